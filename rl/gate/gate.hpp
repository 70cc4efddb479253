// Behaviour gates: which policy acts for each env instance during collection.
//
//   own       instance of task i acts with pi_i (Separated, Shared, DnC)
//   qswitch   QMP: every pi_j proposes a_j ~ pi_j(s); task i's critic scores them,
//             QS_i(s) = argmax_j Q_i(s, a_j) (ties: the own policy, else the lowest j)
//   uniform   QMP-Uniform: j ~ U{0, ..., T-1}
//   domain    QMP-Domain: j ~ w_i / sum(w_i), fixed weights from domain knowledge
//
// The batched Q-switch per step (N instances, T tasks, critic layer 1 = [W_s W_a] on [s; a]):
//   1. proposals: T actor forwards over all N states -> a_j (A x N) for j < T;
//   2. for the n_i instances of task i: Z_s = W_s S_i + b (h x n_i) once, then one product
//      Z = W_a [a_0 | a_1 | ... | a_{T-1}] (h x T n_i) with Z_s added to each proposal's block,
//      and the rest of Q_i on all T n_i columns at once;
//   3. argmax over j per instance; the sampled a_j is executed.
// The executed action is always the sampled one; the scored one is the sample (the paper) or
// tanh(mean) (the authors' code). Scores use Q1 or min(Q1, Q2).
//
// Determinism: all noise comes from one stream per gate in fixed-size blocks per step, and the
// per-task / per-policy work writes disjoint outputs, so results do not depend on threads.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "kernels/rng.hpp"
#include "rl/eval.hpp"
#include "rl/methods/method.hpp"
#include "rl/sac.hpp"

namespace qmp::rl {

struct GateConfig {
  GateKind kind = GateKind::kOwn;
  bool score_mean = false;  // score tanh(mean) instead of the sampled action
  bool score_min = true;    // min(Q1, Q2) instead of Q1
  int hold = 1;             // steps a choice is kept (reset at episode end)
  std::vector<double> domain;  // (T x T) row-major weights for kDomain; empty: uniform
  int threads = 0;             // OpenMP threads for scoring and proposals; 0: the OpenMP default
};

struct GateTimes {
  double policy = 0;   // actor forwards and sampling
  double qswitch = 0;  // scoring, argmax (or the random choice)
};

class BehaviourGate {
 public:
  BehaviourGate(const Sac& sac, std::span<const int> task_of_instance, GateConfig cfg, uint64_t seed);
  ~BehaviourGate();

  // obs (O x N) -> actions (A x N), ld A. mixture = false: every instance uses its own policy
  // (the mixture warm-up). choice()[k] is the policy that acted for instance k.
  void act(const float* obs, bool mixture, float* actions);
  // After env.step(): instances whose episode ended (done[k] != 0) drop a held choice.
  void end_episodes(std::span<const uint8_t> done);
  void reset_holds();

  std::span<const int> choice() const { return choice_; }
  // The last step's sampled proposals: proposals()[(j * N + k) * A + a] = a_j for instance k.
  std::span<const float> proposals() const { return prop_; }
  // Scores of the last Q-switch step: scores()[k * T + j] = Q_{task(k)}(s_k, a_j), for the
  // instances that chose at that step (with qswitch.hold > 1, held instances are not scored).
  std::span<const float> scores() const { return scores_; }
  const GateTimes& times() const { return times_; }
  kernels::RngStream& rng() { return rng_; }
  const kernels::RngStream& rng() const { return rng_; }
  const GateConfig& config() const { return cfg_; }

  // The Q-switch scoring alone: for every instance k of task i and every j < T,
  // scores[k * T + j] = Q_i(s_k, cand[j][:, k]) (Q1 or min by the config).
  // obs (O x N); cand: T blocks (A x N). For tests and the benchmark.
  void score(const float* obs, std::span<const float* const> cand, float* scores);

 private:
  struct Scratch;
  // score() for the instances cols[i] of each task i only.
  void score_columns(const float* obs, std::span<const float* const> cand, const std::vector<std::vector<int>>& cols,
                     float* scores);
  void act_own(const float* obs, float* actions);
  void propose(const float* obs);
  void choose_random(std::span<int> fresh);

  const Sac& sac_;
  GateConfig cfg_;
  int T_, N_, O_, A_;
  TaskColumns groups_;
  std::vector<int> task_;
  kernels::RngStream rng_;
  std::vector<float> eps_;                 // (T x A x N) or (A x N) noise
  std::vector<float> prop_, mean_;         // (T x A x N): sampled and tanh(mean) proposals
  std::vector<float> scores_;              // (N x T)
  std::vector<float> uni_;                 // (N) uniform draws
  std::vector<int> choice_, hold_left_;    // (N)
  std::vector<std::vector<int>> fresh_cols_;  // (T) this step's choosing instances per task
  std::vector<float> own_obs_, own_eps_, own_act_;  // gathered per-task blocks
  std::vector<std::unique_ptr<SacInference>> inf_;  // per thread
  std::vector<std::unique_ptr<Scratch>> scratch_;   // per thread
  GateTimes times_;
};

// Q_i(s, a) for each column by the plain path (Sac::q_values per instance and proposal): the
// reference the batched scores are tested against. Same layout as BehaviourGate::score.
void qswitch_scores_ref(const Sac& sac, std::span<const int> task_of_instance, const float* obs,
                        std::span<const float* const> cand, bool score_min, float* scores);

// Argmax with the Q-switch's tie rule: the own policy wins a tie with the maximum, otherwise
// the lowest index. Non-finite scores are skipped; with none finite the own policy is chosen.
// s: (T) scores of one instance of task `own`.
int qswitch_argmax(const float* s, int T, int own);

}  // namespace qmp::rl
