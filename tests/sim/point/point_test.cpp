#include "sim/point/point.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "sim/registry.hpp"

namespace qmp::sim {
namespace {

TEST(PointEnv, RegisteredWithExpertAndValidatedOptions) {
  const EnvFamily& f = find_env_family("point");
  auto env = f.make(8, 1, {{"tasks", "3"}, {"max_steps", "20"}});
  EXPECT_EQ(env->n_task(), 3);
  EXPECT_EQ(env->obs_dim(), 2);
  EXPECT_EQ(env->act_dim(), 2);
  EXPECT_EQ(env->spec().max_episode_steps, 20);
  EXPECT_THROW(f.make(8, 1, {{"colour", "red"}}), std::invalid_argument);
  EXPECT_THROW(f.make(8, 1, {{"tasks", "three"}}), std::invalid_argument);
}

TEST(PointEnv, StepMovesClipsAndRewardsDistance) {
  PointModel m;
  m.n_task = 1;
  PointEnv env(m, {0, 0}, 3);
  env.reset_all();
  const float x0 = env.x(0), y0 = env.y(0);
  EXPECT_LE(std::abs(x0), m.start_half_width);
  const float a[4] = {5.0f, -0.5f, 0.0f, 0.0f};  // 5 is clipped to 1
  env.step(a);
  EXPECT_NEAR(env.x(0), x0 + 0.1f, 1e-6f);
  EXPECT_NEAR(env.y(0), y0 - 0.05f, 1e-6f);
  const float dx = env.x(0) - m.goal_x(0), dy = env.y(0) - m.goal_y(0);
  EXPECT_NEAR(env.reward()[0], -std::sqrt(dx * dx + dy * dy), 1e-6f);
  EXPECT_FALSE(env.terminated()[0]);
}

TEST(PointEnv, ExpertReachesEveryGoalAndTerminates) {
  PointModel m;
  PointEnv env(m, round_robin_tasks(8, m.n_task), 5);
  env.reset_all();
  auto expert = make_point_expert(env);
  std::vector<float> a(16);
  std::vector<int> reached(8, 0);
  for (int k = 0; k < m.max_episode_steps; ++k) {
    expert->act(env, a.data());
    env.step(a.data());
    for (int i = 0; i < 8; ++i) {
      if (env.terminated()[i]) {
        EXPECT_TRUE(env.success()[i]);
        EXPECT_FALSE(env.truncated()[i]);
        reached[i] = 1;
      }
    }
  }
  for (int r : reached) EXPECT_EQ(r, 1);
}

TEST(PointEnv, TimeOutTruncatesWithoutTerminating) {
  PointModel m;
  m.n_task = 1;
  m.max_episode_steps = 4;
  PointEnv env(m, {0}, 5);
  env.reset_all();
  const float a[2] = {-1.0f, -1.0f};  // away from the goal
  for (int k = 0; k < 4; ++k) env.step(a);
  EXPECT_TRUE(env.truncated()[0]);
  EXPECT_FALSE(env.terminated()[0]);
  EXPECT_NEAR(env.final_obs()[0], env.final_obs()[1], 0.2f);
  EXPECT_LE(std::abs(env.obs()[0]), m.start_half_width);  // auto-reset
}

TEST(PointEnv, GoalsDifferPerTask) {
  PointModel m;
  for (int k = 0; k < m.n_task; ++k)
    for (int j = k + 1; j < m.n_task; ++j)
      EXPECT_GT(std::hypot(m.goal_x(k) - m.goal_x(j), m.goal_y(k) - m.goal_y(j)), 0.5f);
}

}  // namespace
}  // namespace qmp::sim
