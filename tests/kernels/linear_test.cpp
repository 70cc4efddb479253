#include "kernels/linear.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <vector>

#include "common/gradcheck.hpp"
#include "common/random.hpp"
#include "kernels/dense.hpp"
#include "kernels/rng.hpp"

namespace qmp::kernels {
namespace {

template <class T>
std::vector<T> random_block(size_t n, uint64_t stream, float scale = 1.0f) {
  return qmp::testing::uniform_values<T>(n, 123, stream, scale);
}

float max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  float m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

struct LinearCase {
  int out, in, B;
};

class LinearFastVsRef : public ::testing::TestWithParam<LinearCase> {};

// The Eigen kernels against the triple loops, on random data, with padded leading dimensions.
TEST_P(LinearFastVsRef, ForwardAndBackwardAgree) {
  const auto [out, in, B] = GetParam();
  const ptrdiff_t ld_w = padded_ld(out), ld_x = padded_ld(in), ld_y = padded_ld(out);
  auto W = random_block<float>(ld_w * in, 1, 0.3f);
  auto b = random_block<float>(out, 2);
  auto X = random_block<float>(ld_x * B, 3);
  auto dY = random_block<float>(ld_y * B, 4);
  std::vector<float> Y(ld_y * B), Y_ref(ld_y * B);
  linear_forward(Y.data(), ld_y, W.data(), ld_w, b.data(), X.data(), ld_x, out, in, B);
  linear_forward_ref(Y_ref.data(), ld_y, W.data(), ld_w, b.data(), X.data(), ld_x, out, in, B);
  // float accumulation of `in` products of magnitude <= 0.3: error well below 1e-4 * sqrt(in).
  const float tol = 2e-5f * std::sqrt(float(in)) + 1e-6f;
  EXPECT_LT(max_abs_diff(Y, Y_ref), tol);

  for (float beta : {0.0f, 1.0f, 0.5f}) {
    auto dW = random_block<float>(ld_w * in, 5), dW_ref = dW;
    auto db = random_block<float>(out, 6), db_ref = db;
    std::vector<float> dX(ld_x * B), dX_ref(ld_x * B);
    linear_backward(dX.data(), ld_x, dW.data(), ld_w, db.data(), dY.data(), ld_y, W.data(), ld_w, X.data(), ld_x, out,
                    in, B, beta);
    linear_backward_ref(dX_ref.data(), ld_x, dW_ref.data(), ld_w, db_ref.data(), dY.data(), ld_y, W.data(), ld_w,
                        X.data(), ld_x, out, in, B, beta);
    const float tol_b = 2e-5f * std::sqrt(float(std::max(B, out))) + 1e-6f;
    EXPECT_LT(max_abs_diff(dW, dW_ref), tol_b) << "beta " << beta;
    EXPECT_LT(max_abs_diff(db, db_ref), tol_b) << "beta " << beta;
    EXPECT_LT(max_abs_diff(dX, dX_ref), tol_b) << "beta " << beta;
  }
}

INSTANTIATE_TEST_SUITE_P(PaperShapes, LinearFastVsRef,
                         ::testing::Values(LinearCase{256, 4, 256}, LinearCase{256, 256, 256}, LinearCase{4, 256, 256},
                                           LinearCase{256, 31, 32}, LinearCase{12, 256, 32}, LinearCase{7, 5, 3},
                                           LinearCase{1, 1, 1}));

// Padding rows beyond `out` are never written.
TEST(Linear, LeavesPaddingUntouched) {
  const int out = 5, in = 3, B = 4;
  const ptrdiff_t ld = 16;
  std::vector<float> W(ld * in, 0.5f), b(out, 0.1f), X(ld * B, 1.0f), Y(ld * B, -7.0f), dW(ld * in, -7.0f);
  for (int c = 0; c < in; ++c)
    for (int r = out; r < ld; ++r) dW[r + c * ld] = -7.0f;
  linear_forward(Y.data(), ld, W.data(), ld, b.data(), X.data(), ld, out, in, B);
  linear_backward(static_cast<float*>(nullptr), 0, dW.data(), ld, b.data(), Y.data(), ld, W.data(), ld, X.data(), ld,
                  out, in, B, 0.0f);
  for (int c = 0; c < B; ++c)
    for (int r = out; r < ld; ++r) EXPECT_EQ(Y[r + c * ld], -7.0f);
  for (int c = 0; c < in; ++c)
    for (int r = out; r < ld; ++r) EXPECT_EQ(dW[r + c * ld], -7.0f);
}

// The vector tanh against std::tanh: random data over [-12, 12] and [-1e-3, 1e-3], special
// values, and a ragged block (rows not a multiple of 16, padded ld). Bound: 3.5e-7 absolute
// (about 3 float ulps of 1; kernels/simd_math.hpp gives the exhaustive figures) and 4 ulps
// relative below |y| = 0.5; never above 1, and exactly +-1 at +-inf.
TEST(Activation, TanhFastMatchesStdTanh) {
  const int rows = 37, B = 300;
  const ptrdiff_t ld = 48;
  auto A = random_block<float>(ld * B, 21, 12.0f);
  auto small = random_block<float>(ld * 40, 22, 1e-3f);
  std::copy(small.begin(), small.end(), A.begin());
  const float specials[] = {0.0f, -0.0f, 1e-30f, -1e-30f, 1e-40f, 0.34657359f, 0.5f, 9.0f, 10.0f, -10.5f, 88.0f,
                            INFINITY, -INFINITY, 1e38f, -1e38f};
  for (size_t i = 0; i < std::size(specials); ++i) A[ld * 50 + i] = specials[i];
  auto R = A;
  activation_forward(A.data(), ld, rows, B, Activation::kTanh);
  activation_forward_ref(R.data(), ld, rows, B, Activation::kTanh);
  for (int j = 0; j < B; ++j)
    for (int i = 0; i < ld; ++i) {
      const float y = A[i + j * ld], r = R[i + j * ld];
      if (i >= rows) {
        EXPECT_EQ(y, r) << "padding row " << i << " changed";  // R is untouched there too
        continue;
      }
      EXPECT_LE(std::abs(y - r), 3.5e-7f) << "row " << i << " col " << j;
      EXPECT_LE(std::abs(y), 1.0f) << "row " << i << " col " << j;
      if (std::abs(r) < 0.5f) {
        EXPECT_LE(std::abs(y - r), 4 * std::numeric_limits<float>::epsilon() * std::abs(r) + 1e-45f);
      }
      EXPECT_EQ(std::signbit(y), std::signbit(r)) << "row " << i << " col " << j;
    }
  float inf_col[2] = {INFINITY, -INFINITY};
  activation_forward(inf_col, 2, 2, 1, Activation::kTanh);
  EXPECT_EQ(inf_col[0], 1.0f);
  EXPECT_EQ(inf_col[1], -1.0f);
  // Around the clamp, where a rational approximation can overshoot 1.
  std::vector<float> near(4096);
  for (size_t i = 0; i < near.size(); ++i) near[i] = 7.0f + 2.5f * float(i) / float(near.size());
  activation_forward(near.data(), ptrdiff_t(near.size()), ptrdiff_t(near.size()), 1, Activation::kTanh);
  for (float y : near) EXPECT_LE(y, 1.0f);
  float nan_col[3] = {NAN, 1.0f, -NAN};
  activation_forward(nan_col, 3, 3, 1, Activation::kTanh);
  EXPECT_TRUE(std::isnan(nan_col[0]) && std::isnan(nan_col[2])) << "NaN must propagate (blow-up detection)";
}

// The analytic backward (fast kernel, in double) against central differences of a scalar loss
// L = sum(G .* act(W X + b)) for a fixed random G.
class LinearGradCheck : public ::testing::TestWithParam<Activation> {};

TEST_P(LinearGradCheck, MatchesFiniteDifferencesInDouble) {
  const Activation act = GetParam();
  const int out = 6, in = 5, B = 7;
  auto W = random_block<double>(out * in, 11);
  auto b = random_block<double>(out, 12);
  auto X = random_block<double>(in * B, 13);
  auto G = random_block<double>(out * B, 14);
  std::vector<double> Y(out * B);
  auto loss = [&] {
    linear_forward(Y.data(), out, W.data(), out, b.data(), X.data(), in, out, in, B);
    activation_forward(Y.data(), out, out, B, act);
    double s = 0;
    for (size_t i = 0; i < Y.size(); ++i) s += G[i] * Y[i];
    return s;
  };
  loss();
  std::vector<double> dY = G;
  activation_backward(dY.data(), out, Y.data(), out, out, B, act);
  std::vector<double> dW(out * in), db(out), dX(in * B);
  linear_backward(dX.data(), in, dW.data(), out, db.data(), dY.data(), out, W.data(), out, X.data(), in, out, in, B, 0.0);
  for (auto [name, x, g] : {std::tuple{"W", &W, &dW}, std::tuple{"b", &b, &db}, std::tuple{"X", &X, &dX}}) {
    auto r = qmp::testing::grad_check(loss, x->data(), x->size(), g->data());
    EXPECT_LT(r.max_rel_err, 1e-4) << name << " worst index " << r.worst_index;
  }
}

INSTANTIATE_TEST_SUITE_P(Activations, LinearGradCheck,
                         ::testing::Values(Activation::kIdentity, Activation::kTanh, Activation::kRelu));

}  // namespace
}  // namespace qmp::kernels
