#include "rl/methods/dnc.hpp"
#include "kernels/rng_streams.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "kernels/optim.hpp"
#include "sim/batch.hpp"

namespace qmp::rl {

template <class T>
double diag_gauss_kl(const T* hp, ptrdiff_t ld_p, const T* hq, ptrdiff_t ld_q, int A, int n, double scale, T* dq,
                     ptrdiff_t ld_d, float log_std_min, float log_std_max) {
  double total = 0;
  const T lo = T(log_std_min), hi = T(log_std_max), c = T(scale / n);
  for (int k = 0; k < n; ++k) {
    const T* p = hp + k * ld_p;
    const T* q = hq + k * ld_q;
    for (int d = 0; d < A; ++d) {
      const T lsp = std::clamp(p[A + d], lo, hi), lsq_raw = q[A + d], lsq = std::clamp(lsq_raw, lo, hi);
      const T var_p = std::exp(T(2) * lsp), inv_var_q = std::exp(T(-2) * lsq);
      const T diff = p[d] - q[d];
      const T ratio = (var_p + diff * diff) * inv_var_q;
      total += double(lsq - lsp + T(0.5) * ratio - T(0.5));
      if (dq) {
        T* g = dq + k * ld_d;
        g[d] += c * (-diff * inv_var_q);
        if (lsq_raw >= lo && lsq_raw <= hi) g[A + d] += c * (T(1) - ratio);
      }
    }
  }
  return total * scale / n;
}

template double diag_gauss_kl<float>(const float*, ptrdiff_t, const float*, ptrdiff_t, int, int, double, float*,
                                     ptrdiff_t, float, float);
template double diag_gauss_kl<double>(const double*, ptrdiff_t, const double*, ptrdiff_t, int, int, double, double*,
                                      ptrdiff_t, float, float);

// ---- the KL term -------------------------------------------------------------------------

template <class T>
DncKlTerm<T>::DncKlTerm(const SacConfig& cfg, double beta, KlStates states) : cfg_(cfg), beta_(beta), states_(states) {
  if (cfg.variant != NetVariant::kSeparate)
    throw std::invalid_argument("dnc: the KL term needs one network per task (variant separate), got " +
                                std::string(net_variant_name(cfg.variant)));
}

template <class T>
void DncKlTerm<T>::before_update(std::span<SacUnit<T>* const> units) {
  units_.assign(units.begin(), units.end());
  const size_t n = units_.size();
  snapshot_.resize(n);
  for (size_t u = 0; u < n; ++u)
    snapshot_[u].assign(units_[u]->actor_block.params(), units_[u]->actor_block.params() + units_[u]->actor_block.size());
  if (work_.size() != n) {
    work_.clear();
    work_.resize(n);
    const int B = cfg_.batch_size, O = cfg_.obs_dim, A = cfg_.act_dim;
    for (size_t u = 0; u < n; ++u) {
      Work& w = work_[u];
      w.S.assign(size_t(O) * B, T(0));
      w.d_head.assign(size_t(2 * A) * B, T(0));
      w.ws = HeadedWorkspace<T>(units_[u]->actor, B);
      w.ws_j = HeadedWorkspace<T>(units_[u]->actor, B);
    }
  }
}

template <class T>
double DncKlTerm<T>::add_param_grad(SacUnit<T>& u, int h) {
  if (beta_ == 0.0 || units_.size() < 2) return 0.0;
  const int O = cfg_.obs_dim, A = cfg_.act_dim, B = u.s.N(), n = static_cast<int>(units_.size());
  Work& w = work_[u.index];
  const ptrdiff_t seg_v[2] = {0, B};
  const std::span<const ptrdiff_t> seg(seg_v, 2);
  // States: the unit's own batch, or column k from task (k mod T)'s batch (all batches are
  // drawn before any unit updates, and no update writes them).
  for (int k = 0; k < B; ++k) {
    const SacUnit<T>& src = states_ == KlStates::kMixed ? *units_[k % n] : u;
    std::memcpy(w.S.data() + size_t(k) * O, src.s.obs.data() + size_t(k) * O, sizeof(T) * O);
  }
  headed_forward(u.actor, u.actor_block.params(), w.ws, w.S.data(), O, seg);
  std::fill(w.d_head.begin(), w.d_head.end(), T(0));
  double loss = 0;
  for (int j = 0; j < n; ++j) {
    if (j == u.index) continue;
    headed_forward(u.actor, snapshot_[j].data(), w.ws_j, w.S.data(), O, seg);
    loss += diag_gauss_kl(w.ws_j.y.data(), w.ws_j.ld_y, w.ws.y.data(), w.ws.ld_y, A, B, beta_, w.d_head.data(), 2 * A,
                          cfg_.log_std_min, cfg_.log_std_max);
  }
  headed_backward(u.actor, u.actor_block.params(), u.actor_block.grads(), w.ws, w.S.data(), O, w.d_head.data(), 2 * A,
                  seg, static_cast<T*>(nullptr), 0, T(1), true);
  (void)h;
  return loss;
}

template class DncKlTerm<float>;
template class DncKlTerm<double>;

// ---- distillation ------------------------------------------------------------------------

DistillResult dnc_distill(Sac& sac, std::span<const ReplayBuffer> replay, int steps, float lr, uint64_t seed,
                          uint64_t index, bool reset_policies) {
  const SacConfig& cfg = sac.config();
  if (cfg.variant != NetVariant::kSeparate)
    throw std::invalid_argument("dnc distillation needs one network per task (variant separate)");
  const int T = cfg.n_task, O = cfg.obs_dim, A = cfg.act_dim, B = cfg.batch_size, N = T * B;
  for (int t = 0; t < T; ++t)
    if (replay[t].size() == 0) throw std::invalid_argument("dnc distillation: replay of task " + std::to_string(t) + " is empty");
  SacUnit<float>& u0 = sac.unit(0);
  kernels::ParamBlock<float> central(u0.actor_block.layout());
  std::memcpy(central.params(), u0.actor_block.params(), sizeof(float) * central.size());
  const HeadedNet& net = u0.actor;
  HeadedWorkspace<float> ws(net, N);
  SacInference inf(cfg, B);
  std::vector<float> S(size_t(O) * N), target(size_t(2 * A) * N), d_head(size_t(2 * A) * N);
  std::vector<float> act(size_t(A) * B), nxt(size_t(O) * B), rew(B), term(B);
  std::vector<uint32_t> idx(B);
  kernels::RngStream rng(seed, kernels::streams::kDistill(index));
  const ptrdiff_t seg_v[2] = {0, N};
  const std::span<const ptrdiff_t> seg(seg_v, 2);
  auto draw = [&] {
    for (int t = 0; t < T; ++t) {
      sample_indices(rng, replay[t].size(), idx);
      float* s = S.data() + size_t(t) * B * O;
      replay[t].gather<float>(idx, s, O, act.data(), A, rew.data(), nxt.data(), term.data());
      sac.actor_head(t, s, O, B, target.data() + size_t(t) * B * 2 * A, inf);
    }
  };
  auto kl_now = [&] {
    headed_forward(net, central.params(), ws, S.data(), O, seg);
    return diag_gauss_kl<float>(target.data(), 2 * A, ws.y.data(), ws.ld_y, A, N, 1.0, nullptr, 0, cfg.log_std_min,
                                cfg.log_std_max);
  };
  // A held-out batch for the before/after numbers.
  draw();
  std::vector<float> S_eval = S, target_eval = target;
  DistillResult res;
  res.kl_before = kl_now();
  kernels::AdamConfig ac;
  ac.lr = lr;
  for (int step = 0; step < steps; ++step) {
    draw();
    headed_forward(net, central.params(), ws, S.data(), O, seg);
    std::fill(d_head.begin(), d_head.end(), 0.0f);
    diag_gauss_kl<float>(target.data(), 2 * A, ws.y.data(), ws.ld_y, A, N, 1.0, d_head.data(), 2 * A,
                         cfg.log_std_min, cfg.log_std_max);
    headed_backward(net, central.params(), central.grads(), ws, S.data(), O, d_head.data(), 2 * A, seg,
                    static_cast<float*>(nullptr), 0, 0.0f, true);
    kernels::adam_step(central.params(), central.adam_m(), central.adam_v(), central.grads(), central.size(), ac,
                       ++central.adam_steps);
  }
  S = S_eval;
  target = target_eval;
  res.kl_after = kl_now();
  if (reset_policies)
    for (int t = 0; t < T; ++t)
      std::memcpy(sac.unit(t).actor_block.params(), central.params(), sizeof(float) * central.size());
  return res;
}

}  // namespace qmp::rl
