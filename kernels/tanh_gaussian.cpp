#include "kernels/tanh_gaussian.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace qmp::kernels {

template <class T>
T log1m_tanh_sq(T u) {
  // softplus(x) = max(x, 0) + log1p(exp(-|x|)) never overflows.
  const T x = T(-2) * u;
  const T softplus = std::max(x, T(0)) + std::log1p(std::exp(-std::abs(x)));
  return T(2) * (std::numbers::ln2_v<T> - u - softplus);
}

template <class T>
void tanh_gaussian_sample(T* action, ptrdiff_t ld_act, T* log_prob, const T* head, ptrdiff_t ld_head, const T* eps,
                          ptrdiff_t ld_eps, ptrdiff_t A, ptrdiff_t B, const TanhGaussianConfig& cfg) {
  const T half_log_2pi = T(0.5) * std::log(T(2) * std::numbers::pi_v<T>);
  const T lo = T(cfg.log_std_min), hi = T(cfg.log_std_max);
  for (ptrdiff_t j = 0; j < B; ++j) {
    const T* mu = head + j * ld_head;
    const T* raw_ls = mu + A;
    const T* e = eps + j * ld_eps;
    T* a = action + j * ld_act;
    T lp = 0;
    for (ptrdiff_t k = 0; k < A; ++k) {
      const T ls = std::clamp(raw_ls[k], lo, hi);
      const T u = mu[k] + std::exp(ls) * e[k];
      a[k] = std::tanh(u);
      lp += T(-0.5) * e[k] * e[k] - ls - half_log_2pi - log1m_tanh_sq(u);
    }
    log_prob[j] = lp;
  }
}

template <class T>
void tanh_gaussian_mean_action(T* action, ptrdiff_t ld_act, const T* head, ptrdiff_t ld_head, ptrdiff_t A, ptrdiff_t B) {
  for (ptrdiff_t j = 0; j < B; ++j)
    for (ptrdiff_t k = 0; k < A; ++k) action[k + j * ld_act] = std::tanh(head[k + j * ld_head]);
}

template <class T>
void tanh_gaussian_backward(T* d_head, ptrdiff_t ld_dhead, const T* head, ptrdiff_t ld_head, const T* eps,
                            ptrdiff_t ld_eps, const T* d_action, ptrdiff_t ld_dact, const T* d_log_prob, ptrdiff_t A,
                            ptrdiff_t B, const TanhGaussianConfig& cfg) {
  const T lo = T(cfg.log_std_min), hi = T(cfg.log_std_max);
  for (ptrdiff_t j = 0; j < B; ++j) {
    const T* mu = head + j * ld_head;
    const T* raw_ls = mu + A;
    const T* e = eps + j * ld_eps;
    const T* da = d_action + j * ld_dact;
    T* d_mu = d_head + j * ld_dhead;
    T* d_ls = d_mu + A;
    const T dlp = d_log_prob[j];
    for (ptrdiff_t k = 0; k < A; ++k) {
      const bool inside = raw_ls[k] >= lo && raw_ls[k] <= hi;
      const T ls = std::clamp(raw_ls[k], lo, hi);
      const T sd = std::exp(ls);
      const T u = mu[k] + sd * e[k];
      const T a = std::tanh(u);
      // d log pi / du = -d log(1 - tanh^2 u)/du = 2 tanh(u); d log pi / d ls (explicit) = -1.
      const T du = da[k] * (T(1) - a * a) + dlp * T(2) * a;
      d_mu[k] = du;
      const T d_clamped = du * sd * e[k] - dlp;  // d loss / d ls at the clamped value
      const bool inward = (raw_ls[k] > hi && d_clamped > T(0)) || (raw_ls[k] < lo && d_clamped < T(0));
      d_ls[k] = inside || (cfg.pass_inward && inward) ? d_clamped : T(0);
    }
  }
}

#define QMP_INSTANTIATE_TG(T)                                                                                       \
  template T log1m_tanh_sq<T>(T);                                                                                   \
  template void tanh_gaussian_sample<T>(T*, ptrdiff_t, T*, const T*, ptrdiff_t, const T*, ptrdiff_t, ptrdiff_t,    \
                                        ptrdiff_t, const TanhGaussianConfig&);                                      \
  template void tanh_gaussian_mean_action<T>(T*, ptrdiff_t, const T*, ptrdiff_t, ptrdiff_t, ptrdiff_t);             \
  template void tanh_gaussian_backward<T>(T*, ptrdiff_t, const T*, ptrdiff_t, const T*, ptrdiff_t, const T*,        \
                                          ptrdiff_t, const T*, ptrdiff_t, ptrdiff_t, const TanhGaussianConfig&);
QMP_INSTANTIATE_TG(float)
QMP_INSTANTIATE_TG(double)
#undef QMP_INSTANTIATE_TG

}  // namespace qmp::kernels
