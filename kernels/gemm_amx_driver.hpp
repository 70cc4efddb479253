// Internal: the AMX product driver (packing, blocking, epilogue) as a template over the tile
// operations, so that the same code runs on real AMX tiles (gemm_amx.cpp) and on a scalar
// emulation of them (gemm_amx_emulated.cpp, which the tests run on any AVX512_BF16 CPU: the
// layout and index arithmetic are then tested even where no AMX exists).
//
// AMX computes Ct[m][n] += sum_p At[m][p] . Bt[p][n] over 16 x 16 fp32 tiles, with At's rows
// holding 16 bf16 pairs along k and Bt's rows holding one pair of 16 columns. We map its m to
// our column j and its n to our row i, so that a tile of Ct is 16 columns of our column-major C:
//   At = B^T, packed j-major: bt[j * kp_pad + p] = (B(2p, j), B(2p + 1, j)) (one 32-bit word);
//   Bt = A in the VNNI pair layout of pack_a_bf16: 16 pairs x 16 rows at a 128-byte stride.
// A micro-tile is 32 rows x 32 columns of C in accumulators 0-3: 0 = (columns 0-15, rows 0-15),
// 1 = (columns 0-15, rows 16-31), 2 = (16-31, 0-15), 3 = (16-31, 16-31). Depth is padded to
// whole 16-pair tiles with zeros. Threads split whole 32-column blocks.
//
// A Tiles type provides: configure(); release() (after the product); zero(); step(bt0, bt1, bt_stride_bytes, a) for one
// 16-pair slice (bt0/bt1: the two 16-column halves of B^T, a: the 32-row A panel at that
// slice); store(acc) into float acc[4][16][16] ([accumulator][column j][row i]).
#pragma once

#if !defined(__AVX512BF16__)
#error "gemm_amx_driver.hpp is only for sources compiled with -mavx512bf16"
#endif

#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "kernels/dense.hpp"
#include "kernels/gemm.hpp"
#include "kernels/gemm_bf16_pack.hpp"
#include "kernels/gemm_tile.hpp"

namespace qmp::kernels {
namespace {
namespace amx {

constexpr int kMR = 32;  // rows of C per micro-tile (two AMX n-blocks)
constexpr int kNR = 32;  // columns of C per micro-tile (two AMX m-blocks)
constexpr ptrdiff_t kKC = 512;
constexpr ptrdiff_t kMC = 256;
constexpr ptrdiff_t kTilePairs = 16;

// B^T for columns [j0, j0 + nc) and depth [k0, k0 + kc), j-major, kp_pad words per column;
// columns past nc (to a multiple of 32) and pairs past (kc + 1) / 2 are zeros.
inline void pack_bt(uint32_t* __restrict dst, const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, ptrdiff_t k0,
                    ptrdiff_t kc, ptrdiff_t j0, ptrdiff_t nc, ptrdiff_t kp_pad) {
  const ptrdiff_t nc_pad = round_up(nc, kNR), kp = (kc + 1) / 2;
  std::memset(dst, 0, size_t(nc_pad * kp_pad) * sizeof(uint32_t));
  const float* b = B + k0 * rs_b + j0 * cs_b;
  if (rs_b == 1) {
    // Column-major B (X in the forward): a column's pairs are contiguous, 32 floats -> 16 words.
    for (ptrdiff_t j = 0; j < nc; ++j) {
      const float* x = b + j * cs_b;
      for (ptrdiff_t p0 = 0; p0 < kp; p0 += 16) {
        const ptrdiff_t kleft = kc - 2 * p0;
        const __m512i v = cvt32(_mm512_maskz_loadu_ps(first(kleft), x + 2 * p0),
                                _mm512_maskz_loadu_ps(first(kleft - 16), x + 2 * p0 + 16));
        _mm512_mask_storeu_epi32(dst + j * kp_pad + p0, first(kp - p0), v);
      }
    }
  } else if (cs_b == 1) {
    // Row-major B (X^T in dW = dY X^T): rows 2p and 2p + 1 give 16 columns' pairs, interleaved;
    // 16 pairs x 16 columns are then transposed as 32-bit words.
    for (ptrdiff_t jb = 0; jb < nc; jb += 16) {
      const __mmask16 m = first(nc - jb);
      for (ptrdiff_t p0 = 0; p0 < kp; p0 += 16) {
        __m512 r[16];
        for (int q = 0; q < 16; ++q) {
          const ptrdiff_t p = p0 + q;
          if (p < kp) {
            const __m512 lo = _mm512_maskz_loadu_ps(m, b + 2 * p * rs_b + jb);
            const __m512 hi = 2 * p + 1 < kc ? _mm512_maskz_loadu_ps(m, b + (2 * p + 1) * rs_b + jb) : _mm512_setzero_ps();
            r[q] = _mm512_castsi512_ps(interleave_pairs(cvt32(lo, hi)));
          } else {
            r[q] = _mm512_setzero_ps();
          }
        }
        transpose_16x16_regs(r);  // r[c] = column jb + c's pairs p0 .. p0 + 15
        for (int c = 0; c < 16 && jb + c < nc; ++c)
          _mm512_mask_storeu_ps(dst + (jb + c) * kp_pad + p0, first(kp - p0), r[c]);
      }
    }
  } else {
    for (ptrdiff_t j = 0; j < nc; ++j)
      for (ptrdiff_t p = 0; p < kp; ++p) {
        alignas(64) float lo[16] = {}, hi[16] = {};
        lo[0] = b[2 * p * rs_b + j * cs_b];
        hi[0] = 2 * p + 1 < kc ? b[(2 * p + 1) * rs_b + j * cs_b] : 0.0f;
        const __m512i v = interleave_pairs(cvt32(_mm512_load_ps(lo), _mm512_load_ps(hi)));
        dst[j * kp_pad + p] = uint32_t(_mm_cvtsi128_si32(_mm512_castsi512_si128(v)));
      }
  }
}

// C[0:rows, 0:cols] (a 32 x 32 block) from the four accumulators, through the FP32 epilogue.
inline void store_block(const float (&acc)[4][16][16], float* C, ptrdiff_t ldc, float beta, int rows, int cols,
                        TileEpilogue epi) {
  __m512 c0[16], c1[16];
  for (int half = 0; half < 2; ++half) {  // columns 0-15 are accumulators 0, 1; 16-31 are 2, 3
    const int cols_h = std::min(16, cols - 16 * half);
    if (cols_h <= 0) break;
    for (int j = 0; j < 16; ++j) {
      c0[j] = _mm512_load_ps(acc[2 * half][j]);
      c1[j] = _mm512_load_ps(acc[2 * half + 1][j]);
    }
    store_tile<16>(c0, c1, C + 16 * half * ldc, ldc, beta, rows, cols_h, epi);
  }
}

static_assert(kKC == kPackKC && kMC == kPackMC && kTilePairs == kPackTilePairs,
              "packed A (gemm_bf16_pack.hpp) must block as this driver does");

// Columns [j0, j0 + n) of C on the calling thread. packed_a: A already packed by pack_a_whole
// (A, rs_a, cs_a unused), or null to pack it here.
template <class Tiles>
void gemm_columns(Tiles& tiles, ptrdiff_t M, ptrdiff_t j0, ptrdiff_t n, ptrdiff_t K, const float* A, ptrdiff_t rs_a,
                  ptrdiff_t cs_a, const uint16_t* packed_a, const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta,
                  float* C, ptrdiff_t ldc, GemmEpilogue epilogue) {
  tiles.configure();
  auto& buf = thread_pack_buffers<uint16_t, uint32_t>();
  const ptrdiff_t kp_max = round_up((std::min(K, kKC) + 1) / 2, kTilePairs);
  grow(buf.b, round_up(n, kNR) * kp_max);
  if (!packed_a) grow(buf.a, round_up(std::min(M, kMC), kMR) * kp_max * 2);
  const uint16_t* next_packed = packed_a;
  alignas(64) float acc[4][16][16];
  for (ptrdiff_t pc = 0; pc < K; pc += kKC) {
    const ptrdiff_t kc = std::min(kKC, K - pc), kp_pad = packed_pair_stride(kc);
    const float beta_pc = pc == 0 ? beta : 1.0f;
    const float* bias_pc = pc == 0 ? epilogue.bias : nullptr;
    const Activation f_pc = pc + kc == K ? epilogue.f : Activation::kIdentity;
    pack_bt(buf.b.data(), B, rs_b, cs_b, pc, kc, j0, n, kp_pad);
    for (ptrdiff_t ic = 0; ic < M; ic += kMC) {
      const ptrdiff_t mc = std::min(kMC, M - ic);
      const uint16_t* a_block = buf.a.data();
      if (packed_a) {
        a_block = next_packed;
        next_packed += packed_block_elements(mc, kc);
      } else {
        pack_a_bf16(buf.a.data(), A, rs_a, cs_a, ic, mc, pc, kc, kp_pad);
      }
      for (ptrdiff_t jr = 0; jr < n; jr += kNR) {
        const int cols = int(std::min<ptrdiff_t>(kNR, n - jr));
        const uint32_t* bt0 = buf.b.data() + jr * kp_pad;
        const uint32_t* bt1 = bt0 + 16 * kp_pad;
        for (ptrdiff_t ir = 0; ir < mc; ir += kMR) {
          const int rows = int(std::min<ptrdiff_t>(kMR, mc - ir));
          const uint16_t* a = a_block + ir * kp_pad * 2;
          tiles.zero();
          for (ptrdiff_t p0 = 0; p0 < kp_pad; p0 += kTilePairs) tiles.step(bt0 + p0, bt1 + p0, kp_pad * 4, a + p0 * 64);
          tiles.store(acc);
          const TileEpilogue epi{bias_pc ? bias_pc + ic + ir : nullptr, f_pc};
          store_block(acc, C + ic + ir + (j0 + jr) * ldc, ldc, beta_pc, rows, cols, epi);
        }
      }
    }
  }
  tiles.release();
}

template <class Tiles>
void gemm(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
          const uint16_t* packed_a, const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc,
          int threads, GemmEpilogue epilogue) {
  for_column_tiles(M, N, K, kNR, threads, [&](ptrdiff_t j0, ptrdiff_t n) {
    Tiles tiles;
    gemm_columns(tiles, M, j0, n, K, A, rs_a, cs_a, packed_a, B, rs_b, cs_b, beta, C, ldc, epilogue);
  });
}

}  // namespace amx
}  // namespace
}  // namespace qmp::kernels
