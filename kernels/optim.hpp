// Optimizer kernels over a whole parameter block: one flat loop each.
#pragma once

#include <cstddef>
#include <cstdint>

namespace qmp::kernels {

struct AdamConfig {
  float lr = 3e-4f;
  float beta1 = 0.9f;
  float beta2 = 0.999f;
  float eps = 1e-8f;
};

// One Adam step with bias correction (as torch.optim.Adam, no weight decay), step t >= 1:
//   m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2
//   p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)
// All arrays (n).
template <class T>
void adam_step(T* __restrict p, T* __restrict m, T* __restrict v, const T* __restrict g, size_t n,
               const AdamConfig& cfg, int64_t t);
template <class T>
void adam_step_ref(T* p, T* m, T* v, const T* g, size_t n, const AdamConfig& cfg, int64_t t);

// Polyak averaging of a whole block: target = keep * target + (1 - keep) * online.
// (The paper's "tau 0.995" is `keep`.)
template <class T>
void polyak_update(T* __restrict target, const T* __restrict online, size_t n, T keep);
template <class T>
void polyak_update_ref(T* target, const T* online, size_t n, T keep);

}  // namespace qmp::kernels
