#include "sim/batch.hpp"
#include "kernels/rng_streams.hpp"

#include <omp.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

namespace qmp::sim {

BatchEnv::BatchEnv(BatchSpec spec, std::vector<int> task_of_instance, uint64_t seed)
    : spec_(std::move(spec)), task_(std::move(task_of_instance)), seed_(seed) {
  if (spec_.obs_dim <= 0 || spec_.act_dim <= 0 || spec_.n_task <= 0 || spec_.max_episode_steps <= 0 || spec_.n_stages <= 0)
    throw std::invalid_argument("BatchEnv '" + spec_.name +
                                "': obs_dim, act_dim, n_task, max_episode_steps and n_stages must be positive");
  if (task_.empty()) throw std::invalid_argument("BatchEnv '" + spec_.name + "': n_env must be at least 1");
  for (size_t i = 0; i < task_.size(); ++i)
    if (task_[i] < 0 || task_[i] >= spec_.n_task)
      throw std::invalid_argument("BatchEnv '" + spec_.name + "': instance " + std::to_string(i) + " has task " +
                                  std::to_string(task_[i]) + ", expected 0.." + std::to_string(spec_.n_task - 1));
  const size_t n = task_.size();
  obs_.assign(n * spec_.obs_dim, 0.0f);
  final_obs_.assign(n * spec_.obs_dim, 0.0f);
  reward_.assign(n, 0.0f);
  terminated_.assign(n, 0);
  truncated_.assign(n, 0);
  success_.assign(n, 0);
  subgoal_.assign(n, 0);
  stages_.assign(n, 0);
  invalid_.assign(n, 0);
  blown_.assign(n, 0);
  elapsed_.assign(n, 0);
  done_mask_.assign(n, 0);
  describe({});
  rng_.resize(n);
  for (size_t i = 0; i < n; ++i)
    rng_[i] = kernels::RngStream(seed_, kernels::streams::kEnvInstance(i));
}

void BatchEnv::describe(std::vector<std::string> task_names, std::vector<float> obs_low, std::vector<float> obs_high) {
  if (task_names.empty())
    for (int k = 0; k < spec_.n_task; ++k) task_names.push_back("task" + std::to_string(k));
  if (obs_low.empty()) obs_low.assign(spec_.obs_dim, -std::numeric_limits<float>::infinity());
  if (obs_high.empty()) obs_high.assign(spec_.obs_dim, std::numeric_limits<float>::infinity());
  if (static_cast<int>(task_names.size()) != spec_.n_task || static_cast<int>(obs_low.size()) != spec_.obs_dim ||
      static_cast<int>(obs_high.size()) != spec_.obs_dim)
    throw std::invalid_argument("BatchEnv '" + spec_.name + "': describe() takes n_task = " + std::to_string(spec_.n_task) +
                                " task names and obs_dim = " + std::to_string(spec_.obs_dim) + " bounds");
  task_names_ = std::move(task_names);
  obs_low_ = std::move(obs_low);
  obs_high_ = std::move(obs_high);
}

int BatchEnv::step_threads() const { return threads_ > 0 ? threads_ : omp_get_max_threads(); }

void BatchEnv::reset_all() {
  std::vector<uint8_t> all(task_.size(), 1);
  reset(all);
}

void BatchEnv::reset(std::span<const uint8_t> mask) {
  if (mask.size() != task_.size())
    throw std::invalid_argument("BatchEnv::reset: mask has " + std::to_string(mask.size()) + " entries, expected n_env = " +
                                std::to_string(task_.size()));
  for (size_t i = 0; i < mask.size(); ++i)
    if (mask[i]) elapsed_[i] = 0;
  reset_instances(mask);
}

void BatchEnv::step(const float* actions) {
  settled_.store(0, std::memory_order_relaxed);
  settled_blowups_.store(0, std::memory_order_relaxed);
  settled_any_done_.store(false, std::memory_order_relaxed);
  physics_step(actions);
  const int n = n_env();
  const int64_t settled = settled_.load();
  if (settled == 0) {
    // The flags and the copy of s' are a pass over every observation: split across threads for
    // large batches (it was a serial section of the 2-thread step).
    const bool parallel = int64_t(n) * spec_.obs_dim >= kMinParallelObsFloats && !omp_in_parallel();
    const int threads = parallel ? step_threads() : 1;
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int c = 0; c < threads; ++c) settle_instances(int(int64_t(n) * c / threads), int(int64_t(n) * (c + 1) / threads));
  } else if (settled != n) {
    throw std::logic_error(spec_.name + ": physics_step settled " + std::to_string(settled) + " of " + std::to_string(n) +
                           " instances (all or none)");
  }
  blowup_count_ += settled_blowups_.load();
  if (settled_any_done_.load()) reset(done_mask_);
}

void BatchEnv::settle_instances(int first, int end) {
  const int d = spec_.obs_dim;
  int64_t blowups = 0;
  bool any_done = false;
  for (int i = first; i < end; ++i) {
    const float* o = obs_.data() + static_cast<size_t>(i) * d;
    // x - x is 0 for a finite x and NaN otherwise; no early exit, so the loop vectorises.
    bool obs_finite = true;
    for (int k = 0; k < d; ++k) obs_finite &= (o[k] - o[k]) == 0.0f;
    const bool finite = !blown_[i] && std::isfinite(reward_[i]) && obs_finite;
    blown_[i] = 0;
    invalid_[i] = !finite;
    if (!finite) {
      ++blowups;
      terminated_[i] = 0;
      success_[i] = 0;
      subgoal_[i] = 0;
      reward_[i] = 0.0f;
    }
    if (spec_.n_stages == 1) subgoal_[i] = stages_[i] = success_[i];
    ++elapsed_[i];
    truncated_[i] = finite && !terminated_[i] && elapsed_[i] >= spec_.max_episode_steps;
    done_mask_[i] = terminated_[i] | truncated_[i] | invalid_[i];
    any_done |= done_mask_[i] != 0;
    std::memcpy(final_obs_.data() + static_cast<size_t>(i) * d, o, sizeof(float) * d);
  }
  settled_.fetch_add(end - first, std::memory_order_relaxed);
  if (blowups) settled_blowups_.fetch_add(blowups, std::memory_order_relaxed);
  if (any_done) settled_any_done_.store(true, std::memory_order_relaxed);
}

std::vector<int> round_robin_tasks(int n_env, int n_task) {
  std::vector<int> t(n_env);
  for (int i = 0; i < n_env; ++i) t[i] = i % n_task;
  return t;
}

}  // namespace qmp::sim
