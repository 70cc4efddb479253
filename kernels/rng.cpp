#include "kernels/rng.hpp"

namespace qmp::kernels {

uint64_t fill_uniform(float* out, size_t n, float lo, float hi, uint64_t seed, uint64_t stream,
                      uint64_t counter) {
  const float scale = hi - lo;
  size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const Philox4x32Block b = philox4x32(seed, stream, counter++);
    for (int k = 0; k < 4; ++k) out[i + k] = lo + scale * u32_to_unit(b.w[k]);
  }
  if (i < n) {
    const Philox4x32Block b = philox4x32(seed, stream, counter++);
    for (int k = 0; i < n; ++k, ++i) out[i] = lo + scale * u32_to_unit(b.w[k]);
  }
  return counter;
}

uint64_t fill_normal(float* out, size_t n, uint64_t seed, uint64_t stream, uint64_t counter) {
  size_t i = 0;
  float z[4];
  for (; i < n; i += 4) {
    const Philox4x32Block b = philox4x32(seed, stream, counter++);
    box_muller(b.w[0], b.w[1], z[0], z[1]);
    box_muller(b.w[2], b.w[3], z[2], z[3]);
    for (size_t k = 0; k < 4 && i + k < n; ++k) out[i + k] = z[k];
  }
  return counter;
}

}  // namespace qmp::kernels
