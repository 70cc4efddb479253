// The manipulation env on our engine with contacts: every task is solved by its scripted expert
// (at least 0.9 success over 100 episodes, success at any step), a random policy stays near 0,
// the door stays in its range and the drawer on its rail under random actions, resting contact
// penetrates at most 2 mm, a blow-up is flagged, counted and reset on its own instance, and the
// trajectories are the same for 1 and 2 threads.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <unistd.h>
#include <sstream>
#include <fstream>
#include <filesystem>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "kernels/rng.hpp"
#include "sim/manipulation/manipulation_env.hpp"

namespace qmp::sim::manipulation {
namespace {

// Runs one episode per instance (from the reset to its first end) and returns the success rate
// per task (an episode succeeds if any step does).
std::vector<double> episode_success(ManipulationEnv& env, BatchPolicy& policy) {
  env.reset_all();
  const int n = env.n_env();
  std::vector<float> a(size_t(kActDim) * n);
  std::vector<uint8_t> ok(n, 0), done(n, 0);
  for (int step = 0; step < env.spec().max_episode_steps; ++step) {
    policy.act(env, a.data());
    env.step(a.data());
    policy.observe_step(env);
    for (int i = 0; i < n; ++i) {
      if (done[i]) continue;
      EXPECT_FALSE(env.invalid()[i]) << "instance " << i << " step " << step;
      ok[i] |= env.success()[i];
      done[i] = env.truncated()[i] | env.terminated()[i] | env.invalid()[i];
    }
  }
  std::vector<double> rate(kTasks, 0.0), count(kTasks, 0.0);
  for (int i = 0; i < n; ++i) {
    rate[env.task_ids()[i]] += ok[i];
    count[env.task_ids()[i]] += 1;
  }
  for (int t = 0; t < kTasks; ++t) rate[t] /= count[t];
  return rate;
}

TEST(Manipulation, ExpertSolvesEveryTask) {
  // 100 episodes per task: instances cycle through their task's 50 configurations from their
  // rank, so 100 instances per task cover every configuration twice.
  ManipulationEnv env(ManipulationConfig{}, round_robin_tasks(4 * 100, kTasks), 1);
  env.set_threads(2);
  auto expert = make_manipulation_expert(env);
  const std::vector<double> rate = episode_success(env, *expert);
  for (int t = 0; t < kTasks; ++t) {
    std::printf("expert, %s: success %.2f over 100 episodes\n", env.task_names()[t].c_str(), rate[t]);
    EXPECT_GE(rate[t], 0.9) << env.task_names()[t];
  }
  EXPECT_EQ(env.blowup_count(), 0);
}

TEST(Manipulation, DoorOpenExpertSucceedsInMetaWorldsOwnLayout) {
  // The same scene and policy with Meta-World's own door range (x in [0, 0.1] instead of the
  // authors' [-0.1, 0]): the hand starts more than 12 cm from the handle, Meta-World's chain
  // rises by itself, and our added rule (tasks.cpp) must not get in its way.
  std::ifstream in(std::string(QMP_SOURCE_DIR) + "/sim/data/manipulation/tasks.toml");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  const std::string lo = "object_low = [-0.1, 0.85, 0.15]", hi = "object_high = [0.0, 0.95, 0.15]";
  ASSERT_NE(text.find(lo), std::string::npos);  // door-open's are the first of each
  text.replace(text.find(lo), lo.size(), "object_low = [0.0, 0.85, 0.15]");
  ASSERT_NE(text.find(hi), std::string::npos);
  text.replace(text.find(hi), hi.size(), "object_high = [0.1, 0.95, 0.15]");
  const std::string path =
      (std::filesystem::temp_directory_path() / ("qmp_tasks_mw_" + std::to_string(::getpid()) + ".toml")).string();
  std::ofstream(path) << text;
  ManipulationConfig cfg;
  cfg.tasks_path = path;
  ManipulationEnv env(cfg, round_robin_tasks(4 * 100, kTasks), 1);
  env.set_threads(2);
  auto expert = make_manipulation_expert(env);
  const std::vector<double> rate = episode_success(env, *expert);
  std::filesystem::remove(path);
  std::printf("expert, door-open in Meta-World's layout: success %.2f over 100 episodes\n", rate[0]);
  EXPECT_GE(rate[0], 0.9);
}

TEST(Manipulation, RandomPolicyStaysNearZero) {
  ManipulationEnv env(ManipulationConfig{}, round_robin_tasks(4 * 50, kTasks), 2);
  env.set_threads(2);
  auto random = make_random_policy(7);
  const std::vector<double> rate = episode_success(env, *random);
  for (int t = 0; t < kTasks; ++t) {
    std::printf("random, %s: success %.2f over 50 episodes\n", env.task_names()[t].c_str(), rate[t]);
    EXPECT_LE(rate[t], 0.2) << env.task_names()[t];
  }
}

// The env keeps the door's derived values per instance while its angle stays (DoorMemo): its
// observations must be the ones computed afresh from the scene state, bit for bit, on steps where
// the door moved and where it rested, across a reset (new door placements).
TEST(Manipulation, ObservationThroughTheDoorMemoIsTheFreshOne) {
  ManipulationEnv env(ManipulationConfig{}, round_robin_tasks(64, kTasks), 4);
  env.set_threads(2);
  env.reset_all();
  // The expert in half the instances (it opens and closes doors: the angle moves); the others
  // hold still, so their doors keep their angle into the next episode's new placement.
  auto expert = make_manipulation_expert(env);
  const int door = env.engine().model().joint_id("door_hinge");
  const auto& d = env.data();
  std::vector<float> a(size_t(kActDim) * env.n_env()), angle(env.n_env());
  int moved = 0, rested = 0;
  for (int step = 0; step < 520; ++step) {
    for (int i = 0; i < env.n_env(); ++i) angle[i] = d.qpos_[size_t(door) * d.n_pad + i];
    expert->act(env, a.data());
    for (int i = 0; i < env.n_env(); ++i)
      if (i % 8 >= 4) std::fill_n(a.data() + size_t(i) * kActDim, kActDim, 0.0f);
    env.step(a.data());
    for (int i = 0; i < env.n_env(); ++i) {
      const float now = d.qpos_[size_t(door) * d.n_pad + i];
      (now == angle[i] ? rested : moved) += 1;
      float fresh[kObsDim];
      observation(env.task_data(), static_cast<Task>(env.task_ids()[i]), env.episode_config(i), env.scene_state(i), fresh);
      ASSERT_EQ(std::memcmp(fresh, env.obs() + size_t(i) * kObsDim, sizeof fresh), 0) << "instance " << i << " step " << step;
    }
  }
  std::printf("door moved in %d instance-steps, rested in %d\n", moved, rested);
  EXPECT_GT(moved, 1000);
  EXPECT_GT(rested, 1000);
}

TEST(Manipulation, JointsStayInRangeAndStateStaysFiniteUnderRandomActions) {
  // 1e6 env steps of random actions (4096 instances x 245 steps, crossing episode ends).
  ManipulationEnv env(ManipulationConfig{}, round_robin_tasks(4096, kTasks), 3);
  env.set_threads(2);
  env.reset_all();
  auto random = make_random_policy(9);
  const kernels::ArticulatedModel& m = env.engine().model();
  const int door = m.joint_id("door_hinge"), drawer = m.joint_id("drawer_slide");
  std::vector<float> a(size_t(kActDim) * env.n_env());
  const auto& d = env.data();
  // The door's and the drawer's limits are soft (MuJoCo's): past their stops by what the hand's
  // servos push (measured under random actions: 0.027 rad, 4.8 mm; the experts hold the drawer
  // 17 mm past its open stop and 34 mm past its closed one, as MuJoCo does).
  constexpr float kDoorPast = 0.1f, kDrawerPast = 0.04f;  // rad, m
  float door_past = 0, drawer_past = 0;
  for (int step = 0; step < 245; ++step) {
    random->act(env, a.data());
    env.step(a.data());
    for (int i = 0; i < env.n_env(); ++i) {
      const float th = d.qpos_[size_t(door) * d.n_pad + i], q = d.qpos_[size_t(drawer) * d.n_pad + i];
      door_past = std::max({door_past, -2.0f - th, th});
      drawer_past = std::max({drawer_past, -0.16f - q, q});
      ASSERT_TRUE(th >= -2.0f - kDoorPast && th <= kDoorPast) << "door angle " << th;
      ASSERT_TRUE(q >= -0.16f - kDrawerPast && q <= kDrawerPast) << "drawer " << q;
      for (int k = 0; k < kObsDim; ++k) ASSERT_TRUE(std::isfinite(env.obs()[size_t(i) * kObsDim + k]));
    }
  }
  std::printf("random actions: the door at most %.4f rad past a stop, the drawer %.4f m\n", door_past, drawer_past);
  EXPECT_EQ(env.blowup_count(), 0);
}

TEST(Manipulation, HandPressedOntoTheDrawerHandlePenetratesAtMostTwoMillimetres) {
  // The closed gripper driven down onto the drawer's handle bar, its target 9 cm below the point
  // where the claw meets the bar: the servo presses with about 200 N, and the worst penetration
  // over every pair stays under 2 mm while the contact holds the hand up.
  ManipulationEnv env(ManipulationConfig{}, {2}, 4);  // drawer-open: the drawer where its config puts it
  env.reset_all();
  const auto& d = env.data();
  const float bar_x = env.episode_config(0).drawer_pos[0], bar_y = 0.74f;
  std::vector<float> a(kActDim);
  float worst = 0, closest = 1;
  for (int step = 0; step < 200; ++step) {
    const SceneState s = env.scene_state(0);
    // Over the bar with claw_r on it (closed, claw_r sits 1 cm to -y of the hand), then down.
    const float want[3] = {bar_x, bar_y + 0.01f, step < 60 ? 0.25f : 0.05f};
    for (int k = 0; k < 3; ++k) a[k] = 10.0f * (want[k] - s.hand[k]);
    a[3] = 1.0f;
    env.step(a.data());
    if (step < 120) continue;  // settling on the bar
    for (int p = 0; p < d.npair; ++p) {
      worst = std::max(worst, -d.contact_dist(p, 0));
      closest = std::min(closest, d.contact_dist(p, 0));
    }
  }
  const SceneState s = env.scene_state(0);
  std::printf("hand pressed on the drawer handle: hand z %.4f m, worst penetration %.3g mm\n", s.hand[2], 1e3 * worst);
  EXPECT_LE(closest, 1e-3f) << "the hand must be resting on something";
  EXPECT_GT(s.hand[2], 0.12f) << "the bar must hold the hand up";
  EXPECT_LE(worst, 2e-3f);
}

TEST(Manipulation, DoorAtRestAgainstTheHandGainsNoEnergy) {
  // Door-close's expert pushes the open door until the hand touches the panel; then the target is
  // put back on the hand and held. The door, resting against the hand, must not gain energy
  // (a contact solver that adds energy shows up as a door that creeps or starts to swing).
  ManipulationEnv env(ManipulationConfig{}, {1}, 7);
  env.reset_all();
  auto expert = make_manipulation_expert(env);
  const auto& d = env.data();
  const kernels::ArticulatedModel& m = env.engine().model();
  const int door = m.joint_id("door_hinge");
  const int panel = m.geom_id("door_panel");
  auto touching = [&] {
    for (int p = 0; p < d.npair; ++p)
      if ((m.pair_geom1[p] == panel || m.pair_geom2[p] == panel) && d.contact_dist(p, 0) < 1e-3f) return true;
    return false;
  };
  std::vector<float> a(kActDim);
  int step = 0;
  for (; step < 300 && !touching(); ++step) {
    expert->act(env, a.data());
    env.step(a.data());
  }
  ASSERT_LT(step, 300) << "the hand never reached the door";
  // Back onto the hand, then hold: let the push's momentum die out first.
  const SceneState s0 = env.scene_state(0);
  for (int k = 0; k < 3; ++k) a[k] = (s0.hand[k] - env.target(0)[k]) / env.config().action_scale;
  a[3] = 1.0f;
  env.step(a.data());
  std::fill(a.begin(), a.begin() + 3, 0.0f);
  for (int k = 0; k < 40; ++k) env.step(a.data());
  // Two windows of 100 steps (1.25 s each): the door's top speed must not grow from the first to
  // the second, and in the second it must be still.
  float top[2] = {0, 0}, th[2] = {0, 0};
  for (int w = 0; w < 2; ++w) {
    th[w] = d.qpos_[size_t(door) * d.n_pad];
    for (int k = 0; k < 100; ++k) {
      env.step(a.data());
      top[w] = std::max(top[w], std::abs(d.qvel_[size_t(door) * d.n_pad]));
    }
  }
  const float drift = std::abs(d.qpos_[size_t(door) * d.n_pad] - th[1]);
  std::printf("door at rest against the hand: top speed %.2g then %.2g rad/s, drift in the second window %.2g rad\n",
              top[0], top[1], drift);
  EXPECT_LE(top[1], top[0] + 1e-4f) << "the door gained energy";
  EXPECT_LT(top[1], 5e-3f);
  EXPECT_LT(drift, 1e-3f);
}

TEST(Manipulation, BlowUpIsFlaggedCountedAndResetOnItsOwnInstance) {
  ManipulationEnv env(ManipulationConfig{}, round_robin_tasks(8, kTasks), 5);
  env.reset_all();
  std::vector<float> a(size_t(kActDim) * 8, 0.0f);
  env.step(a.data());
  // Corrupt instance 3's state as a numerical blow-up would.
  auto& d = const_cast<articulated::BatchData&>(env.data());
  d.qvel_[3] = 1e12f;
  env.step(a.data());
  EXPECT_EQ(env.blowup_count(), 1);
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(env.invalid()[i] != 0, i == 3) << "instance " << i;
    EXPECT_EQ(env.elapsed()[i], i == 3 ? 0 : 2) << "instance " << i;
  }
  for (int k = 0; k < kObsDim; ++k) EXPECT_TRUE(std::isfinite(env.obs()[3 * kObsDim + k]));
}

TEST(Manipulation, SameStateHashForOneAndTwoThreads) {
  auto run = [](int threads) {
    ManipulationEnv env(ManipulationConfig{}, round_robin_tasks(300, kTasks), 6);
    env.set_threads(threads);
    env.reset_all();
    auto random = make_random_policy(8);
    std::vector<float> a(size_t(kActDim) * env.n_env());
    uint64_t h = 1469598103934665603ull;  // FNV-1a over obs, reward and success of every step
    auto mix = [&h](const void* p, size_t n) {
      const auto* b = static_cast<const unsigned char*>(p);
      for (size_t k = 0; k < n; ++k) h = (h ^ b[k]) * 1099511628211ull;
    };
    for (int s = 0; s < 80; ++s) {
      random->act(env, a.data());
      env.step(a.data());
      mix(env.obs(), sizeof(float) * kObsDim * env.n_env());
      mix(env.reward().data(), sizeof(float) * env.n_env());
      mix(env.success().data(), env.n_env());
    }
    return h;
  };
  EXPECT_EQ(run(1), run(2));
}

TEST(Manipulation, MissingScenePartIsNamed) {
  ManipulationConfig cfg;
  cfg.model_path = std::string(QMP_SOURCE_DIR) + "/sim/data/models/arm6.xml";
  try {
    ManipulationEnv env(cfg, {0}, 1);
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("arm6.xml has no joint 'hand_x'"), std::string::npos) << e.what();
  }
}

// env.joint_limits picks the door's and the drawer's limit model: soft (MuJoCo's, the default)
// or stop (the inelastic stop of the runs before 2026-12-25); anything else is named.
TEST(Manipulation, JointLimitsOptionPicksTheLimitModel) {
  const EnvFamily& family = find_env_family("manipulation");
  auto soft_limits = [&](const EnvOptions& options) {
    const auto env = family.make(8, 1, options);
    return dynamic_cast<const ManipulationEnv&>(*env).engine().contact.soft_limits;
  };
  EXPECT_TRUE(soft_limits({}));
  EXPECT_TRUE(soft_limits({{"joint_limits", "soft"}}));
  EXPECT_FALSE(soft_limits({{"joint_limits", "stop"}}));
  try {
    soft_limits({{"joint_limits", "hard"}});
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("joint_limits: expected soft or stop, got 'hard'"), std::string::npos) << e.what();
  }
  // Pulled open by the expert, the soft limit lets the drawer past its stop as MuJoCo's does; the
  // stop holds it on the stop.
  auto drawer_after_expert = [&](const char* limits) {
    const auto env = family.make(4, 1, {{"joint_limits", limits}});
    auto& manip = dynamic_cast<ManipulationEnv&>(*env);
    manip.reset_all();
    auto expert = family.make_expert(*env);
    std::vector<float> a(size_t(kActDim) * env->n_env());
    for (int step = 0; step < 300; ++step) {
      expert->act(*env, a.data());
      env->step(a.data());
      expert->observe_step(*env);
    }
    const int drawer = manip.engine().model().joint_id("drawer_slide");
    return manip.data().qpos_[size_t(drawer) * manip.data().n_pad + 2];  // instance 2: drawer-open
  };
  const float soft = drawer_after_expert("soft"), stop = drawer_after_expert("stop");
  std::printf("drawer-open after 300 expert steps: soft limit %.4f m, stop %.4f m\n", soft, stop);
  EXPECT_LT(soft, -0.165f);
  EXPECT_GE(stop, -0.16f);
}

}  // namespace
}  // namespace qmp::sim::manipulation
