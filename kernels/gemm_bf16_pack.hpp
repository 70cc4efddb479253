// Internal to gemm_bf16.cpp and gemm_amx.cpp (both built with -mavx512bf16): fp32 -> bf16
// conversion in packing order, and the A-operand packing both kernels share.
#pragma once

#if !defined(__AVX512BF16__)
#error "gemm_bf16_pack.hpp is only for sources compiled with -mavx512bf16"
#endif

#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "kernels/dense.hpp"
#include "kernels/gemm_tile.hpp"

namespace qmp::kernels {
namespace {

// 32 floats (lo = elements 0-15, hi = 16-31) to 32 bf16 in the same order.
[[gnu::always_inline]] inline __m512i cvt32(__m512 lo, __m512 hi) {
  return reinterpret_cast<__m512i>(_mm512_cvtne2ps_pbh(hi, lo));
}

// [x_0 .. x_15, y_0 .. y_15] (bf16) -> [x_0, y_0, x_1, y_1, ...]: pairs along k.
[[gnu::always_inline]] inline __m512i interleave_pairs(__m512i v) {
  const __m512i idx = _mm512_set_epi16(31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7, 22, 6,
                                       21, 5, 20, 4, 19, 3, 18, 2, 17, 1, 16, 0);
  return _mm512_permutexvar_epi16(idx, v);
}

// Lines l < live of up to 16 (line l: the floats x0[l * stride + 0 .. 31], of which the first
// kleft are in the depth block), converted to bf16 pair words and transposed: r[q] then holds
// pair q of lines 0-15, zeros past `live` or past the block.
[[gnu::always_inline]] inline void pair_words_transposed(__m512 r[16], const float* x0, ptrdiff_t stride, int live, ptrdiff_t kleft) {
  for (int l = 0; l < 16; ++l) {
    if (l < live) {
      const float* x = x0 + l * stride;
      r[l] = _mm512_castsi512_ps(
          cvt32(_mm512_maskz_loadu_ps(first(kleft), x), _mm512_maskz_loadu_ps(first(kleft - 16), x + 16)));
    } else {
      r[l] = _mm512_setzero_ps();
    }
  }
  transpose_16x16_regs(r);
}

// Packs rows [i0, i0 + mc) x depth [k0, k0 + kc) of A into 32-row panels of k pairs:
// panel[p * 64 + 2 r + e] = A(r, k0 + 2p + e), so a zmm load is 16 rows' pairs (vdpbf16ps' A)
// and 16 consecutive pairs at a 128-byte stride are an AMX B tile. Ragged rows, the odd last k
// and the pairs from (kc + 1) / 2 up to kp_stride (AMX pads depth to 16 pairs) are zeros.
inline void pack_a_bf16(uint16_t* __restrict dst, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, ptrdiff_t i0,
                        ptrdiff_t mc, ptrdiff_t k0, ptrdiff_t kc, ptrdiff_t kp_stride) {
  constexpr int kMR = 32;
  const ptrdiff_t kp = (kc + 1) / 2;
  for (ptrdiff_t ip = 0; ip < mc; ip += kMR) {
    const int rows = int(std::min<ptrdiff_t>(kMR, mc - ip));
    uint16_t* panel = dst + ip * kp_stride * 2;
    std::memset(panel + kp * 64, 0, size_t(kp_stride - kp) * 64 * sizeof(uint16_t));
    const float* a = A + (i0 + ip) * rs_a + k0 * cs_a;
    if (rs_a == 1) {
      // Column-major A (weights in the forward, dY in dW): each k is `rows` contiguous floats.
      const __mmask16 m[2] = {lo_mask(rows), hi_mask(rows)};
      for (ptrdiff_t p = 0; p < kp; ++p) {
        const float* x = a + 2 * p * cs_a;
        const bool two = 2 * p + 1 < kc;
        for (int h = 0; h < 2; ++h) {
          const __m512 lo = _mm512_maskz_loadu_ps(m[h], x + 16 * h);
          const __m512 hi = two ? _mm512_maskz_loadu_ps(m[h], x + cs_a + 16 * h) : _mm512_setzero_ps();
          _mm512_storeu_si512(panel + p * 64 + 32 * h, interleave_pairs(cvt32(lo, hi)));
        }
      }
    } else if (cs_a == 1) {
      // Row-major A (W^T in dX = W^T dY): a row's pairs are contiguous, so 16 rows x 16 pairs
      // are converted as rows and transposed as 32-bit elements.
      for (int h = 0; h < 2; ++h) {
        for (ptrdiff_t p0 = 0; p0 < kp; p0 += 16) {
          __m512 r[16];
          pair_words_transposed(r, a + 16 * h * rs_a + 2 * p0, rs_a, rows - 16 * h, kc - 2 * p0);
          const ptrdiff_t np = std::min<ptrdiff_t>(16, kp - p0);
          for (ptrdiff_t q = 0; q < np; ++q) _mm512_storeu_ps(panel + (p0 + q) * 64 + 32 * h, r[q]);
        }
      }
    } else {
      alignas(64) float lo[16], hi[16];
      for (ptrdiff_t p = 0; p < kp; ++p)
        for (int h = 0; h < 2; ++h) {
          for (int i = 0; i < 16; ++i) {
            const int row = 16 * h + i;
            const bool two = 2 * p + 1 < kc;
            lo[i] = row < rows ? a[row * rs_a + 2 * p * cs_a] : 0.0f;
            hi[i] = row < rows && two ? a[row * rs_a + (2 * p + 1) * cs_a] : 0.0f;
          }
          _mm512_storeu_si512(panel + p * 64 + 32 * h, interleave_pairs(cvt32(_mm512_load_ps(lo), _mm512_load_ps(hi))));
        }
    }
  }
}

// A whole A operand packed once (kernels/packed_weights.hpp: a weight matrix, refreshed after
// each optimiser step, not per product). Both bf16 kernels block A the same way, depth blocks of
// kPackKC and row blocks of kPackMC, in that loop order, each block a pack_a_bf16 image with its
// pairs padded to whole 16-pair AMX tiles; the AVX512-BF16 kernel reads the first (kc + 1) / 2.
constexpr ptrdiff_t kPackKC = 512, kPackMC = 256, kPackTilePairs = 16;
inline ptrdiff_t packed_pair_stride(ptrdiff_t kc) { return round_up((kc + 1) / 2, kPackTilePairs); }
inline ptrdiff_t packed_block_elements(ptrdiff_t mc, ptrdiff_t kc) { return round_up(mc, 32) * packed_pair_stride(kc) * 2; }

inline ptrdiff_t packed_a_elements(ptrdiff_t M, ptrdiff_t K) {
  ptrdiff_t n = 0;
  for (ptrdiff_t pc = 0; pc < K; pc += kPackKC)
    for (ptrdiff_t ic = 0; ic < M; ic += kPackMC) n += packed_block_elements(std::min(kPackMC, M - ic), std::min(kPackKC, K - pc));
  return n;
}

inline void pack_a_whole(uint16_t* dst, ptrdiff_t M, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a) {
  for (ptrdiff_t pc = 0; pc < K; pc += kPackKC) {
    const ptrdiff_t kc = std::min(kPackKC, K - pc);
    for (ptrdiff_t ic = 0; ic < M; ic += kPackMC) {
      const ptrdiff_t mc = std::min(kPackMC, M - ic);
      pack_a_bf16(dst, A, rs_a, cs_a, ic, mc, pc, kc, packed_pair_stride(kc));
      dst += packed_block_elements(mc, kc);
    }
  }
}

}  // namespace
}  // namespace qmp::kernels
