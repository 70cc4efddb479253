// The stream registry: its ids are the ones committed runs were trained with (so they keep
// reproducing), a range refuses an index past its end, and the env keys derived from run seeds
// do not collide across runs, segments and evaluations.
#include <gtest/gtest.h>

#include <cstdint>
#include <stdexcept>
#include <unordered_set>

#include "kernels/rng_streams.hpp"

namespace qmp::kernels::streams {
namespace {

TEST(RngStreams, IdsAreTheHistoricalOnes) {
  auto id = [](uint64_t domain, uint64_t index) { return (domain << 32) | index; };
  EXPECT_EQ(kEnvInstance(4095), id(1, 4095));
  EXPECT_EQ(kReplaySample(9), id(2, 9));
  EXPECT_EQ(kUpdateNoise(9), id(2, 0x10000 + 9));
  EXPECT_EQ(kDistill(3), id(2, 0x30000 + 3));
  EXPECT_EQ(kRandomPolicy(), id(3, 0xFFFF));
  EXPECT_EQ(kEvalPolicy(), id(3, 0x20000));
  EXPECT_EQ(kInit(4 * 7 + 2), id(4, 30));
  EXPECT_EQ(kGate(), id(5, 0));
  EXPECT_EQ(kBootstrap(123), id(7, 123));
  EXPECT_EQ(kDispersion(5), id(8, 5));
  // The derived env keys of seed 0 (the committed runs' first segment and evaluation).
  EXPECT_EQ(env_segment_seed(0, 0), mix64(0));
  EXPECT_EQ(eval_env_seed(0, 0), mix64(0x5eed5eedull));
}

TEST(RngStreams, AnIndexPastItsRangeIsRefused) {
  EXPECT_THROW(kGate(1), std::out_of_range);
  EXPECT_THROW(kReplaySample(0x10000), std::out_of_range);
  EXPECT_NO_THROW(kReplaySample(0xFFFF));
  static_assert(no_two_ranges_overlap());
  EXPECT_TRUE(overlap(Range{"a", 2, 0, 10}, Range{"b", 2, 9, 1}));
  EXPECT_FALSE(overlap(Range{"a", 2, 0, 10}, Range{"b", 2, 10, 1}));
  EXPECT_FALSE(overlap(Range{"a", 2, 0, 10}, Range{"b", 3, 0, 10}));
}

// Every training segment and every evaluation of 300 seeds (300 of each per run) gets an env
// key of its own: two envs never replay each other's instance streams.
TEST(RngStreams, DerivedEnvKeysOfManyRunsDoNotCollide) {
  std::unordered_set<uint64_t> keys;
  const uint64_t n = 300;
  for (uint64_t seed = 0; seed < n; ++seed)
    for (uint64_t k = 0; k < n; ++k) {
      EXPECT_TRUE(keys.insert(env_segment_seed(seed, k)).second) << "segment " << k << " of seed " << seed;
      EXPECT_TRUE(keys.insert(eval_env_seed(seed, k)).second) << "evaluation " << k << " of seed " << seed;
    }
  // Seeds far apart too (sweeps use large seeds).
  for (uint64_t seed : {uint64_t(1) << 40, (uint64_t(1) << 63) - 1})
    for (uint64_t k = 0; k < n; ++k) {
      EXPECT_TRUE(keys.insert(env_segment_seed(seed, k)).second);
      EXPECT_TRUE(keys.insert(eval_env_seed(seed, k)).second);
    }
}

}  // namespace
}  // namespace qmp::kernels::streams
