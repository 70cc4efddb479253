#include "rl/eval.hpp"
#include "kernels/rng_streams.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace qmp::rl {

TaskColumns::TaskColumns(std::span<const int> task_of_instance, int n_task) : cols(n_task) {
  for (size_t i = 0; i < task_of_instance.size(); ++i) {
    const int t = task_of_instance[i];
    if (t < 0 || t >= n_task)
      throw std::invalid_argument("TaskColumns: instance " + std::to_string(i) + " has task " + std::to_string(t) +
                                  ", expected 0.." + std::to_string(n_task - 1));
    cols[t].push_back(static_cast<int>(i));
  }
  for (const auto& c : cols) max_cols = std::max(max_cols, static_cast<int>(c.size()));
}

TaskActor::TaskActor(const Sac& sac, std::span<const int> task_of_instance)
    : sac_(sac), groups_(task_of_instance, sac.n_task()), inf_(sac.config(), std::max(1, groups_.max_cols)) {
  const size_t m = static_cast<size_t>(std::max(1, groups_.max_cols));
  obs_g_.resize(m * sac.config().obs_dim);
  eps_g_.resize(m * sac.config().act_dim);
  act_g_.resize(m * sac.config().act_dim);
}

void TaskActor::act(const float* obs, const float* eps, float* actions) {
  const int O = sac_.config().obs_dim, A = sac_.config().act_dim;
  for (int t = 0; t < sac_.n_task(); ++t) {
    const auto& c = groups_.cols[t];
    const int n = static_cast<int>(c.size());
    if (n == 0) continue;
    for (int j = 0; j < n; ++j) {
      std::memcpy(obs_g_.data() + ptrdiff_t(j) * O, obs + ptrdiff_t(c[j]) * O, sizeof(float) * O);
      if (eps) std::memcpy(eps_g_.data() + ptrdiff_t(j) * A, eps + ptrdiff_t(c[j]) * A, sizeof(float) * A);
    }
    sac_.act(t, obs_g_.data(), O, n, eps ? eps_g_.data() : nullptr, act_g_.data(), A, nullptr, inf_);
    for (int j = 0; j < n; ++j)
      std::memcpy(actions + ptrdiff_t(c[j]) * A, act_g_.data() + ptrdiff_t(j) * A, sizeof(float) * A);
  }
}

int eval_instances(int64_t episodes_per_task, int n_task) {
  const int64_t n = episodes_per_task * n_task;
  if (episodes_per_task < 1 || n > (1 << 22))
    throw std::invalid_argument(std::to_string(episodes_per_task) + " episodes per task x " + std::to_string(n_task) +
                                " tasks: expected 1 to 4194304 episodes in all");
  return static_cast<int>(n);
}

EvalResult evaluate(sim::BatchEnv& env, sim::BatchPolicy& policy, const EvalStepObserver& observe) {
  const int T = env.n_task(), n = env.n_env();
  const TaskColumns groups(env.task_ids(), T);
  for (int t = 0; t < T; ++t)
    if (groups.cols[t].empty()) throw std::invalid_argument("evaluate: the env has no instance of task " + std::to_string(t));
  std::vector<double> ret(n, 0.0), ret_sq(T, 0.0);
  std::vector<uint8_t> succ(n, 0), subgoal(n, 0), stages(n, 0), counted(n, 0);
  const int O = env.obs_dim(), A = env.act_dim();
  std::vector<float> actions(static_cast<size_t>(A) * n);
  std::vector<float> acted_on(observe ? static_cast<size_t>(O) * n : 0);  // the step replaces env.obs()
  std::vector<int> episode_of(n, 0);  // each instance's episode's number within its task
  for (const std::vector<int>& cols : groups.cols)
    for (size_t e = 0; e < cols.size(); ++e) episode_of[cols[e]] = int(e);
  std::vector<TaskEval> res(T);
  env.reset_all();
  int open = n;
  // Every first episode has ended (at the latest by truncation) after max_episode_steps steps.
  for (int k = 0; k < env.spec().max_episode_steps && open > 0; ++k) {
    policy.act(env, actions.data());
    if (observe) std::memcpy(acted_on.data(), env.obs(), sizeof(float) * acted_on.size());
    env.step(actions.data());
    policy.observe_step(env);
    for (int i = 0; i < n; ++i) {
      if (counted[i]) continue;  // its first episode is over; later ones do not count
      ret[i] += env.reward()[i];
      succ[i] |= env.success()[i];
      subgoal[i] |= env.subgoal()[i];
      stages[i] = std::max(stages[i], env.stages()[i]);
      const bool blowup = env.invalid()[i] != 0;
      if (observe)
        observe({i, env.task_ids()[i], episode_of[i], k, {acted_on.data() + ptrdiff_t(i) * O, size_t(O)},
                 {actions.data() + ptrdiff_t(i) * A, size_t(A)}, env.reward()[i], env.success()[i] != 0,
                 env.terminated()[i] != 0, env.truncated()[i] != 0, blowup});
      if (!(env.terminated()[i] || env.truncated()[i] || blowup)) continue;
      counted[i] = 1;
      --open;
      const int t = env.task_ids()[i];
      TaskEval& e = res[t];
      ++e.episodes;
      e.successes += succ[i] && !blowup;
      e.subgoal_successes += subgoal[i] && !blowup;
      e.mean_stages += blowup ? 0 : stages[i];
      e.blowups += blowup;
      e.mean_return += ret[i];
      ret_sq[t] += ret[i] * ret[i];
      e.mean_length += k + 1;
    }
  }
  if (open > 0)
    throw std::logic_error("evaluate: " + std::to_string(open) + " episodes of env '" + env.spec().name +
                           "' did not end within max_episode_steps = " + std::to_string(env.spec().max_episode_steps));
  EvalResult out;
  out.tasks = std::move(res);
  out.n_stages = env.spec().n_stages;
  for (int t = 0; t < T; ++t) {
    TaskEval& e = out.tasks[t];
    const double m = e.episodes;
    e.success_rate = e.successes / m;
    e.subgoal_rate = e.subgoal_successes / m;
    e.mean_stages /= m;
    e.mean_return /= m;
    e.return_std = std::sqrt(std::max(0.0, ret_sq[t] / m - e.mean_return * e.mean_return));
    e.mean_length /= m;
    out.mean_success += e.success_rate / T;
    out.mean_subgoal += e.subgoal_rate / T;
    out.blowups += e.blowups;
  }
  return out;
}

EvalResult evaluate(sim::BatchEnv& env, const Sac& sac, const EvalStepObserver& observe) {
  DeterministicSacPolicy policy(sac, env.task_ids());
  return evaluate(env, policy, observe);
}

OwnPolicyCollector::OwnPolicyCollector(sim::BatchEnv& env, const Sac& sac, uint64_t seed)
    : env_(env),
      actor_(sac, env.task_ids()),
      rng_(seed, kernels::streams::kEvalPolicy()),
      obs_(static_cast<size_t>(env.obs_dim()) * env.n_env()),
      act_(static_cast<size_t>(env.act_dim()) * env.n_env()),
      eps_(static_cast<size_t>(env.act_dim()) * env.n_env()),
      ep_return_(env.n_env(), 0.0),
      ep_success_(env.n_env(), 0),
      stats_(env.n_task()) {
  if (env.obs_dim() != sac.config().obs_dim || env.act_dim() != sac.config().act_dim || env.n_task() != sac.n_task())
    throw std::invalid_argument("OwnPolicyCollector: env (obs " + std::to_string(env.obs_dim()) + ", act " +
                                std::to_string(env.act_dim()) + ", tasks " + std::to_string(env.n_task()) +
                                ") does not match the SAC config");
}

void OwnPolicyCollector::step(std::span<ReplayBuffer> replay, bool random) {
  const int n = env_.n_env(), O = env_.obs_dim(), A = env_.act_dim();
  std::memcpy(obs_.data(), env_.obs(), sizeof(float) * obs_.size());
  if (random) {
    rng_.fill_uniform(act_.data(), act_.size(), -1.0f, 1.0f);
  } else {
    rng_.fill_normal(eps_.data(), eps_.size());
    actor_.act(obs_.data(), eps_.data(), act_.data());
  }
  env_.step(act_.data());
  for (int i = 0; i < n; ++i) {
    const int t = env_.task_ids()[i];
    if (!env_.invalid()[i])
      replay[t].add(obs_.data() + ptrdiff_t(i) * O, act_.data() + ptrdiff_t(i) * A, env_.reward()[i],
                    env_.final_obs() + ptrdiff_t(i) * O, env_.terminated()[i] != 0);
    ep_return_[i] += env_.reward()[i];
    ep_success_[i] |= env_.success()[i];
    if (env_.terminated()[i] || env_.truncated()[i] || env_.invalid()[i]) {
      TaskEval& e = stats_[t];
      ++e.episodes;
      e.success_rate += ep_success_[i];
      e.mean_return += ep_return_[i];
      ep_return_[i] = 0;
      ep_success_[i] = 0;
    }
  }
}

std::vector<TaskEval> OwnPolicyCollector::take_episode_stats() {
  std::vector<TaskEval> out = stats_;
  for (TaskEval& e : out)
    if (e.episodes > 0) {
      e.success_rate /= e.episodes;
      e.mean_return /= e.episodes;
    }
  stats_.assign(stats_.size(), TaskEval{});
  return out;
}

}  // namespace qmp::rl
