// The manipulation experts in MuJoCo 2.2 and in our engine, on the same scene file and the same
// 50 configurations per task: contact solvers differ (MuJoCo's soft Newton solver against our
// soft-step impulses), so the two are compared by outcome, not by trajectory. Used by
// tests/sim/manipulation/expert_mujoco_test.cpp. Built only with MuJoCo (qmp_sim_mujoco).
#pragma once

#include <array>
#include <vector>

#include "sim/manipulation/manipulation_env.hpp"

namespace qmp::sim::manipulation {

struct ExpertOutcome {
  std::vector<uint8_t> success;   // (episodes) success at any step
  std::vector<float> final_joint;  // (episodes) the object's joint at the last step: door angle (rad) or drawer q (m)
  double success_rate() const;
};
using ExpertOutcomes = std::array<ExpertOutcome, kTasks>;

// Episode e of a task runs configuration e (e < 50), 500 steps, the expert acting on the 25-dim
// observation, in one engine or the other.
ExpertOutcomes run_expert_mujoco(const ManipulationConfig& cfg, int episodes_per_task);
ExpertOutcomes run_expert_ours(const ManipulationConfig& cfg, int episodes_per_task, int threads = 0);

}  // namespace qmp::sim::manipulation
