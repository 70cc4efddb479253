#include "rl/replay.hpp"

#include <gtest/gtest.h>

#include <sstream>
#include <vector>

#include "rl/eval.hpp"
#include "rl/sac.hpp"
#include "sim/point/point.hpp"

namespace qmp::rl {
namespace {

void add_item(ReplayBuffer& rb, int k) {
  const float o[2] = {float(k), float(k) + 0.5f}, o2[2] = {float(-k), 0.0f}, a[1] = {float(k) * 0.1f};
  rb.add(o, a, float(k) * 10, o2, k % 2 == 1);
}

TEST(Replay, WrapsAroundOverwritingTheOldest) {
  ReplayBuffer rb(2, 1, 3);
  for (int k = 0; k < 5; ++k) add_item(rb, k);
  EXPECT_EQ(rb.size(), 3u);
  EXPECT_EQ(rb.total_added(), 5u);
  EXPECT_EQ(rb.head(), 2u);
  // Slots: 0 <- item 3, 1 <- item 4, 2 <- item 2.
  const int expect[3] = {3, 4, 2};
  for (size_t s = 0; s < 3; ++s) {
    EXPECT_EQ(rb.obs(s)[0], float(expect[s]));
    EXPECT_EQ(rb.obs(s)[1], float(expect[s]) + 0.5f);
    EXPECT_EQ(rb.next_obs(s)[0], float(-expect[s]));
    EXPECT_EQ(rb.act(s)[0], float(expect[s]) * 0.1f);
    EXPECT_EQ(rb.reward(s), float(expect[s]) * 10);
    EXPECT_EQ(rb.terminated(s), expect[s] % 2 == 1);
  }
  add_item(rb, 5);
  EXPECT_EQ(rb.head(), 0u);
  EXPECT_EQ(rb.obs(2)[0], 5.0f);
}

// The reward range is over the transitions held: an overwritten reward leaves it.
TEST(Replay, RewardRangeIsOverTheTransitionsHeld) {
  ReplayBuffer rb(2, 1, 3);
  EXPECT_TRUE(rb.reward_range().empty());
  EXPECT_EQ(rb.reward_range().magnitude(), 0.0f);
  for (int k = 0; k < 3; ++k) add_item(rb, k - 2);  // rewards -20, -10, 0
  EXPECT_EQ(rb.reward_range().lo, -20.0f);
  EXPECT_EQ(rb.reward_range().hi, 0.0f);
  EXPECT_EQ(rb.reward_range().magnitude(), 20.0f);
  add_item(rb, 1);  // overwrites -20
  EXPECT_EQ(rb.reward_range().lo, -10.0f);
  EXPECT_EQ(rb.reward_range().hi, 10.0f);
  RewardRange both = rb.reward_range();
  both |= RewardRange{-30.0f, 5.0f};
  EXPECT_EQ(both.lo, -30.0f);
  EXPECT_EQ(both.hi, 10.0f);
  both |= RewardRange{};  // an empty range changes nothing
  EXPECT_EQ(both.lo, -30.0f);
  EXPECT_EQ(both.hi, 10.0f);
}

TEST(Replay, GatherAndSampleStayInRange) {
  ReplayBuffer rb(2, 1, 8);
  for (int k = 0; k < 5; ++k) add_item(rb, k);
  kernels::RngStream rng(1, 2);
  std::vector<uint32_t> idx(200);
  sample_indices(rng, rb.size(), idx);
  std::vector<int> hits(5, 0);
  for (uint32_t i : idx) {
    ASSERT_LT(i, 5u);
    ++hits[i];
  }
  for (int h : hits) EXPECT_GT(h, 10);
  std::vector<double> o(4), o2(4), a(2), r(2), d(2);
  const uint32_t pick[2] = {3, 1};
  rb.gather<double>(pick, o.data(), 2, a.data(), 1, r.data(), o2.data(), d.data());
  EXPECT_EQ(o[0], 3.0);
  EXPECT_EQ(o[2], 1.0);
  EXPECT_EQ(r[1], 10.0);
  EXPECT_EQ(d[0], 1.0);
  EXPECT_EQ(d[1], 1.0);
}

TEST(Replay, PooledSamplingCoversEveryBuffer) {
  ReplayBuffer a(2, 1, 8), b(2, 1, 8);
  for (int k = 0; k < 2; ++k) add_item(a, k);
  for (int k = 0; k < 6; ++k) add_item(b, k);
  const ReplayBuffer* bufs[2] = {&a, &b};
  kernels::RngStream rng(1, 3);
  std::vector<uint32_t> which(800), slot(800);
  sample_pooled(rng, bufs, which, slot);
  int from_a = 0;
  for (size_t k = 0; k < which.size(); ++k) {
    ASSERT_LT(slot[k], bufs[which[k]]->size());
    from_a += which[k] == 0;
  }
  EXPECT_NEAR(from_a / 800.0, 0.25, 0.06);  // 2 of 8 transitions
}

TEST(Replay, CheckpointRoundTrip) {
  ReplayBuffer rb(2, 1, 4);
  for (int k = 0; k < 6; ++k) add_item(rb, k);
  std::stringstream ss;
  rb.save(ss);
  ReplayBuffer back(2, 1, 4);
  back.load(ss);
  EXPECT_EQ(back.size(), rb.size());
  EXPECT_EQ(back.head(), rb.head());
  EXPECT_EQ(back.total_added(), rb.total_added());
  for (size_t s = 0; s < rb.size(); ++s) EXPECT_EQ(back.obs(s)[1], rb.obs(s)[1]);
  ReplayBuffer wrong(3, 1, 4);
  std::stringstream ss2;
  rb.save(ss2);
  EXPECT_THROW(wrong.load(ss2), std::runtime_error);
}

TEST(Replay, RejectsBadShapes) {
  EXPECT_THROW(ReplayBuffer(0, 1, 4), std::invalid_argument);
  EXPECT_THROW(ReplayBuffer(2, 1, 0), std::invalid_argument);
}

// The collector stores a time-out with terminated = 0 and s' = the final obs (not the reset
// obs), and a reached goal with terminated = 1.
TEST(Replay, CollectorStoresTimeoutsAsBootstrappingAndTerminationsAsTerminal) {
  SacConfig c;
  c.obs_dim = 2;
  c.act_dim = 2;
  c.n_task = 1;
  c.hidden = {8};
  Sac sac(c);
  {
    sim::PointModel m;
    m.n_task = 1;
    m.max_episode_steps = 3;
    m.goal_radius = 0.9f;
    m.reach_radius = 0.01f;  // unreachable in 3 steps from the start box
    sim::PointEnv env(m, {0, 0}, 4);
    env.reset_all();
    std::vector<ReplayBuffer> rb;
    rb.emplace_back(2, 2, 100);
    OwnPolicyCollector col(env, sac, 1);
    for (int k = 0; k < 3; ++k) col.step(rb, true);
    ASSERT_EQ(rb[0].size(), 6u);
    for (size_t s = 0; s < 6; ++s) EXPECT_FALSE(rb[0].terminated(s));
    // Step 3 timed out: its s' is where the point went, one step from its s (the reset obs is
    // elsewhere, drawn in the start box).
    for (size_t s = 4; s < 6; ++s) {
      const float dx = rb[0].next_obs(s)[0] - rb[0].obs(s)[0], dy = rb[0].next_obs(s)[1] - rb[0].obs(s)[1];
      EXPECT_NEAR(dx, 0.1f * std::clamp(rb[0].act(s)[0], -1.0f, 1.0f), 1e-6f);
      EXPECT_NEAR(dy, 0.1f * std::clamp(rb[0].act(s)[1], -1.0f, 1.0f), 1e-6f);
    }
    EXPECT_EQ(env.elapsed()[0], 0);  // auto-reset happened
  }
  {
    sim::PointModel m;
    m.n_task = 1;
    m.reach_radius = 5.0f;  // every step reaches the goal
    sim::PointEnv env(m, {0}, 4);
    env.reset_all();
    std::vector<ReplayBuffer> rb;
    rb.emplace_back(2, 2, 100);
    OwnPolicyCollector col(env, sac, 1);
    col.step(rb, false);
    ASSERT_EQ(rb[0].size(), 1u);
    EXPECT_TRUE(rb[0].terminated(0));
  }
}

}  // namespace
}  // namespace qmp::rl
