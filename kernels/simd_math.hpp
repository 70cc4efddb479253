// Elementwise math on 16 floats at a time (AVX-512), shared by the GEMM's fused epilogue and
// the activation passes so both give bit-identical results.
#pragma once

#if defined(__AVX512F__)
#include <immintrin.h>

namespace qmp::kernels::simd {

// tanh of 16 floats: tanh|x| = e / (e + 2) with e = expm1(2|x|), and the sign put back.
// expm1(u) = 2^n (1 + expm1(r)) - 1 with u = n ln2 + r, |r| <= ln2 / 2, and expm1(r) from its
// Taylor series through r^7 (remainder below 6e-9), so small |x| keeps its relative accuracy
// (no 1 - 2 / (1 + e^2x) cancellation). The division is rcp14 plus one Newton step: Eigen's
// tanh spent most of its time in vdivps. NaN propagates; +-inf gives +-1.
inline __m512 tanh16(__m512 x) {
  const __m512 one = _mm512_set1_ps(1.0f), two = _mm512_set1_ps(2.0f);
  const __m512 sign = _mm512_and_ps(x, _mm512_set1_ps(-0.0f));
  const __m512 ax = _mm512_andnot_ps(_mm512_set1_ps(-0.0f), x);
  // tanh(10) rounds to 1 in float; min(c, u) returns u when u is NaN.
  const __m512 u = _mm512_min_ps(_mm512_set1_ps(20.0f), _mm512_add_ps(ax, ax));
  const __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(u, _mm512_set1_ps(1.44269504088896341f)),
                                        _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693145751953125f), u);  // ln2 split hi + lo
  r = _mm512_fnmadd_ps(n, _mm512_set1_ps(1.42860682030941723212e-6f), r);
  __m512 p = _mm512_set1_ps(1.0f / 5040);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 720));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 120));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 24));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 6));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(0.5f));
  const __m512 em1_r = _mm512_fmadd_ps(_mm512_mul_ps(r, r), p, r);
  const __m512 two_n = _mm512_scalef_ps(one, n);
  const __m512 e = _mm512_fmadd_ps(two_n, em1_r, _mm512_sub_ps(two_n, one));
  const __m512 d = _mm512_add_ps(e, two);
  __m512 inv = _mm512_rcp14_ps(d);
  inv = _mm512_mul_ps(inv, _mm512_fnmadd_ps(d, inv, two));
  return _mm512_or_ps(_mm512_mul_ps(e, inv), sign);
}


// max(x, 0), with NaN giving 0 as the scalar `x > 0 ? x : 0` does.
inline __m512 relu16(__m512 x) { return _mm512_max_ps(x, _mm512_setzero_ps()); }

}  // namespace qmp::kernels::simd

#endif
