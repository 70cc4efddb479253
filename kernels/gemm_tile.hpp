// Internal to the per-ISA GEMM sources (gemm_avx512.cpp, gemm_bf16.cpp, gemm_amx.cpp): the
// register transpose and the fused epilogue every micro-kernel ends with. Each of those files
// is compiled with its own -m flags, so everything here has internal linkage: one copy per file,
// built for that file's ISA.
#pragma once

#if !defined(__AVX512F__)
#error "gemm_tile.hpp is only for sources compiled with AVX-512 flags"
#endif

#include <immintrin.h>
#include <omp.h>

#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <vector>

#include "kernels/activation.hpp"
#include "kernels/profile.hpp"
#include "kernels/simd_math.hpp"

namespace qmp::kernels {
namespace {

// The tile's epilogue: bias (the tile's rows, or null) and f (kIdentity until the last block
// of depth).
struct TileEpilogue {
  const float* bias;
  Activation f;
};

// r[c] <- column c of the 16 x 16 matrix whose rows are r[0..15] (32-bit elements): four
// rounds of in-lane unpacks and cross-lane shuffles (64 shuffles; gathers measured 3x slower).
[[gnu::always_inline]] inline void transpose_16x16_regs(__m512 r[16]) {
  __m512 t[16];
  for (int i = 0; i < 8; ++i) {
    t[2 * i] = _mm512_unpacklo_ps(r[2 * i], r[2 * i + 1]);
    t[2 * i + 1] = _mm512_unpackhi_ps(r[2 * i], r[2 * i + 1]);
  }
  // In each lane L, r[4g + m] now holds column 4L + m of rows 4g .. 4g + 3.
  for (int g = 0; g < 4; ++g) {
    r[4 * g + 0] = _mm512_shuffle_ps(t[4 * g], t[4 * g + 2], 0x44);
    r[4 * g + 1] = _mm512_shuffle_ps(t[4 * g], t[4 * g + 2], 0xEE);
    r[4 * g + 2] = _mm512_shuffle_ps(t[4 * g + 1], t[4 * g + 3], 0x44);
    r[4 * g + 3] = _mm512_shuffle_ps(t[4 * g + 1], t[4 * g + 3], 0xEE);
  }
  // Gather the four row groups' lanes so each register is one column.
  for (int m = 0; m < 4; ++m) {
    t[m] = _mm512_shuffle_f32x4(r[m], r[4 + m], 0x88);
    t[4 + m] = _mm512_shuffle_f32x4(r[m], r[4 + m], 0xDD);
    t[8 + m] = _mm512_shuffle_f32x4(r[8 + m], r[12 + m], 0x88);
    t[12 + m] = _mm512_shuffle_f32x4(r[8 + m], r[12 + m], 0xDD);
  }
  for (int m = 0; m < 4; ++m) {
    r[m] = _mm512_shuffle_f32x4(t[m], t[8 + m], 0x88);
    r[8 + m] = _mm512_shuffle_f32x4(t[m], t[8 + m], 0xDD);
    r[4 + m] = _mm512_shuffle_f32x4(t[4 + m], t[12 + m], 0x88);
    r[12 + m] = _mm512_shuffle_f32x4(t[4 + m], t[12 + m], 0xDD);
  }
}

// dst[c * ld_dst + r] = src[r * ld_src + c] for r, c < 16.
[[gnu::always_inline]] inline void transpose_16x16(float* dst, ptrdiff_t ld_dst, const float* src, ptrdiff_t ld_src) {
  __m512 r[16];
  for (int i = 0; i < 16; ++i) r[i] = _mm512_loadu_ps(src + i * ld_src);
  transpose_16x16_regs(r);
  for (int c = 0; c < 16; ++c) _mm512_storeu_ps(dst + c * ld_dst, r[c]);
}

// The first n of 16 lanes (none for n <= 0, all for n >= 16): a ragged tail's mask.
[[gnu::always_inline]] inline __mmask16 first(ptrdiff_t n) {
  return n >= 16 ? __mmask16(0xFFFF) : n <= 0 ? __mmask16(0) : __mmask16((1u << n) - 1);
}

// Row masks of a 32-row tile with `rows` live rows.
[[gnu::always_inline]] inline __mmask16 lo_mask(int rows) {
  return rows >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << rows) - 1);
}
[[gnu::always_inline]] inline __mmask16 hi_mask(int rows) {
  return rows >= 32 ? __mmask16(0xFFFF) : rows <= 16 ? __mmask16(0) : __mmask16((1u << (rows - 16)) - 1);
}

// C[0:rows, 0:cols] = f(acc + beta C + bias) for a 32 x kNC tile whose rows 0-15 of column j
// are in c0[j] and rows 16-31 in c1[j]. f is the same vector code as activation_forward's, so
// fused and unfused results are bit-identical.
template <int kNC>
[[gnu::always_inline]] inline void store_tile(const __m512* c0, const __m512* c1, float* C, ptrdiff_t ldc,
                                              float beta, int rows, int cols, TileEpilogue epi) {
  const __mmask16 m0 = lo_mask(rows), m1 = hi_mask(rows);
  const __m512 vb = _mm512_set1_ps(beta);
  const __m512 bias0 = epi.bias ? _mm512_maskz_loadu_ps(m0, epi.bias) : _mm512_setzero_ps();
  const __m512 bias1 = epi.bias ? _mm512_maskz_loadu_ps(m1, epi.bias + 16) : _mm512_setzero_ps();
#pragma GCC unroll 16
  for (int j = 0; j < kNC; ++j) {
    if (j >= cols) break;
    float* cj = C + j * ldc;
    __m512 r0 = c0[j], r1 = c1[j];
    if (beta != 0.0f) {
      r0 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m0, cj), r0);
      r1 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m1, cj + 16), r1);
    }
    if (epi.bias) {
      r0 = _mm512_add_ps(r0, bias0);
      r1 = _mm512_add_ps(r1, bias1);
    }
    if (epi.f == Activation::kTanh) {
      r0 = simd::tanh16(r0);
      r1 = simd::tanh16(r1);
    } else if (epi.f == Activation::kRelu) {
      r0 = simd::relu16(r0);
      r1 = simd::relu16(r1);
    }
    _mm512_mask_storeu_ps(cj, m0, r0);
    _mm512_mask_storeu_ps(cj + 16, m1, r1);
  }
}

// Runs columns(j0, n) over the columns [0, N) of C: on the calling thread, or split in whole
// tiles of tile_n columns across up to `threads` OpenMP threads when called outside a parallel
// region and the product is big enough to pay for the fork (M N K >= 1e6). A tile's arithmetic
// does not depend on which thread computes it, so neither does the result.
template <class Columns>
void for_column_tiles(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, ptrdiff_t tile_n, int threads, Columns&& columns) {
  const ptrdiff_t tiles = (N + tile_n - 1) / tile_n;
  const int nt = (threads > 1 && !omp_in_parallel() && tiles >= 2 && double(M) * N * K >= 1e6)
                     ? int(std::min<ptrdiff_t>(threads, tiles)) : 1;
  if (nt == 1) {
    columns(ptrdiff_t(0), N);
    return;
  }
  const profile::Region region("gemm.split");
#pragma omp parallel num_threads(nt)
  {
    const profile::ThreadWork work;
    // Split by the threads OpenMP started (OMP_DYNAMIC or a thread limit may give fewer).
    const int t = omp_get_thread_num(), team = omp_get_num_threads();
    const ptrdiff_t t0 = tiles * t / team, t1 = tiles * (t + 1) / team;
    const ptrdiff_t j0 = t0 * tile_n, j1 = std::min(N, t1 * tile_n);
    if (j1 > j0) columns(j0, j1 - j0);
  }
}

// A thread's packed panels of A and B, element types per kernel; one set per thread per file.
template <class TA, class TB>
struct PackBuffers {
  std::vector<TA, Eigen::aligned_allocator<TA>> a;
  std::vector<TB, Eigen::aligned_allocator<TB>> b;
};
template <class TA, class TB>
PackBuffers<TA, TB>& thread_pack_buffers() {
  thread_local PackBuffers<TA, TB> buf;
  return buf;
}

// Grows a thread's pack buffer, never shrinks it: resizing down and up between products of
// different shapes re-zeroed it every time (a memset per product).
template <class V>
void grow(V& v, ptrdiff_t size) {
  if (v.size() < static_cast<size_t>(size)) v.resize(static_cast<size_t>(size));
}

}  // namespace
}  // namespace qmp::kernels
