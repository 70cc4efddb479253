// The tanh-squashed diagonal Gaussian policy head used by SAC.
//
// The actor network's output `head` is (2A x B): rows [0, A) are the mean mu, rows [A, 2A) the
// raw log-std, clamped to [log_std_min, log_std_max] (gradient zero outside the clamp).
// With eps ~ N(0, I) (A x B) supplied by the caller (counter-based RNG):
//   u = mu + exp(ls) * eps,   a = tanh(u)
//   log pi(a) = sum_k [ -eps_k^2 / 2 - ls_k - log(2 pi) / 2 - log(1 - tanh(u_k)^2) ]
// and log(1 - tanh(u)^2) is evaluated as 2 (log 2 - u - softplus(-2u)), which stays finite for
// any |u| (the naive form is log(0) once tanh rounds to 1).
#pragma once

#include <cstddef>

namespace qmp::kernels {

struct TanhGaussianConfig {
  float log_std_min = -20.0f;
  float log_std_max = 2.0f;
  // The backward pass at a raw log-std outside the clamp. false: nothing (the clamp's true
  // derivative, as garage and Stable-Baselines3 have it). true: the gradient at the clamped value
  // when a descent step on it moves the raw log-std back toward the interval, else nothing, so a
  // head that has left the clamp can return (docs/RESULTS.md "Learner failures"). The forward
  // pass is the same either way.
  bool pass_inward = false;
};

// action (A x B), log_prob (B). ld_head / ld_eps / ld_act are leading dimensions.
template <class T>
void tanh_gaussian_sample(T* action, ptrdiff_t ld_act, T* log_prob, const T* head, ptrdiff_t ld_head, const T* eps,
                          ptrdiff_t ld_eps, ptrdiff_t A, ptrdiff_t B, const TanhGaussianConfig& cfg);

// The deterministic action used for evaluation: a = tanh(mu).
template <class T>
void tanh_gaussian_mean_action(T* action, ptrdiff_t ld_act, const T* head, ptrdiff_t ld_head, ptrdiff_t A, ptrdiff_t B);

// Given d(loss)/d(action) (A x B) and d(loss)/d(log_prob) (B) for the sample drawn with the
// same head and eps, writes d(loss)/d(head) (2A x B) through the reparameterisation (for a raw
// log-std outside the clamp, see TanhGaussianConfig::pass_inward).
// For SAC's actor loss mean(alpha log pi - Q(s, a)): d_action = -dQ/da / B, d_log_prob = alpha / B.
template <class T>
void tanh_gaussian_backward(T* d_head, ptrdiff_t ld_dhead, const T* head, ptrdiff_t ld_head, const T* eps,
                            ptrdiff_t ld_eps, const T* d_action, ptrdiff_t ld_dact, const T* d_log_prob, ptrdiff_t A,
                            ptrdiff_t B, const TanhGaussianConfig& cfg);

// Numerically stable log(1 - tanh(u)^2).
template <class T>
T log1m_tanh_sq(T u);

}  // namespace qmp::kernels
