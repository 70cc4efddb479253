// The policy-change test of rl/stats/dispersion.hpp against cases whose answer is known: the
// statistic by hand, its p-value against the chi-square tail where that is accurate (many
// episodes), and its calibration on counts drawn from one fixed rate by an independent generator.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <vector>

#include "rl/stats/dispersion.hpp"

namespace qmp::rl::stats {
namespace {

TEST(PearsonDispersion, ByHand) {
  // Pooled rate 15 / 30 = 0.5; X^2 = (9 + 9 + 0) / (10 * 0.25).
  EXPECT_DOUBLE_EQ(pearson_dispersion(std::vector<int>{2, 8, 5}, 10), 7.2);
  EXPECT_DOUBLE_EQ(pearson_dispersion(std::vector<int>{3, 3, 3, 3}, 10), 0.0);
  EXPECT_DOUBLE_EQ(pearson_dispersion(std::vector<int>{0, 0, 0}, 10), 0.0);    // rate 0
  EXPECT_DOUBLE_EQ(pearson_dispersion(std::vector<int>{10, 10}, 10), 0.0);     // rate 1
}

TEST(DispersionTest, AlwaysOrNeverSucceedingCannotHaveChanged) {
  for (const std::vector<int>& c : {std::vector<int>{10, 10, 10}, std::vector<int>{0, 0, 0, 0}}) {
    const DispersionTest t = binomial_dispersion_test(c, 10, 0, 0, 1000);
    EXPECT_EQ(t.p_value, 1.0);
    EXPECT_EQ(t.statistic, 0.0);
    EXPECT_EQ(t.evaluations, int(c.size()));
  }
}

TEST(DispersionTest, AFlippingPolicyIsAsExtremeAsItGets) {
  // All or nothing, alternating: no set of 10 Binomial(10, 0.5) counts spreads wider.
  const std::vector<int> flips = {0, 10, 0, 10, 0, 10, 0, 10, 0, 10};
  const DispersionTest t = binomial_dispersion_test(flips, 10, 0, 0, 2000);
  EXPECT_DOUBLE_EQ(t.rate, 0.5);
  EXPECT_DOUBLE_EQ(t.statistic, 100.0);  // each (5^2) / 2.5
  EXPECT_DOUBLE_EQ(t.p_value, 1.0 / 2001);
}

TEST(DispersionTest, MatchesTheChiSquareTailWithManyEpisodes) {
  // 1000 episodes, 5 evaluations, pooled rate exactly 0.5: X^2 = 2 * 34^2 / 250 = 9.248 on 4
  // degrees of freedom, whose tail is exp(-x / 2) (1 + x / 2) = 0.0552 (even df: closed form).
  const std::vector<int> c = {534, 466, 500, 500, 500};
  const DispersionTest t = binomial_dispersion_test(c, 1000, 3, 7, 20000);
  EXPECT_NEAR(t.statistic, 9.248, 1e-12);
  const double chi2_tail = std::exp(-t.statistic / 2) * (1 + t.statistic / 2);
  EXPECT_NEAR(chi2_tail, 0.0552, 1e-4);
  EXPECT_NEAR(t.p_value, chi2_tail, 0.008);  // Monte Carlo sd 0.0016, plus the binomial's discreteness
}

TEST(DispersionTest, SameSeedAndIndexSameDraws) {
  const std::vector<int> c = {3, 7, 4, 6, 2};
  const DispersionTest a = binomial_dispersion_test(c, 10, 11, 4, 3000), b = binomial_dispersion_test(c, 10, 11, 4, 3000);
  EXPECT_EQ(a.p_value, b.p_value);
  const DispersionTest other = binomial_dispersion_test(c, 10, 11, 5, 3000);
  EXPECT_NEAR(other.p_value, a.p_value, 0.05);  // other draws, the same answer
}

// The null's calibration: counts of one unchanging policy (std::binomial_distribution, not the
// code under test) are flagged at the rate asked for, at a middling rate and near the edge.
TEST(DispersionTest, OneUnchangingPolicyIsFlaggedAtTheNominalRate) {
  for (const double p : {0.5, 0.85}) {
    std::mt19937_64 gen(2026);
    std::binomial_distribution<int> episodes_won(10, p);
    const int n_runs = 1000;
    int below_05 = 0, below_20 = 0;
    for (int run = 0; run < n_runs; ++run) {
      std::vector<int> c(10);
      for (int& x : c) x = episodes_won(gen);
      const double pv = binomial_dispersion_test(c, 10, 0, uint32_t(run), 1000).p_value;
      below_05 += pv <= 0.05;
      below_20 += pv <= 0.20;
    }
    std::printf("one unchanging policy of rate %.2f: %d of %d runs at p <= 0.05, %d at p <= 0.20\n", p, below_05, n_runs,
                below_20);
    // Expected 50 and 200 of 1000 (sd 7 and 13); a discrete statistic may run a little under.
    EXPECT_GE(below_05, 25) << "p = " << p;
    EXPECT_LE(below_05, 75) << "p = " << p;
    EXPECT_GE(below_20, 150) << "p = " << p;
    EXPECT_LE(below_20, 245) << "p = " << p;
  }
}

TEST(DispersionTest, BadInputIsRefused) {
  EXPECT_THROW(binomial_dispersion_test(std::vector<int>{3}, 10, 0, 0, 100), std::invalid_argument);
  EXPECT_THROW(binomial_dispersion_test(std::vector<int>{3, 11}, 10, 0, 0, 100), std::invalid_argument);
  EXPECT_THROW(binomial_dispersion_test(std::vector<int>{3, -1}, 10, 0, 0, 100), std::invalid_argument);
  EXPECT_THROW(binomial_dispersion_test(std::vector<int>{0, 0}, 0, 0, 0, 100), std::invalid_argument);
  EXPECT_THROW(binomial_dispersion_test(std::vector<int>{3, 4}, 10, 0, 0, 0), std::invalid_argument);
}

}  // namespace
}  // namespace qmp::rl::stats
