#include "kernels/gemm.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <tuple>
#include <vector>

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
