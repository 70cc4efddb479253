// The built-in batched 2-D point-reaching task used to prove that the learners learn.
//
// A point in the square [-1, 1]^2 moves by step_size * a per step (a in [-1, 1]^2, clipped).
// Task k's goal sits on a circle: goal_k = goal_radius (cos phi_k, sin phi_k), phi_k = pi/4 +
// 2 pi k / n_task. The task id is not in the observation, which is the position (x, y).
//   reward      = -|p - goal|  (dense), plus success_bonus on reaching the goal
//   terminated  = success      = |p - goal| < reach_radius (a true termination: no bootstrap)
//   time-out    = max_episode_steps (truncation: bootstraps)
// Episodes start uniformly in [-start_half_width, start_half_width]^2.
#pragma once

#include <memory>
#include <vector>

#include "sim/batch.hpp"
#include "sim/registry.hpp"

namespace qmp::sim {

struct PointModel {
  int n_task = 4;
  int max_episode_steps = 50;
  float step_size = 0.1f;
  float goal_radius = 0.8f;
  float reach_radius = 0.1f;
  float start_half_width = 0.1f;
  float success_bonus = 1.0f;
  // Derived: goal of task k.
  float goal_x(int k) const;
  float goal_y(int k) const;
  void validate() const;  // throws naming the field and the expected range
};

class PointEnv final : public BatchEnv {
 public:
  PointEnv(const PointModel& model, std::vector<int> task_of_instance, uint64_t seed);
  const PointModel& model() const { return model_; }
  // Position of instance i after the last step/reset (before auto-reset for final_obs()).
  float x(int i) const { return obs_[2 * static_cast<size_t>(i)]; }
  float y(int i) const { return obs_[2 * static_cast<size_t>(i) + 1]; }

 protected:
  void physics_step(const float* actions) override;
  void reset_instances(std::span<const uint8_t> mask) override;

 private:
  PointModel model_;
  std::vector<float> gx_, gy_;  // (n_env) goal of each instance's task
};

// The scripted expert: full-speed straight line to the goal.
std::unique_ptr<BatchPolicy> make_point_expert(const BatchEnv& env);

// Registry entry "point"; options: tasks, max_steps (integers).
EnvFamily point_family();

}  // namespace qmp::sim
