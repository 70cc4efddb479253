// bf16 products with fp32 accumulation on AVX512-BF16: C = f(A B + beta C + bias) where A and B
// are rounded to bf16 (round to nearest even, the hardware's vcvtne2ps2bf16) as they are packed,
// and vdpbf16ps adds each pair of bf16 products into fp32 accumulators. Everything outside the
// product (bias, beta C, the activation) is fp32, through the same epilogue as the FP32 kernel.
//
// Layout: vdpbf16ps multiplies 32-bit lanes that each hold a pair of bf16 values along k. So the
// packed A panel holds, for each k pair p, 32 rows x (k = 2p, 2p + 1) as two zmm registers, and
// the packed B panel holds, for each p, 12 columns of (k = 2p, 2p + 1) pairs, one broadcast each.
// An odd K is padded with a zero pair element. The 32 x 12 tile and the split of whole tiles of
// columns across threads are the FP32 kernel's, so results do not depend on the thread count.
//
// Compiled with -mavx512bf16 (kernels/CMakeLists.txt); called only when cpu_info().avx512_bf16.
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "kernels/dense.hpp"
#include "kernels/gemm_kernels.hpp"
#include "kernels/gemm_bf16_pack.hpp"
#include "kernels/gemm_tile.hpp"

namespace qmp::kernels {
namespace {

constexpr int kMR = 32;  // pack_a_bf16's panel height
constexpr int kNR = 12;
constexpr ptrdiff_t kKC = 512;  // depth per block: a 32-row bf16 panel of 512 is 32 KiB (L1)
constexpr ptrdiff_t kMC = 256;

// Packs depth [k0, k0 + kc) x columns [j0, j0 + nc) of B into kNR-column panels of pairs, one
// 32-bit word per (pair, column): panel[p * kNR + c] = (B(k0 + 2p, c), B(k0 + 2p + 1, c)).
void pack_b(uint32_t* __restrict dst, const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, ptrdiff_t k0, ptrdiff_t kc,
            ptrdiff_t j0, ptrdiff_t nc) {
  const ptrdiff_t kp = (kc + 1) / 2;
  for (ptrdiff_t jp = 0; jp < nc; jp += kNR) {
    const int cols = int(std::min<ptrdiff_t>(kNR, nc - jp));
    uint32_t* panel = dst + jp * kp;
    const float* b = B + k0 * rs_b + (j0 + jp) * cs_b;
    if (rs_b == 1) {
      // Column-major B (X in the forward, dY in dX): a column's pairs are contiguous; 12
      // columns x 16 pairs are converted and transposed, then 12 words stored per pair.
      for (ptrdiff_t p0 = 0; p0 < kp; p0 += 16) {
        __m512 r[16];
        pair_words_transposed(r, b + 2 * p0, cs_b, cols, kc - 2 * p0);
        const ptrdiff_t np = std::min<ptrdiff_t>(16, kp - p0);
        for (ptrdiff_t q = 0; q < np; ++q) _mm512_mask_storeu_ps(panel + (p0 + q) * kNR, 0x0FFF, r[q]);
      }
    } else if (cs_b == 1) {
      // Row-major B (X^T in dW = dY X^T): rows k and k + 1 are 12 contiguous floats each.
      const __mmask16 m = first(cols);
      for (ptrdiff_t p = 0; p < kp; ++p) {
        const __m512 lo = _mm512_maskz_loadu_ps(m, b + 2 * p * rs_b);
        const __m512 hi = 2 * p + 1 < kc ? _mm512_maskz_loadu_ps(m, b + (2 * p + 1) * rs_b) : _mm512_setzero_ps();
        _mm512_mask_storeu_epi32(panel + p * kNR, 0x0FFF, interleave_pairs(cvt32(lo, hi)));
      }
    } else {
      alignas(64) float lo[16], hi[16];
      for (ptrdiff_t p = 0; p < kp; ++p) {
        for (int c = 0; c < 16; ++c) {
          lo[c] = c < cols ? b[2 * p * rs_b + c * cs_b] : 0.0f;
          hi[c] = c < cols && 2 * p + 1 < kc ? b[(2 * p + 1) * rs_b + c * cs_b] : 0.0f;
        }
        _mm512_mask_storeu_epi32(panel + p * kNR, 0x0FFF, interleave_pairs(cvt32(_mm512_load_ps(lo), _mm512_load_ps(hi))));
      }
    }
  }
}

// One 32 x kNC tile over kp pairs of depth from packed panels.
template <int kNC>
inline void micro_kernel(ptrdiff_t kp, const uint16_t* __restrict a, const uint32_t* __restrict b, float* C,
                         ptrdiff_t ldc, float beta, int rows, int cols, TileEpilogue epi) {
  __m512 c0[kNC], c1[kNC];
#pragma GCC unroll 12
  for (int j = 0; j < kNC; ++j) {
    c0[j] = _mm512_setzero_ps();
    c1[j] = _mm512_setzero_ps();
  }
  for (ptrdiff_t p = 0; p < kp; ++p) {
    const __m512bh a0 = reinterpret_cast<__m512bh>(_mm512_loadu_si512(a + p * 64));
    const __m512bh a1 = reinterpret_cast<__m512bh>(_mm512_loadu_si512(a + p * 64 + 32));
#pragma GCC unroll 12
    for (int j = 0; j < kNC; ++j) {
      const __m512bh bj = reinterpret_cast<__m512bh>(_mm512_set1_epi32(int(b[p * kNR + j])));
      c0[j] = _mm512_dpbf16_ps(c0[j], a0, bj);
      c1[j] = _mm512_dpbf16_ps(c1[j], a1, bj);
    }
  }
  store_tile<kNC>(c0, c1, C, ldc, beta, rows, cols, epi);
}

inline void tile(ptrdiff_t kp, const uint16_t* a, const uint32_t* b, float* C, ptrdiff_t ldc, float beta, int rows,
                 int cols, TileEpilogue epi) {
  if (cols > 8) micro_kernel<12>(kp, a, b, C, ldc, beta, rows, cols, epi);
  else if (cols > 4) micro_kernel<8>(kp, a, b, C, ldc, beta, rows, cols, epi);
  else micro_kernel<4>(kp, a, b, C, ldc, beta, rows, cols, epi);
}

static_assert(kKC == kPackKC && kMC == kPackMC, "packed A (gemm_bf16_pack.hpp) must block as this kernel does");

// Columns [j0, j0 + n) of C on the calling thread. packed_a: A already packed by pack_a_whole
// (then A, rs_a and cs_a are unused), or null to pack it here block by block.
void gemm_columns(ptrdiff_t M, ptrdiff_t j0, ptrdiff_t n, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                  const uint16_t* packed_a, const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C,
                  ptrdiff_t ldc, GemmEpilogue epilogue) {
  auto& buf = thread_pack_buffers<uint16_t, uint32_t>();
  const ptrdiff_t kp_max = (std::min(K, kKC) + 1) / 2;
  grow(buf.b, round_up(n, kNR) * kp_max);
  if (!packed_a) grow(buf.a, round_up(std::min(M, kMC), kMR) * kp_max * 2);
  const uint16_t* next_packed = packed_a;
  for (ptrdiff_t pc = 0; pc < K; pc += kKC) {
    const ptrdiff_t kc = std::min(kKC, K - pc), kp = (kc + 1) / 2;
    const float beta_pc = pc == 0 ? beta : 1.0f;
    const float* bias_pc = pc == 0 ? epilogue.bias : nullptr;
    const Activation f_pc = pc + kc == K ? epilogue.f : Activation::kIdentity;
    pack_b(buf.b.data(), B, rs_b, cs_b, pc, kc, j0, n);
    for (ptrdiff_t ic = 0; ic < M; ic += kMC) {
      const ptrdiff_t mc = std::min(kMC, M - ic);
      const uint16_t* a_block = buf.a.data();
      ptrdiff_t a_stride = kp;  // pairs per row of the block's panels
      if (packed_a) {
        a_block = next_packed;
        a_stride = packed_pair_stride(kc);
        next_packed += packed_block_elements(mc, kc);
      } else {
        pack_a_bf16(buf.a.data(), A, rs_a, cs_a, ic, mc, pc, kc, kp);
      }
      for (ptrdiff_t jr = 0; jr < n; jr += kNR) {
        const int cols = int(std::min<ptrdiff_t>(kNR, n - jr));
        for (ptrdiff_t ir = 0; ir < mc; ir += kMR) {
          const int rows = int(std::min<ptrdiff_t>(kMR, mc - ir));
          const TileEpilogue epi{bias_pc ? bias_pc + ic + ir : nullptr, f_pc};
          tile(kp, a_block + ir * a_stride * 2, buf.b.data() + jr * kp, C + ic + ir + (j0 + jr) * ldc, ldc, beta_pc,
               rows, cols, epi);
        }
      }
    }
  }
}

}  // namespace

namespace detail {

void gemm_bf16_avx512(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                      const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc,
                      int threads, GemmEpilogue epilogue) {
  for_column_tiles(M, N, K, kNR, threads, [&](ptrdiff_t j0, ptrdiff_t n) {
    gemm_columns(M, j0, n, K, A, rs_a, cs_a, nullptr, B, rs_b, cs_b, beta, C, ldc, epilogue);
  });
}

void gemm_bf16_avx512_packed(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const uint16_t* packed_a, const float* B,
                             ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads,
                             GemmEpilogue epilogue) {
  for_column_tiles(M, N, K, kNR, threads, [&](ptrdiff_t j0, ptrdiff_t n) {
    gemm_columns(M, j0, n, K, nullptr, 0, 0, packed_a, B, rs_b, cs_b, beta, C, ldc, epilogue);
  });
}

ptrdiff_t bf16_packed_a_elements(ptrdiff_t M, ptrdiff_t K) { return packed_a_elements(M, K); }

void bf16_pack_a(ptrdiff_t M, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, uint16_t* dst) {
  pack_a_whole(dst, M, K, A, rs_a, cs_a);
}

// 12 independent vdpbf16ps chains: each is 16 lanes x 2 products x 2 flops.
double bf16_dot_loop(long iters, float& sink) {
  constexpr int kChains = 12;
  __m512 acc[kChains];
  for (int c = 0; c < kChains; ++c) acc[c] = _mm512_set1_ps(1e-3f * c);
  const __m512bh x = _mm512_cvtne2ps_pbh(_mm512_set1_ps(0.999f), _mm512_set1_ps(1e-3f));
  const __m512bh y = _mm512_cvtne2ps_pbh(_mm512_set1_ps(1e-3f), _mm512_set1_ps(0.998f));
  for (long it = 0; it < iters; ++it) {
#pragma GCC unroll 12
    for (int c = 0; c < kChains; ++c) acc[c] = _mm512_dpbf16_ps(acc[c], x, y);
  }
  float s = 0;
  for (int c = 0; c < kChains; ++c) s += _mm512_reduce_add_ps(acc[c]);
  sink = s;
  return 4.0 * 16 * kChains * static_cast<double>(iters);
}

void round_to_bf16_avx512(const float* x, float* y, ptrdiff_t n) {
  for (ptrdiff_t i = 0; i < n; i += 16) {
    const __mmask16 m = first(n - i);
    const __m256i h = reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, x + i)));
    _mm512_mask_storeu_ps(y + i, m, _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32(h), 16)));
  }
}

}  // namespace detail
}  // namespace qmp::kernels
