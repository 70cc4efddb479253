#include "kernels/dense.hpp"

#include <mutex>

namespace qmp::kernels {

ptrdiff_t padded_ld(ptrdiff_t rows) {
  ptrdiff_t ld = round_up(rows, kLineFloats);
  if (ld % 256 == 0) ld += kLineFloats;
  return ld;
}

void configure_eigen() {
  static std::once_flag once;
  // L1 64 KiB, L2 1 MiB, L3 32 MiB per core on this EPYC (PEERS.md); Eigen's defaults block
  // K = 256 products badly here.
  std::call_once(once, [] { Eigen::setCpuCacheSizes(64 << 10, 1 << 20, 32 << 20); });
}

}  // namespace qmp::kernels
