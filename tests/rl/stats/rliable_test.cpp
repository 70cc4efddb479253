// rliable's statistics on fixed inputs against hand computations, the stratified bootstrap's
// resampling and determinism, and a coverage simulation: on a known distribution the 95%
// interval must cover the true value about 95% of the time. (tests/tools/report_scipy_check.py
// checks the same statistics against scipy through `qmp report`.)
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "kernels/rng.hpp"
#include "rl/stats/rliable.hpp"

namespace qmp::rl::stats {
namespace {

// 3 runs x 2 tasks: task 0 = {0, 0.5, 1}, task 1 = {0.2, 0.2, 0.8}.
Scores small() {
  Scores s(3, 2);
  s.v = {0.0, 0.2, 0.5, 0.2, 1.0, 0.8};
  return s;
}

TEST(Rliable, PointEstimatesByHand) {
  const Scores s = small();
  EXPECT_DOUBLE_EQ(mean(s), 0.45);            // task means 0.5 and 0.4
  EXPECT_DOUBLE_EQ(median(s), 0.45);          // median of {0.5, 0.4}
  EXPECT_DOUBLE_EQ(iqm(s), 1.7 / 4);          // sorted {0, .2, .2, .5, .8, 1}, one cut from each end
  EXPECT_DOUBLE_EQ(optimality_gap(s), 0.55);  // 1 - 2.7 / 6
  EXPECT_DOUBLE_EQ(optimality_gap(s, 0.5), 0.5 - (0.0 + 0.2 + 0.5 + 0.2 + 0.5 + 0.5) / 6);
  EXPECT_DOUBLE_EQ(fraction_above(s, 0.2), 0.5);  // strictly above: .5, .8, 1
  EXPECT_DOUBLE_EQ(fraction_above(s, -1), 1.0);
  EXPECT_DOUBLE_EQ(fraction_above(s, 1.0), 0.0);
}

TEST(Rliable, IqmCutsFloorOfAQuarterLikeScipyTrimMean) {
  Scores five(5, 1);
  five.v = {100, 2, 4, 1, 3};  // sorted {1, 2, 3, 4, 100}: one cut from each end
  EXPECT_DOUBLE_EQ(iqm(five), 3.0);
  Scores three(3, 1);
  three.v = {0, 1, 5};  // floor(3 / 4) = 0: the plain mean
  EXPECT_DOUBLE_EQ(iqm(three), 2.0);
  Scores eight(4, 2);
  eight.v = {1, 2, 3, 4, 5, 6, 7, 80};  // two cut from each end: {3, 4, 5, 6}
  EXPECT_DOUBLE_EQ(iqm(eight), 4.5);
}

TEST(Rliable, MedianOfTaskMeansWithAnEvenNumberOfTasks) {
  Scores s(2, 4);
  s.v = {0.0, 0.2, 0.4, 1.0,   // run 0
         0.2, 0.2, 0.8, 1.0};  // run 1: task means 0.1, 0.2, 0.6, 1.0
  EXPECT_DOUBLE_EQ(median(s), 0.4);
  EXPECT_DOUBLE_EQ(mean(s), 1.9 / 4);
}

TEST(Rliable, ProbabilityOfImprovementByHand) {
  const Scores x = small();
  Scores y(2, 2);
  y.v = {0.5, 0.1, 0.5, 0.2};
  // Task 0: x {0, .5, 1} against y {.5, .5}: 0 + 0 + .5 + .5 + 1 + 1 = 3 of 6.
  // Task 1: x {.2, .2, .8} against y {.1, .2}: (1 + .5) * 2 + 2 = 5 of 6.
  EXPECT_DOUBLE_EQ(probability_of_improvement(x, y), (0.5 + 5.0 / 6) / 2);
  EXPECT_DOUBLE_EQ(probability_of_improvement(x, x), 0.5);
  EXPECT_NEAR(probability_of_improvement(x, y) + probability_of_improvement(y, x), 1.0, 1e-15);
  Scores other_tasks(2, 3);
  EXPECT_THROW(probability_of_improvement(x, other_tasks), std::invalid_argument);
}

TEST(Rliable, PercentileInterpolatesLikeNumpy) {
  const std::vector<double> v = {1, 2, 3, 4};
  EXPECT_DOUBLE_EQ(percentile_sorted(v, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(percentile_sorted(v, 0.025), 1.075);
  EXPECT_DOUBLE_EQ(percentile_sorted(v, 0.975), 3.925);
  EXPECT_DOUBLE_EQ(percentile_sorted(v, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(percentile_sorted(v, 1.0), 4.0);
}

TEST(Rliable, RejectsEmptyScoresAndBadOptions) {
  EXPECT_THROW(mean(Scores{}), std::invalid_argument);
  BootstrapOptions bad;
  bad.reps = 0;
  EXPECT_THROW(stratified_bootstrap(small(), iqm, bad), std::invalid_argument);
  bad.reps = 10;
  bad.confidence = std::nan("");
  EXPECT_THROW(stratified_bootstrap(small(), iqm, bad), std::invalid_argument);
}

TEST(StratifiedBootstrap, ResamplesRunsWithinEachTask) {
  // Task t's scores all lie in [t, t + 1), so a draw from another task would show.
  Scores s(6, 3);
  for (int r = 0; r < 6; ++r)
    for (int t = 0; t < 3; ++t) s.at(r, t) = t + 0.1 * r;
  std::vector<int> count(6, 0);
  Scores out;
  for (uint64_t rep = 0; rep < 2000; ++rep) {
    stratified_resample(s, 9, 0, rep, out);
    ASSERT_EQ(out.n_run, 6);
    ASSERT_EQ(out.n_task, 3);
    for (int r = 0; r < 6; ++r)
      for (int t = 0; t < 3; ++t) {
        const double x = out.at(r, t);
        ASSERT_GE(x, t);
        ASSERT_LT(x, t + 1);
        ++count[int(std::lround((x - t) * 10))];
      }
  }
  // Each run is drawn 2000 * 6 * 3 / 6 = 6000 times in expectation (sd about 71).
  for (int c : count) EXPECT_NEAR(c, 6000, 400);
}

// 5000 replications of 50 scores: above kParallelBootstrapScores, so the threads share them.
TEST(StratifiedBootstrap, SameSeedSameIntervalOnAnyThreadCount) {
  Scores s(10, 5);
  kernels::RngStream rng(3, 1);
  for (double& x : s.v) x = rng.uniform();
  BootstrapOptions o;
  o.reps = 5000;
  omp_set_num_threads(1);
  const Interval one = stratified_bootstrap(s, iqm, o);
  omp_set_num_threads(2);
  const Interval two = stratified_bootstrap(s, iqm, o);
  EXPECT_EQ(one.estimate, two.estimate);
  EXPECT_EQ(one.lo, two.lo);
  EXPECT_EQ(one.hi, two.hi);
  EXPECT_DOUBLE_EQ(one.estimate, iqm(s));
  EXPECT_LT(one.lo, one.estimate);
  EXPECT_GT(one.hi, one.estimate);
  o.seed = 1;
  const Interval other = stratified_bootstrap(s, iqm, o);
  EXPECT_NE(other.lo, one.lo);
}

TEST(StratifiedBootstrap, ConstantScoresGiveAPointInterval) {
  Scores s(4, 2);
  s.v.assign(8, 0.7);
  BootstrapOptions o;
  o.reps = 200;
  const Interval i = stratified_bootstrap(s, mean, o);
  EXPECT_DOUBLE_EQ(i.lo, 0.7);
  EXPECT_DOUBLE_EQ(i.hi, 0.7);
  Scores low(3, 2);
  low.v.assign(6, 0.1);
  const Interval p = probability_of_improvement_interval(s, low, o);
  EXPECT_DOUBLE_EQ(p.estimate, 1.0);
  EXPECT_DOUBLE_EQ(p.lo, 1.0);
  EXPECT_DOUBLE_EQ(p.hi, 1.0);
}

// 400 experiments of 10 runs x 5 tasks, scores ~ N(mu_t, 0.2) with task means mu_t spread
// around 0.5 symmetrically (so the pooled distribution is symmetric about 0.5 and its
// population IQM is 0.5, as is the mean over tasks). The 95% percentile intervals of the mean
// and the IQM must each cover 0.5 in 90-98% of the experiments (binomial sd 1.1%).
TEST(StratifiedBootstrap, CoverageOfMeanAndIqmOnAKnownDistribution) {
  const double mu[5] = {0.3, 0.4, 0.5, 0.6, 0.7};
  const int experiments = 400;
  BootstrapOptions o;
  o.reps = 1000;
  int cover_mean = 0, cover_iqm = 0;
  for (int e = 0; e < experiments; ++e) {
    kernels::RngStream rng(77, uint64_t(e));
    Scores s(10, 5);
    for (int r = 0; r < 10; ++r)
      for (int t = 0; t < 5; ++t) s.at(r, t) = mu[t] + 0.2 * rng.normal();
    o.seed = uint64_t(e);
    const std::vector<Interval> iv = stratified_bootstrap(
        s,
        [](const Scores& x, double* out) {
          out[0] = mean(x);
          out[1] = iqm(x);
        },
        2, o);
    cover_mean += iv[0].lo <= 0.5 && 0.5 <= iv[0].hi;
    cover_iqm += iv[1].lo <= 0.5 && 0.5 <= iv[1].hi;
  }
  const double cm = double(cover_mean) / experiments, ci = double(cover_iqm) / experiments;
  std::printf("coverage of the 95%% interval over %d experiments: mean %.3f, IQM %.3f\n", experiments, cm, ci);
  EXPECT_GE(cm, 0.90);
  EXPECT_LE(cm, 0.98);
  EXPECT_GE(ci, 0.90);
  EXPECT_LE(ci, 0.98);
}

}  // namespace
}  // namespace qmp::rl::stats
