// SAC solves the built-in point task within a fixed budget; a random policy does not.
//
// Budget: 4 tasks (separate networks, 2 x 64 tanh, batch 128, lr 1e-3), 16 env instances
// (4 per task), 300 random warm-up steps then 2500 steps with one gradient step per env step:
// 11200 transitions and 2500 updates per task, on one thread (ctest runs two suites at once;
// thread-count invariance is tested in sac_test.cpp).
// Thresholds, over 10 deterministic episodes per task (one per eval instance): SAC mean success >= 0.9; the uniform
// random policy <= 0.2.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <vector>

#include "rl/eval.hpp"
#include "rl/sac.hpp"
#include "sim/point/point.hpp"
#include "sim/registry.hpp"

namespace qmp::rl {
namespace {

// One budget for every build: about 2.5 s in Release on one thread, well under 2 minutes under
// ASan + UBSan. With the one-episode-per-instance evaluator, seeds 1-4 and 7 all reach 1.00 at
// 2500 steps (at 1500, seed 7 reaches 0.88: its task 3 succeeds from half the starts, which the
// old order-of-ending evaluator hid); 0.9 leaves room for a kernel change that alters rounding.
constexpr int kTrainSteps = 2500;

TEST(SacLearns, SolvesPointReachingWhereRandomDoesNot) {
  const auto t0 = std::chrono::steady_clock::now();
  sim::PointModel model;  // 4 tasks, goals at radius 0.8, reach radius 0.1, 50 steps
  const int n_env = 16;
  sim::PointEnv env(model, sim::round_robin_tasks(n_env, model.n_task), 1);
  sim::PointEnv eval_env(model, sim::round_robin_tasks(10 * model.n_task, model.n_task), 2);  // 10 episodes per task

  SacConfig c;
  c.obs_dim = 2;
  c.act_dim = 2;
  c.n_task = model.n_task;
  c.hidden = {64, 64};
  c.batch_size = 128;
  c.lr_actor = c.lr_critic = c.lr_alpha = 1e-3f;
  c.seed = 7;
  c.threads = 1;
  Sac sac(c);

  auto random = sim::make_random_policy(3);
  const EvalResult floor = evaluate(eval_env, *random);

  std::vector<ReplayBuffer> replay;
  for (int t = 0; t < c.n_task; ++t) replay.emplace_back(2, 2, 100000);
  env.reset_all();
  OwnPolicyCollector collector(env, sac, 5);
  for (int k = 0; k < 300; ++k) collector.step(replay, true);
  for (int k = 0; k < kTrainSteps; ++k) {
    collector.step(replay, false);
    sac.update(replay);
  }
  const EvalResult res = evaluate(eval_env, sac);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (int t = 0; t < c.n_task; ++t)
    std::printf("task %d: SAC success %.2f return %.2f length %.1f | random success %.2f return %.2f\n", t,
                res.tasks[t].success_rate, res.tasks[t].mean_return, res.tasks[t].mean_length,
                floor.tasks[t].success_rate, floor.tasks[t].mean_return);
  std::printf("mean success: SAC %.2f, random %.2f (%.1f s)\n", res.mean_success, floor.mean_success, secs);
  EXPECT_GE(res.mean_success, 0.9);
  EXPECT_LE(floor.mean_success, 0.2);
  for (const TaskEval& e : res.tasks) EXPECT_EQ(e.episodes, 10);
}

TEST(SacEval, ExpertSolvesAndEpisodeStatsAreConsistent) {
  sim::PointModel model;
  sim::PointEnv env(model, sim::round_robin_tasks(10 * model.n_task, model.n_task), 2);
  auto expert = sim::find_env_family("point").make_expert(env);
  const EvalResult r = evaluate(env, *expert);
  EXPECT_DOUBLE_EQ(r.mean_success, 1.0);
  for (const TaskEval& e : r.tasks) {
    EXPECT_EQ(e.episodes, 10);
    EXPECT_GT(e.mean_length, 5);   // 0.7 from the start box at 0.1 per axis per step
    EXPECT_LT(e.mean_length, 12);
  }
}

}  // namespace
}  // namespace qmp::rl
