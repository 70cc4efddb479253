// Random test data from the counter-based generator: drawn in float (so a double copy holds
// exactly the same values) and returned as T.
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/rng.hpp"

namespace qmp::testing {

template <class T>
std::vector<T> uniform_values(size_t n, uint64_t seed, uint64_t stream, float scale = 1.0f) {
  std::vector<float> f(n);
  kernels::fill_uniform(f.data(), n, -scale, scale, seed, stream, 0);
  return std::vector<T>(f.begin(), f.end());
}

}  // namespace qmp::testing
