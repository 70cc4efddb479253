// The diverging-critic check (rl/critic_bound.hpp) against cases whose answer is known: the
// entropy bound holds for the policy head SAC samples from; the soft-Q bound holds for such
// policies' exact soft values on a chain with termination, and is attained by the uniform policy
// at constant reward; and the check flags the Reacher run whose critic ran away (Shared, seed 3,
// docs/runs/reacher5-shared) but none of the healthy evaluations of the same runs.
#include "rl/critic_bound.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "kernels/rng.hpp"
#include "kernels/tanh_gaussian.hpp"

namespace qmp::rl {
namespace {

// -E[log pi(a)] of the tanh-squashed Gaussian with this mean and log-std in every one of A
// dimensions, by Monte Carlo over n samples drawn by the kernel SAC itself uses; and E[|a|^2].
struct HeadMoments {
  double entropy = 0, entropy_se = 0, mean_sq_action = 0;
};
HeadMoments head_moments(int A, float mu, float log_std, int n, uint64_t seed) {
  const size_t cols = size_t(n);
  std::vector<float> head(2 * size_t(A) * cols), eps(size_t(A) * cols), act(size_t(A) * cols), logp(cols);
  for (int j = 0; j < n; ++j)
    for (int k = 0; k < A; ++k) head[size_t(j) * 2 * A + k] = mu, head[size_t(j) * 2 * A + A + k] = log_std;
  kernels::RngStream(seed, 1).fill_normal(eps.data(), eps.size());
  kernels::tanh_gaussian_sample(act.data(), A, logp.data(), head.data(), 2 * A, eps.data(), A, A, n,
                                kernels::TanhGaussianConfig{});
  HeadMoments m;
  double sq = 0;
  for (const float lp : logp) m.entropy -= double(lp) / n, sq += double(lp) * lp / n;
  m.entropy_se = std::sqrt(std::max(0.0, sq - m.entropy * m.entropy) / n);
  for (float a : act) m.mean_sq_action += double(a) * a / n;
  return m;
}

TEST(CriticBound, NoTanhGaussianHasMoreEntropyThanTheUniformBox) {
  EXPECT_DOUBLE_EQ(max_action_entropy(1), std::numbers::ln2);
  EXPECT_DOUBLE_EQ(max_action_entropy(6), 6 * std::numbers::ln2);
  double best = -INFINITY;
  for (float log_std : {-3.0f, -1.0f, -0.5f, -0.2f, 0.0f, 0.3f, 2.0f})
    for (float mu : {0.0f, 0.5f, 2.0f}) {
      const HeadMoments m = head_moments(2, mu, log_std, 200000, 7);
      EXPECT_LE(m.entropy, max_action_entropy(2) + 4 * m.entropy_se) << "mu " << mu << " log_std " << log_std;
      best = std::max(best, m.entropy);
    }
  // The widest-spread head comes close (tanh of N(0, 0.8^2) is nearly uniform), so the bound is
  // not loose by more than a few percent of a nat per dimension.
  EXPECT_GT(best, max_action_entropy(2) - 0.1);
}

// A chain whose reward depends on the action only, r(a) = r_max - c |a|^2 <= r_max, and whose
// every step terminates with probability p: under a fixed policy the soft value of (s, a0) is
//   r(a0) + g (E r + alpha H) / (1 - g),   g = gamma (1 - p)
// exactly, with E r and H the policy's (Monte Carlo). It never exceeds the bound.
TEST(CriticBound, TheBoundHoldsForTanhGaussianPoliciesOnAChainWithTermination) {
  const int A = 3;
  const double gamma = 0.99, c = 0.5;
  for (double r_max : {-1.0, -0.05, 0.0, 1.0})
    for (double alpha : {0.0, 0.01, 0.5, 2.0})
      for (double p : {0.0, 0.3})
        for (float log_std : {-2.0f, -0.2f, 1.0f}) {
          const HeadMoments m = head_moments(A, 0.3f, log_std, 20000, 11);
          const double g = gamma * (1 - p), step = r_max - c * m.mean_sq_action + alpha * m.entropy;
          const double q_best_a0 = r_max + g * step / (1 - g);  // a0 = 0 earns r_max
          EXPECT_LE(q_best_a0, soft_q_upper_bound(r_max, alpha, A, gamma) + 1e-9)
              << "r_max " << r_max << " alpha " << alpha << " p " << p << " log_std " << log_std;
        }
}

TEST(CriticBound, TheUniformPolicyAtConstantRewardAttainsTheBound) {
  // r_max every step, H_max every later step, no termination: r + gamma (r + alpha H) / (1 - gamma).
  EXPECT_NEAR(soft_q_upper_bound(0.5, 0.2, 2, 0.9), 0.5 + 0.9 * (0.5 + 0.2 * 2 * std::numbers::ln2) / 0.1, 1e-12);
  // Negative rewards and little entropy: ending at once (a terminal step) is the best a policy
  // can do, so the bound is r_max itself.
  EXPECT_DOUBLE_EQ(soft_q_upper_bound(-0.5, 0.01, 2, 0.99), -0.5);
}

// The Multistage Reacher runs of docs/runs/reacher5-shared (Shared, 5 tasks, A = 6, gamma 0.99):
// seed 3's mean Q1 at the evaluations of 350k-600k env steps and the largest alpha near them,
// against its buffers' rewards (the checkpoint's replay: [-2.912, 0.9952]; every other reward is
// negative, the sparse task's goal pays about +1); seed 0 at 600k. The runaway at 375k-525k is
// over the bound, the healthy values around it are not.
TEST(CriticBound, FlagsTheReacherCriticThatRanAwayAndNotTheHealthyOnes) {
  const RewardRange rewards{-2.912f, 0.9952f};
  struct Point {
    double q1, alpha;
    bool over;
  };
  const std::vector<Point> seed3 = {{-93.2, 0.0093, false}, {-38.5, 0.047, false}, {92.3, 0.104, false},
                                    {544.5, 0.358, true},   {1442.1, 0.582, true}, {1341.1, 0.582, true},
                                    {795.1, 0.294, true},   {416.3, 0.117, true},  {206.9, 0.079, true},
                                    {170.1, 0.062, true},   {127.0, 0.062, false}, {48.3, 0.053, false}};
  for (const Point& p : seed3) {
    const CriticCheck c = check_critic(p.q1, p.alpha, rewards, 6, 0.99);
    EXPECT_EQ(c.over, p.over) << "Q1 " << p.q1 << " alpha " << p.alpha << " bound " << c.bound;
  }
  EXPECT_FALSE(check_critic(-95.0, 0.0095, rewards, 6, 0.99).over);
}

TEST(CriticBound, ANonFiniteCriticIsOverAndNoRewardsBoundNothing) {
  const RewardRange rewards{-1.0f, 0.0f};
  EXPECT_TRUE(check_critic(NAN, 0.1, rewards, 2, 0.99).over);
  EXPECT_TRUE(check_critic(INFINITY, 0.1, rewards, 2, 0.99).over);
  EXPECT_TRUE(check_critic(-INFINITY, 0.1, rewards, 2, 0.99).over);
  EXPECT_FALSE(check_critic(1e30, 0.1, RewardRange{}, 2, 0.99).over);
  // The slack: 10% of (max |r| + alpha H_max) / (1 - gamma) above the bound itself.
  const double bound = soft_q_upper_bound(0.0, 0.1, 2, 0.99);
  const double slack = kCriticBoundSlack * (1.0 + 0.1 * max_action_entropy(2)) / 0.01;
  EXPECT_NEAR(check_critic(0, 0.1, rewards, 2, 0.99).bound, bound + slack, 1e-9);
  EXPECT_FALSE(check_critic(bound + 0.99 * slack, 0.1, rewards, 2, 0.99).over);
  EXPECT_TRUE(check_critic(bound + 1.01 * slack, 0.1, rewards, 2, 0.99).over);
}

}  // namespace
}  // namespace qmp::rl
