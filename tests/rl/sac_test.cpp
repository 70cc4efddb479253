// SAC update: gradients against finite differences (double), a hand-computed case for the TD
// target, entropy term and temperature step, termination vs time-out, and determinism.
#include "rl/sac.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <sstream>
#include <vector>

#include "kernels/cpu.hpp"
#include "kernels/gemm_backend.hpp"
#include "kernels/rng.hpp"
#include "rl/replay.hpp"

namespace qmp::rl {
namespace {

SacConfig tiny_config(NetVariant v, int n_task) {
  SacConfig c;
  c.obs_dim = 3;
  c.act_dim = 2;
  c.n_task = n_task;
  c.variant = v;
  c.hidden = {6, 5};
  c.batch_size = 4;
  c.lr_actor = c.lr_critic = c.lr_alpha = 0.0f;  // Adam leaves params as they are: grads stay readable
  c.seed = 11;
  return c;
}

// Deterministic, non-trivial inputs for a unit: a batch, noise, targets != online, alpha != 1.
template <class T>
void prepare(SacUnit<T>& u) {
  kernels::RngStream rng(5, 7);
  auto fill = [&](std::vector<T>& v, float lo, float hi) {
    for (T& x : v) x = T(rng.uniform(lo, hi));
  };
  fill(u.s.obs, -1, 1);
  fill(u.s.next_obs, -1, 1);
  fill(u.s.act, -0.9f, 0.9f);
  fill(u.s.reward, -1, 1);
  for (size_t j = 0; j < u.s.terminated.size(); ++j) u.s.terminated[j] = T(j % 3 == 1);
  for (T& x : u.s.eps_next) x = T(rng.normal());
  for (T& x : u.s.eps_pi) x = T(rng.normal());
  for (size_t i = 0; i < u.target_block.size(); ++i) u.target_block.params()[i] += T(0.05 * rng.normal());
  for (int h = 0; h < u.n_heads; ++h) u.alpha_block.param(u.log_alpha)[h] = T(-0.4 + 0.1 * h);
}

struct Losses {
  double critic = 0, actor = 0;
};

// An extra actor-loss term, c * mean(mu^2) per head, through the d_head hook (what a DnC KL
// term on the batch's states does).
class MeanSquareTerm final : public ActorLossTerm<double> {
 public:
  double add_head_grad(SacUnit<double>& u, int h) override {
    const int A2 = static_cast<int>(u.actor.out()), A = A2 / 2;
    const ptrdiff_t b = u.s.seg[h], e = u.s.seg[h + 1];
    double loss = 0;
    for (ptrdiff_t j = b; j < e; ++j)
      for (int k = 0; k < A; ++k) {
        const double mu = u.s.head_pi[j * A2 + k];
        loss += kC * mu * mu / double(e - b);
        u.s.d_head[j * A2 + k] += 2 * kC * mu / double(e - b);
      }
    return loss;
  }
  static constexpr double kC = 0.7;
};

Losses run_losses(const SacConfig& cfg, int block, size_t i, double delta, std::vector<double>* grads,
                  ActorLossTerm<double>* extra = nullptr) {
  SacUnit<double> u(cfg, 0);
  prepare(u);
  kernels::ParamBlock<double>& b = block == 0 ? u.critic_block : u.actor_block;
  b.params()[i] += delta;
  std::vector<SacMetrics> m(u.n_heads);
  sac_update(u, cfg, std::span(m), extra);
  Losses l;
  for (const SacMetrics& x : m) {
    l.critic += x.qf1_loss + x.qf2_loss;
    l.actor += x.actor_loss + x.extra_actor_loss;
  }
  if (grads) grads->assign(b.grads(), b.grads() + b.size());
  return l;
}

void check_gradients(const SacConfig& cfg, ActorLossTerm<double>* extra = nullptr) {
  for (int block = 0; block < 2; ++block) {
    std::vector<double> g;
    run_losses(cfg, block, 0, 0.0, &g, extra);
    SacUnit<double> probe(cfg, 0);
    const kernels::ParamLayout& layout = (block == 0 ? probe.critic_block : probe.actor_block).layout();
    double max_err = 0;
    int checked = 0;
    for (size_t k = 0; k < layout.tensors().size(); ++k) {
      const kernels::TensorView& t = layout.tensors()[k];
      for (ptrdiff_t c = 0; c < t.cols; ++c)
        for (ptrdiff_t r = 0; r < t.rows; ++r) {
          const size_t i = t.offset + c * t.ld + r;
          const double h = 1e-6;
          const Losses lp = run_losses(cfg, block, i, h, nullptr, extra),
                       lm = run_losses(cfg, block, i, -h, nullptr, extra);
          const double fd = block == 0 ? (lp.critic - lm.critic) / (2 * h) : (lp.actor - lm.actor) / (2 * h);
          const double err = std::abs(fd - g[i]) / (1e-6 + std::abs(fd) + std::abs(g[i]));
          max_err = std::max(max_err, err);
          EXPECT_LT(err, 1e-5) << (block == 0 ? "critic " : "actor ") << layout.names()[k] << " [" << r << "," << c
                               << "]: analytic " << g[i] << " fd " << fd;
          ++checked;
        }
    }
    std::printf("%s %s: %d params, max relative error %.2e\n", net_variant_name(cfg.variant),
                block == 0 ? "critic" : "actor", checked, max_err);
  }
}

TEST(SacGradients, SeparateMatchesFiniteDifferences) { check_gradients(tiny_config(NetVariant::kSeparate, 1)); }
TEST(SacGradients, MultiheadMatchesFiniteDifferences) { check_gradients(tiny_config(NetVariant::kMultihead, 2)); }
TEST(SacGradients, ExtraActorTermAddsItsGradient) {
  MeanSquareTerm term;
  check_gradients(tiny_config(NetVariant::kMultihead, 2), &term);
}
TEST(SacGradients, ReluMatchesFiniteDifferences) {
  SacConfig c = tiny_config(NetVariant::kSeparate, 1);
  c.activation = kernels::Activation::kRelu;
  check_gradients(c);
}

// The float update (packed SGEMM paths) agrees with the double one (checked above against
// finite differences) on the same params, batch and noise.
TEST(SacGradients, FloatMatchesDouble) {
  for (NetVariant v : {NetVariant::kSeparate, NetVariant::kMultihead}) {
    SacConfig cfg = tiny_config(v, 2);
    cfg.hidden = {40, 24};  // wider than one micro-tile
    cfg.batch_size = 19;
    SacUnit<double> ud(cfg, 0);
    prepare(ud);
    SacUnit<float> uf(cfg, 0);
    auto copy = [](auto& dst, const auto& src) {
      for (size_t i = 0; i < src.size(); ++i) dst[i] = static_cast<std::decay_t<decltype(dst[0])>>(src[i]);
    };
    copy(uf.s.obs, ud.s.obs);
    copy(uf.s.next_obs, ud.s.next_obs);
    copy(uf.s.act, ud.s.act);
    copy(uf.s.reward, ud.s.reward);
    copy(uf.s.terminated, ud.s.terminated);
    copy(uf.s.eps_next, ud.s.eps_next);
    copy(uf.s.eps_pi, ud.s.eps_pi);
    for (size_t i = 0; i < ud.target_block.size(); ++i) uf.target_block.params()[i] = float(ud.target_block.params()[i]);
    for (int h = 0; h < ud.n_heads; ++h) uf.alpha_block.param(uf.log_alpha)[h] = float(ud.alpha_block.param(ud.log_alpha)[h]);
    std::vector<SacMetrics> md(ud.n_heads), mf(uf.n_heads);
    sac_update(ud, cfg, std::span(md));
    sac_update(uf, cfg, std::span(mf));
    auto max_rel = [](const double* a, const float* b, size_t n) {
      double num = 0, den = 0;
      for (size_t i = 0; i < n; ++i) {
        num = std::max(num, std::abs(a[i] - double(b[i])));
        den = std::max(den, std::abs(a[i]));
      }
      return num / den;
    };
    EXPECT_LT(max_rel(ud.critic_block.grads(), uf.critic_block.grads(), ud.critic_block.size()), 1e-4) << net_variant_name(v);
    EXPECT_LT(max_rel(ud.actor_block.grads(), uf.actor_block.grads(), ud.actor_block.size()), 1e-4) << net_variant_name(v);
    for (int h = 0; h < ud.n_heads; ++h) EXPECT_NEAR(md[h].actor_loss, mf[h].actor_loss, 1e-4 * (1 + std::abs(md[h].actor_loss)));
  }
}

// All weights zero: every net outputs its head bias, so the update can be computed by hand.
struct HandCase {
  SacConfig cfg;
  double mu = 0.3, ls = -0.5;        // actor head bias
  double c1 = 0.7, c2 = -0.2;        // online critics' head biases
  double t1 = 1.5, t2 = 1.1;         // target critics' head biases
  double log_alpha0 = 0.25;  // exact in float, like every constant here
  std::vector<double> eps_next = {0.5, -1.0}, eps_pi = {-0.3, 1.2};
  std::vector<double> r = {0.25, -0.75}, d = {1.0, 0.0};  // sample 0 terminated, sample 1 a time-out
  HandCase() {
    cfg.obs_dim = 1;
    cfg.act_dim = 1;
    cfg.hidden = {2};
    cfg.batch_size = 2;
    cfg.lr_actor = cfg.lr_critic = 0.0f;
    cfg.lr_alpha = 0.1f;
    cfg.init_log_alpha = float(log_alpha0);
  }
  static double logp(double mu, double ls, double e) {
    const double u = mu + std::exp(ls) * e;
    return -0.5 * e * e - ls - 0.5 * std::log(2 * std::numbers::pi) - std::log(1 - std::tanh(u) * std::tanh(u));
  }
};

void set_hand_params(SacUnit<double>& u, const HandCase& hc) {
  for (auto* b : {&u.actor_block, &u.critic_block, &u.target_block}) std::fill(b->params(), b->params() + b->size(), 0.0);
  u.actor_block.param(u.actor.heads[0].b[0])[0] = hc.mu;
  u.actor_block.param(u.actor.heads[0].b[0])[1] = hc.ls;
  u.critic_block.param(u.q1.heads[0].b[0])[0] = hc.c1;
  u.critic_block.param(u.q2.heads[0].b[0])[0] = hc.c2;
  u.target_block.param(u.q1.heads[0].b[0])[0] = hc.t1;
  u.target_block.param(u.q2.heads[0].b[0])[0] = hc.t2;
  for (int j = 0; j < 2; ++j) {
    u.s.obs[j] = 0.1 * j;
    u.s.next_obs[j] = -0.1 * j;
    u.s.act[j] = 0.2;
    u.s.reward[j] = hc.r[j];
    u.s.terminated[j] = hc.d[j];
    u.s.eps_next[j] = hc.eps_next[j];
    u.s.eps_pi[j] = hc.eps_pi[j];
  }
}

// The policy head's stuck fractions, by hand: the head bias sets every sample's raw log-std
// and mean, so which are outside the clamp, and which actions saturate, is known.
TEST(SacHandCase, ClampedLogStdsAndSaturatedActionsAreCounted) {
  struct Case {
    double mu, ls, clamped, saturated;
  };
  // eps_pi = {-0.3, 1.2}: with mu 3 and std 1, u = 2.7 and 4.2, so |tanh(u)| = 0.991 and 0.9996.
  for (const Case c : {Case{0.3, -0.5, 0.0, 0.0}, Case{0.3, -25.0, 1.0, 0.0}, Case{0.3, 2.5, 1.0, 0.5},
                       Case{3.0, 0.0, 0.0, 0.5}, Case{20.0, -30.0, 1.0, 1.0}}) {
    HandCase hc;
    hc.mu = c.mu;
    hc.ls = c.ls;
    SacUnit<double> u(hc.cfg, 0);
    set_hand_params(u, hc);
    SacMetrics m;
    sac_update(u, hc.cfg, std::span(&m, 1));
    EXPECT_DOUBLE_EQ(m.log_std_clamped, c.clamped) << "mu " << c.mu << " log-std " << c.ls;
    EXPECT_DOUBLE_EQ(m.action_saturated, c.saturated) << "mu " << c.mu << " log-std " << c.ls;
  }
}

TEST(SacHandCase, TdTargetEntropyAndTemperature) {
  HandCase hc;
  SacUnit<double> u(hc.cfg, 0);
  set_hand_params(u, hc);
  SacMetrics m;
  sac_update(u, hc.cfg, std::span(&m, 1));

  const double gamma = double(0.99f), alpha = std::exp(hc.log_alpha0);
  const double min_t = std::min(hc.t1, hc.t2);
  // y = r + gamma (1 - d) (min Q' - alpha log pi(a'|s'))
  const double y0 = hc.r[0];  // terminated: no bootstrap
  const double y1 = hc.r[1] + gamma * (min_t - alpha * HandCase::logp(hc.mu, hc.ls, hc.eps_next[1]));
  EXPECT_NEAR(u.s.y[0], y0, 1e-12);
  EXPECT_NEAR(u.s.y[1], y1, 1e-12);
  EXPECT_NEAR(m.qf1_loss, 0.5 * ((hc.c1 - y0) * (hc.c1 - y0) + (hc.c1 - y1) * (hc.c1 - y1)), 1e-12);
  EXPECT_NEAR(m.qf2_loss, 0.5 * ((hc.c2 - y0) * (hc.c2 - y0) + (hc.c2 - y1) * (hc.c2 - y1)), 1e-12);
  EXPECT_NEAR(m.qf1_values, hc.c1, 1e-12);

  const double lp0 = HandCase::logp(hc.mu, hc.ls, hc.eps_pi[0]), lp1 = HandCase::logp(hc.mu, hc.ls, hc.eps_pi[1]);
  EXPECT_NEAR(m.entropy, -0.5 * (lp0 + lp1), 1e-12);
  EXPECT_NEAR(m.alpha, alpha, 1e-12);
  EXPECT_NEAR(m.actor_loss, 0.5 * ((alpha * lp0 - std::min(hc.c1, hc.c2)) + (alpha * lp1 - std::min(hc.c1, hc.c2))),
              1e-12);
  // alpha_loss = mean(-log_alpha (log pi + target_entropy)), target entropy -|A| = -1.
  const double mean_lp_h = 0.5 * (lp0 + lp1) - 1.0;
  EXPECT_NEAR(m.alpha_loss, -hc.log_alpha0 * mean_lp_h, 1e-12);
  // d/d log_alpha = -mean(log pi + H); Adam's first step moves by lr * g / (|g| + eps).
  const double g = -mean_lp_h;
  EXPECT_NEAR(u.alpha_block.grad(u.log_alpha)[0], g, 1e-12);
  EXPECT_NEAR(u.alpha_block.param(u.log_alpha)[0], hc.log_alpha0 - 0.1 * g / (std::abs(g) + 1e-8), 1e-7);
  // Polyak: target <- 0.995 target + 0.005 online.
  EXPECT_NEAR(u.target_block.param(u.q1.heads[0].b[0])[0], double(0.995f) * hc.t1 + (1 - double(0.995f)) * hc.c1, 1e-12);
}

TEST(SacHandCase, TerminatedStopsBootstrapTimeoutDoesNot) {
  // The same transitions stored as terminated vs as a time-out (terminated = 0) differ by
  // exactly gamma (min Q' - alpha log pi'), and a terminated target ignores Q' entirely.
  HandCase a, b;
  b.d = {0.0, 0.0};
  b.t1 = a.t1 + 10.0;  // changing the targets must not change a terminated sample's y
  SacUnit<double> ua(a.cfg, 0), ub(b.cfg, 0);
  set_hand_params(ua, a);
  set_hand_params(ub, b);
  SacMetrics m;
  sac_update(ua, a.cfg, std::span(&m, 1));
  sac_update(ub, b.cfg, std::span(&m, 1));
  EXPECT_EQ(ua.s.y[0], a.r[0]);
  const double boot = double(0.99f) * (std::min(b.t1, b.t2) - std::exp(b.log_alpha0) * HandCase::logp(b.mu, b.ls, b.eps_next[0]));
  EXPECT_NEAR(ub.s.y[0], b.r[0] + boot, 1e-12);
  EXPECT_NE(ua.s.y[0], ub.s.y[0]);
}

// ---- the T-task learner -------------------------------------------------------------------

std::vector<ReplayBuffer> random_replay(const SacConfig& c, int n) {
  std::vector<ReplayBuffer> rb;
  kernels::RngStream rng(3, 9);
  std::vector<float> o(c.obs_dim), o2(c.obs_dim), a(c.act_dim);
  for (int t = 0; t < c.n_task; ++t) {
    rb.emplace_back(c.obs_dim, c.act_dim, 1000);
    for (int k = 0; k < n; ++k) {
      for (float& x : o) x = rng.uniform(-1, 1);
      for (float& x : o2) x = rng.uniform(-1, 1);
      for (float& x : a) x = rng.uniform(-1, 1);
      rb.back().add(o.data(), a.data(), rng.uniform(-1, 1), o2.data(), rng.uniform() < 0.1f);
    }
  }
  return rb;
}

uint64_t hash_after_updates(SacConfig c, int threads, int updates) {
  c.threads = threads;
  Sac sac(c);
  const auto rb = random_replay(c, 300);
  for (int k = 0; k < updates; ++k) sac.update(rb);
  return sac.hash();
}

TEST(SacDeterminism, BitIdenticalOnOneAndTwoThreads) {
  for (NetVariant v : {NetVariant::kSeparate, NetVariant::kShared, NetVariant::kMultihead}) {
    SacConfig c;
    c.obs_dim = 4;
    c.act_dim = 2;
    c.n_task = 3;
    c.variant = v;
    c.hidden = {32, 32};
    c.batch_size = 16;
    c.seed = 21;
    const uint64_t h1 = hash_after_updates(c, 1, 4), h2 = hash_after_updates(c, 2, 4);
    EXPECT_EQ(h1, h2) << net_variant_name(v);
    c.split_leftover_units = false;  // leftover units on one thread instead of split products
    EXPECT_EQ(h1, hash_after_updates(c, 2, 4)) << net_variant_name(v);
    c.split_leftover_units = true;
    EXPECT_NE(h1, Sac(c).hash()) << net_variant_name(v) << ": the updates changed nothing";
  }
}

// The packed bf16 weights (kernels/packed_weights.hpp) are a cache: training with them is bit
// for bit training without them, including after the weights change outside an update (as
// DnC's distillation and a checkpoint load do), and they are actually used and refreshed.
TEST(SacPackedWeights, TrainingIsBitIdenticalWithAndWithoutThem) {
  if (!kernels::cpu_info().avx512_bf16) GTEST_SKIP() << "no bf16 backend on " << kernels::cpu_info().model;
  const kernels::ScopedGemmBackend bf16(kernels::gemm_backend("bf16-avx512"));
  for (NetVariant v : {NetVariant::kSeparate, NetVariant::kMultihead}) {
    SacConfig c;
    c.obs_dim = 5;
    c.act_dim = 2;
    c.n_task = 2;
    c.variant = v;
    c.hidden = {48, 40};  // the 40 x 48 layer is a bf16 product in both orientations
    c.batch_size = 24;
    c.seed = 5;
    c.threads = 2;
    const auto rb = random_replay(c, 200);
    Sac with(c), without(c);
    for (int u = 0; u < without.n_units(); ++u) without.unit(u).packed.reset();
    for (int k = 0; k < 3; ++k) {
      with.update(rb);
      without.update(rb);
    }
    EXPECT_EQ(with.hash(), without.hash()) << net_variant_name(v);
    // A change between updates, through the block: the next update must see it.
    for (Sac* s : {&with, &without}) s->unit(0).actor_block.params()[7] += 0.25f;
    with.update(rb);
    without.update(rb);
    EXPECT_EQ(with.hash(), without.hash()) << net_variant_name(v) << " after an outside change";
    const auto& pk = *with.unit(0).packed;
    EXPECT_GT(pk.critic.packed_bytes(), 0u);
    // Each optimiser step repacks its block once; the update's own start-of-step check packs
    // only after the outside change.
    EXPECT_EQ(pk.critic.refreshes(), 4 + 1) << "first update + one per critic step";
    EXPECT_EQ(pk.actor.refreshes(), 4 + 1 + 1) << "first update + one per actor step + the outside change";
  }
}

TEST(Sac, UpdatesMoveParamsAndReportFiniteMetrics) {
  SacConfig c;
  c.obs_dim = 4;
  c.act_dim = 2;
  c.n_task = 2;
  c.hidden = {16, 16};
  c.batch_size = 8;
  Sac sac(c);
  const auto rb = random_replay(c, 50);
  const auto m = sac.update(rb);
  ASSERT_EQ(m.size(), 2u);
  for (const SacMetrics& x : m)
    for (double v : metric_values(x)) EXPECT_TRUE(std::isfinite(v));
  EXPECT_EQ(metric_names().size(), metric_values(m[0]).size());
  EXPECT_DOUBLE_EQ(m[0].alpha, 1.0);  // initial log alpha 0
}

TEST(Sac, CheckpointRoundTripContinuesIdentically) {
  SacConfig c;
  c.obs_dim = 4;
  c.act_dim = 2;
  c.n_task = 2;
  c.hidden = {16, 16};
  c.batch_size = 8;
  const auto rb = random_replay(c, 50);
  Sac a(c);
  a.update(rb);
  std::stringstream ss;
  a.save(ss);
  Sac b(c);
  b.load(ss);
  EXPECT_EQ(a.hash(), b.hash());
  a.update(rb);
  b.update(rb);
  EXPECT_EQ(a.hash(), b.hash());
}

TEST(SacConfig, RejectsBadFieldsNamingThem) {
  SacConfig c;
  c.obs_dim = 4;
  c.act_dim = 0;
  try {
    c.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("act_dim"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_net_variant("sharde"), std::invalid_argument);
  EXPECT_EQ(parse_net_variant("multihead"), NetVariant::kMultihead);
}

TEST(SacFlops, CountsEveryProduct) {
  SacConfig c;
  c.obs_dim = 4;
  c.act_dim = 2;
  c.hidden = {256, 256};
  c.batch_size = 256;
  const double ma = 4 * 256 + 256 * 256 + 256 * 4, mc = 6 * 256 + 256 * 256 + 256;
  // forward counts: pi x2, Q x6 (target x2, critic x2, actor x2); backward: critics 2 x (2 MC - first),
  // dQ/da 2 x (MC - first + action rows of the first), actor 2 MA - first.
  const double expect =
      2.0 * 256 * (2 * ma + 6 * mc + 2 * (2 * mc - 6 * 256) + 2 * (mc - 6 * 256 + 2 * 256) + 2 * ma - 4 * 256);
  EXPECT_DOUBLE_EQ(sac_update_flops(c), expect);
}

}  // namespace
}  // namespace qmp::rl
