#include "rl/sac.hpp"
#include "kernels/rng_streams.hpp"

#include "rl/io/run_dir.hpp"

#include <omp.h>

#include <algorithm>
#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <string>
#include <utility>

#include "kernels/dense.hpp"
#include "kernels/optim.hpp"
#include "kernels/profile.hpp"
#include "kernels/tanh_gaussian.hpp"
#include "rl/timer.hpp"
#include "sim/batch.hpp"

namespace qmp::rl {

using kernels::ParamBlock;
using kernels::ParamLayout;

namespace {
std::string str(double v) { return std::to_string(v); }
void demand(bool ok, const std::string& field, const std::string& expected, const std::string& got) {
  if (!ok) throw std::invalid_argument("SacConfig." + field + ": expected " + expected + ", got " + got);
}
}  // namespace

void SacConfig::validate() const {
  demand(obs_dim > 0, "obs_dim", "> 0", str(obs_dim));
  demand(act_dim > 0, "act_dim", "> 0", str(act_dim));
  demand(n_task > 0, "n_task", "> 0", str(n_task));
  demand(!hidden.empty(), "hidden", "at least one width", "none");
  for (int w : hidden) demand(w > 0, "hidden", "positive widths", str(w));
  demand(batch_size > 0, "batch_size", "> 0", str(batch_size));
  demand(gamma >= 0 && gamma <= 1, "gamma", "in [0, 1]", str(gamma));
  demand(polyak_keep >= 0 && polyak_keep <= 1, "polyak_keep", "in [0, 1]", str(polyak_keep));
  demand(lr_actor >= 0, "lr_actor", ">= 0", str(lr_actor));
  demand(lr_critic >= 0, "lr_critic", ">= 0", str(lr_critic));
  demand(lr_alpha >= 0, "lr_alpha", ">= 0", str(lr_alpha));
  demand(log_std_min < log_std_max, "log_std_min", "< log_std_max", str(log_std_min));
  demand(threads >= 0, "threads", ">= 0", str(threads));
}

std::vector<std::string> metric_names() {
  return {"losses/qf1_loss", "losses/qf2_loss",  "losses/qf1_values", "losses/qf2_values", "losses/actor_loss",
          "losses/alpha",    "losses/alpha_loss", "losses/entropy",    "losses/extra_actor_loss",
          "policy/log_std_clamped", "policy/action_saturated"};
}
std::vector<double> metric_values(const SacMetrics& m) {
  return {m.qf1_loss, m.qf2_loss, m.qf1_values, m.qf2_values, m.actor_loss, m.alpha, m.alpha_loss, m.entropy,
          m.extra_actor_loss, m.log_std_clamped, m.action_saturated};
}

SacStageTimes& SacStageTimes::operator+=(const SacStageTimes& o) {
  sample += o.sample;
  target += o.target;
  critic += o.critic;
  actor += o.actor;
  alpha += o.alpha;
  polyak += o.polyak;
  return *this;
}

// ---- units -------------------------------------------------------------------------------

namespace {

// Initialises a block's params from the float PyTorch-style init (double units for tests).
template <class T>
void init_net(const HeadedNet& net, ParamBlock<T>& block, uint64_t seed, uint64_t stream) {
  if constexpr (std::is_same_v<T, float>) {
    init_headed_net(net, block.params(), seed, stream);
  } else {
    // Round-trip the block through float so other nets already in it are kept (they came
    // from this float init, so the round trip is exact).
    std::vector<float> tmp(block.params(), block.params() + block.size());
    init_headed_net(net, tmp.data(), seed, stream);
    for (size_t i = 0; i < tmp.size(); ++i) block.params()[i] = T(tmp[i]);
  }
}

}  // namespace

template <class T>
SacUnit<T>::SacUnit(const SacConfig& cfg, int unit_index) : index(unit_index), n_heads(cfg.n_heads()) {
  cfg.validate();
  const int O = cfg.obs_dim, A = cfg.act_dim, H = n_heads, N = cfg.unit_batch();
  ParamLayout la, lc, lt;
  actor = add_headed_net(la, O, cfg.hidden, 2 * A, cfg.activation, H, "pi.");
  q1 = add_headed_net(lc, O + A, cfg.hidden, 1, cfg.activation, H, "q1.");
  q2 = add_headed_net(lc, O + A, cfg.hidden, 1, cfg.activation, H, "q2.");
  ParamLayout lalpha;
  log_alpha = lalpha.add("log_alpha", H, 1);
  actor_block = ParamBlock<T>(la);
  critic_block = ParamBlock<T>(lc);
  target_block = ParamBlock<T>(lc);
  alpha_block = ParamBlock<T>(lalpha);

  const uint64_t base = uint64_t(unit_index) * 4;
  init_net(actor, actor_block, cfg.seed, kernels::streams::kInit(base + 0));
  init_net(q1, critic_block, cfg.seed, kernels::streams::kInit(base + 1));
  init_net(q2, critic_block, cfg.seed, kernels::streams::kInit(base + 2));
  std::memcpy(target_block.params(), critic_block.params(), sizeof(T) * critic_block.size());
  for (int h = 0; h < H; ++h) alpha_block.param(log_alpha)[h] = T(cfg.init_log_alpha);
  if constexpr (std::is_same_v<T, float>)
    packed.reset(new PackedNets{kernels::PackedWeights(actor_block), kernels::PackedWeights(critic_block),
                                kernels::PackedWeights(target_block, true, false)});

  // Replay indices and update noise: one stream each per unit.
  sample_rng = kernels::RngStream(cfg.seed, kernels::streams::kReplaySample(uint64_t(unit_index)));
  noise_rng = kernels::RngStream(cfg.seed, kernels::streams::kUpdateNoise(uint64_t(unit_index)));

  s.seg.resize(H + 1);
  for (int h = 0; h <= H; ++h) s.seg[h] = static_cast<ptrdiff_t>(h) * (N / H);
  const size_t n = static_cast<size_t>(N);
  s.obs.assign(O * n, T(0));
  s.next_obs.assign(O * n, T(0));
  s.act.assign(A * n, T(0));
  s.reward.assign(n, T(0));
  s.terminated.assign(n, T(0));
  s.eps_next.assign(A * n, T(0));
  s.eps_pi.assign(A * n, T(0));
  s.a_next.assign(A * n, T(0));
  s.a_pi.assign(A * n, T(0));
  s.logp_next.assign(n, T(0));
  s.logp_pi.assign(n, T(0));
  s.y.assign(n, T(0));
  s.dq1.assign(n, T(0));
  s.dq2.assign(n, T(0));
  s.ld_sa = kernels::padded_ld(O + A);
  s.sa.assign(s.ld_sa * n, T(0));
  s.d_sa1.assign(A * n, T(0));
  s.d_sa2.assign(A * n, T(0));
  s.head_pi.assign(2 * A * n, T(0));
  s.d_head.assign(2 * A * n, T(0));
  s.d_act.assign(A * n, T(0));
  s.d_logp.assign(n, T(0));
  s.alpha.assign(H, T(0));
}

template <class T>
SacWorkspace<T>::SacWorkspace(const HeadedNet& actor_net, const HeadedNet& critic_net, ptrdiff_t max_cols)
    : actor(actor_net, max_cols), q1(critic_net, max_cols), q2(critic_net, max_cols) {}

template <class T>
SacWorkspace<T>::SacWorkspace(const SacUnit<T>& u) : SacWorkspace(u.actor, u.q1, u.s.N()) {}

template <class T>
uint64_t SacUnit<T>::hash() const {
  uint64_t h = 0xcbf29ce484222325ull;
  for (const ParamBlock<T>* b : {&actor_block, &critic_block, &target_block, &alpha_block}) {
    h = kernels::hash_bytes(b->raw(), sizeof(T) * b->raw_size(), h);
    h = kernels::hash_bytes(&b->adam_steps, sizeof(b->adam_steps), h);
  }
  return h;
}

// ---- the update --------------------------------------------------------------------------

namespace {

// sa = [s; a] column by column: the critics' input.
template <class T>
void concat_sa(T* sa, ptrdiff_t ld_sa, const T* s, int O, const T* a, int A, int N) {
  for (int j = 0; j < N; ++j) {
    std::memcpy(sa + j * ld_sa, s + ptrdiff_t(j) * O, sizeof(T) * O);
    std::memcpy(sa + j * ld_sa + O, a + ptrdiff_t(j) * A, sizeof(T) * A);
  }
}

template <class T>
void adam(ParamBlock<T>& b, float lr) {
  const kernels::profile::Timed timed(kernels::profile::Counter::kOptimiser);
  kernels::AdamConfig c;
  c.lr = lr;
  kernels::adam_step(b.params(), b.adam_m(), b.adam_v(), b.grads(), b.size(), c, ++b.adam_steps);
}

}  // namespace

template <class T>
void sac_update(SacUnit<T>& u, const SacConfig& cfg, std::span<SacMetrics> metrics, ActorLossTerm<T>* extra) {
  SacWorkspace<T> ws(u);
  sac_update(u, ws, cfg, metrics, extra);
}

template <class T>
void sac_update(SacUnit<T>& u, SacWorkspace<T>& ws, const SacConfig& cfg, std::span<SacMetrics> metrics,
                ActorLossTerm<T>* extra) {
  SacScratch<T>& s = u.s;
  const int O = cfg.obs_dim, A = cfg.act_dim, N = s.N(), H = u.n_heads;
  const std::span<const ptrdiff_t> seg(s.seg);
  const kernels::TanhGaussianConfig tg{cfg.log_std_min, cfg.log_std_max, cfg.log_std_pass_inward};
  const T gamma = T(cfg.gamma), target_entropy = T(cfg.resolved_target_entropy());
  const T* log_alpha = u.alpha_block.param(u.log_alpha);
  T* alpha = s.alpha.data();
  for (int h = 0; h < H; ++h) alpha[h] = std::exp(log_alpha[h]);
  auto& ws_pi = ws.actor;
  auto& ws_q1 = ws.q1;
  auto& ws_q2 = ws.q2;
  const ptrdiff_t ldq = ws_q1.ld_y;  // Q values: row 0 of ws.y, one column per sample
  // The weights, read through const blocks: a non-const params() marks a block changed, which
  // would make its packed copy stale (kernels/packed_weights.hpp). Only Adam and Polyak write.
  const T* actor_w = std::as_const(u.actor_block).params();
  const T* critic_w = std::as_const(u.critic_block).params();
  const T* target_w = std::as_const(u.target_block).params();
  // Products whose A is one of these weights take the packed copy; each copy is refreshed right
  // after its optimiser step, and here (a no-op unless something else changed the weights).
  typename SacUnit<T>::PackedNets* pk = u.packed.get();
  if (pk) {
    pk->actor.refresh();
    pk->critic.refresh();
    pk->target.refresh();
  }
  const kernels::UsePackedWeights use_packed{pk ? &pk->actor : nullptr, pk ? &pk->critic : nullptr,
                                             pk ? &pk->target : nullptr};
  Stopwatch clock;

  // ---- 1. TD target (no gradient):
  //         y = r + gamma (1 - terminated) (min_k Q'_k(s', a') - alpha log pi(a'|s')),  a' ~ pi(.|s')
  headed_forward(u.actor, actor_w, ws_pi, s.next_obs.data(), O, seg);
  kernels::tanh_gaussian_sample(s.a_next.data(), A, s.logp_next.data(), ws_pi.y.data(), ws_pi.ld_y,
                                s.eps_next.data(), A, A, N, tg);
  concat_sa(s.sa.data(), s.ld_sa, s.next_obs.data(), O, s.a_next.data(), A, N);
  headed_forward(u.q1, target_w, ws_q1, s.sa.data(), s.ld_sa, seg);
  headed_forward(u.q2, target_w, ws_q2, s.sa.data(), s.ld_sa, seg);
  for (int h = 0; h < H; ++h)
    for (ptrdiff_t j = seg[h]; j < seg[h + 1]; ++j) {
      const T min_q_next = std::min(ws_q1.y[j * ldq], ws_q2.y[j * ldq]);
      s.y[j] = s.reward[j] + gamma * (T(1) - s.terminated[j]) * (min_q_next - alpha[h] * s.logp_next[j]);
    }
  u.times.target += clock.lap();

  // ---- 2. Critics: qf_loss = mean (Q_1(s, a) - y)^2 + mean (Q_2(s, a) - y)^2 ----------------
  concat_sa(s.sa.data(), s.ld_sa, s.obs.data(), O, s.act.data(), A, N);
  headed_forward(u.q1, critic_w, ws_q1, s.sa.data(), s.ld_sa, seg);
  headed_forward(u.q2, critic_w, ws_q2, s.sa.data(), s.ld_sa, seg);
  for (int h = 0; h < H; ++h) {
    const ptrdiff_t n = seg[h + 1] - seg[h];
    double l1 = 0, l2 = 0, v1 = 0, v2 = 0;
    for (ptrdiff_t j = seg[h]; j < seg[h + 1]; ++j) {
      const T e1 = ws_q1.y[j * ldq] - s.y[j], e2 = ws_q2.y[j * ldq] - s.y[j];
      s.dq1[j] = T(2) * e1 / T(n);
      s.dq2[j] = T(2) * e2 / T(n);
      l1 += double(e1) * e1;
      l2 += double(e2) * e2;
      v1 += ws_q1.y[j * ldq];
      v2 += ws_q2.y[j * ldq];
    }
    metrics[h].qf1_loss = l1 / n;
    metrics[h].qf2_loss = l2 / n;
    metrics[h].qf1_values = v1 / n;
    metrics[h].qf2_values = v2 / n;
  }
  T* gc = u.critic_block.grads();
  headed_backward(u.q1, critic_w, gc, ws_q1, s.sa.data(), s.ld_sa, s.dq1.data(), 1, seg,
                  static_cast<T*>(nullptr), 0, T(0), true);
  headed_backward(u.q2, critic_w, gc, ws_q2, s.sa.data(), s.ld_sa, s.dq2.data(), 1, seg,
                  static_cast<T*>(nullptr), 0, T(0), true);
  adam(u.critic_block, cfg.lr_critic);
  if (pk) pk->critic.refresh();
  u.times.critic += clock.lap();

  // ---- 3. Actor: actor_loss = mean (alpha log pi(a~|s) - min_k Q_k(s, a~)),  a~ ~ pi(.|s) ------
  //         (with the critics just updated, as CleanRL and Spinning Up do)
  headed_forward(u.actor, actor_w, ws_pi, s.obs.data(), O, seg);
  for (int j = 0; j < N; ++j)
    std::memcpy(s.head_pi.data() + ptrdiff_t(j) * 2 * A, ws_pi.y.data() + j * ws_pi.ld_y, sizeof(T) * 2 * A);
  kernels::tanh_gaussian_sample(s.a_pi.data(), A, s.logp_pi.data(), s.head_pi.data(), 2 * A, s.eps_pi.data(), A, A,
                                N, tg);
  concat_sa(s.sa.data(), s.ld_sa, s.obs.data(), O, s.a_pi.data(), A, N);
  headed_forward(u.q1, critic_w, ws_q1, s.sa.data(), s.ld_sa, seg);
  headed_forward(u.q2, critic_w, ws_q2, s.sa.data(), s.ld_sa, seg);
  for (int h = 0; h < H; ++h) {
    const ptrdiff_t n = seg[h + 1] - seg[h];
    double loss = 0, logp_sum = 0;
    for (ptrdiff_t j = seg[h]; j < seg[h + 1]; ++j) {
      const T q1 = ws_q1.y[j * ldq], q2 = ws_q2.y[j * ldq];
      const bool first = q1 <= q2;  // the gradient of min flows to the smaller critic
      s.dq1[j] = first ? T(-1) / T(n) : T(0);
      s.dq2[j] = first ? T(0) : T(-1) / T(n);
      s.d_logp[j] = alpha[h] / T(n);
      loss += double(alpha[h]) * s.logp_pi[j] - (first ? q1 : q2);
      logp_sum += s.logp_pi[j];
    }
    metrics[h].actor_loss = loss / n;
    metrics[h].entropy = -logp_sum / n;
    metrics[h].alpha = alpha[h];
    int64_t clamped = 0, saturated = 0;
    for (ptrdiff_t j = seg[h]; j < seg[h + 1]; ++j)
      for (int k = 0; k < A; ++k) {
        const T raw_log_std = s.head_pi[j * 2 * A + A + k];
        clamped += !(raw_log_std >= T(cfg.log_std_min) && raw_log_std <= T(cfg.log_std_max));
        saturated += !(std::abs(s.a_pi[j * A + k]) <= T(0.999));
      }
    metrics[h].log_std_clamped = double(clamped) / double(n * A);
    metrics[h].action_saturated = double(saturated) / double(n * A);
  }
  // dQ/da through both critics (no parameter gradients), then through the tanh-Gaussian.
  headed_input_grad(u.q1, critic_w, ws_q1, s.dq1.data(), 1, seg, O, A, s.d_sa1.data(), A);
  headed_input_grad(u.q2, critic_w, ws_q2, s.dq2.data(), 1, seg, O, A, s.d_sa2.data(), A);
  for (size_t i = 0; i < s.d_act.size(); ++i) s.d_act[i] = s.d_sa1[i] + s.d_sa2[i];
  kernels::tanh_gaussian_backward(s.d_head.data(), 2 * A, s.head_pi.data(), 2 * A, s.eps_pi.data(), A,
                                  s.d_act.data(), A, s.d_logp.data(), A, N, tg);
  for (int h = 0; h < H; ++h) metrics[h].extra_actor_loss = extra ? extra->add_head_grad(u, h) : 0.0;
  headed_backward(u.actor, actor_w, u.actor_block.grads(), ws_pi, s.obs.data(), O, s.d_head.data(),
                  2 * A, seg, static_cast<T*>(nullptr), 0, T(0), true);
  if (extra)
    for (int h = 0; h < H; ++h) metrics[h].extra_actor_loss += extra->add_param_grad(u, h);
  adam(u.actor_block, cfg.lr_actor);
  if (pk) pk->actor.refresh();
  u.times.actor += clock.lap();

  // ---- 4. Temperature: alpha_loss = mean (-log alpha (log pi(a~|s) + target_entropy)) ------
  //         (log pi detached; the log-alpha form of Haarnoja et al.'s softlearning and garage)
  T* g_alpha = u.alpha_block.grad(u.log_alpha);
  for (int h = 0; h < H; ++h) {
    const ptrdiff_t n = seg[h + 1] - seg[h];
    double m = 0;
    for (ptrdiff_t j = seg[h]; j < seg[h + 1]; ++j) m += double(s.logp_pi[j]) + double(target_entropy);
    m /= double(n);
    g_alpha[h] = T(-m);
    metrics[h].alpha_loss = -double(log_alpha[h]) * m;
  }
  adam(u.alpha_block, cfg.lr_alpha);
  u.times.alpha += clock.lap();

  // ---- 5. Targets: Q'_k <- keep Q'_k + (1 - keep) Q_k -------------------------------------
  const kernels::profile::Timed polyak_timed(kernels::profile::Counter::kOptimiser);
  kernels::polyak_update(u.target_block.params(), critic_w, u.critic_block.size(), T(cfg.polyak_keep));
  if (pk) pk->target.refresh();
  u.times.polyak += clock.lap();
}

template struct SacUnit<float>;
template struct SacUnit<double>;
template struct SacWorkspace<float>;
template struct SacWorkspace<double>;
template void sac_update<float>(SacUnit<float>&, const SacConfig&, std::span<SacMetrics>, ActorLossTerm<float>*);
template void sac_update<double>(SacUnit<double>&, const SacConfig&, std::span<SacMetrics>, ActorLossTerm<double>*);
template void sac_update<float>(SacUnit<float>&, SacWorkspace<float>&, const SacConfig&, std::span<SacMetrics>,
                                ActorLossTerm<float>*);
template void sac_update<double>(SacUnit<double>&, SacWorkspace<double>&, const SacConfig&, std::span<SacMetrics>,
                                 ActorLossTerm<double>*);

double sac_update_flops(const SacConfig& cfg) {
  // Per sample: a forward is sum_l w_l w_{l+1} multiply-adds; a backward with parameter
  // gradients does dW on every layer and dX on every layer but the first; the dQ/da backward
  // does dX on every layer, and only the action rows of the first.
  auto macs = [&](int in, int out) {
    double m = 0;
    int prev = in;
    for (int w : cfg.hidden) {
      m += double(prev) * w;
      prev = w;
    }
    return m + double(prev) * out;
  };
  const double ma = macs(cfg.obs_dim, 2 * cfg.act_dim), mc = macs(cfg.obs_dim + cfg.act_dim, 1);
  const double a_first = double(cfg.obs_dim) * cfg.hidden.front();
  const double c_first = double(cfg.obs_dim + cfg.act_dim) * cfg.hidden.front();
  const double target = ma + 2 * mc;                                  // pi(s'), Q'_1, Q'_2
  const double critic = 2 * mc + 2 * (2 * mc - c_first);              // forward + backward, x2
  const double dq_da = mc - c_first + double(cfg.act_dim) * cfg.hidden.front();
  const double actor = ma + 2 * mc + 2 * dq_da + (2 * ma - a_first);  // pi(s), Q_k fwd, dQ/da, pi bwd
  return 2.0 * (target + critic + actor) * cfg.unit_batch();
}

// ---- inference ---------------------------------------------------------------------------

SacInference::SacInference(const SacConfig& c, int max_cols_)
    : max_cols(max_cols_), ld_sa(kernels::padded_ld(c.obs_dim + c.act_dim)) {
  ParamLayout shapes_only;  // the nets' shapes; params live in the units
  const HeadedNet pi = add_headed_net(shapes_only, c.obs_dim, c.hidden, 2 * c.act_dim, c.activation, c.n_heads(), "pi.");
  const HeadedNet q = add_headed_net(shapes_only, c.obs_dim + c.act_dim, c.hidden, 1, c.activation, c.n_heads(), "q.");
  seg.assign(c.n_heads() + 1, 0);
  sa.assign(ld_sa * max_cols, 0.0f);
  head.assign(2 * c.act_dim * max_cols, 0.0f);
  logp.assign(max_cols, 0.0f);
  ws = SacWorkspace<float>(pi, q, max_cols);
}

std::span<const ptrdiff_t> Sac::inference_seg(int task, int n, SacInference& inf) const {
  if (task < 0 || task >= cfg_.n_task)
    throw std::invalid_argument("Sac: task " + std::to_string(task) + " out of range [0, " +
                                std::to_string(cfg_.n_task) + ")");
  if (n > inf.max_cols)
    throw std::invalid_argument("Sac: " + std::to_string(n) + " columns exceed SacInference.max_cols = " +
                                std::to_string(inf.max_cols));
  // Head h of the task gets all n columns; every other head none.
  const int h = head_of_task(task);
  for (size_t k = 0; k < inf.seg.size(); ++k) inf.seg[k] = static_cast<int>(k) > h ? n : 0;
  return inf.seg;
}

void Sac::actor_head(int task, const float* obs, ptrdiff_t ld_obs, int n, float* head, SacInference& inf) const {
  const auto seg = inference_seg(task, n, inf);
  const SacUnit<float>& u = unit(unit_of_task(task));
  headed_forward(u.actor, u.actor_block.params(), inf.ws.actor, obs, ld_obs, seg);
  const int A2 = 2 * cfg_.act_dim;
  for (int j = 0; j < n; ++j)
    std::memcpy(head + ptrdiff_t(j) * A2, inf.ws.actor.y.data() + j * inf.ws.actor.ld_y, sizeof(float) * A2);
}

void Sac::act(int task, const float* obs, ptrdiff_t ld_obs, int n, const float* eps, float* action, ptrdiff_t ld_act,
              float* log_prob, SacInference& inf) const {
  actor_head(task, obs, ld_obs, n, inf.head.data(), inf);
  const int A = cfg_.act_dim;
  if (!eps) {
    kernels::tanh_gaussian_mean_action(action, ld_act, inf.head.data(), 2 * A, A, n);
    return;
  }
  kernels::tanh_gaussian_sample(action, ld_act, log_prob ? log_prob : inf.logp.data(), inf.head.data(), 2 * A, eps,
                                A, A, n, kernels::TanhGaussianConfig{cfg_.log_std_min, cfg_.log_std_max});
}

void Sac::q_values(int task, const float* obs, ptrdiff_t ld_obs, const float* action, ptrdiff_t ld_act, int n,
                   float* q1, float* q2, SacInference& inf) const {
  const auto seg = inference_seg(task, n, inf);
  const SacUnit<float>& u = unit(unit_of_task(task));
  const int O = cfg_.obs_dim, A = cfg_.act_dim;
  for (int j = 0; j < n; ++j) {
    std::memcpy(inf.sa.data() + j * inf.ld_sa, obs + j * ld_obs, sizeof(float) * O);
    std::memcpy(inf.sa.data() + j * inf.ld_sa + O, action + j * ld_act, sizeof(float) * A);
  }
  if (q1) {
    headed_forward(u.q1, u.critic_block.params(), inf.ws.q1, inf.sa.data(), inf.ld_sa, seg);
    for (int j = 0; j < n; ++j) q1[j] = inf.ws.q1.y[j * inf.ws.q1.ld_y];
  }
  if (q2) {
    headed_forward(u.q2, u.critic_block.params(), inf.ws.q2, inf.sa.data(), inf.ld_sa, seg);
    for (int j = 0; j < n; ++j) q2[j] = inf.ws.q2.y[j * inf.ws.q2.ld_y];
  }
}

// ---- the T-task learner ------------------------------------------------------------------

Sac::Sac(const SacConfig& cfg) : cfg_(cfg) {
  cfg_.validate();
  for (int u = 0; u < cfg_.n_units(); ++u) units_.push_back(std::make_unique<SacUnit<float>>(cfg_, u));
  head_metrics_.resize(static_cast<size_t>(cfg_.n_units()) * cfg_.n_heads());
  task_metrics_.resize(cfg_.n_task);
}

void Sac::sample_unit(int ui, std::span<const ReplayBuffer> replay) {
  SacUnit<float>& u = *units_[ui];
  SacScratch<float>& s = u.s;
  const int O = cfg_.obs_dim, A = cfg_.act_dim, B = cfg_.batch_size;
  Stopwatch clock;
  uint32_t idx[1024];  // indices per chunk: no allocation inside the update
  auto gather_from = [&](const ReplayBuffer& rb, ptrdiff_t col0, int n) {
    for (int c = 0; c < n; c += 1024) {
      const int m = std::min(1024, n - c);
      sample_indices(u.sample_rng, rb.size(), std::span(idx, m));
      const ptrdiff_t j = col0 + c;
      rb.gather(std::span<const uint32_t>(idx, m), s.obs.data() + j * O, O, s.act.data() + j * A, A,
                s.reward.data() + j, s.next_obs.data() + j * O, s.terminated.data() + j);
    }
  };
  switch (cfg_.variant) {
    case NetVariant::kSeparate: gather_from(replay[ui], 0, B); break;
    case NetVariant::kMultihead:
      for (int t = 0; t < cfg_.n_task; ++t) gather_from(replay[t], ptrdiff_t(t) * B, B);
      break;
    case NetVariant::kShared: {
      std::vector<const ReplayBuffer*> bufs;
      for (const ReplayBuffer& rb : replay) bufs.push_back(&rb);
      std::vector<uint32_t> which(B), slot(B);
      sample_pooled(u.sample_rng, bufs, which, slot);
      for (int j = 0; j < B; ++j)
        bufs[which[j]]->gather(std::span<const uint32_t>(&slot[j], 1), s.obs.data() + ptrdiff_t(j) * O, O,
                               s.act.data() + ptrdiff_t(j) * A, A, s.reward.data() + j,
                               s.next_obs.data() + ptrdiff_t(j) * O, s.terminated.data() + j);
      break;
    }
  }
  const size_t n_eps = s.eps_next.size();
  u.noise_rng.fill_normal(s.eps_next.data(), n_eps);
  u.noise_rng.fill_normal(s.eps_pi.data(), n_eps);
  u.times.sample += clock.lap();
}

void Sac::check_replay(std::span<const ReplayBuffer> replay) const {
  if (static_cast<int>(replay.size()) != cfg_.n_task)
    throw std::invalid_argument("Sac::update: got " + std::to_string(replay.size()) + " replay buffers, expected n_task = " +
                                std::to_string(cfg_.n_task));
  for (int t = 0; t < cfg_.n_task; ++t) {
    if (replay[t].size() == 0 && cfg_.variant != NetVariant::kShared)
      throw std::invalid_argument("Sac::update: replay buffer of task " + std::to_string(t) + " is empty");
    if (replay[t].obs_dim() != cfg_.obs_dim || replay[t].act_dim() != cfg_.act_dim)
      throw std::invalid_argument("Sac::update: replay buffer of task " + std::to_string(t) + " has dims (" +
                                  std::to_string(replay[t].obs_dim()) + ", " + std::to_string(replay[t].act_dim()) +
                                  "), expected (obs_dim, act_dim) = (" + std::to_string(cfg_.obs_dim) + ", " +
                                  std::to_string(cfg_.act_dim) + ")");
  }
}

std::span<const SacMetrics> Sac::update(std::span<const ReplayBuffer> replay, ActorLossTerm<float>* extra) {
  Sac* self = this;
  update_together(std::span(&self, 1), std::span(&replay, 1), std::span(&extra, 1));
  return task_metrics_;
}

void Sac::update_together(std::span<Sac* const> sacs, std::span<const std::span<const ReplayBuffer>> replay,
                          std::span<ActorLossTerm<float>* const> extra) {
  if (sacs.empty()) return;
  if (replay.size() != sacs.size() || extra.size() != sacs.size())
    throw std::invalid_argument("Sac::update_together: expected one replay set and one loss term per learner");
  const kernels::profile::Span profiled(kernels::profile::SpanKind::kUpdate);  // `qmp profile`
  Sac& lead = *sacs[0];
  for (size_t k = 0; k < sacs.size(); ++k) {
    if (sacs[k]->n_units() != lead.n_units() || sacs[k]->cfg_.unit_batch() != lead.cfg_.unit_batch())
      throw std::invalid_argument("Sac::update_together: learners of different shapes");
    sacs[k]->check_replay(replay[k]);
  }
  const int H = lead.cfg_.n_heads(), per = lead.n_units(), n = per * static_cast<int>(sacs.size());
  const int threads = lead.cfg_.threads > 0 ? lead.cfg_.threads : omp_get_max_threads();
  for (size_t k = 0; k < sacs.size(); ++k)
    if (extra[k]) {
      std::vector<SacUnit<float>*> all;
      for (auto& u : sacs[k]->units_) all.push_back(u.get());
      extra[k]->before_update(all);
    }
  // Unit i of the batch is unit i % per of learner i / per.
  // Stage 1: every unit's batch and noise (all batches exist before any unit changes, so a
  // loss term may read other units' batches). Stage 2: the updates.
  {
    const kernels::profile::Region region("sac.sample");
#pragma omp parallel for schedule(static, 1) num_threads(threads)
    for (int i = 0; i < n; ++i) {
      const kernels::profile::ThreadWork work;
      sacs[i / per]->sample_unit(i % per, replay[i / per]);
    }
  }
  // Whole rounds of units run one per thread; the units left over (all of them when there are
  // fewer units than threads, e.g. one shared network) run one at a time with their products
  // split across the threads. Either way a unit's arithmetic is the same, so results depend
  // neither on the thread count nor on which learners share the batch. The workspaces are the
  // first learner's: an update writes its workspace before reading it.
  const int n_parallel = threads > 1 && lead.cfg_.split_leftover_units ? n - n % threads : n;
  while (static_cast<int>(lead.thread_ws_.size()) < std::min(threads, n)) lead.thread_ws_.emplace_back(*lead.units_[0]);
  auto update_unit = [&](int i, SacWorkspace<float>& ws) {
    Sac& s = *sacs[i / per];
    const int u = i % per;
    sac_update(*s.units_[u], ws, s.cfg_, std::span(s.head_metrics_).subspan(static_cast<size_t>(u) * H, H),
               extra[i / per]);
  };
  {
    const kernels::profile::Region region("sac.update");
#pragma omp parallel for schedule(static, 1) num_threads(threads)
    for (int i = 0; i < n_parallel; ++i) {
      const kernels::profile::ThreadWork work;
      SacWorkspace<float>& ws = lead.thread_ws_[omp_get_thread_num()];
      ws.set_gemm_threads(1);
      update_unit(i, ws);
    }
  }
  for (int i = n_parallel; i < n; ++i) {
    lead.thread_ws_[0].set_gemm_threads(threads);
    update_unit(i, lead.thread_ws_[0]);
  }
  for (Sac* s : sacs)
    for (int t = 0; t < s->cfg_.n_task; ++t)
      s->task_metrics_[t] = s->head_metrics_[static_cast<size_t>(s->unit_of_task(t)) * H + s->head_of_task(t)];
}

uint64_t Sac::hash() const {
  uint64_t h = 0xcbf29ce484222325ull;
  for (const auto& u : units_) {
    const uint64_t hu = u->hash();
    h = kernels::hash_bytes(&hu, sizeof(hu), h);
  }
  return h;
}

SacStageTimes Sac::stage_times() const {
  SacStageTimes t;
  for (const auto& u : units_) t += u->times;
  return t;
}

namespace {
constexpr uint64_t kSacMagic = 0x31434153504d51ull;  // "QMPSAC1"
using io::put;
// Plain binary values, failing with this reader's name when the stream ends early.
template <class V>
V get(std::istream& is) {
  return io::get<V>(is, "Sac::load");
}
}  // namespace

void Sac::save(std::ostream& os) const {
  put(os, kSacMagic);
  put(os, int32_t(n_units()));
  for (const auto& u : units_) {
    for (const ParamBlock<float>* b : {&u->actor_block, &u->critic_block, &u->target_block, &u->alpha_block}) {
      put(os, uint64_t(b->raw_size()));
      put(os, b->adam_steps);
      os.write(reinterpret_cast<const char*>(b->raw()), sizeof(float) * b->raw_size());
    }
    put(os, u->sample_rng.counter());
    put(os, u->noise_rng.counter());
  }
}

void Sac::load(std::istream& is) {
  if (get<uint64_t>(is) != kSacMagic) throw std::runtime_error("Sac::load: not a SAC checkpoint");
  const int32_t n = get<int32_t>(is);
  if (n != n_units())
    throw std::runtime_error("Sac::load: checkpoint has " + std::to_string(n) + " units, expected " +
                             std::to_string(n_units()));
  for (auto& u : units_) {
    for (ParamBlock<float>* b : {&u->actor_block, &u->critic_block, &u->target_block, &u->alpha_block}) {
      const uint64_t sz = get<uint64_t>(is);
      if (sz != b->raw_size())
        throw std::runtime_error("Sac::load: block of " + std::to_string(sz) + " floats, expected " +
                                 std::to_string(b->raw_size()) + " (different network shape?)");
      b->adam_steps = get<int64_t>(is);
      is.read(reinterpret_cast<char*>(b->raw()), sizeof(float) * sz);
    }
    u->sample_rng.set_counter(get<uint64_t>(is));
    u->noise_rng.set_counter(get<uint64_t>(is));
  }
  if (!is) throw std::runtime_error("Sac::load: stream ended early");
}

}  // namespace qmp::rl
