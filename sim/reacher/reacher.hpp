// Multistage Reacher (5 tasks) on qmp's own 6-DoF arm and batched articulated engine.
// The facts are in the spec (ENVIRONMENTS.md, section 2); the numbers live in ReacherConfig,
// one documented field each, and can be overridden by env options (see reacher_family()).
//
// Tasks (subgoal order): T0 g0,g1,g2;  T1 g0,g1,g3;  T2 g1,g3,g2;  T3 g1,g2,g0 with sparse reward;
// T4 "stay": the target is the hand's initial position for all three stages.
// Per env step (frame skip 4 physics steps, actions held):
//   d = |hand - target(stage)|; a step with d <= 0.05 succeeds and advances the stage
//   (T4: stage = successful steps / 30); the episode terminates, successfully, at stage 3.
//   reward = distance + stage + control (+ preset shift):
//     distance  -d                    (0 for T3)
//     stage     -0.4 (3 - stage)      for the time-penalised tasks T0, T1, T2, T4 (stage after the step)
//               +1 per subgoal reached for T3 (the paper)
//     control   -0.01 |a|^2 - 0.001 mean|qvel| - 1e-5 mean|qacc|   (every task)
//   The released code's preset ("released") also shifts T1 by -2 per step and adds a success
//   bonus on completing T1.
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

enum class RewardPreset { kPaper, kReleased };

struct ReacherConfig {
  std::string model_path;  // the arm's MJCF; empty: the data root's models/arm6.xml (sim/io/data_path.hpp)
  std::string hand_site = "hand";               // the site whose position is "the hand"
  int frame_skip = 4;                           // physics steps per env step
  int max_episode_steps = 200;                  // truncation
  float success_radius = 0.05f;                 // m
  std::array<std::array<float, 3>, 4> subgoals = {{{0.2f, 0.3f, 0.5f}, {0.3f, 0.0f, 0.3f}, {0.4f, -0.3f, 0.4f}, {0.4f, 0.3f, 0.2f}}};
  std::array<std::array<int, 3>, 4> task_subgoals = {{{0, 1, 2}, {0, 1, 3}, {1, 3, 2}, {1, 2, 0}}};  // T0..T3
  int sparse_task = 3;                          // distance term 0, +1 per subgoal reached, no time penalty
  int stay_task = 4;                            // target = initial hand position
  int stay_steps_per_stage = 30;                // T4: stage = successful steps / 30
  float stage_penalty = 0.4f;                   // -0.4 (3 - stage)
  float sparse_subgoal_reward = 1.0f;
  float ctrl_cost = 0.01f, qvel_cost = 0.001f, qacc_cost = 1e-5f;
  float qpos_noise = 0.01f, qvel_noise = 0.001f;  // reset noise half-widths
  RewardPreset preset = RewardPreset::kPaper;
  int released_shift_task = 1;                  // the released code's per-task shift ...
  float released_shift = -2.0f;                 // ... per step
  float released_success_bonus = 10.0f;         // ... and its success bonus (the spec says "large"; our value)
  bool obs_hand = false;                        // append the hand position (obs 18)
};

inline constexpr int kReacherTasks = 5;
inline constexpr int kStages = 3;

class ReacherEnv final : public articulated::ArticulatedEnv {
 public:
  ReacherEnv(ReacherConfig config, std::vector<int> task_of_instance, uint64_t seed);

  const ReacherConfig& config() const { return cfg_; }
  int hand_site() const { return hand_site_; }
  // Per instance: current stage (0..3), the target it is reaching for, the hand position.
  int stage(int i) const { return stage_[i]; }
  std::array<float, 3> target(int i) const;
  std::array<float, 3> hand(int i) const { return site_position(hand_site_, i); }
  // Stages completed in the episode that just ended for an instance reset in the last step()
  // (valid when terminated/truncated is set), for evaluation.
  int final_stages(int i) const { return final_stage_[i]; }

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
  std::vector<int> final_stage_;            // (n_env)
  std::vector<std::array<float, 3>> stay_target_;  // (n_env)
};

// The family: "reacher". Options: reward=paper|released, obs_hand=0|1, model=PATH.
EnvFamily reacher_family();

// The scripted expert: damped-least-squares IK on the hand site's Jacobian toward the current
// target, tracked by a PD torque law with gravity compensation, scaled by the mass matrix:
//   dq = J^T (J J^T + lambda^2 I)^-1 (target - hand);  tau = g(q) + M(q) (kp dq - kd qvel).
std::unique_ptr<BatchPolicy> make_reacher_expert(const BatchEnv& env);

}  // namespace qmp::sim::reacher
