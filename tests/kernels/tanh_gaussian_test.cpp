#include "kernels/tanh_gaussian.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "common/gradcheck.hpp"
#include "kernels/rng.hpp"

namespace qmp::kernels {
namespace {

TEST(TanhGaussian, LogProbMatchesNaiveFormulaWhereItIsAccurate) {
  const int A = 3, B = 4;
  std::vector<double> head = {0.1, -0.2, 0.3, -1.0, -0.5, 0.2,  0.0, 0.5,  -0.4, 0.1, 0.0, -2.0,
                              -0.3, 0.2, 0.1, 0.5,  1.0,  -1.5, 0.7, -0.7, 0.0,  -3, -0.1, 0.4};
  std::vector<double> eps = {0.5, -1.0, 0.2, 1.5, 0.0, -0.3, -0.7, 0.8, 1.1, 0.2, -0.2, 0.9};
  std::vector<double> a(A * B), lp(B);
  tanh_gaussian_sample(a.data(), A, lp.data(), head.data(), 2 * A, eps.data(), A, A, B, TanhGaussianConfig{});
  for (int j = 0; j < B; ++j) {
    double ref = 0;
    for (int k = 0; k < A; ++k) {
      const double mu = head[k + 2 * A * j], ls = head[A + k + 2 * A * j], e = eps[k + A * j];
      const double sd = std::exp(ls), u = mu + sd * e;
      EXPECT_NEAR(a[k + A * j], std::tanh(u), 1e-15);
      // log N(u; mu, sd) - log(1 - tanh(u)^2)
      ref += -0.5 * e * e - ls - 0.5 * std::log(2 * std::numbers::pi) - std::log(1 - std::tanh(u) * std::tanh(u));
    }
    EXPECT_NEAR(lp[j], ref, 1e-12);
  }
}

TEST(TanhGaussian, StableWhereTanhSaturates) {
  // u = 30: tanh(u) rounds to 1 in float and the naive correction is log(0).
  std::vector<float> head = {30.0f, 0.0f}, eps = {0.0f}, a(1), lp(1);
  tanh_gaussian_sample(a.data(), 1, lp.data(), head.data(), 2, eps.data(), 1, 1, 1, TanhGaussianConfig{});
  ASSERT_TRUE(std::isfinite(lp[0]));
  // log(1 - tanh^2(30)) = 2 (log 2 - 30 - log1p(e^-60)) ~ -58.6137
  EXPECT_NEAR(lp[0], -0.5f * std::log(2 * std::numbers::pi_v<float>) + 2 * (30 - std::numbers::ln2_v<float>), 1e-3f);
  EXPECT_NEAR(log1m_tanh_sq(-30.0), log1m_tanh_sq(30.0), 1e-12);
  EXPECT_NEAR(log1m_tanh_sq(0.3), std::log(1 - std::tanh(0.3) * std::tanh(0.3)), 1e-14);
}

TEST(TanhGaussian, LogStdIsClampedAndMeanActionIsTanhOfMean) {
  std::vector<float> head = {0.2f, 10.0f}, eps = {1.0f}, a(1), lp(1), mean_a(1);
  tanh_gaussian_sample(a.data(), 1, lp.data(), head.data(), 2, eps.data(), 1, 1, 1, TanhGaussianConfig{});
  EXPECT_NEAR(a[0], std::tanh(0.2f + std::exp(2.0f)), 1e-6f);  // log-std 10 clamped to 2
  tanh_gaussian_mean_action(mean_a.data(), 1, head.data(), 2, 1, 1);
  EXPECT_FLOAT_EQ(mean_a[0], std::tanh(0.2f));
  // Outside the clamp the log-std gets no gradient.
  std::vector<float> dhead(2), da = {1.0f}, dlp = {1.0f};
  tanh_gaussian_backward(dhead.data(), 2, head.data(), 2, eps.data(), 1, da.data(), 1, dlp.data(), 1, 1,
                         TanhGaussianConfig{});
  EXPECT_EQ(dhead[1], 0.0f);
  EXPECT_NE(dhead[0], 0.0f);
}

// pass_inward: outside the clamp the log-std gets the clamped value's gradient exactly when a
// descent step moves it back toward [-20, 2]; inside, and for the mean, nothing changes. At a
// raw log-std above the top, a tanh-Gaussian this wide loses entropy as it widens, so the
// log-prob's gradient (d_log_prob > 0, SAC's alpha) points down: back inside. The log-prob's
// gradient alone, d log pi / d ls at the clamped value, is known in closed form.
TEST(TanhGaussian, PassInwardReturnsOnlyTheGradientThatPointsBackInside) {
  const TanhGaussianConfig hard{}, inward{-20.0f, 2.0f, true};
  auto grads = [](float mu, float raw_ls, float e, float d_action, float d_logp, const TanhGaussianConfig& cfg) {
    std::vector<float> head = {mu, raw_ls}, eps = {e}, dhead(2), da = {d_action}, dlp = {d_logp};
    tanh_gaussian_backward(dhead.data(), 2, head.data(), 2, eps.data(), 1, da.data(), 1, dlp.data(), 1, 1, cfg);
    return dhead;
  };
  for (const float e : {-1.3f, -0.2f, 0.7f, 1.5f}) {
    // Inside: identical.
    EXPECT_EQ(grads(0.1f, 0.5f, e, 0.3f, 0.2f, hard), grads(0.1f, 0.5f, e, 0.3f, 0.2f, inward));
    // Above the top, the log-prob term only (d_action 0): d/d ls [-e^2/2 - ls - log(1 - tanh^2 u)]
    // at ls = 2, u = mu + e^2 e: -1 + 2 tanh(u) e^2 e.
    const double u = 0.1 + std::exp(2.0) * e;
    const double d_ls = -1 + 2 * std::tanh(u) * std::exp(2.0) * e;
    const std::vector<float> up = grads(0.1f, 5.0f, e, 0.0f, 1.0f, inward);
    EXPECT_NEAR(up[1], d_ls > 0 ? d_ls : 0.0, 1e-4 * std::abs(d_ls)) << "eps " << e;
    EXPECT_EQ(grads(0.1f, 5.0f, e, 0.0f, 1.0f, hard)[1], 0.0f);
    EXPECT_EQ(up[0], grads(0.1f, 5.0f, e, 0.0f, 1.0f, hard)[0]);  // the mean's gradient is the same
    // Below the bottom the same rule mirrored: a descent step must raise the log-std, so only a
    // negative gradient passes (d log pi / d ls = -1 there: d_log_prob > 0 passes, < 0 does not).
    EXPECT_NEAR(grads(0.1f, -25.0f, e, 0.0f, 1.0f, inward)[1], -1.0f, 1e-6f);
    EXPECT_EQ(grads(0.1f, -25.0f, e, 0.0f, -1.0f, inward)[1], 0.0f);
  }
}

// SAC's actor loss through the head: L = mean_j( alpha logp_j - sum_k c_kj a_kj ), the linear
// term standing in for Q(s, a). Analytic gradient against central differences in double.
TEST(TanhGaussian, ActorLossGradientMatchesFiniteDifferences) {
  const int A = 4, B = 5;
  const double alpha = 0.3;
  std::vector<float> hf(2 * A * B), ef(A * B), cf(A * B);
  fill_uniform(hf.data(), hf.size(), -1.5f, 1.5f, 5, 1, 0);
  fill_normal(ef.data(), ef.size(), 5, 2, 0);
  fill_uniform(cf.data(), cf.size(), -1, 1, 5, 3, 0);
  std::vector<double> head(hf.begin(), hf.end()), eps(ef.begin(), ef.end()), c(cf.begin(), cf.end());
  std::vector<double> a(A * B), lp(B);
  auto loss = [&] {
    tanh_gaussian_sample(a.data(), A, lp.data(), head.data(), 2 * A, eps.data(), A, A, B, TanhGaussianConfig{});
    double s = 0;
    for (int j = 0; j < B; ++j) {
      s += alpha * lp[j];
      for (int k = 0; k < A; ++k) s -= c[k + A * j] * a[k + A * j];
    }
    return s / B;
  };
  loss();
  std::vector<double> da(A * B), dlp(B, alpha / B), dhead(2 * A * B);
  for (int i = 0; i < A * B; ++i) da[i] = -c[i] / B;
  tanh_gaussian_backward(dhead.data(), 2 * A, head.data(), 2 * A, eps.data(), A, da.data(), A, dlp.data(), A, B,
                         TanhGaussianConfig{});
  auto r = qmp::testing::grad_check(loss, head.data(), head.size(), dhead.data());
  EXPECT_LT(r.max_rel_err, 1e-4) << "worst index " << r.worst_index;
}

}  // namespace
}  // namespace qmp::kernels
