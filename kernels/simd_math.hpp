// Elementwise math on 16 floats at a time (AVX-512), shared by the GEMM's fused epilogue and
// the activation passes so both give bit-identical results.
#pragma once

#if defined(__AVX512F__)
#include <immintrin.h>

namespace qmp::kernels::simd {

// tanh of 16 floats as x P(x^2) / Q(x^2), degrees 13 / 6: Eigen 3.4's generic_fast_tanh_float
// coefficients divided by Q's constant term, so that P starts 0.99999988 x and Q starts 1 (a
// denormal x then comes back as x, not as x rounded and scaled by 200). 16 vector operations and
// a divide, no exp: 1.8x the throughput of the expm1-based form it replaced on AMD Zen 5
// (BM_TanhForward; that CPU's divider keeps up). It is most of the cost of a few-input layer and
// part of every hidden layer's epilogue.
// Error against std::tanh over every float (checked exhaustively): at most 3.4e-7 absolute
// (2.8 float ulps of 1) and 2.9 ulps relative below |y| = 0.5; never above 1 in magnitude.
// x is clamped to +-8.08405304, the largest float below the rational's first excursion above 1
// where it gives exactly 1, so +-inf gives +-1. The clamp takes x as its second operand: NaN
// propagates (blow-up detection relies on it).
inline __m512 tanh16(__m512 x) {
  const __m512 c = _mm512_set1_ps(8.08405304f);
  x = _mm512_max_ps(_mm512_sub_ps(_mm512_setzero_ps(), c), _mm512_min_ps(c, x));
  const __m512 x2 = _mm512_mul_ps(x, x);
  __m512 p = _mm512_set1_ps(-5.64167616e-14f);
  p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(4.08741721e-11f));
  p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(-1.75837886e-08f));
  p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(1.04674991e-05f));
  p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(0.00303609832f));
  p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(0.130225539f));
  p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(0.999999881f));
  p = _mm512_mul_ps(p, x);
  __m512 q = _mm512_set1_ps(0.000244866096f);
  q = _mm512_fmadd_ps(q, x2, _mm512_set1_ps(0.0242227633f));
  q = _mm512_fmadd_ps(q, x2, _mm512_set1_ps(0.463558376f));
  q = _mm512_fmadd_ps(q, x2, _mm512_set1_ps(1.0f));
  return _mm512_div_ps(p, q);
}


// max(x, 0), with NaN giving 0 as the scalar `x > 0 ? x : 0` does.
inline __m512 relu16(__m512 x) { return _mm512_max_ps(x, _mm512_setzero_ps()); }

}  // namespace qmp::kernels::simd

#endif
