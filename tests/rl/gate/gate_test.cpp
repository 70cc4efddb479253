// The behaviour gates: the Q-switch picks the argmax of hand-built critics (ties go to the own
// policy), its batched scores equal the per-instance reference, and the random gates choose
// with their stated frequencies.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "kernels/rng.hpp"
#include "rl/gate/gate.hpp"
#include "rl/sac.hpp"
#include "sim/batch.hpp"

namespace qmp::rl {
namespace {

SacConfig small_config(int T, NetVariant v = NetVariant::kSeparate) {
  SacConfig c;
  c.obs_dim = 5;
  c.act_dim = 3;
  c.n_task = T;
  c.variant = v;
  c.hidden = {16, 12};
  c.batch_size = 8;
  c.seed = 7;
  return c;
}

std::vector<float> random_block(size_t n, uint64_t stream, float lo = -1, float hi = 1) {
  std::vector<float> v(n);
  kernels::RngStream(11, stream).fill_uniform(v.data(), n, lo, hi);
  return v;
}

TEST(QSwitchArgmax, PicksMaximumAndOwnOnTies) {
  const float s[] = {0.1f, 0.5f, 0.3f, 0.5f};
  EXPECT_EQ(qswitch_argmax(s, 4, 0), 1);  // max, lowest index among ties
  EXPECT_EQ(qswitch_argmax(s, 4, 3), 3);  // the own policy wins a tie with the max
  EXPECT_EQ(qswitch_argmax(s, 4, 2), 1);
  const float flat[] = {2.0f, 2.0f, 2.0f};
  for (int own = 0; own < 3; ++own) EXPECT_EQ(qswitch_argmax(flat, 3, own), own);
}

TEST(QSwitchArgmax, NonFiniteScoresNeverWin) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const float first_nan[] = {nan, 0.2f, 0.7f};
  EXPECT_EQ(qswitch_argmax(first_nan, 3, 0), 2);  // the finite maximum, not the NaN at index 0
  EXPECT_EQ(qswitch_argmax(first_nan, 3, 1), 2);
  const float own_nan[] = {0.1f, nan, 0.4f};
  EXPECT_EQ(qswitch_argmax(own_nan, 3, 1), 2);
  const float overflow[] = {inf, 0.3f, -inf};
  EXPECT_EQ(qswitch_argmax(overflow, 3, 2), 1);
  const float all_bad[] = {nan, nan, inf, nan};
  for (int own = 0; own < 4; ++own) EXPECT_EQ(qswitch_argmax(all_bad, 4, own), own);  // a diverged critic keeps its own policy
}

// Batched scores (state part once, all proposals in one product) == Sac::q_values per pair.
void expect_batched_equals_reference(NetVariant v, bool score_min) {
  const int T = 4, N = 37;
  Sac sac(small_config(T, v));
  const auto tasks = sim::round_robin_tasks(N, T);
  GateConfig gc;
  gc.kind = GateKind::kQSwitch;
  gc.score_min = score_min;
  BehaviourGate gate(sac, tasks, gc, 3);
  const auto obs = random_block(size_t(5) * N, 1);
  std::vector<std::vector<float>> cand;
  std::vector<const float*> ptr;
  for (int j = 0; j < T; ++j) cand.push_back(random_block(size_t(3) * N, 10 + j));
  for (auto& c : cand) ptr.push_back(c.data());
  std::vector<float> fast(size_t(N) * T), ref(size_t(N) * T);
  gate.score(obs.data(), ptr, fast.data());
  qswitch_scores_ref(sac, tasks, obs.data(), ptr, score_min, ref.data());
  double max_diff = 0;
  for (size_t k = 0; k < fast.size(); ++k) max_diff = std::max(max_diff, double(std::abs(fast[k] - ref[k])));
  EXPECT_LT(max_diff, 1e-5) << "max |batched - reference| = " << max_diff;
}

TEST(QSwitchScores, BatchedEqualsPerInstanceReferenceQ1) { expect_batched_equals_reference(NetVariant::kSeparate, false); }
TEST(QSwitchScores, BatchedEqualsPerInstanceReferenceMin) { expect_batched_equals_reference(NetVariant::kSeparate, true); }
TEST(QSwitchScores, BatchedEqualsPerInstanceReferenceMultihead) {
  expect_batched_equals_reference(NetVariant::kMultihead, true);
}

// Hand-built nets: actor j proposes tanh(c_j) (deterministic: log-std at its floor); critic i
// scores Q_i(s, a) = w_i tanh(a_0) (both critics), so the gate must pick argmax_j w_i c_j.
void build_hand_nets(Sac& sac, const std::vector<float>& c, const std::vector<float>& w) {
  const int T = sac.n_task();
  for (int t = 0; t < T; ++t) {
    SacUnit<float>& u = sac.unit(t);
    float* pa = u.actor_block.params();
    std::fill(pa, pa + u.actor_block.size(), 0.0f);
    const kernels::Mlp& head = u.actor.heads[0];
    float* b = pa + head.b[0].offset;  // (2A): [mean; log-std]
    const int A = sac.config().act_dim;
    for (int k = 0; k < A; ++k) b[k] = k == 0 ? c[t] : 0.0f;
    for (int k = 0; k < A; ++k) b[A + k] = -20.0f;
    float* pc = u.critic_block.params();
    std::fill(pc, pc + u.critic_block.size(), 0.0f);
    for (const HeadedNet* q : {&u.q1, &u.q2}) {
      // Layer 1: unit 0 = tanh(a_0) (first input after the state); deeper layers pass unit 0.
      const int O = sac.config().obs_dim;
      pc[q->trunk.W[0].offset + O * q->trunk.W[0].ld + 0] = 1.0f;
      for (int l = 1; l < q->trunk.shape.n_layers(); ++l) pc[q->trunk.W[l].offset] = 1.0f;
      pc[q->heads[0].W[0].offset] = w[t];
    }
  }
}

TEST(QSwitchGate, PicksArgmaxOfHandBuiltCritics) {
  const int T = 3, N = 30;
  SacConfig cfg = small_config(T);
  cfg.hidden = {4};
  Sac sac(cfg);
  // Proposals: pi_0 -> a_0 = tanh(-1), pi_1 -> tanh(0.2), pi_2 -> tanh(1).
  // Task 0 prefers large a_0 (w = +1) -> pi_2; task 1 small (w = -1) -> pi_0; task 2 is
  // indifferent (w = 0): a tie of all three -> its own policy.
  build_hand_nets(sac, {-1.0f, 0.2f, 1.0f}, {1.0f, -1.0f, 0.0f});
  const auto tasks = sim::round_robin_tasks(N, T);
  for (bool mean : {false, true})
    for (bool mn : {false, true}) {
      GateConfig gc;
      gc.kind = GateKind::kQSwitch;
      gc.score_mean = mean;
      gc.score_min = mn;
      BehaviourGate gate(sac, tasks, gc, 5);
      const auto obs = random_block(size_t(cfg.obs_dim) * N, 2);
      std::vector<float> act(size_t(cfg.act_dim) * N);
      gate.act(obs.data(), true, act.data());
      for (int k = 0; k < N; ++k) {
        const int expect = tasks[k] == 0 ? 2 : tasks[k] == 1 ? 0 : 2;
        EXPECT_EQ(gate.choice()[k], expect) << "instance " << k << " task " << tasks[k];
        EXPECT_NEAR(act[size_t(k) * cfg.act_dim], std::tanh(std::vector<float>{-1.0f, 0.2f, 1.0f}[expect]), 1e-6);
      }
      // Warm-up (mixture off): every instance acts with its own policy.
      gate.act(obs.data(), false, act.data());
      for (int k = 0; k < N; ++k) EXPECT_EQ(gate.choice()[k], tasks[k]);
    }
}

TEST(QSwitchGate, IdenticalPoliciesTieToOwn) {
  const int T = 4, N = 16;
  SacConfig cfg = small_config(T);
  cfg.hidden = {4};
  Sac sac(cfg);
  build_hand_nets(sac, {0.3f, 0.3f, 0.3f, 0.3f}, {1.0f, -2.0f, 0.5f, 3.0f});
  const auto tasks = sim::round_robin_tasks(N, T);
  GateConfig gc;
  gc.kind = GateKind::kQSwitch;
  gc.score_mean = true;  // exactly equal candidates -> exactly equal scores
  BehaviourGate gate(sac, tasks, gc, 5);
  const auto obs = random_block(size_t(cfg.obs_dim) * N, 2);
  std::vector<float> act(size_t(cfg.act_dim) * N);
  gate.act(obs.data(), true, act.data());
  for (int k = 0; k < N; ++k) EXPECT_EQ(gate.choice()[k], tasks[k]);
}

// Choice frequencies of the random gates over many instances and steps.
std::vector<double> choice_freq(const GateConfig& gc, int T, int N, int steps) {
  Sac sac(small_config(T));
  const auto tasks = sim::round_robin_tasks(N, T);
  BehaviourGate gate(sac, tasks, gc, 9);
  const auto obs = random_block(size_t(5) * N, 2);
  std::vector<float> act(size_t(3) * N);
  std::vector<double> f(size_t(T) * T, 0.0);
  for (int s = 0; s < steps; ++s) {
    gate.act(obs.data(), true, act.data());
    for (int k = 0; k < N; ++k) f[size_t(tasks[k]) * T + gate.choice()[k]] += 1.0;
  }
  for (int i = 0; i < T; ++i) {
    double row = 0;
    for (int j = 0; j < T; ++j) row += f[size_t(i) * T + j];
    for (int j = 0; j < T; ++j) f[size_t(i) * T + j] /= row;
  }
  return f;
}

TEST(RandomGates, UniformChoosesEveryPolicyEqually) {
  GateConfig gc;
  gc.kind = GateKind::kUniform;
  const int T = 4;
  const auto f = choice_freq(gc, T, 400, 50);  // 5000 draws per task
  for (double v : f) EXPECT_NEAR(v, 0.25, 0.03);
}

TEST(RandomGates, DomainChoosesWithItsWeights) {
  GateConfig gc;
  gc.kind = GateKind::kDomain;
  const int T = 3;
  gc.domain = {2, 1, 1, 0, 1, 0, 1, 1, 6};
  const auto f = choice_freq(gc, T, 300, 60);  // 6000 draws per task
  const double expect[] = {0.5, 0.25, 0.25, 0, 1, 0, 0.125, 0.125, 0.75};
  for (int k = 0; k < T * T; ++k) EXPECT_NEAR(f[k], expect[k], 0.03) << "entry " << k;
}

// A gate of one kind holding its choices for H steps, over N instances of T tasks (round
// robin) on random states, with its action buffer.
struct HeldGate {
  HeldGate(GateKind kind, int T, int N, int H, uint64_t seed, uint64_t obs_stream)
      : sac(small_config(T)),
        tasks(sim::round_robin_tasks(N, T)),
        gate(sac, tasks, config(kind, H), seed),
        obs(random_block(size_t(5) * N, obs_stream)),
        act(size_t(3) * N) {}
  static GateConfig config(GateKind kind, int H) {
    GateConfig gc;
    gc.kind = kind;
    gc.hold = H;
    return gc;
  }
  Sac sac;
  std::vector<int> tasks;
  BehaviourGate gate;
  std::vector<float> obs, act;
};

TEST(RandomGates, HoldKeepsTheChoiceForHSteps) {
  const int T = 4, N = 64, H = 3;
  HeldGate g(GateKind::kUniform, T, N, H, 4, 2);
  BehaviourGate& gate = g.gate;
  const auto& obs = g.obs;
  auto& act = g.act;
  std::vector<int> first;
  int changed_inside = 0, changed_at_boundary = 0;
  for (int s = 0; s < 10; ++s) {  // step 9 chooses afresh, so a hold is running at the end
    gate.act(obs.data(), true, act.data());
    const std::vector<int> now(gate.choice().begin(), gate.choice().end());
    if (s > 0)
      for (int k = 0; k < N; ++k)
        if (now[k] != first[k]) (s % H == 0 ? changed_at_boundary : changed_inside)++;
    first = now;
  }
  EXPECT_EQ(changed_inside, 0);
  EXPECT_GT(changed_at_boundary, 0);
  // An episode end drops the hold: the next step chooses afresh (for some instances, a change).
  std::vector<uint8_t> done(N, 1);
  gate.end_episodes(done);
  gate.act(obs.data(), true, act.data());
  int changed = 0;
  for (int k = 0; k < N; ++k) changed += gate.choice()[k] != first[k];
  EXPECT_GT(changed, 0);
}

// With a hold, only the instances choosing this step are scored: their scores and choices are
// still those of the full reference, and the held instances keep their choice.
TEST(QSwitchGate, HoldScoresOnlyTheChoosingInstancesAndTheyMatchTheReference) {
  const int T = 4, N = 40, H = 3, A = 3;
  HeldGate g(GateKind::kQSwitch, T, N, H, 3, 3);
  BehaviourGate& gate = g.gate;
  const auto& obs = g.obs;
  const auto& tasks = g.tasks;
  auto& act = g.act;
  gate.act(obs.data(), true, act.data());  // every instance chooses; holds run to step H
  const std::vector<int> held(gate.choice().begin(), gate.choice().end());
  std::vector<uint8_t> done(N, 0);
  for (int k = 0; k < N; k += 2) done[k] = 1;  // even instances end their episode
  gate.end_episodes(done);
  gate.act(obs.data(), true, act.data());  // so only they choose afresh
  std::vector<const float*> cand;
  for (int j = 0; j < T; ++j) cand.push_back(gate.proposals().data() + size_t(j) * N * A);
  std::vector<float> ref(size_t(N) * T);
  qswitch_scores_ref(g.sac, tasks, obs.data(), cand, gate.config().score_min, ref.data());
  for (int k = 0; k < N; ++k) {
    if (k % 2 == 1) {
      EXPECT_EQ(gate.choice()[k], held[k]) << "held instance " << k << " changed its choice";
      continue;
    }
    for (int j = 0; j < T; ++j)
      EXPECT_NEAR(gate.scores()[size_t(k) * T + j], ref[size_t(k) * T + j], 1e-5) << "instance " << k << " policy " << j;
    EXPECT_EQ(gate.choice()[k], qswitch_argmax(ref.data() + size_t(k) * T, T, tasks[k])) << "instance " << k;
  }
}

}  // namespace
}  // namespace qmp::rl
