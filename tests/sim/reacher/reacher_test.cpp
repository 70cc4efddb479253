// Multistage Reacher: the subgoals are inside the arm's workspace and holdable against gravity,
// the scripted expert completes all stages of all 5 tasks, and the env's layout, rewards and
// determinism.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <random>

#include "kernels/articulated/reference.hpp"
#include "sim/articulated/test_models.hpp"
#include "sim/reacher/reacher.hpp"
#include "sim/registry.hpp"

namespace qmp::sim::reacher {
namespace {

// Damped-least-squares IK to a point, from a start configuration; returns the final error.
double solve_ik(const kernels::ArticulatedModel& m, kernels::RefData& d, int site, const kernels::spatial::Vec3& goal,
                std::vector<double>& q) {
  Eigen::Matrix<double, 6, Eigen::Dynamic> J;
  for (int it = 0; it < 500; ++it) {
    kernels::site_jacobian(m, d, q, site, J);
    const kernels::spatial::Vec3 err = goal - kernels::site_position(m, d, site);
    if (err.norm() < 1e-6) break;
    const Eigen::Matrix<double, 3, Eigen::Dynamic> Jp = J.bottomRows<3>();
    const Eigen::VectorXd dq = Jp.transpose() * (Jp * Jp.transpose() + 1e-4 * Eigen::Matrix3d::Identity()).ldlt().solve(err);
    for (int j = 0; j < m.nq(); ++j) q[j] = std::clamp(q[j] + 0.5 * dq[j], m.range_lo[j], m.range_hi[j]);
  }
  kernels::forward_kinematics(m, d, q);
  return (goal - kernels::site_position(m, d, site)).norm();
}

// Both arms (sim/data/models): arm6.xml and arm6-compact.xml.
class ReacherArm : public ::testing::TestWithParam<const char*> {
 protected:
  bool standard() const { return std::string(GetParam()) == "standard"; }
  ReacherConfig config() const {
    ReacherConfig cfg;
    cfg.model_path = standard() ? test::arm6_path() : test::arm6_compact_path();
    return cfg;
  }
};

TEST_P(ReacherArm, SubgoalsReachableAndHoldableAgainstGravity) {
  const ReacherEnv env(config(), {0}, 1);
  const kernels::ArticulatedModel& m = env.engine().model();
  kernels::RefData d(m);
  for (int s = 0; s < 4; ++s) {
    const auto& g = env.config().subgoals[s];
    // The standard arm starts straight up: a bent guess; the compact arm starts bent.
    std::vector<double> q(m.nq(), 0.0);
    if (standard()) {
      q[1] = 0.3;
      q[2] = 0.6;
    }
    const double err = solve_ik(m, d, env.hand_site(), {g[0], g[1], g[2]}, q);
    EXPECT_LT(err, 1e-4) << "subgoal " << s << " is outside the workspace";
    // Holding torque g(q) = rnea(q, 0, 0) must be within the motors' reach (ctrl 1 x gear), with margin.
    std::vector<double> zero(m.nv(), 0.0), tau(m.nv());
    kernels::rnea(m, d, q, zero, zero, tau);
    double worst = 0;
    for (int k = 0; k < m.nu; ++k) worst = std::max(worst, std::abs(tau[m.actuator_link[k]]) / m.gear[k]);
    std::printf("subgoal %d: IK error %.2g m, holding torque at most %.0f%% of the motor's\n", s, err, 100 * worst);
    EXPECT_LE(worst, 0.7) << "subgoal " << s;
  }
}

TEST(Reacher, LayoutAndFamily) {
  const EnvFamily& f = find_env_family("reacher");
  auto env = f.make(10, 3, {});
  EXPECT_EQ(env->obs_dim(), 15);
  EXPECT_EQ(env->act_dim(), 6);
  EXPECT_EQ(env->n_task(), 5);
  EXPECT_EQ(env->spec().max_episode_steps, 200);
  env->reset_all();
  for (int i = 0; i < env->n_env(); ++i) {
    const float* o = env->obs() + i * 15;
    for (int j = 0; j < 6; ++j) EXPECT_LE(std::abs(o[j]), 0.01f);
    for (int j = 6; j < 12; ++j) EXPECT_LE(std::abs(o[j]), 0.001f);
    EXPECT_EQ(o[12], 1.0f);
    EXPECT_EQ(o[13] + o[14], 0.0f);
  }
  auto with_hand = f.make(2, 3, {{"obs_hand", "1"}});
  EXPECT_EQ(with_hand->obs_dim(), 18);
  EXPECT_THROW(f.make(2, 3, {{"bogus", "1"}}), std::invalid_argument);
}

TEST(Reacher, RewardTermsAtRest) {
  // Zero actions at the start: reward = -d - 0.4 * 3 (time-penalised), 0 for the sparse task,
  // minus tiny velocity/acceleration costs.
  ReacherEnv env(ReacherConfig{}, {0, 3, 4}, 5);
  env.reset_all();
  std::vector<float> a(6 * 3, 0.0f);
  env.step(a.data());
  const auto h = env.hand(0), g = env.target(0);
  const float d = std::hypot(h[0] - g[0], h[1] - g[1], h[2] - g[2]);
  EXPECT_NEAR(env.reward()[0], -d - 1.2f, 0.02f);
  EXPECT_NEAR(env.reward()[1], 0.0f, 0.02f);
  EXPECT_NEAR(env.reward()[2], -1.2f, 0.06f);  // stay: the hand is still near its start
}

TEST(Reacher, ReleasedRewardsAtRest) {
  // The authors' code: T1 has no time term but a -2 shift, T3 only the time term, T4 only the
  // distance term (its target is where the hand starts, so about 0).
  ReacherConfig cfg;
  cfg.rewards = released_rewards();
  ReacherEnv env(cfg, {0, 1, 3, 4}, 5);
  env.reset_all();
  std::vector<float> a(6 * 4, 0.0f);
  env.step(a.data());
  const auto dist = [&](int i) {
    const auto h = env.hand(i), g = env.target(i);
    return std::hypot(h[0] - g[0], h[1] - g[1], h[2] - g[2]);
  };
  EXPECT_NEAR(env.reward()[0], -dist(0) - 1.2f, 0.02f);
  EXPECT_NEAR(env.reward()[1], -dist(1) - 2.0f, 0.02f);
  EXPECT_NEAR(env.reward()[2], -1.2f, 0.02f);
  EXPECT_NEAR(env.reward()[3], 0.0f, 0.06f);
}

// env.success=subgoal (the authors' rule): a step succeeds when it reaches its current target, so
// the first subgoal already counts; T4 (the expert, which holds its start) on its first step.
// The default rule: only the step that completes the third stage.
TEST(Reacher, SuccessRulePerOption) {
  const EnvFamily& f = find_env_family("reacher");
  for (const char* rule : {"episode", "subgoal"}) {
    auto env = f.make(5, 7, {{"success", rule}});
    auto expert = f.make_expert(*env);
    env->reset_all();
    const auto& r = dynamic_cast<const ReacherEnv&>(*env);
    std::vector<float> actions(6 * 5);
    std::vector<int> first_success(5, -1), first_advance(5, -1), done_at(5, -1);
    for (int step = 0; step < 200; ++step) {
      std::vector<int> stage_before(5);
      for (int i = 0; i < 5; ++i) stage_before[i] = r.stage(i);
      expert->act(*env, actions.data());
      env->step(actions.data());
      for (int i = 0; i < 5; ++i) {
        if (done_at[i] >= 0) continue;
        if (env->success()[i] && first_success[i] < 0) first_success[i] = step;
        const bool advanced = env->terminated()[i] || r.stage(i) > stage_before[i];
        if (advanced && first_advance[i] < 0) first_advance[i] = step;
        if (env->terminated()[i] || env->truncated()[i]) done_at[i] = step;
      }
    }
    for (int i = 0; i < 5; ++i) {
      ASSERT_GE(done_at[i], 0) << rule << " task " << i;
      if (std::string(rule) == "episode") {
        EXPECT_EQ(first_success[i], done_at[i]) << "task " << i;
      } else if (i == 4) {
        EXPECT_EQ(first_success[i], 0);
      } else {
        EXPECT_EQ(first_success[i], first_advance[i]) << "task " << i;
        EXPECT_LT(first_success[i], done_at[i]) << "task " << i;
      }
    }
  }
  EXPECT_THROW(f.make(2, 3, {{"success", "sometimes"}}), std::invalid_argument);
}

// The expert drives every task through its stages; the rewards on the steps that advance a stage
// against the steps that do not, per preset, show the subgoal bonus and the time term's rise.
TEST(Reacher, SubgoalBonusAndTimeTermPerPreset) {
  for (const bool released : {false, true}) {
    ReacherConfig cfg;
    if (released) cfg.rewards = released_rewards();
    ReacherEnv env(cfg, {1, 3}, 7);
    auto expert = make_reacher_expert(env);
    env.reset_all();
    std::vector<float> actions(6 * 2);
    std::vector<int> stages_reached(2, 0);
    for (int step = 0; step < 200 && (stages_reached[0] < 3 || stages_reached[1] < 3); ++step) {
      const int stage1 = env.stage(1), stage0 = env.stage(0);
      expert->act(env, actions.data());
      env.step(actions.data());
      expert->observe_step(env);
      // The env resets an instance in the step that ends its episode: its stage is then 3.
      const auto stage_after = [&](int i) { return env.terminated()[i] ? 3 : env.stage(i); };
      // T3 (instance 1): no distance term; only its subgoal bonus (paper) or time term (released).
      if (stages_reached[1] < 3) {
        const float time_term = released ? -0.4f * static_cast<float>(3 - stage_after(1)) : 0.0f;
        const float bonus = (!released && stage_after(1) > stage1) ? 1.0f : 0.0f;
        EXPECT_NEAR(env.reward()[1], time_term + bonus, 0.1f) << "released " << released << " step " << step;
      }
      // T1 (instance 0) on a step that advances the stage: 200 more than its other steps in the released code.
      if (stages_reached[0] < 3 && stage_after(0) > stage0) {
        if (released) EXPECT_GT(env.reward()[0], 190.0f) << "step " << step;
        else EXPECT_LT(env.reward()[0], 0.0f) << "step " << step;
      }
      for (int i = 0; i < 2; ++i) stages_reached[i] = std::max(stages_reached[i], stage_after(i));
    }
    EXPECT_EQ(stages_reached[0], 3);
    EXPECT_EQ(stages_reached[1], 3);
  }
}

TEST_P(ReacherArm, ExpertCompletesAllStagesOfAllTasks) {
  constexpr int kPerTask = 8;
  ReacherEnv env(config(), round_robin_tasks(5 * kPerTask, 5), 11);
  auto expert = make_reacher_expert(env);
  env.reset_all();
  const int n = env.n_env();
  std::vector<float> actions(6 * n);
  std::vector<int> done_at(n, -1), stages(n, 0);
  for (int step = 0; step < 200; ++step) {
    expert->act(env, actions.data());
    env.step(actions.data());
    expert->observe_step(env);
    for (int i = 0; i < n; ++i) {
      ASSERT_FALSE(env.invalid()[i]);
      if (done_at[i] >= 0) continue;
      if (env.terminated()[i] || env.truncated()[i]) {
        done_at[i] = step + 1;
        stages[i] = env.stages()[i];  // the ended episode's, after its reset
        EXPECT_TRUE(env.success()[i]) << "instance " << i << " task " << env.task_ids()[i];
      }
    }
  }
  for (int i = 0; i < n; ++i) {
    std::printf("task %d instance %d: %d stages in %d steps\n", env.task_ids()[i], i, stages[i], done_at[i]);
    EXPECT_EQ(stages[i], 3) << "instance " << i << " task " << env.task_ids()[i];
  }
}

INSTANTIATE_TEST_SUITE_P(Arms, ReacherArm, ::testing::Values("standard", "compact"),
                         [](const auto& info) { return std::string(info.param); });

// env.arm=compact: the hand starts where the authors' Jaco's does, 0.17-0.45 m from the subgoals
// (the standard arm: straight up, 0.7-1.1 m).
TEST(Reacher, CompactArmStartsNearTheSubgoals) {
  const EnvFamily& f = find_env_family("reacher");
  for (const char* arm : {"standard", "compact"}) {
    auto env = f.make(5, 3, {{"arm", arm}});
    env->reset_all();
    const auto& r = dynamic_cast<const ReacherEnv&>(*env);
    const auto h = r.hand(0);
    double nearest = 1e9, farthest = 0;
    for (const auto& g : r.config().subgoals) {
      const double d = std::hypot(h[0] - g[0], h[1] - g[1], h[2] - g[2]);
      nearest = std::min(nearest, d);
      farthest = std::max(farthest, d);
    }
    std::printf("%s arm: hand starts at (%.3f, %.3f, %.3f), %.2f-%.2f m from the subgoals\n", arm, h[0], h[1], h[2],
                nearest, farthest);
    if (std::string(arm) == "compact") {
      EXPECT_NEAR(h[0], 0.41, 0.02);
      EXPECT_NEAR(h[1], 0.12, 0.02);
      EXPECT_NEAR(h[2], 0.24, 0.02);
      EXPECT_LT(farthest, 0.5);
    } else {
      EXPECT_GT(nearest, 0.7);
    }
  }
  EXPECT_THROW(f.make(2, 3, {{"arm", "bogus"}}), std::invalid_argument);
  EXPECT_THROW(f.make(2, 3, {{"arm", "compact"}, {"model", test::arm6_path()}}), std::invalid_argument);
}

TEST(Reacher, BlowUpIsFlaggedCountedAndReset) {
  // The arm under absurd gravity and without limits: still finite after one env step, but its
  // kinetic energy is out of bounds, so every instance is flagged invalid, counted and reset.
  std::ifstream in(test::arm6_path());
  std::stringstream ss;
  ss << in.rdbuf();
  std::string xml = ss.str();
  const std::string from = "gravity=\"0 0 -9.81\"";
  ASSERT_NE(xml.find(from), std::string::npos);
  xml.replace(xml.find(from), from.size(), "gravity=\"3e6 0 -9.81\"");
  const std::string lim = "limited=\"true\"";  // without limits: joint stops would absorb it
  ASSERT_NE(xml.find(lim), std::string::npos);
  xml.replace(xml.find(lim), lim.size(), "limited=\"false\"");
  const std::string path = (std::filesystem::temp_directory_path() / ("qmp_reacher_blowup_" + std::to_string(::getpid()) + ".xml")).string();
  std::ofstream(path) << xml;
  ReacherConfig cfg;
  cfg.model_path = path;
  ReacherEnv env(cfg, {0, 1, 2}, 3);
  env.reset_all();
  std::vector<float> a(18, 0.0f);
  env.step(a.data());
  EXPECT_EQ(env.blowup_count(), 3);
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(env.invalid()[i]);
    EXPECT_EQ(env.elapsed()[i], 0);  // reset
    EXPECT_LE(std::abs(env.obs()[15 * i]), 0.01f);
  }
}

TEST(Reacher, SameTrajectoriesForAnyThreadCount) {
  auto run = [](int threads) {
    ReacherEnv env(ReacherConfig{}, round_robin_tasks(70, 5), 21);
    env.set_threads(threads);
    env.reset_all();
    auto policy = make_random_policy(4);
    std::vector<float> a(6 * 70), trace;
    for (int s = 0; s < 60; ++s) {
      policy->act(env, a.data());
      env.step(a.data());
      trace.insert(trace.end(), env.obs(), env.obs() + 15 * 70);
      trace.insert(trace.end(), env.reward().begin(), env.reward().end());
    }
    return trace;
  };
  EXPECT_EQ(run(1), run(2));
}

}  // namespace
}  // namespace qmp::sim::reacher
