// FP32 products with fewer than 16 rows: the networks' output layers (a critic's 1-row head, an
// actor's 2 x act rows), their weight gradients, and the input gradient of a few-input layer.
// A 32-row register tile would be mostly padding there, and Eigen's paths for these shapes
// reached 3-10 GFLOP/s (bench/kernels/gemm_bench.cpp, BM_SmallRows). Each element of C is a
// dot product over k accumulated in a fixed order, so results do not depend on the thread count.
//
//   B column-major (rs_b = 1): C's rows x a few columns of B at a time, 16 k per FMA, and one
//     horizontal sum per element. A is copied once per call into rows padded to 16 k.
//   B row-major (cs_b = 1): 16 columns of C per register, A(i, k) broadcast.
//
// Compiled with the AVX-512 flags (kernels/CMakeLists.txt); called only when cpu_info().avx512.
#include <immintrin.h>

#include <algorithm>
#include <array>
#include <utility>
#include <vector>

#include "kernels/dense.hpp"
#include "kernels/gemm_kernels.hpp"
#include "kernels/gemm_tile.hpp"
#include "kernels/linear.hpp"

namespace qmp::kernels::detail {
namespace {

constexpr int kMaxAccumulators = 20;  // of 32 zmm registers; the rest hold B and A

// C(i, j) = beta C(i, j) + bias(i) + s, the epilogue before the activation.
inline void finish(float* c, float s, float beta, const float* bias, ptrdiff_t i) {
  float v = beta == 0.0f ? s : s + beta * *c;
  if (bias) v += bias[i];
  *c = v;
}

// B column-major: columns [j0, j0 + kNB) of C, every row, from the padded rows of A (at, kp
// floats each, zeros past K).
template <int kM, int kNB>
void columns_by_depth(ptrdiff_t K, const float* at, ptrdiff_t kp, const float* B, ptrdiff_t cs_b, ptrdiff_t j0,
                      float beta, float* C, ptrdiff_t ldc, const float* bias) {
  __m512 acc[kM][kNB];
#pragma GCC unroll 16
  for (int i = 0; i < kM; ++i)
#pragma GCC unroll 8
    for (int c = 0; c < kNB; ++c) acc[i][c] = _mm512_setzero_ps();
  for (ptrdiff_t k = 0; k < K; k += 16) {
    // Past K, B may hold anything (NaN times A's zero padding is NaN): masked loads.
    const __mmask16 m = first(K - k);
    __m512 b[kNB];
#pragma GCC unroll 8
    for (int c = 0; c < kNB; ++c) b[c] = _mm512_maskz_loadu_ps(m, B + k + (j0 + c) * cs_b);
#pragma GCC unroll 16
    for (int i = 0; i < kM; ++i) {
      const __m512 a = _mm512_load_ps(at + i * kp + k);
#pragma GCC unroll 8
      for (int c = 0; c < kNB; ++c) acc[i][c] = _mm512_fmadd_ps(a, b[c], acc[i][c]);
    }
  }
#pragma GCC unroll 8
  for (int c = 0; c < kNB; ++c)
#pragma GCC unroll 16
    for (int i = 0; i < kM; ++i)
      finish(C + i + (j0 + c) * ldc, _mm512_reduce_add_ps(acc[i][c]), beta, bias, i);
}

template <int kM>
void small_rows_by_depth(ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, const float* B,
                         ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, const float* bias) {
  constexpr int kNB = std::max(1, std::min(8, kMaxAccumulators / kM));
  const ptrdiff_t kp = round_up(K, 16);
  thread_local std::vector<float, Eigen::aligned_allocator<float>> at;
  if (at.size() < size_t(kM * kp)) at.resize(size_t(kM * kp));
  for (int i = 0; i < kM; ++i) {
    float* row = at.data() + i * kp;
    for (ptrdiff_t k = 0; k < K; ++k) row[k] = A[i * rs_a + k * cs_a];
    std::fill(row + K, row + kp, 0.0f);
  }
  ptrdiff_t j = 0;
  for (; j + kNB <= N; j += kNB) columns_by_depth<kM, kNB>(K, at.data(), kp, B, cs_b, j, beta, C, ldc, bias);
  for (; j < N; ++j) columns_by_depth<kM, 1>(K, at.data(), kp, B, cs_b, j, beta, C, ldc, bias);
}

// B row-major: columns [j0, j0 + 16 kNC) of C (the last chunk masked to N), every row.
template <int kM, int kNC>
void columns_by_width(ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, const float* B,
                      ptrdiff_t rs_b, ptrdiff_t j0, float beta, float* C, ptrdiff_t ldc, const float* bias) {
  __m512 acc[kM][kNC];
  __mmask16 m[kNC];
#pragma GCC unroll 8
  for (int c = 0; c < kNC; ++c) m[c] = first(N - j0 - 16 * c);
#pragma GCC unroll 16
  for (int i = 0; i < kM; ++i)
#pragma GCC unroll 8
    for (int c = 0; c < kNC; ++c) acc[i][c] = _mm512_setzero_ps();
  for (ptrdiff_t k = 0; k < K; ++k) {
    __m512 b[kNC];
#pragma GCC unroll 8
    for (int c = 0; c < kNC; ++c) b[c] = _mm512_maskz_loadu_ps(m[c], B + k * rs_b + j0 + 16 * c);
#pragma GCC unroll 16
    for (int i = 0; i < kM; ++i) {
      const __m512 a = _mm512_set1_ps(A[i * rs_a + k * cs_a]);
#pragma GCC unroll 8
      for (int c = 0; c < kNC; ++c) acc[i][c] = _mm512_fmadd_ps(a, b[c], acc[i][c]);
    }
  }
  alignas(64) float s[16];
  for (int c = 0; c < kNC; ++c)
    for (int i = 0; i < kM; ++i) {
      _mm512_store_ps(s, acc[i][c]);
      const ptrdiff_t jc = j0 + 16 * c, n = std::min<ptrdiff_t>(16, N - jc);
      for (ptrdiff_t l = 0; l < n; ++l) finish(C + i + (jc + l) * ldc, s[l], beta, bias, i);
    }
}

template <int kM>
void small_rows_by_width(ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, const float* B,
                         ptrdiff_t rs_b, float beta, float* C, ptrdiff_t ldc, const float* bias) {
  // A power of two of 16-column chunks, so that whole passes cover the batch (256 columns).
  constexpr int kFit = std::min(8, kMaxAccumulators / kM);
  constexpr int kNC = kFit >= 8 ? 8 : kFit >= 4 ? 4 : kFit >= 2 ? 2 : 1;
  for (ptrdiff_t j = 0; j < N; j += 16 * kNC) columns_by_width<kM, kNC>(N, K, A, rs_a, cs_a, B, rs_b, j, beta, C, ldc, bias);
}

using SmallFn = void (*)(ptrdiff_t, ptrdiff_t, const float*, ptrdiff_t, ptrdiff_t, const float*, ptrdiff_t, float,
                         float*, ptrdiff_t, const float*);

template <int... kMs>
constexpr auto by_depth_table(std::integer_sequence<int, kMs...>) {
  return std::array<SmallFn, sizeof...(kMs)>{small_rows_by_depth<kMs + 1>...};
}
template <int... kMs>
constexpr auto by_width_table(std::integer_sequence<int, kMs...>) {
  return std::array<SmallFn, sizeof...(kMs)>{small_rows_by_width<kMs + 1>...};
}
constexpr auto kByDepth = by_depth_table(std::make_integer_sequence<int, kSmallRowsMax>{});
constexpr auto kByWidth = by_width_table(std::make_integer_sequence<int, kSmallRowsMax>{});

}  // namespace

bool sgemm_small_rows_avx512(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                             const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc,
                             GemmEpilogue epilogue) {
  if (M < 1 || M > kSmallRowsMax || N < 1 || K < 1) return false;
  if (rs_b == 1) kByDepth[M - 1](N, K, A, rs_a, cs_a, B, cs_b, beta, C, ldc, epilogue.bias);
  else if (cs_b == 1) kByWidth[M - 1](N, K, A, rs_a, cs_a, B, rs_b, beta, C, ldc, epilogue.bias);
  else return false;
  activation_forward(C, ldc, M, N, epilogue.f);
  return true;
}

}  // namespace qmp::kernels::detail
