// Multistage Reacher (5 tasks) on qmp's own 6-DoF arm and batched articulated engine.
// The facts are in the spec (ENVIRONMENTS.md, section 2); the numbers live in ReacherConfig,
// one documented field each, and can be overridden by env options (see reacher_family()).
//
// Tasks (subgoal order): T0 g0,g1,g2;  T1 g0,g1,g3;  T2 g1,g3,g2;  T3 g1,g2,g0 with sparse reward;
// T4 "stay": the target is the hand's initial position for all three stages.
// Per env step (frame skip 4 physics steps, actions held):
//   d = |hand - target(stage)|; a step with d <= 0.05 succeeds and advances the stage
//   (T4: stage = successful steps / 30); the episode terminates, successfully, at stage 3.
//   reward = distance + time + subgoal + control + shift, each term weighted per task
//   (TaskReward; two tables, the env option reward=paper|released):
//     distance  -w_d d
//     time      -w_t (3 - stage)      (stage after the step)
//     subgoal   +b on the step that advances the stage
//     control   -0.01 |a|^2 - 0.001 mean|qvel| - 1e-5 mean|qacc|   (every task)
//     shift     +s per step
//   paper (default):   T0, T1, T2, T4: w_d 1, w_t 0.4;  T3: w_d 0, b 1 (+1 per subgoal reached).
//   released (the authors' code, jaco_reach_multistage*.py): T0, T2: w_d 1, w_t 0.4;
//     T1: w_d 1, b 200 ((|s| + 1) 200 / 3), s -2, no time term;  T3: w_d 0, w_t 0.4 (its only
//     signal is the time term's rise at each subgoal);  T4: w_d 1 only.
// Observation (15): [qpos 6, qvel 6, stage one-hot 3]; optionally the hand position appended (18).
// Reset: qpos = qpos0 + U(-0.01, 0.01), qvel = U(-0.001, 0.001).
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "sim/articulated/articulated_env.hpp"
#include "sim/registry.hpp"

namespace qmp::sim::reacher {

inline constexpr int kReacherTasks = 5;
inline constexpr int kStages = 3;

// One task's reward weights (see the formula above).
struct TaskReward {
  float distance = 1.0f;      // w_d: weight of -|hand - target|
  float time = 0.4f;          // w_t: per stage still to go, per step
  float subgoal = 0.0f;       // b: on the step that advances the stage
  float shift = 0.0f;         // s: per step
};

// The seed paper's rewards: distance and time terms everywhere but the sparse T3, which gets only
// +1 per subgoal reached.
constexpr std::array<TaskReward, kReacherTasks> paper_rewards() {
  return {TaskReward{}, TaskReward{}, TaskReward{}, TaskReward{0.0f, 0.0f, 1.0f, 0.0f}, TaskReward{}};
}
// The authors' released code (JacoReachMT5Env): T1 shifted by -2 with a 200 bonus per subgoal and
// no time term, T3 with the time term only, T4 with the distance term only.
constexpr std::array<TaskReward, kReacherTasks> released_rewards() {
  return {TaskReward{}, TaskReward{1.0f, 0.0f, 200.0f, -2.0f}, TaskReward{}, TaskReward{0.0f, 0.4f, 0.0f, 0.0f},
          TaskReward{1.0f, 0.0f, 0.0f, 0.0f}};
}

struct ReacherConfig {
  std::string model_path;  // the arm's MJCF; empty: the data root's models/arm6.xml (sim/io/data_path.hpp)
  std::string hand_site = "hand";               // the site whose position is "the hand"
  int frame_skip = 4;                           // physics steps per env step
  int max_episode_steps = 200;                  // truncation
  float success_radius = 0.05f;                 // m
  std::array<std::array<float, 3>, 4> subgoals = {{{0.2f, 0.3f, 0.5f}, {0.3f, 0.0f, 0.3f}, {0.4f, -0.3f, 0.4f}, {0.4f, 0.3f, 0.2f}}};
  std::array<std::array<int, 3>, 4> task_subgoals = {{{0, 1, 2}, {0, 1, 3}, {1, 3, 2}, {1, 2, 0}}};  // T0..T3
  int stay_task = 4;                            // target = initial hand position
  int stay_steps_per_stage = 30;                // T4: stage = successful steps / 30
  std::array<TaskReward, kReacherTasks> rewards = paper_rewards();  // per task; released_rewards() is the preset
  float ctrl_cost = 0.01f, qvel_cost = 0.001f, qacc_cost = 1e-5f;
  float qpos_noise = 0.01f, qvel_noise = 0.001f;  // reset noise half-widths
  bool obs_hand = false;                        // append the hand position (obs 18)
  // What a step's success flag reports (the evaluator counts an episode a success if any step
  // reports one): kEpisode, the episode completing all three stages (the spec's rule); kSubgoal,
  // the hand within success_radius of its current target (the authors' code: their
  // SuccessRate is then "reached the first subgoal", and for T4 "was near its start").
  // Either way every step also reports subgoal() (the hand within success_radius of its target)
  // and stages() (stage after the step), so an evaluation gives both rules.
  enum class SuccessRule { kEpisode, kSubgoal } success_rule = SuccessRule::kEpisode;
};

class ReacherEnv final : public articulated::ArticulatedEnv {
 public:
  ReacherEnv(ReacherConfig config, std::vector<int> task_of_instance, uint64_t seed);

  const ReacherConfig& config() const { return cfg_; }
  int hand_site() const { return hand_site_; }
  // Per instance: current stage (0..3), the target it is reaching for, the hand position.
  int stage(int i) const { return stage_[i]; }
  std::array<float, 3> target(int i) const;
  std::array<float, 3> hand(int i) const { return site_position(hand_site_, i); }

 protected:
  void score_step(const float* actions, int first, int end) override;
  void start_episodes(std::span<const uint8_t> mask) override;
  void observe_start(std::span<const uint8_t> mask) override;

 private:
  void write_obs(int i);

  ReacherConfig cfg_;
  int hand_site_ = 0;
  std::vector<int> stage_;                  // (n_env) 0..3
  std::vector<int> stay_count_;             // (n_env) T4 successful steps
  std::vector<std::array<float, 3>> stay_target_;  // (n_env)
};

// The family: "reacher". Options: reward=paper|released, success=episode|subgoal, obs_hand=0|1,
// arm=standard|compact (models/arm6.xml, models/arm6-compact.xml), model=PATH (another MJCF; not
// with arm).
EnvFamily reacher_family();

// The scripted expert: damped-least-squares IK on the hand site's Jacobian toward the current
// target, tracked by a PD torque law with gravity compensation, scaled by the mass matrix:
//   dq = J^T (J J^T + lambda^2 I)^-1 (target - hand);  tau = g(q) + M(q) (kp dq - kd qvel).
std::unique_ptr<BatchPolicy> make_reacher_expert(const BatchEnv& env);

}  // namespace qmp::sim::reacher
