#include "kernels/gemm.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <tuple>
#include <vector>

#include "kernels/linear.hpp"
#include "kernels/param_block.hpp"
#include "kernels/rng.hpp"

namespace qmp::kernels {
namespace {

struct GemmCase {
  int M, N, K;
  bool a_transposed, b_transposed;
  float beta;
};

class GemmFastVsRef : public ::testing::TestWithParam<GemmCase> {};

TEST_P(GemmFastVsRef, AgreesOnRandomData) {
  const auto [M, N, K, at, bt, beta] = GetParam();
  // Stored column-major with padded leading dimensions; transposed operands are read (ld, 1).
  const ptrdiff_t lda = (at ? K : M) + 3, ldb = (bt ? N : K) + 5, ldc = M + 7;
  std::vector<float> A(lda * (at ? M : K)), B(ldb * (bt ? K : N)), C(ldc * N), C_ref;
  fill_uniform(A.data(), A.size(), -1, 1, 1, 1, 0);
  fill_uniform(B.data(), B.size(), -1, 1, 1, 2, 0);
  fill_uniform(C.data(), C.size(), -1, 1, 1, 3, 0);
  C_ref = C;
  const ptrdiff_t rs_a = at ? lda : 1, cs_a = at ? 1 : lda, rs_b = bt ? ldb : 1, cs_b = bt ? 1 : ldb;
  sgemm(M, N, K, A.data(), rs_a, cs_a, B.data(), rs_b, cs_b, beta, C.data(), ldc, 2);
  sgemm_ref(M, N, K, A.data(), rs_a, cs_a, B.data(), rs_b, cs_b, beta, C_ref.data(), ldc);
  float worst = 0;
  for (ptrdiff_t j = 0; j < N; ++j)
    for (ptrdiff_t i = 0; i < ldc; ++i) {
      const float d = std::abs(C[i + j * ldc] - C_ref[i + j * ldc]);
      if (i >= M) ASSERT_EQ(d, 0.0f) << "wrote padding row " << i;  // rows beyond M untouched
      worst = std::max(worst, d);
    }
  EXPECT_LE(worst, 4e-5f * std::sqrt(float(K)) + 1e-6f) << "max |fast - ref|";
}

INSTANTIATE_TEST_SUITE_P(
    Shapes, GemmFastVsRef,
    ::testing::Values(GemmCase{256, 256, 256, false, false, 0.0f}, GemmCase{256, 256, 256, false, true, 1.0f},
                      GemmCase{256, 256, 256, true, false, 0.0f}, GemmCase{256, 32, 15, false, false, 0.0f},
                      GemmCase{33, 13, 7, true, true, 0.5f}, GemmCase{1, 1, 1, false, false, 1.0f},
                      GemmCase{12, 256, 256, false, false, 0.0f}, GemmCase{300, 50, 600, false, true, 1.0f},
                      GemmCase{31, 11, 513, true, false, 0.0f}, GemmCase{64, 24, 0, false, false, 0.5f}));

// The fused epilogue (bias, activation) against the reference twin, and bit for bit against
// the unfused sequence it replaces: C = bias 1^T, C += A B, then activation_forward. Shapes
// cover the native kernel (M >= 16), Eigen's (M < 16), ragged tiles, K over one block (the
// bias must join once and the activation only after the last block) and K = 0.
struct EpilogueCase {
  int M, N, K;
  Activation f;
};
class GemmEpilogueFused : public ::testing::TestWithParam<EpilogueCase> {};

TEST_P(GemmEpilogueFused, MatchesRefAndTheUnfusedPasses) {
  const auto [M, N, K, f] = GetParam();
  const ptrdiff_t lda = M + 1, ldb = K + 2, ldc = M + 5;
  std::vector<float> A(lda * std::max(K, 1)), B(ldb * N), bias(M), C(ldc * N, std::nanf(""));
  fill_uniform(A.data(), A.size(), -0.3f, 0.3f, 4, 1, 0);
  fill_uniform(B.data(), B.size(), -1, 1, 4, 2, 0);
  fill_uniform(bias.data(), bias.size(), -2, 2, 4, 3, 0);
  std::vector<float> C_ref = C, C_unfused(ldc * N, 0.0f);
  const GemmEpilogue epi{bias.data(), f};
  sgemm(M, N, K, A.data(), 1, lda, B.data(), 1, ldb, 0.0f, C.data(), ldc, 2, epi);
  sgemm_ref(M, N, K, A.data(), 1, lda, B.data(), 1, ldb, 0.0f, C_ref.data(), ldc, epi);
  for (ptrdiff_t j = 0; j < N; ++j)
    for (ptrdiff_t i = 0; i < M; ++i) C_unfused[i + j * ldc] = bias[i];
  sgemm(M, N, K, A.data(), 1, lda, B.data(), 1, ldb, 1.0f, C_unfused.data(), ldc, 2);
  activation_forward(C_unfused.data(), ldc, M, N, f);
  float worst = 0;
  for (ptrdiff_t j = 0; j < N; ++j)
    for (ptrdiff_t i = 0; i < M; ++i) {
      const float c = C[i + j * ldc];
      worst = std::max(worst, std::abs(c - C_ref[i + j * ldc]));
      ASSERT_EQ(c, C_unfused[i + j * ldc]) << "fused differs from unfused at (" << i << ", " << j << ")";
    }
  EXPECT_LE(worst, 4e-5f * std::sqrt(float(K) + 1) + 3e-7f) << "max |fast - ref|";
}

INSTANTIATE_TEST_SUITE_P(Shapes, GemmEpilogueFused,
                         ::testing::Values(EpilogueCase{256, 256, 256, Activation::kTanh},
                                           EpilogueCase{256, 256, 6, Activation::kTanh},
                                           EpilogueCase{40, 37, 300, Activation::kTanh},
                                           EpilogueCase{834, 30, 834, Activation::kRelu},
                                           EpilogueCase{64, 13, 19, Activation::kIdentity},
                                           EpilogueCase{4, 256, 256, Activation::kTanh},
                                           EpilogueCase{1, 9, 256, Activation::kRelu},
                                           EpilogueCase{20, 5, 0, Activation::kTanh}));

TEST(Gemm, BitIdenticalAcrossThreadCounts) {
  const int M = 256, N = 200, K = 256;
  std::vector<float> A(M * K), B(K * N);
  fill_uniform(A.data(), A.size(), -1, 1, 2, 1, 0);
  fill_uniform(B.data(), B.size(), -1, 1, 2, 2, 0);
  auto run = [&](int threads) {
    std::vector<float> C(M * N);
    sgemm(M, N, K, A.data(), 1, M, B.data(), 1, K, 0.0f, C.data(), M, threads);
    return hash_bytes(C.data(), C.size() * sizeof(float));
  };
  EXPECT_EQ(run(1), run(2));
  EXPECT_EQ(run(1), run(3));
}

TEST(Gemm, BetaZeroIgnoresGarbageInC) {
  std::vector<float> A(4, 1.0f), B(4, 1.0f), C(4, std::nanf(""));
  sgemm(2, 2, 2, A.data(), 1, 2, B.data(), 1, 2, 0.0f, C.data(), 2);
  for (float c : C) EXPECT_EQ(c, 2.0f);
}

}  // namespace
}  // namespace qmp::kernels
