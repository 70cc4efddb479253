#include "kernels/optim.hpp"

#include <cmath>

namespace qmp::kernels {

template <class T>
void adam_step(T* __restrict p, T* __restrict m, T* __restrict v, const T* __restrict g, size_t n,
               const AdamConfig& cfg, int64_t t) {
  const double bc1 = 1.0 - std::pow(double(cfg.beta1), double(t));
  const double bc2 = 1.0 - std::pow(double(cfg.beta2), double(t));
  const T step = T(cfg.lr / bc1);
  const T inv_sqrt_bc2 = T(1.0 / std::sqrt(bc2));
  const T b1 = T(cfg.beta1), b2 = T(cfg.beta2), eps = T(cfg.eps);
  const T c1 = T(1) - b1, c2 = T(1) - b2;
#pragma omp simd
  for (size_t i = 0; i < n; ++i) {
    const T gi = g[i];
    const T mi = b1 * m[i] + c1 * gi;
    const T vi = b2 * v[i] + c2 * gi * gi;
    m[i] = mi;
    v[i] = vi;
    p[i] -= step * mi / (std::sqrt(vi) * inv_sqrt_bc2 + eps);
  }
}

template <class T>
void adam_step_ref(T* p, T* m, T* v, const T* g, size_t n, const AdamConfig& cfg, int64_t t) {
  for (size_t i = 0; i < n; ++i) {
    m[i] = T(cfg.beta1 * double(m[i]) + (1.0 - cfg.beta1) * double(g[i]));
    v[i] = T(cfg.beta2 * double(v[i]) + (1.0 - cfg.beta2) * double(g[i]) * double(g[i]));
    const double m_hat = double(m[i]) / (1.0 - std::pow(double(cfg.beta1), double(t)));
    const double v_hat = double(v[i]) / (1.0 - std::pow(double(cfg.beta2), double(t)));
    p[i] = T(double(p[i]) - cfg.lr * m_hat / (std::sqrt(v_hat) + cfg.eps));
  }
}

template <class T>
void polyak_update(T* __restrict target, const T* __restrict online, size_t n, T keep) {
  const T mix = T(1) - keep;
#pragma omp simd
  for (size_t i = 0; i < n; ++i) target[i] = keep * target[i] + mix * online[i];
}

template <class T>
void polyak_update_ref(T* target, const T* online, size_t n, T keep) {
  for (size_t i = 0; i < n; ++i) target[i] = T(double(keep) * target[i] + (1.0 - double(keep)) * online[i]);
}

template void adam_step<float>(float*, float*, float*, const float*, size_t, const AdamConfig&, int64_t);
template void adam_step<double>(double*, double*, double*, const double*, size_t, const AdamConfig&, int64_t);
template void adam_step_ref<float>(float*, float*, float*, const float*, size_t, const AdamConfig&, int64_t);
template void adam_step_ref<double>(double*, double*, double*, const double*, size_t, const AdamConfig&, int64_t);
template void polyak_update<float>(float*, const float*, size_t, float);
template void polyak_update<double>(double*, const double*, size_t, double);
template void polyak_update_ref<float>(float*, const float*, size_t, float);
template void polyak_update_ref<double>(double*, const double*, size_t, double);

}  // namespace qmp::kernels
