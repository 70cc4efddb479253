// The batched environment interface shared by every task family (maze, reacher, manipulation,
// the built-in point task used to test the learners).
//
// One object steps n_env instances at once; each instance carries its own task id. All state
// lives in the derived class as struct-of-arrays. Outputs are column-major blocks ready to be
// fed to a network: obs is (obs_dim x n_env), instance i in column i.
//
// Auto-reset semantics are defined here, once, for every environment:
//   step(actions):
//     1. derived physics_step() advances every instance and writes obs, reward, terminated,
//        success (and, with several stages, subgoal and stages) for the *transition* just taken;
//     2. a blow-up the family reports (blown_) or non-finite observations or rewards flag the instance `invalid` (counted in
//        blowup_count()); its transition must not be stored; it is reset;
//     3. elapsed steps are counted; truncated = (elapsed == max_episode_steps) && !terminated;
//     4. final_obs <- obs for every instance (the s' the replay buffer needs);
//     5. every instance that is done (terminated | truncated | invalid) is reset by the derived
//        reset_instances(), which overwrites its column of obs with the new episode's first obs.
// So after step(): final_obs is s' of the transition, obs is the state to act on next.
// Steps 2-4 are per instance (settle_instances); the articulated families run them inside their
// own parallel pass, the others get a pass of their own.
#pragma once

#include <atomic>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "kernels/rng.hpp"

namespace qmp::sim {

struct BatchSpec {
  std::string name;           // "maze", "reacher", ...
  int obs_dim = 0;
  int act_dim = 0;            // actions are in [-1, 1]^act_dim
  int n_task = 0;
  int max_episode_steps = 0;  // truncation (time-out, bootstraps)
  // Stages an episode passes through (the Reacher: 3 subgoals); success is completing them all.
  // Families of more than one write subgoal() and stages() themselves.
  int n_stages = 1;
};

class BatchEnv {
 public:
  // task_of_instance: (n_env) task id of each instance, each in [0, spec.n_task).
  BatchEnv(BatchSpec spec, std::vector<int> task_of_instance, uint64_t seed);
  virtual ~BatchEnv() = default;
  BatchEnv(const BatchEnv&) = delete;
  BatchEnv& operator=(const BatchEnv&) = delete;

  const BatchSpec& spec() const { return spec_; }
  int n_env() const { return static_cast<int>(task_.size()); }
  int obs_dim() const { return spec_.obs_dim; }
  int act_dim() const { return spec_.act_dim; }
  int n_task() const { return spec_.n_task; }
  std::span<const int> task_ids() const { return task_; }

  // Resets every instance (start of a run). Must be called before the first step().
  void reset_all();
  // Resets the instances whose mask entry is nonzero; mask is (n_env).
  void reset(std::span<const uint8_t> mask);
  // actions: (act_dim x n_env) column-major, clipped to [-1, 1] by the env.
  void step(const float* actions);

  // ---- outputs of the last step() / reset (all owned here, valid until the next call) ----
  const float* obs() const { return obs_.data(); }              // (obs_dim x n_env)
  const float* final_obs() const { return final_obs_.data(); }  // (obs_dim x n_env)
  std::span<const float> reward() const { return reward_; }        // (n_env)
  std::span<const uint8_t> terminated() const { return terminated_; }  // (n_env)
  std::span<const uint8_t> truncated() const { return truncated_; }    // (n_env)
  std::span<const uint8_t> success() const { return success_; }        // (n_env) per step
  std::span<const uint8_t> invalid() const { return invalid_; }        // (n_env) blow-up
  // Progress inside an episode, for families of several stages (spec().n_stages > 1; the others
  // report success in both): subgoal, this step reached the goal of the stage it was in (the
  // authors' Reacher success); stages, the stages its episode had completed after the step
  // (0..n_stages, the ended episode's for a done instance; a one-stage family reports this step's
  // success, so an episode's count is its most over its steps, as the evaluator takes it).
  std::span<const uint8_t> subgoal() const { return subgoal_; }        // (n_env) per step
  std::span<const uint8_t> stages() const { return stages_; }          // (n_env)
  std::span<const int> elapsed() const { return elapsed_; }            // (n_env) steps so far
  int64_t blowup_count() const { return blowup_count_; }

  // Number of OpenMP threads the env may use for its own step (0: the OpenMP default).
  void set_threads(int n) { threads_ = n; }
  int threads() const { return threads_; }
  // The threads a parallel section of the step runs on: threads(), or the OpenMP default for 0.
  int step_threads() const;

  uint64_t seed() const { return seed_; }

  // For users outside the trainer (the Python API's env.spec): one name per task ("task<k>"
  // unless the family names them) and the observation's bounds (-inf..inf unless it gives them).
  const std::vector<std::string>& task_names() const { return task_names_; }
  std::span<const float> obs_low() const { return obs_low_; }    // (obs_dim)
  std::span<const float> obs_high() const { return obs_high_; }  // (obs_dim)

 protected:
  // Called by a family's constructor; sizes must be n_task and obs_dim (empty bounds: unbounded).
  void describe(std::vector<std::string> task_names, std::vector<float> obs_low = {}, std::vector<float> obs_high = {});

  // Advance all instances by one env step. Writes obs_, reward_, terminated_, success_. A family
  // that scores its instances inside its own parallel pass may also call settle_instances() on
  // each range there (steps 2-4 above, while the range is in cache); then it must do so for
  // every instance, and step() skips its own pass.
  virtual void physics_step(const float* actions) = 0;
  // Steps 2-4 for instances [first, end) of this step; safe to call from several threads on
  // disjoint ranges.
  void settle_instances(int first, int end);
  // Reset the masked instances: new initial state, drawn from rng(i); writes column i of obs_.
  virtual void reset_instances(std::span<const uint8_t> mask) = 0;

  // Per-instance random stream: one seed gives the same draws for any thread count, because
  // instance i only ever draws from its own stream.
  kernels::RngStream& rng(int i) { return rng_[i]; }
  float* obs_col(int i) { return obs_.data() + static_cast<size_t>(i) * spec_.obs_dim; }

  BatchSpec spec_;
  std::vector<int> task_;          // (n_env)
  std::vector<float> obs_;         // (obs_dim x n_env)
  std::vector<float> final_obs_;   // (obs_dim x n_env)
  std::vector<float> reward_;      // (n_env)
  std::vector<uint8_t> terminated_, truncated_, success_, invalid_;  // (n_env)
  std::vector<uint8_t> subgoal_, stages_;  // (n_env) written by families of n_stages > 1
  std::vector<int> elapsed_;       // (n_env)
  // (n_env) set by physics_step() for an instance whose physics blew up: step() flags it invalid,
  // counts it and resets it, as it does for a non-finite observation or reward.
  std::vector<uint8_t> blown_;
  int threads_ = 0;
  // Below this many observation floats, step()'s flag pass stays on one thread (a fork costs
  // more than the pass).
  static constexpr int64_t kMinParallelObsFloats = 32768;

 private:
  std::vector<kernels::RngStream> rng_;  // (n_env)
  std::vector<uint8_t> done_mask_;       // (n_env) scratch
  // This step's settle_instances() tallies: instances settled, blow-ups, whether any is done.
  std::atomic<int64_t> settled_{0}, settled_blowups_{0};
  std::atomic<bool> settled_any_done_{false};
  std::vector<std::string> task_names_;  // (n_task)
  std::vector<float> obs_low_, obs_high_;  // (obs_dim)
  uint64_t seed_;
  int64_t blowup_count_ = 0;
};

// Round-robin task assignment: instance i runs task i % n_task.
std::vector<int> round_robin_tasks(int n_env, int n_task);

}  // namespace qmp::sim
