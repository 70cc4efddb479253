#include "kernels/gemm.hpp"

#include "kernels/cpu.hpp"
#include "kernels/dense.hpp"
#include "kernels/gemm_kernels.hpp"
#include "kernels/linear.hpp"

namespace qmp::kernels {

void sgemm_ref(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, const float* B,
               ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, GemmEpilogue epilogue) {
  for (ptrdiff_t j = 0; j < N; ++j)
    for (ptrdiff_t i = 0; i < M; ++i) {
      double s = epilogue.bias ? double(epilogue.bias[i]) : 0.0;
      for (ptrdiff_t k = 0; k < K; ++k) s += double(A[i * rs_a + k * cs_a]) * double(B[k * rs_b + j * cs_b]);
      float& c = C[i + j * ldc];
      c = beta == 0.0f ? float(s) : float(s + double(beta) * c);
    }
  activation_forward_ref(C, ldc, M, N, epilogue.f);
}

namespace {
// Eigen, for the shapes the packed kernel does not suit. Operands are mapped with a unit
// inner stride (as the matrix or its transpose) so that Eigen can vectorise: a map with a
// dynamic inner stride silently takes Eigen's scalar path.
template <class AOp, class BOp>
void eigen_product(const AOp& a, const BOp& b, float beta, float* C, ptrdiff_t M, ptrdiff_t N, ptrdiff_t ldc) {
  auto c = map(C, M, N, ldc);
  if (beta == 0.0f) {
    c.noalias() = a * b;
  } else {
    if (beta != 1.0f) c *= beta;
    c.noalias() += a * b;
  }
}

template <class AOp>
void eigen_product_b(const AOp& a, ptrdiff_t N, ptrdiff_t K, const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b,
                     float beta, float* C, ptrdiff_t M, ptrdiff_t ldc) {
  using Stride = Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>;
  if (rs_b == 1) eigen_product(a, cmap(B, K, N, cs_b), beta, C, M, N, ldc);
  else if (cs_b == 1) eigen_product(a, cmap(B, N, K, rs_b).transpose(), beta, C, M, N, ldc);
  else eigen_product(a, Eigen::Map<const Mat<float>, Eigen::Unaligned, Stride>(B, K, N, Stride(cs_b, rs_b)), beta, C, M, N, ldc);
}

void sgemm_eigen(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, const float* B,
                 ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, GemmEpilogue epilogue) {
  configure_eigen();
  if (epilogue.bias) {  // C = bias 1^T + beta C, then the product accumulates into it
    const Eigen::Map<const Eigen::VectorXf> bias(epilogue.bias, M);
    auto c = map(C, M, N, ldc);
    for (ptrdiff_t j = 0; j < N; ++j) c.col(j) = beta == 0.0f ? bias : (bias + beta * c.col(j)).eval();
    beta = 1.0f;
  }
  using Stride = Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>;
  if (rs_a == 1) eigen_product_b(cmap(A, M, K, cs_a), N, K, B, rs_b, cs_b, beta, C, M, ldc);
  else if (cs_a == 1) eigen_product_b(cmap(A, K, M, rs_a).transpose(), N, K, B, rs_b, cs_b, beta, C, M, ldc);
  else eigen_product_b(Eigen::Map<const Mat<float>, Eigen::Unaligned, Stride>(A, M, K, Stride(cs_a, rs_a)), N, K, B, rs_b, cs_b, beta, C, M, ldc);
  activation_forward(C, ldc, M, N, epilogue.f);
}
}  // namespace

bool sgemm_is_native() { return cpu_info().avx512; }

void sgemm(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, const float* B,
           ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads, GemmEpilogue epilogue) {
  if (M <= 0 || N <= 0) return;
  if (K <= 0) {
    for (ptrdiff_t j = 0; j < N; ++j)
      for (ptrdiff_t i = 0; i < M; ++i)
        C[i + j * ldc] = (beta == 0.0f ? 0.0f : beta * C[i + j * ldc]) + (epilogue.bias ? epilogue.bias[i] : 0.0f);
    activation_forward(C, ldc, M, N, epilogue.f);
    return;
  }
  // Below 16 rows most of a 32-row tile would be padding: those go to the small-rows kernel
  // (bench/kernels/gemm_bench.cpp, BM_SmallRows), or to Eigen for B with no unit stride.
  if (M < 16 && cpu_info().avx512 &&
      detail::sgemm_small_rows_avx512(M, N, K, A, rs_a, cs_a, B, rs_b, cs_b, beta, C, ldc, epilogue))
    return;
  if (M < 16 || !cpu_info().avx512) {
    sgemm_eigen(M, N, K, A, rs_a, cs_a, B, rs_b, cs_b, beta, C, ldc, epilogue);
    return;
  }
  detail::sgemm_avx512(M, N, K, A, rs_a, cs_a, B, rs_b, cs_b, beta, C, ldc, threads, epilogue);
}

}  // namespace qmp::kernels
