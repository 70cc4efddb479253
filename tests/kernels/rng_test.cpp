#include "kernels/rng.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <vector>

namespace qmp::kernels {
namespace {

// Reference values for Philox4x32-10 from the Random123 known-answer tests (kat_vectors):
// counter = 0, key = 0  -> 6627e8d5 e169c58d bc57ac4c 9b00dbd8
// counter = all ones, key = all ones -> 408f276d 41c83b0e a20bc7c6 6d5451fd
TEST(Philox, MatchesRandom123KnownAnswers) {
  Philox4x32Block z = philox4x32(0, 0, 0);
  EXPECT_EQ(z.w[0], 0x6627e8d5u);
  EXPECT_EQ(z.w[1], 0xe169c58du);
  EXPECT_EQ(z.w[2], 0xbc57ac4cu);
  EXPECT_EQ(z.w[3], 0x9b00dbd8u);
  Philox4x32Block o = philox4x32(~0ull, ~0ull, ~0ull);
  EXPECT_EQ(o.w[0], 0x408f276du);
  EXPECT_EQ(o.w[1], 0x41c83b0eu);
  EXPECT_EQ(o.w[2], 0xa20bc7c6u);
  EXPECT_EQ(o.w[3], 0x6d5451fdu);
}

TEST(Philox, UniformMomentsAndRange) {
  std::vector<float> u(1 << 20);
  fill_uniform(u.data(), u.size(), -1.0f, 3.0f, 7, 1, 0);
  double mean = 0, var = 0;
  for (float x : u) {
    ASSERT_GE(x, -1.0f);
    ASSERT_LT(x, 3.0f);
    mean += x;
  }
  mean /= u.size();
  for (float x : u) var += (x - mean) * (x - mean);
  var /= u.size();
  // U(-1, 3): mean 1, variance 16/12. Standard error of the mean is ~1e-3.
  EXPECT_NEAR(mean, 1.0, 5e-3);
  EXPECT_NEAR(var, 16.0 / 12.0, 1e-2);
}

TEST(Philox, NormalMoments) {
  std::vector<float> z(1 << 20);
  fill_normal(z.data(), z.size(), 11, 3, 0);
  double m1 = 0, m2 = 0, m4 = 0;
  for (float x : z) {
    ASSERT_TRUE(std::isfinite(x));
    m1 += x;
    m2 += double(x) * x;
    m4 += double(x) * x * x * x;
  }
  m1 /= z.size();
  m2 /= z.size();
  m4 /= z.size();
  EXPECT_NEAR(m1, 0.0, 5e-3);
  EXPECT_NEAR(m2, 1.0, 1e-2);
  EXPECT_NEAR(m4, 3.0, 5e-2);  // kurtosis of a normal
}

TEST(Philox, StreamsAndSeedsDiffer) {
  EXPECT_NE(philox4x32(1, 0, 0).w[0], philox4x32(2, 0, 0).w[0]);
  EXPECT_NE(philox4x32(1, 0, 0).w[0], philox4x32(1, 1, 0).w[0]);
  EXPECT_NE(philox4x32(1, 0, 0).w[0], philox4x32(1, 0, 1).w[0]);
}

TEST(Philox, FillIsBlockAddressed) {
  // Filling in two halves from the returned counter equals one fill.
  std::vector<float> whole(64), parts(64);
  fill_normal(whole.data(), 64, 5, 9, 100);
  uint64_t next = fill_normal(parts.data(), 32, 5, 9, 100);
  EXPECT_EQ(next, 108u);
  fill_normal(parts.data() + 32, 32, 5, 9, next);
  EXPECT_EQ(whole, parts);
}

TEST(Philox, DrawsDoNotDependOnThreadCount) {
  constexpr int kStreams = 257;
  auto draw = [&](int threads) {
    std::vector<float> out(kStreams * 16);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 3)
    for (int s = 0; s < kStreams; ++s) {
      RngStream r(42, make_stream(1, s));
      for (int k = 0; k < 8; ++k) out[s * 16 + k] = r.normal();
      r.fill_uniform(out.data() + s * 16 + 8, 8);
    }
    return out;
  };
  const auto one = draw(1);
  EXPECT_EQ(one, draw(2));
  EXPECT_EQ(one, draw(5));
}

TEST(RngStream, BelowIsInRangeAndCoversIt) {
  RngStream r(3, 4);
  std::vector<int> hits(10, 0);
  for (int i = 0; i < 10000; ++i) {
    uint32_t x = r.below(10);
    ASSERT_LT(x, 10u);
    ++hits[x];
  }
  for (int h : hits) EXPECT_GT(h, 800);
}

}  // namespace
}  // namespace qmp::kernels
