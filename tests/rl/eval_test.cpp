// The evaluator against a case whose true answer is known: a coin-flip env in which every
// episode succeeds with a known probability p, successes end early and failures run to the
// time limit. The estimate must match p within its binomial interval. The loop the evaluator
// replaced (episodes counted in the order they end) is kept here as a negative control: it
// must fail the same check, which shows the check can fail. A staged twin (three subgoals, each
// reached with a known probability) checks the subgoal rate and the stages completed likewise.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "rl/eval.hpp"
#include "sim/batch.hpp"
#include "sim/registry.hpp"

namespace qmp::rl {
namespace {

constexpr int kMaxSteps = 600;
constexpr int kSuccessStep = 100;

// Task t's episodes succeed with probability p[t], drawn once per episode at its reset.
// A success is reported at step kSuccessStep. kTerminate ends the episode there; kFlash runs on
// to the time limit and reports no more success (so only an any-step rule counts it); kBlowUp
// turns the observation non-finite there instead (the base class flags and resets it).
enum class Mode { kTerminate, kFlash, kBlowUp };
class CoinFlipEnv final : public sim::BatchEnv {
 public:
  CoinFlipEnv(std::vector<double> p, int per_task, uint64_t seed, Mode mode = Mode::kTerminate)
      : BatchEnv({"coinflip", 1, 1, static_cast<int>(p.size()), kMaxSteps},
                 sim::round_robin_tasks(per_task * static_cast<int>(p.size()), static_cast<int>(p.size())), seed),
        p_(std::move(p)),
        mode_(mode),
        will_succeed_(n_env(), 0),
        step_(n_env(), 0) {}

 protected:
  void physics_step(const float*) override {
    for (int i = 0; i < n_env(); ++i) {
      ++step_[i];
      const bool hit = will_succeed_[i] && step_[i] == kSuccessStep;
      success_[i] = hit;
      terminated_[i] = hit && mode_ == Mode::kTerminate;
      reward_[i] = hit ? 1.0f : 0.0f;
      obs_col(i)[0] = hit && mode_ == Mode::kBlowUp ? NAN : float(step_[i]) / kMaxSteps;
    }
  }
  void reset_instances(std::span<const uint8_t> mask) override {
    for (int i = 0; i < n_env(); ++i) {
      if (!mask[i]) continue;
      will_succeed_[i] = rng(i).uniform() < p_[task_[i]];
      step_[i] = 0;
      obs_col(i)[0] = 0.0f;
    }
  }

 private:
  std::vector<double> p_;
  Mode mode_;
  std::vector<uint8_t> will_succeed_;
  std::vector<int> step_;
};

class ZeroPolicy final : public sim::BatchPolicy {
 public:
  void act(const sim::BatchEnv& env, float* actions) override {
    std::memset(actions, 0, sizeof(float) * env.act_dim() * env.n_env());
  }
};

// The loop rl::evaluate had until 2026-12-15: E instances per task, episodes counted in the
// order they end until each task has E of them.
EvalResult evaluate_in_order_of_ending(sim::BatchEnv& env, int episodes_per_task, sim::BatchPolicy& policy) {
  const int T = env.n_task(), n = env.n_env();
  std::vector<TaskEval> res(T);
  std::vector<uint8_t> succ(n, 0);
  std::vector<float> actions(static_cast<size_t>(env.act_dim()) * n);
  env.reset_all();
  int remaining = T;
  const int64_t max_steps = int64_t(env.spec().max_episode_steps) * (episodes_per_task + 1);
  for (int64_t k = 0; k < max_steps && remaining > 0; ++k) {
    policy.act(env, actions.data());
    env.step(actions.data());
    for (int i = 0; i < n; ++i) {
      succ[i] |= env.success()[i];
      if (!(env.terminated()[i] || env.truncated()[i] || env.invalid()[i])) continue;
      TaskEval& e = res[env.task_ids()[i]];
      if (e.episodes < episodes_per_task) {
        e.successes += succ[i];
        if (++e.episodes == episodes_per_task) --remaining;
      }
      succ[i] = 0;
    }
  }
  EvalResult out;
  out.tasks = res;
  for (TaskEval& e : out.tasks) e.success_rate = double(e.successes) / e.episodes;
  return out;
}

struct Pooled {
  std::vector<long> successes, episodes;
};

// Many evaluations of E episodes per task, each on a freshly seeded env, pooled per task.
template <class EvalFn>
Pooled pool(const std::vector<double>& p, int per_task, int evaluations, EvalFn eval_once) {
  Pooled out{std::vector<long>(p.size(), 0), std::vector<long>(p.size(), 0)};
  ZeroPolicy policy;
  for (int k = 0; k < evaluations; ++k) {
    CoinFlipEnv env(p, per_task, 1000 + uint64_t(k));
    const EvalResult r = eval_once(env, policy);
    for (size_t t = 0; t < p.size(); ++t) {
      out.successes[t] += r.tasks[t].successes;
      out.episodes[t] += r.tasks[t].episodes;
    }
  }
  return out;
}

// Wilson score interval at z = 3.29 (99.9%): the evaluator is correct if p lies inside.
bool binomial_interval_holds(long successes, long n, double p, double* lo, double* hi) {
  const double z = 3.29, ph = double(successes) / n;
  const double centre = (ph + z * z / (2 * n)) / (1 + z * z / n);
  const double half = z / (1 + z * z / n) * std::sqrt(ph * (1 - ph) / n + z * z / (4.0 * n * n));
  *lo = centre - half;
  *hi = centre + half;
  return *lo <= p && p <= *hi;
}

const std::vector<double> kP = {0.3, 0.05, 0.7};
constexpr int kPerTask = 10;      // METHODS.md: 10 evaluation episodes per task
constexpr int kEvaluations = 300;  // 3,000 episodes per task

TEST(Evaluate, MatchesKnownSuccessProbabilityWhenSuccessesEndEarly) {
  const Pooled r = pool(kP, kPerTask, kEvaluations, [](sim::BatchEnv& env, sim::BatchPolicy& pol) { return evaluate(env, pol); });
  for (size_t t = 0; t < kP.size(); ++t) {
    double lo, hi;
    const bool ok = binomial_interval_holds(r.successes[t], r.episodes[t], kP[t], &lo, &hi);
    std::printf("task %zu: p = %.2f, estimate %.4f, 99.9%% interval [%.4f, %.4f] over %ld episodes\n", t, kP[t],
                double(r.successes[t]) / r.episodes[t], lo, hi, r.episodes[t]);
    EXPECT_EQ(r.episodes[t], long(kPerTask) * kEvaluations);
    EXPECT_TRUE(ok) << "task " << t;
  }
}

TEST(Evaluate, OrderOfEndingLoopFailsTheSameCheck) {
  const Pooled r = pool(kP, kPerTask, kEvaluations, [](sim::BatchEnv& env, sim::BatchPolicy& pol) {
    return evaluate_in_order_of_ending(env, kPerTask, pol);
  });
  for (size_t t = 0; t < kP.size(); ++t) {
    double lo, hi;
    const bool ok = binomial_interval_holds(r.successes[t], r.episodes[t], kP[t], &lo, &hi);
    std::printf("old loop, task %zu: p = %.2f, estimate %.4f, 99.9%% interval [%.4f, %.4f]\n", t, kP[t],
                double(r.successes[t]) / r.episodes[t], lo, hi);
    // With rare successes (p = 0.05) few instances ever refill the quota early, so the bias is
    // within the noise; at p = 0.3 and 0.7 it is far outside.
    if (kP[t] >= 0.3) {
      EXPECT_FALSE(ok) << "task " << t << ": the old loop should over-count success";
      EXPECT_GT(lo, kP[t]);
    }
  }
}

TEST(Evaluate, CountsEachInstanceOnceWithPerTaskCounts) {
  ZeroPolicy policy;
  CoinFlipEnv env({1.0, 0.0}, 7, 3);
  const EvalResult r = evaluate(env, policy);
  ASSERT_EQ(r.tasks.size(), 2u);
  EXPECT_EQ(r.tasks[0].episodes, 7);
  EXPECT_EQ(r.tasks[0].successes, 7);
  EXPECT_DOUBLE_EQ(r.tasks[0].mean_length, kSuccessStep);
  EXPECT_DOUBLE_EQ(r.tasks[0].mean_return, 1.0);
  EXPECT_DOUBLE_EQ(r.tasks[0].return_std, 0.0);
  EXPECT_EQ(r.tasks[1].episodes, 7);
  EXPECT_EQ(r.tasks[1].successes, 0);
  EXPECT_DOUBLE_EQ(r.tasks[1].mean_length, kMaxSteps);
  EXPECT_DOUBLE_EQ(r.mean_success, 0.5);
}

// Each action names its batched step and instance, so a recorded action can be traced back.
class StampPolicy final : public sim::BatchPolicy {
 public:
  void act(const sim::BatchEnv& env, float* actions) override {
    for (int i = 0; i < env.n_env(); ++i) actions[i] = float(calls_ * 1000 + i);
    ++calls_;
  }

 private:
  int calls_ = 0;
};

// The step observer (`qmp eval --record`) sees every step of every counted episode and nothing
// else: per instance (numbered within its task in instance order) the steps 0, 1, ... in order,
// on the observation acted on (the coin-flip
// env's obs is step / kMaxSteps) with that step's action, ending at the step that ended the
// episode, and its rewards and successes add up to the evaluator's own counts. It leaves the
// result as it was.
TEST(Evaluate, StepObserverSeesEachCountedStepOnce) {
  const std::vector<double> p = {0.5, 1.0, 0.0};
  struct Seen {
    int steps = 0;
    double ret = 0;
    bool success = false, ended = false;
  };
  CoinFlipEnv env(p, 6, 11);
  std::vector<Seen> seen(env.n_env());
  int out_of_order = 0, after_end = 0, wrong_obs = 0, wrong_action = 0, wrong_episode = 0;
  std::vector<int> episodes_of_task(p.size(), 0), episode_of(env.n_env(), -1);  // numbered in instance order
  for (int i = 0; i < env.n_env(); ++i) episode_of[i] = episodes_of_task[env.task_ids()[i]]++;
  StampPolicy stamp;
  const EvalResult r = evaluate(env, stamp, [&](const EvalStep& s) {
    Seen& e = seen.at(s.instance);
    out_of_order += s.step != e.steps || s.task != env.task_ids()[s.instance];
    after_end += e.ended;
    wrong_obs += s.obs.size() != 1 || s.obs[0] != float(s.step) / kMaxSteps;
    wrong_action += s.action.size() != 1 || s.action[0] != float(s.step * 1000 + s.instance);
    wrong_episode += s.episode != episode_of[s.instance];
    ++e.steps;
    e.ret += s.reward;
    e.success |= s.success;
    e.ended = s.terminated || s.truncated || s.blowup;
  });
  EXPECT_EQ(out_of_order, 0);
  EXPECT_EQ(after_end, 0) << "a step after the counted episode's end was observed";
  EXPECT_EQ(wrong_obs, 0);
  EXPECT_EQ(wrong_action, 0);
  EXPECT_EQ(wrong_episode, 0);
  std::vector<double> steps(p.size()), ret(p.size());
  std::vector<int> successes(p.size());
  for (int i = 0; i < env.n_env(); ++i) {
    const int t = env.task_ids()[i];
    EXPECT_TRUE(seen[i].ended) << "instance " << i;
    steps[t] += seen[i].steps;
    ret[t] += seen[i].ret;
    successes[t] += seen[i].success;
  }
  for (size_t t = 0; t < p.size(); ++t) {
    EXPECT_DOUBLE_EQ(steps[t], r.tasks[t].mean_length * r.tasks[t].episodes) << "task " << t;
    EXPECT_NEAR(ret[t], r.tasks[t].mean_return * r.tasks[t].episodes, 1e-9) << "task " << t;
    EXPECT_EQ(successes[t], r.tasks[t].successes) << "task " << t;
  }
  EXPECT_GT(r.tasks[0].successes, 0);  // task 0 has both kinds of episode
  EXPECT_LT(r.tasks[0].successes, 6);
  CoinFlipEnv same(p, 6, 11);
  StampPolicy stamp_again;
  const EvalResult unobserved = evaluate(same, stamp_again);
  for (size_t t = 0; t < p.size(); ++t) {
    EXPECT_EQ(unobserved.tasks[t].successes, r.tasks[t].successes);
    EXPECT_EQ(unobserved.tasks[t].mean_length, r.tasks[t].mean_length);
  }
}

TEST(Evaluate, SuccessAtAnyStepCounts) {
  ZeroPolicy policy;
  CoinFlipEnv env({1.0}, 5, 4, Mode::kFlash);
  const EvalResult r = evaluate(env, policy);
  EXPECT_EQ(r.tasks[0].episodes, 5);
  EXPECT_DOUBLE_EQ(r.tasks[0].success_rate, 1.0);          // success at step 100, not at the last step
  EXPECT_DOUBLE_EQ(r.tasks[0].mean_length, kMaxSteps);     // the episode ran to the limit
}

TEST(Evaluate, BlowUpIsACountedFailure) {
  ZeroPolicy policy;
  CoinFlipEnv env({1.0}, 6, 5, Mode::kBlowUp);
  const EvalResult r = evaluate(env, policy);
  EXPECT_EQ(r.tasks[0].episodes, 6);
  EXPECT_EQ(r.tasks[0].successes, 0);
  EXPECT_EQ(r.tasks[0].blowups, 6);
  EXPECT_EQ(r.blowups, 6);
  EXPECT_DOUBLE_EQ(r.tasks[0].mean_length, kSuccessStep);
}

// Three stages, each reached with probability q given the one before (at steps 50, 100, 150), so
// an episode completes k or more stages with probability q^k: the subgoal rate (some stage's
// goal reached) is q, the mean stages q + q^2 + q^3, and success (all three, which ends the
// episode) q^3. Stages reached report subgoal on their step only; stages() holds the count.
class StagedCoinEnv final : public sim::BatchEnv {
 public:
  static constexpr int kStageSteps = 50;
  StagedCoinEnv(std::vector<double> q, int per_task, uint64_t seed)
      : BatchEnv({"staged-coin", 1, 1, static_cast<int>(q.size()), kMaxSteps, 3},
                 sim::round_robin_tasks(per_task * static_cast<int>(q.size()), static_cast<int>(q.size())), seed),
        q_(std::move(q)),
        will_reach_(n_env(), 0),
        step_(n_env(), 0) {}

 protected:
  void physics_step(const float*) override {
    for (int i = 0; i < n_env(); ++i) {
      ++step_[i];
      const int reached = std::min(will_reach_[i], step_[i] / kStageSteps);
      subgoal_[i] = step_[i] % kStageSteps == 0 && step_[i] / kStageSteps <= will_reach_[i];
      stages_[i] = static_cast<uint8_t>(reached);
      success_[i] = terminated_[i] = reached == 3;
      reward_[i] = subgoal_[i];
      obs_col(i)[0] = float(step_[i]) / kMaxSteps;
    }
  }
  void reset_instances(std::span<const uint8_t> mask) override {
    for (int i = 0; i < n_env(); ++i) {
      if (!mask[i]) continue;
      int k = 0;
      while (k < 3 && rng(i).uniform() < q_[task_[i]]) ++k;
      will_reach_[i] = k;
      step_[i] = 0;
      obs_col(i)[0] = 0.0f;
    }
  }

 private:
  std::vector<double> q_;
  std::vector<int> will_reach_, step_;
};

TEST(Evaluate, StagedEpisodesMatchKnownSubgoalStageAndSuccessProbabilities) {
  const std::vector<double> q = {0.5, 0.9, 0.2};
  constexpr int kEvals = 300;
  ZeroPolicy policy;
  std::vector<long> episodes(q.size(), 0), subgoals(q.size(), 0), successes(q.size(), 0);
  std::vector<double> stage_sum(q.size(), 0.0);
  for (int k = 0; k < kEvals; ++k) {
    StagedCoinEnv env(q, kPerTask, 2000 + uint64_t(k));
    const EvalResult r = evaluate(env, policy);
    EXPECT_EQ(r.n_stages, 3);
    for (size_t t = 0; t < q.size(); ++t) {
      const TaskEval& e = r.tasks[t];
      episodes[t] += e.episodes;
      subgoals[t] += e.subgoal_successes;
      successes[t] += e.successes;
      stage_sum[t] += e.mean_stages * e.episodes;
      EXPECT_DOUBLE_EQ(e.subgoal_rate, double(e.subgoal_successes) / e.episodes);
    }
  }
  for (size_t t = 0; t < q.size(); ++t) {
    const double p1 = q[t], p3 = q[t] * q[t] * q[t];
    const double mean = q[t] + q[t] * q[t] + p3;
    // E[K^2] = sum over k of (2k - 1) P(K >= k).
    const double var = (q[t] + 3 * q[t] * q[t] + 5 * p3) - mean * mean;
    const long n = episodes[t];
    double lo, hi;
    EXPECT_TRUE(binomial_interval_holds(subgoals[t], n, p1, &lo, &hi))
        << "task " << t << ": subgoal rate " << double(subgoals[t]) / n << ", expected " << p1;
    EXPECT_TRUE(binomial_interval_holds(successes[t], n, p3, &lo, &hi))
        << "task " << t << ": success " << double(successes[t]) / n << ", expected " << p3;
    const double half = 3.29 * std::sqrt(var / n);
    EXPECT_NEAR(stage_sum[t] / n, mean, half) << "task " << t;
    std::printf("staged task %zu: q = %.1f, subgoal %.4f (%.4f), stages %.4f (%.4f), success %.4f (%.4f), %ld episodes\n",
                t, q[t], double(subgoals[t]) / n, p1, stage_sum[t] / n, mean, double(successes[t]) / n, p3, n);
  }
}

// One-stage families report success as their subgoal and stage: the three counts agree.
TEST(Evaluate, OneStageFamiliesRepeatSuccessInSubgoalAndStages) {
  ZeroPolicy policy;
  for (const Mode mode : {Mode::kTerminate, Mode::kFlash, Mode::kBlowUp}) {
    CoinFlipEnv env({0.5, 1.0}, 40, 6, mode);
    const EvalResult r = evaluate(env, policy);
    EXPECT_EQ(r.n_stages, 1);
    for (const TaskEval& e : r.tasks) {
      EXPECT_EQ(e.subgoal_successes, e.successes);
      EXPECT_DOUBLE_EQ(e.mean_stages, e.success_rate);
    }
    EXPECT_DOUBLE_EQ(r.mean_subgoal, r.mean_success);
    if (mode != Mode::kBlowUp) {
      EXPECT_GT(r.tasks[1].successes, 0);
    }
  }
}

}  // namespace
}  // namespace qmp::rl
