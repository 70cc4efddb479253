#include "rl/gate/gate.hpp"
#include "kernels/rng_streams.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "kernels/gemm_backend.hpp"
#include "kernels/linear.hpp"
#include "kernels/profile.hpp"
#include "kernels/tanh_gaussian.hpp"
#include "rl/timer.hpp"

namespace qmp::rl {

int qswitch_argmax(const float* s, int T, int own) {
  // A non-finite score (a diverged critic) never wins: every comparison with NaN is false, so
  // without the check a NaN at index 0 would pick policy 0 for every instance.
  int best = -1;
  for (int j = 0; j < T; ++j)
    if (std::isfinite(s[j]) && (best < 0 || s[j] > s[best])) best = j;
  if (best < 0 || (std::isfinite(s[own]) && s[own] >= s[best])) return own;
  return best;
}

// Per-thread buffers for scoring one task's instances (sized for the largest task group).
struct BehaviourGate::Scratch {
  std::vector<float> S;        // (O x n) gathered states
  std::vector<float> cand;     // (A x T n) candidates, proposal j in columns [j n, (j + 1) n)
  std::vector<float> zs;       // (h1 x n) W_s S + b
  std::vector<float> z[2];     // (h_max x T n) ping-pong layer outputs
  std::vector<float> q1, q2;   // (T n)
};

namespace {

// Q of one critic (trunk + head h) on T candidate blocks for n states, the state part of the
// first layer computed once: q[j n + k] = Q(S[:, k], cand[:, j n + k]).
void critic_scores(const HeadedNet& net, const float* params, int h, const float* S, int O, const float* cand, int A,
                   int n, int T, std::vector<float>* z, std::vector<float>& zs, float* q) {
  const kernels::Mlp& tr = net.trunk;
  const int L = tr.shape.n_layers();
  const ptrdiff_t nc = ptrdiff_t(T) * n;
  const int h1 = tr.shape.widths[1];
  const float* W1 = params + tr.W[0].offset;
  const ptrdiff_t ld1 = tr.W[0].ld;
  const float* b1 = params + tr.b[0].offset;
  // Z_s = W_s S + b: once per state.
  kernels::gemm(h1, n, O, W1, 1, ld1, S, 1, O, 0.0f, zs.data(), h1, 1, kernels::GemmEpilogue{b1});
  // Z = W_a [a_0 | ... | a_{T-1}] for all T n candidates in one product, plus Z_s per block.
  float* Z = z[0].data();
  kernels::gemm(h1, nc, A, W1 + O * ld1, 1, ld1, cand, 1, A, 0.0f, Z, h1);
  for (int j = 0; j < T; ++j)
    for (int k = 0; k < n; ++k) {
      float* col = Z + (size_t(j) * n + k) * h1;
      const float* s = zs.data() + size_t(k) * h1;
      for (int r = 0; r < h1; ++r) col[r] += s[r];
    }
  kernels::activation_forward(Z, h1, h1, nc, net.activation());
  int cur = 0, width = h1;
  for (int l = 1; l < L; ++l) {
    const int out = tr.shape.widths[l + 1];
    float* Y = z[1 - cur].data();
    kernels::linear_forward(Y, out, params + tr.W[l].offset, tr.W[l].ld, params + tr.b[l].offset, z[cur].data(), width,
                            out, width, nc, 1, net.activation());
    cur = 1 - cur;
    width = out;
  }
  const kernels::Mlp& hd = net.heads[h];
  kernels::linear_forward(q, 1, params + hd.W[0].offset, hd.W[0].ld, params + hd.b[0].offset, z[cur].data(), width, 1,
                          width, nc);
}

}  // namespace

BehaviourGate::BehaviourGate(const Sac& sac, std::span<const int> task_of_instance, GateConfig cfg, uint64_t seed)
    : sac_(sac),
      cfg_(std::move(cfg)),
      T_(sac.n_task()),
      N_(static_cast<int>(task_of_instance.size())),
      O_(sac.config().obs_dim),
      A_(sac.config().act_dim),
      groups_(task_of_instance, sac.n_task()),
      task_(task_of_instance.begin(), task_of_instance.end()),
      rng_(seed, kernels::streams::kGate()) {
  if (cfg_.hold < 1) throw std::invalid_argument("qswitch.hold: expected >= 1, got " + std::to_string(cfg_.hold));
  if (cfg_.kind == GateKind::kDomain && !cfg_.domain.empty() && cfg_.domain.size() != size_t(T_) * T_)
    throw std::invalid_argument("qswitch.domain: expected a " + std::to_string(T_) + " x " + std::to_string(T_) +
                                " matrix for this env, got " + std::to_string(cfg_.domain.size()) + " entries");
  const size_t TAN = size_t(T_) * A_ * N_;
  eps_.resize(TAN);
  prop_.resize(TAN);
  mean_.resize(TAN);
  scores_.assign(size_t(N_) * T_, 0.0f);
  uni_.resize(N_);
  choice_.resize(N_);
  for (int k = 0; k < N_; ++k) choice_[k] = task_[k];
  hold_left_.assign(N_, 0);
  const int m = std::max(1, groups_.max_cols);
  own_obs_.resize(size_t(m) * O_);
  own_eps_.resize(size_t(m) * A_);
  own_act_.resize(size_t(m) * A_);
  const int threads = std::max(1, cfg_.threads > 0 ? cfg_.threads : omp_get_max_threads());
  int hmax = 1;
  for (int w : sac.config().hidden) hmax = std::max(hmax, w);
  for (int t = 0; t < threads; ++t) {
    inf_.push_back(std::make_unique<SacInference>(sac.config(), std::max(N_, 1)));
    auto s = std::make_unique<Scratch>();
    s->S.resize(size_t(m) * O_);
    s->cand.resize(size_t(A_) * T_ * m);
    s->zs.resize(size_t(sac.config().hidden.front()) * m);
    s->z[0].resize(size_t(hmax) * T_ * m);
    s->z[1].resize(size_t(hmax) * T_ * m);
    s->q1.resize(size_t(T_) * m);
    s->q2.resize(size_t(T_) * m);
    scratch_.push_back(std::move(s));
  }
}

BehaviourGate::~BehaviourGate() = default;

void BehaviourGate::act_own(const float* obs, float* actions) {
  Stopwatch clock;
  rng_.fill_normal(eps_.data(), size_t(A_) * N_);
  SacInference& inf = *inf_[0];
  for (int t = 0; t < T_; ++t) {
    const auto& c = groups_.cols[t];
    const int n = static_cast<int>(c.size());
    if (n == 0) continue;
    for (int j = 0; j < n; ++j) {
      std::memcpy(own_obs_.data() + size_t(j) * O_, obs + size_t(c[j]) * O_, sizeof(float) * O_);
      std::memcpy(own_eps_.data() + size_t(j) * A_, eps_.data() + size_t(c[j]) * A_, sizeof(float) * A_);
    }
    sac_.act(t, own_obs_.data(), O_, n, own_eps_.data(), own_act_.data(), A_, nullptr, inf);
    for (int j = 0; j < n; ++j) {
      std::memcpy(actions + size_t(c[j]) * A_, own_act_.data() + size_t(j) * A_, sizeof(float) * A_);
      choice_[c[j]] = t;
    }
  }
  times_.policy += clock.lap();
}

void BehaviourGate::propose(const float* obs) {
  rng_.fill_normal(eps_.data(), eps_.size());
  const size_t AN = size_t(A_) * N_;
  const kernels::TanhGaussianConfig tg{sac_.config().log_std_min, sac_.config().log_std_max};
  const int threads = static_cast<int>(inf_.size());
  const kernels::profile::Region region("gate.policy");
#pragma omp parallel for schedule(static, 1) num_threads(threads)
  for (int j = 0; j < T_; ++j) {
    const kernels::profile::ThreadWork work;
    SacInference& inf = *inf_[omp_get_thread_num()];
    sac_.actor_head(j, obs, O_, N_, inf.head.data(), inf);
    kernels::tanh_gaussian_sample(prop_.data() + j * AN, A_, inf.logp.data(), inf.head.data(), 2 * A_,
                                  eps_.data() + j * AN, A_, A_, N_, tg);
    if (cfg_.score_mean) kernels::tanh_gaussian_mean_action(mean_.data() + j * AN, A_, inf.head.data(), 2 * A_, A_, N_);
  }
}

void BehaviourGate::score(const float* obs, std::span<const float* const> cand, float* scores) {
  score_columns(obs, cand, groups_.cols, scores);
}

void BehaviourGate::score_columns(const float* obs, std::span<const float* const> cand,
                                  const std::vector<std::vector<int>>& cols, float* scores) {
  if (static_cast<int>(cand.size()) != T_)
    throw std::invalid_argument("BehaviourGate::score: expected " + std::to_string(T_) + " candidate blocks");
  const int threads = static_cast<int>(scratch_.size());
  const kernels::profile::Region region("gate.qswitch");
#pragma omp parallel for schedule(static, 1) num_threads(threads)
  for (int i = 0; i < T_; ++i) {
    const kernels::profile::ThreadWork work;
    Scratch& s = *scratch_[omp_get_thread_num()];
    const auto& c = cols[i];
    const int n = static_cast<int>(c.size());
    if (n == 0) continue;
    for (int k = 0; k < n; ++k) std::memcpy(s.S.data() + size_t(k) * O_, obs + size_t(c[k]) * O_, sizeof(float) * O_);
    for (int j = 0; j < T_; ++j)
      for (int k = 0; k < n; ++k)
        std::memcpy(s.cand.data() + (size_t(j) * n + k) * A_, cand[j] + size_t(c[k]) * A_, sizeof(float) * A_);
    const SacUnit<float>& u = sac_.unit(sac_.unit_of_task(i));
    const int h = sac_.head_of_task(i);
    critic_scores(u.q1, u.critic_block.params(), h, s.S.data(), O_, s.cand.data(), A_, n, T_, s.z, s.zs, s.q1.data());
    if (cfg_.score_min) {
      critic_scores(u.q2, u.critic_block.params(), h, s.S.data(), O_, s.cand.data(), A_, n, T_, s.z, s.zs,
                    s.q2.data());
      for (int k = 0; k < T_ * n; ++k) s.q1[k] = std::min(s.q1[k], s.q2[k]);
    }
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < T_; ++j) scores[size_t(c[k]) * T_ + j] = s.q1[size_t(j) * n + k];
  }
}

void BehaviourGate::act(const float* obs, bool mixture, float* actions) {
  if (!mixture || cfg_.kind == GateKind::kOwn) {
    act_own(obs, actions);
    return;
  }
  Stopwatch clock;
  propose(obs);
  times_.policy += clock.lap();
  // Instances whose hold ran out choose again.
  std::vector<int> fresh;
  fresh.reserve(N_);
  for (int k = 0; k < N_; ++k)
    if (hold_left_[k] <= 0) fresh.push_back(k);
  if (cfg_.kind == GateKind::kQSwitch) {
    const size_t AN = size_t(A_) * N_;
    std::vector<const float*> cand(T_);
    const float* base = cfg_.score_mean ? mean_.data() : prop_.data();
    for (int j = 0; j < T_; ++j) cand[j] = base + j * AN;
    // Only instances choosing this step are scored: with hold H that is about 1/H of them.
    if (static_cast<int>(fresh.size()) == N_) {
      score(obs, cand, scores_.data());
    } else if (!fresh.empty()) {
      fresh_cols_.resize(T_);
      for (auto& c : fresh_cols_) c.clear();
      for (int k : fresh) fresh_cols_[task_[k]].push_back(k);
      score_columns(obs, cand, fresh_cols_, scores_.data());
    }
    for (int k : fresh) choice_[k] = qswitch_argmax(scores_.data() + size_t(k) * T_, T_, task_[k]);
  } else {
    choose_random(fresh);
  }
  for (int k = 0; k < N_; ++k) {
    if (hold_left_[k] <= 0) hold_left_[k] = cfg_.hold;
    --hold_left_[k];
    std::memcpy(actions + size_t(k) * A_, prop_.data() + (size_t(choice_[k]) * N_ + k) * A_, sizeof(float) * A_);
  }
  times_.qswitch += clock.lap();
}

void BehaviourGate::choose_random(std::span<int> fresh) {
  // One uniform per instance every step (used or not), so the stream does not depend on holds.
  rng_.fill_uniform(uni_.data(), uni_.size());
  for (int k : fresh) {
    const int i = task_[k];
    const float u = uni_[k];
    if (cfg_.kind == GateKind::kUniform || cfg_.domain.empty()) {
      choice_[k] = std::min(T_ - 1, static_cast<int>(u * T_));
      continue;
    }
    const double* w = cfg_.domain.data() + size_t(i) * T_;
    double total = 0;
    for (int j = 0; j < T_; ++j) total += w[j];
    double acc = 0;
    int pick = T_ - 1;
    for (int j = 0; j < T_; ++j) {
      acc += w[j];
      if (u * total < acc) {
        pick = j;
        break;
      }
    }
    while (w[pick] <= 0 && pick > 0) --pick;  // never land on a zero weight by rounding
    choice_[k] = pick;
  }
}

void BehaviourGate::end_episodes(std::span<const uint8_t> done) {
  for (int k = 0; k < N_; ++k)
    if (done[k]) hold_left_[k] = 0;
}

void BehaviourGate::reset_holds() { std::fill(hold_left_.begin(), hold_left_.end(), 0); }

void qswitch_scores_ref(const Sac& sac, std::span<const int> task_of_instance, const float* obs,
                        std::span<const float* const> cand, bool score_min, float* scores) {
  const int T = sac.n_task(), O = sac.config().obs_dim, A = sac.config().act_dim;
  SacInference inf(sac.config(), 1);
  for (size_t k = 0; k < task_of_instance.size(); ++k)
    for (int j = 0; j < T; ++j) {
      float q1 = 0, q2 = 0;
      sac.q_values(task_of_instance[k], obs + k * O, O, cand[j] + k * A, A, 1, &q1, &q2, inf);
      scores[k * T + j] = score_min ? std::min(q1, q2) : q1;
    }
}

}  // namespace qmp::rl
