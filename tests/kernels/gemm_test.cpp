#include "kernels/gemm.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <tuple>
#include <vector>

#include "kernels/cpu.hpp"
#include "kernels/gemm_kernels.hpp"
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
      if (i >= M) {  // rows beyond M untouched
        ASSERT_EQ(d, 0.0f) << "wrote padding row " << i;
      }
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

// The small-rows kernel (M < 16: output layers and their gradients) called directly, against
// the reference on every row count, ragged N and K (16-lane tails), both layouts of A and B,
// beta and the epilogue. B's padding past K and C's rows past M hold NaN: a kernel that reads
// the one or writes the other fails.
TEST(GemmSmallRows, AgreesWithRefOnEveryRowCount) {
  if (!cpu_info().avx512) GTEST_SKIP() << "no AVX-512 on this CPU: the small-rows kernel is not used here";
  int cases = 0;
  for (int M = 1; M <= detail::kSmallRowsMax; ++M)
    for (int N : {1, 7, 17, 70})
      for (int K : {1, 15, 16, 33, 256})
        for (int layout = 0; layout < 4; ++layout) {
          const bool at = layout & 1, bt = layout & 2;
          const float beta = (M + N + K) % 3 == 0 ? 0.5f : 0.0f;
          const ptrdiff_t lda = (at ? K : M) + 3, ldb = (bt ? N : K) + 5, ldc = M + 2;
          std::vector<float> A(lda * (at ? M : K)), B(ldb * (bt ? K : N), std::nanf("")), bias(M);
          std::vector<float> C(ldc * N, std::nanf(""));
          fill_uniform(A.data(), A.size(), -1, 1, 7, uint64_t(M), uint64_t(K));
          for (ptrdiff_t c = 0; c < (bt ? K : N); ++c)  // B's live part only: padding stays NaN
            fill_uniform(B.data() + c * ldb, bt ? N : K, -1, 1, 7, 100 + uint64_t(c), uint64_t(N));
          fill_uniform(bias.data(), M, -1, 1, 7, 999, 0);
          for (ptrdiff_t j = 0; j < N; ++j)
            for (ptrdiff_t i = 0; i < M; ++i) C[i + j * ldc] = 0.25f * float(i - j);
          std::vector<float> C_ref = C;
          const ptrdiff_t rs_a = at ? lda : 1, cs_a = at ? 1 : lda, rs_b = bt ? ldb : 1, cs_b = bt ? 1 : ldb;
          const GemmEpilogue epi{layout == 1 ? nullptr : bias.data(), layout == 2 ? Activation::kTanh : Activation::kIdentity};
          ASSERT_TRUE(detail::sgemm_small_rows_avx512(M, N, K, A.data(), rs_a, cs_a, B.data(), rs_b, cs_b, beta,
                                                      C.data(), ldc, epi));
          sgemm_ref(M, N, K, A.data(), rs_a, cs_a, B.data(), rs_b, cs_b, beta, C_ref.data(), ldc, epi);
          for (ptrdiff_t j = 0; j < N; ++j)
            for (ptrdiff_t i = 0; i < ldc; ++i) {
              const float c = C[i + j * ldc];
              if (i >= M) {
                ASSERT_TRUE(std::isnan(c)) << "wrote padding row " << i;
                continue;
              }
              ASSERT_NEAR(c, C_ref[i + j * ldc], 4e-5f * std::sqrt(float(K)) + 1e-6f)
                  << "M " << M << " N " << N << " K " << K << " layout " << layout << " at (" << i << ", " << j << ")";
            }
          ++cases;
        }
  EXPECT_EQ(cases, detail::kSmallRowsMax * 4 * 5 * 4);
}

TEST(GemmSmallRows, DeclinesShapesItDoesNotCover) {
  if (!cpu_info().avx512) GTEST_SKIP() << "no AVX-512 on this CPU";
  std::vector<float> A(64, 1.0f), B(64, 1.0f), C(64, 7.0f);
  EXPECT_FALSE(detail::sgemm_small_rows_avx512(16, 2, 2, A.data(), 1, 16, B.data(), 1, 2, 0.0f, C.data(), 16, {}));
  EXPECT_FALSE(detail::sgemm_small_rows_avx512(2, 2, 2, A.data(), 1, 2, B.data(), 2, 3, 0.0f, C.data(), 2, {}));
  for (float c : C) EXPECT_EQ(c, 7.0f);
}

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
