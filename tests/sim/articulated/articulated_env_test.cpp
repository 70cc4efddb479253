// The articulated-env base on test_models.hpp's 7-DoF arm: actions reach the controls through the
// drives (clipped, scaled) and the family's hook, a misdeclared drive is refused, an instance
// whose physics blows up is flagged from BatchData::blown (its obs stays finite), counted and
// reset alone while the others go on exactly as without it, and the state hash is the same for
// 1 and 2 threads.
#include <gtest/gtest.h>

#include <atomic>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "sim/articulated/articulated_env.hpp"
#include "sim/mjcf/mjcf.hpp"
#include "test_models.hpp"

namespace qmp::sim::articulated {
namespace {

constexpr int kActDim = 2;
constexpr float kTargetRate = 0.1f;  // motor 3 ctrl added per unit of action 1 and step

// The family, on test_models.hpp's 7-DoF arm (unlimited joints, 4 motors, a site "tip"):
// obs = qpos only (so that a blow-up can only be seen through BatchData::blown); motor 0 <- a0,
// motor 1 <- -0.5 a1, motor 3 <- a target that a1 integrates; motor 2 is left at 0.
class TestArm final : public ArticulatedEnv {
 public:
  TestArm(std::vector<int> tasks, uint64_t seed, int frame_skip = 2)
      : ArticulatedEnv(mjcf::load_mjcf_string(test::kArm7, "arm7"),
                       [](const kernels::ArticulatedModel& m) { return BatchSpec{"test-arm7", m.nq(), kActDim, 2, 50}; },
                       frame_skip, std::move(tasks), seed) {
    set_drives({{0, 0, 1.0f}, {1, 1, -0.5f}});
    target_.assign(n_env(), 0.0f);
  }
  using ArticulatedEnv::set_drives;
  float target(int i) const { return target_[i]; }  // the integrated ctrl of motor 3
  std::atomic<int> target_calls = 0;  // instance-calls of drive_targets

 protected:
  void drive_targets(const float* actions, int first, int end) override {
    target_calls += end - first;
    for (int i = first; i < end; ++i) {
      target_[i] += kTargetRate * std::clamp(actions[size_t(i) * kActDim + 1], -1.0f, 1.0f);
      data_.ctrl(3, i) = target_[i];
    }
  }
  void score_step(const float*, int first, int end) override {
    for (int i = first; i < end; ++i) {
      write_obs(i);
      reward_[i] = 0.0f;
      terminated_[i] = success_[i] = 0;
    }
  }
  void start_episodes(std::span<const uint8_t> mask) override {
    for (int i = 0; i < n_env(); ++i) {
      if (!mask[i]) continue;
      for (int j = 0; j < data_.nq; ++j) data_.qpos(j, i) = float(engine_.model().qpos0[j]) + rng(i).uniform(-0.1f, 0.1f);
      for (int j = 0; j < data_.nv; ++j) data_.qvel(j, i) = 0.0f;
      target_[i] = 0.0f;
    }
  }
  void observe_start(std::span<const uint8_t> mask) override {
    for (int i = 0; i < n_env(); ++i)
      if (mask[i]) write_obs(i);
  }

 private:
  void write_obs(int i) {
    for (int j = 0; j < data_.nq; ++j) obs_col(i)[j] = data_.qpos(j, i);
  }
  std::vector<float> target_;
};

BatchData& mutable_data(TestArm& env) { return const_cast<BatchData&>(env.data()); }

TEST(ArticulatedEnv, ActionsReachTheControlsThroughTheDrivesAndTheHook) {
  TestArm env({0, 1, 0}, 1);
  env.reset_all();
  const std::vector<float> a = {0.3f, -2.0f, /**/ -5.0f, 0.5f, /**/ 0.0f, 1.0f};
  env.step(a.data());
  env.step(a.data());
  EXPECT_EQ(env.target_calls, 2 * 3);  // two steps of three instances
  auto& d = mutable_data(env);
  for (int i = 0; i < 3; ++i) {
    const float a0 = std::clamp(a[2 * i], -1.0f, 1.0f), a1 = std::clamp(a[2 * i + 1], -1.0f, 1.0f);
    EXPECT_EQ(d.ctrl(0, i), a0) << "instance " << i;
    EXPECT_EQ(d.ctrl(1, i), -0.5f * a1) << "instance " << i;
    EXPECT_EQ(d.ctrl(2, i), 0.0f) << "instance " << i;
    EXPECT_FLOAT_EQ(d.ctrl(3, i), 2 * kTargetRate * a1) << "instance " << i;
    EXPECT_EQ(d.ctrl(3, i), env.target(i));
  }
  // The site positions are those of the state the step ended in.
  const int tip = env.engine().model().site_id("tip");
  const auto p = env.site_position(tip, 1);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(p[k], d.site_pos(tip, k, 1));
}

TEST(ArticulatedEnv, MisdeclaredDrivesAndFrameSkipAreRefused) {
  TestArm env({0}, 1);
  EXPECT_THROW(env.set_drives({{0, 0, 1.0f}, {0, 1, 1.0f}}), std::invalid_argument);  // actuator 0 twice
  EXPECT_THROW(env.set_drives({{4, 0, 1.0f}}), std::invalid_argument);                // no actuator 4
  EXPECT_THROW(env.set_drives({{1, 2, 1.0f}}), std::invalid_argument);                // no action 2
  EXPECT_NO_THROW(env.set_drives({}));                                                // every ctrl the family's
  EXPECT_THROW(TestArm({0}, 1, /*frame_skip=*/0), std::invalid_argument);
}

TEST(ArticulatedEnv, BlowUpIsFlaggedCountedAndResetOnItsOwnInstance) {
  const int n = 5, blown = 2;
  TestArm env(round_robin_tasks(n, 2), 3), twin(round_robin_tasks(n, 2), 3);
  env.reset_all();
  twin.reset_all();
  std::vector<float> a(size_t(kActDim) * n);
  for (size_t k = 0; k < a.size(); ++k) a[k] = 0.1f * float(k % 7) - 0.3f;
  env.step(a.data());
  twin.step(a.data());
  // A velocity as a numerical blow-up would leave it: the state stays finite (so does the obs,
  // qpos only), but its kinetic energy is out of bounds.
  mutable_data(env).qvel(1, blown) = 1e5f;
  env.step(a.data());
  twin.step(a.data());
  EXPECT_EQ(env.blowup_count(), 1);
  EXPECT_EQ(twin.blowup_count(), 0);
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(env.invalid()[i] != 0, i == blown) << "instance " << i;
    EXPECT_EQ(env.elapsed()[i], i == blown ? 0 : 2) << "instance " << i;
    EXPECT_EQ(env.data().blown[i], 0) << "instance " << i;  // cleared by its reset
    for (int j = 0; j < env.obs_dim(); ++j) {
      const float o = env.obs()[size_t(i) * env.obs_dim() + j];
      EXPECT_TRUE(std::isfinite(o));
      if (i == blown) EXPECT_LE(std::abs(o - float(env.engine().model().qpos0[j])), 0.1f) << "not reset";
      else EXPECT_EQ(o, twin.obs()[size_t(i) * twin.obs_dim() + j]) << "instance " << i << " was disturbed";
    }
  }
  EXPECT_EQ(env.reward()[blown], 0.0f);
  EXPECT_EQ(env.target(blown), 0.0f);
  // The reset instance then steps on like any other.
  env.step(a.data());
  EXPECT_EQ(env.blowup_count(), 1);
  EXPECT_EQ(env.elapsed()[blown], 1);
}

TEST(ArticulatedEnv, StateHashIsTheSameForOneAndTwoThreadsAndFollowsTheState) {
  auto run = [](int threads) {
    TestArm env(round_robin_tasks(130, 2), 9);  // enough lane blocks for the engine to use threads
    env.set_threads(threads);
    env.reset_all();
    std::vector<float> a(size_t(kActDim) * env.n_env());
    kernels::RngStream g(5, 0);
    for (int s = 0; s < 40; ++s) {
      for (float& x : a) x = g.uniform(-1.0f, 1.0f);
      env.step(a.data());
    }
    return env.state_hash();
  };
  const uint64_t h1 = run(1);
  EXPECT_EQ(h1, run(2));
  TestArm env({0, 1}, 9);
  env.reset_all();
  const uint64_t before = env.state_hash();
  mutable_data(env).qvel(0, 1) += 1.0f;
  EXPECT_NE(env.state_hash(), before);
}

}  // namespace
}  // namespace qmp::sim::articulated
