// Collection with each task's own policy, and evaluation of the deterministic policies.
#pragma once

#include <functional>
#include <span>
#include <vector>

#include "kernels/rng.hpp"
#include "rl/replay.hpp"
#include "rl/sac.hpp"
#include "sim/batch.hpp"

namespace qmp::rl {

// Columns of a batch env grouped by task, for per-task network calls on gathered blocks.
struct TaskColumns {
  explicit TaskColumns(std::span<const int> task_of_instance, int n_task);
  std::vector<std::vector<int>> cols;  // (n_task) instance indices of each task
  int max_cols = 0;                    // largest group
};

// Acts for every instance with its task's policy: actions (act_dim x n_env), ld act_dim.
// eps (act_dim x n_env) or null for the deterministic tanh(mean).
class TaskActor {
 public:
  TaskActor(const Sac& sac, std::span<const int> task_of_instance);
  void act(const float* obs, const float* eps, float* actions);

 private:
  const Sac& sac_;
  TaskColumns groups_;
  SacInference inf_;
  std::vector<float> obs_g_, eps_g_, act_g_;  // gathered blocks
};

struct TaskEval {
  int episodes = 0;
  double success_rate = 0;  // an episode succeeds if any of its steps reports success
  double mean_return = 0;
  double mean_length = 0;
};
struct EvalResult {
  std::vector<TaskEval> tasks;  // (n_task)
  double mean_success = 0;      // average over tasks
};

// Runs episodes_per_task episodes per task (METHODS.md: 10) with the policy given as
// act(obs (obs_dim x n_env), actions (act_dim x n_env)). Resets the env first; an instance's
// episodes count in the order they end, until its task has enough.
using BatchActFn = std::function<void(const float* obs, float* actions)>;
EvalResult evaluate(sim::BatchEnv& env, int episodes_per_task, const BatchActFn& act);
// The SAC policies pi_i, deterministic (tanh of the mean).
EvalResult evaluate(sim::BatchEnv& env, int episodes_per_task, const Sac& sac);

// Collects env steps with each task's own stochastic policy (or uniform random actions while
// `random`), storing every valid transition in its task's buffer. Time-outs are stored with
// terminated = 0 and s' = final_obs, so they bootstrap.
class OwnPolicyCollector {
 public:
  OwnPolicyCollector(sim::BatchEnv& env, const Sac& sac, uint64_t seed);
  void step(std::span<ReplayBuffer> replay, bool random);
  // Finished episodes since the last call: success rate and mean return, per task.
  std::vector<TaskEval> take_episode_stats();

 private:
  sim::BatchEnv& env_;
  TaskActor actor_;
  kernels::RngStream rng_;
  std::vector<float> obs_, act_, eps_;
  std::vector<double> ep_return_;
  std::vector<uint8_t> ep_success_;
  std::vector<TaskEval> stats_;
};

}  // namespace qmp::rl
