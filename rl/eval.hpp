// Collection with each task's own policy, and evaluation of the deterministic policies.
#pragma once

#include <functional>
#include <span>
#include <vector>

#include "kernels/rng.hpp"
#include "rl/replay.hpp"
#include "rl/sac.hpp"
#include "sim/batch.hpp"
#include "sim/registry.hpp"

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
  int successes = 0;
  int blowups = 0;          // episodes ended by a numerical blow-up (counted as failures)
  double success_rate = 0;  // successes / episodes
  // Families of several stages (the Reacher): episodes in which some step reached the goal of
  // its stage (the authors' success rule), and the stages an episode completed, on average.
  // With one stage these repeat the success counts.
  int subgoal_successes = 0;
  double subgoal_rate = 0;  // subgoal_successes / episodes
  double mean_stages = 0;   // 0..n_stages
  double mean_return = 0;
  double return_std = 0;
  double mean_length = 0;
};
struct EvalResult {
  std::vector<TaskEval> tasks;  // (n_task)
  double mean_success = 0;      // average over tasks
  double mean_subgoal = 0;      // average over tasks of subgoal_rate
  int n_stages = 1;             // the env's spec().n_stages
  int blowups = 0;
};

// One step of a counted episode as the evaluator saw it: the observation the policy acted on,
// its action, and what the step gave. For recording rollouts (`qmp eval --record`).
struct EvalStep {
  int instance = 0;
  int task = 0;
  int episode = 0;                // its number among the task's episodes, in instance order
  int step = 0;                   // 0 for the action taken on the reset's observation
  std::span<const float> obs;     // obs_dim values
  std::span<const float> action;  // act_dim values
  float reward = 0;
  bool success = false;
  bool terminated = false, truncated = false, blowup = false;  // the episode ended at this step
};
using EvalStepObserver = std::function<void(const EvalStep&)>;

// The one evaluator, for the trainer and `qmp eval`. Resets the env, then every instance runs
// exactly one episode, from the reset to its first end (terminated, truncated or blow-up);
// episodes begun by an auto-reset are not counted. So task t gets one episode per instance of
// task t, and which episodes count does not depend on how long they take. (Counting episodes
// in the order they end would let a fast-succeeding instance fill its task's quota before the
// slow failures finish.) An episode succeeds if any of its steps reports success, Meta-World's
// rule (likewise for subgoal), and completed the most stages any of its steps reports; a blow-up
// is a failure on every count. Runs at most max_episode_steps batched steps. `observe`, if set,
// sees every step of every counted episode, in step order, instances in order within a step.
EvalResult evaluate(sim::BatchEnv& env, sim::BatchPolicy& policy, const EvalStepObserver& observe = {});
// The env instances an evaluation of `episodes_per_task` episodes of each of n_task tasks needs
// (one episode per instance); throws std::invalid_argument above 4194304.
int eval_instances(int64_t episodes_per_task, int n_task);
// The SAC policies pi_i, deterministic (tanh of the mean).
EvalResult evaluate(sim::BatchEnv& env, const Sac& sac, const EvalStepObserver& observe = {});

// The deterministic SAC policies as a batch policy: instance i acts with pi_{task(i)}.
class DeterministicSacPolicy final : public sim::BatchPolicy {
 public:
  DeterministicSacPolicy(const Sac& sac, std::span<const int> task_of_instance) : actor_(sac, task_of_instance) {}
  void act(const sim::BatchEnv& env, float* actions) override { actor_.act(env.obs(), nullptr, actions); }

 private:
  TaskActor actor_;
};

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
