// Shapes shared by the MLP benchmark and its libtorch peer, so both run the same work.
#pragma once

#include <cstdint>

namespace qmp::bench {

// 2 hidden layers of 256, tanh (the paper's Table 1).
constexpr int kHidden = 256;

// FLOPs of one forward + backward (dW, db; dX for every layer but the first) + Adam-free.
inline double mlp_fwd_bwd_flops(int in, int out, int batch) {
  const double macs = double(in) * kHidden + double(kHidden) * kHidden + double(kHidden) * out;
  const double dx_macs = double(kHidden) * kHidden + double(kHidden) * out;  // no dX into the input
  return 2.0 * batch * (2.0 * macs + dx_macs);
}

}  // namespace qmp::bench
