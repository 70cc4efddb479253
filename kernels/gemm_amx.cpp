// bf16 products with fp32 accumulation on AMX tiles (tdpbf16ps): the arithmetic contract of
// gemm_bf16.cpp (inputs rounded to bf16 by the same packing, fp32 accumulators, fp32 epilogue).
//
// AMX computes Ct[m][n] += sum_p At[m][p] . Bt[p][n] over 16 x 16 fp32 tiles, with At's rows
// holding 16 bf16 pairs along k and Bt's rows holding one pair of 16 columns. We map its m to
// our column j and its n to our row i, so that a tile of Ct is 16 columns of our column-major C:
//   At = B^T, packed j-major: bt[j * kp_pad + p] = (B(2p, j), B(2p + 1, j)) (one 32-bit word);
//   Bt = A in the VNNI pair layout of pack_a_bf16: 16 pairs x 16 rows at a 128-byte stride.
// A micro-tile is 32 rows x 32 columns of C in tiles 0-3; tiles 4-5 hold B^T, 6-7 hold A.
// Depth is padded to whole 16-pair tiles with zeros. Threads split whole 32-column blocks, so
// the result does not depend on the thread count.
//
// Tile configuration: loaded at the start of each product on each thread. Once per thread
// would be enough for qmp alone, but another library in the process (oneDNN under libtorch, in
// the benchmarks) loads its own palette between our calls; ldtilecfg costs far less than the
// smallest product routed here.
//
// Compiled with -mamx-tile -mamx-bf16 -mavx512bf16; run only after amx_permitted().
#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "kernels/dense.hpp"
#include "kernels/gemm_bf16_pack.hpp"
#include "kernels/gemm_kernels.hpp"
#include "kernels/gemm_tile.hpp"

namespace qmp::kernels {
namespace {

constexpr int kMR = 32;  // rows of C per micro-tile (two AMX n-blocks)
constexpr int kNR = 32;  // columns of C per micro-tile (two AMX m-blocks)
constexpr ptrdiff_t kKC = 512;
constexpr ptrdiff_t kMC = 256;
constexpr ptrdiff_t kTilePairs = 16;

struct alignas(64) TileConfig {
  uint8_t palette = 1;
  uint8_t start_row = 0;
  uint8_t reserved[14] = {};
  uint16_t colsb[16] = {};
  uint8_t rows[16] = {};
};

void configure_tiles() {
  TileConfig cfg;
  for (int t = 0; t < 8; ++t) {
    cfg.rows[t] = 16;
    cfg.colsb[t] = 64;
  }
  _tile_loadconfig(&cfg);
}

// B^T for columns [j0, j0 + nc) and depth [k0, k0 + kc), j-major, kp_pad words per column;
// columns past nc (to a multiple of 32) and pairs past (kc + 1) / 2 are zeros.
void pack_bt(uint32_t* __restrict dst, const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, ptrdiff_t k0, ptrdiff_t kc,
             ptrdiff_t j0, ptrdiff_t nc, ptrdiff_t kp_pad) {
  const ptrdiff_t nc_pad = round_up(nc, kNR), kp = (kc + 1) / 2;
  std::memset(dst, 0, size_t(nc_pad * kp_pad) * sizeof(uint32_t));
  const float* b = B + k0 * rs_b + j0 * cs_b;
  if (rs_b == 1) {
    // A column's pairs are contiguous: convert 32 floats straight into 16 words.
    for (ptrdiff_t j = 0; j < nc; ++j) {
      const float* x = b + j * cs_b;
      for (ptrdiff_t p0 = 0; p0 < kp; p0 += 16) {
        const ptrdiff_t kleft = kc - 2 * p0;
        const __m512i v = cvt32(_mm512_maskz_loadu_ps(first(kleft), x + 2 * p0),
                                _mm512_maskz_loadu_ps(first(kleft - 16), x + 2 * p0 + 16));
        _mm512_mask_storeu_epi32(dst + j * kp_pad + p0, first(kp - p0), v);
      }
    }
    return;
  }
  for (ptrdiff_t j = 0; j < nc; ++j)
    for (ptrdiff_t p = 0; p < kp; ++p) {
      alignas(64) float lo[16] = {}, hi[16] = {};
      lo[0] = b[2 * p * rs_b + j * cs_b];
      hi[0] = 2 * p + 1 < kc ? b[(2 * p + 1) * rs_b + j * cs_b] : 0.0f;
      const __m512i v = interleave_pairs(cvt32(_mm512_load_ps(lo), _mm512_load_ps(hi)));
      dst[j * kp_pad + p] = uint32_t(_mm_cvtsi128_si32(_mm512_castsi512_si128(v)));
    }
}

// C[0:rows, 0:cols] (a 32 x 32 block) from the four accumulator tiles, through the FP32 epilogue.
inline void store_block(float* C, ptrdiff_t ldc, float beta, int rows, int cols, TileEpilogue epi) {
  alignas(64) float acc[4][16][16];  // [tile][column j][row i]
  _tile_stored(0, acc[0], 64);
  _tile_stored(1, acc[1], 64);
  _tile_stored(2, acc[2], 64);
  _tile_stored(3, acc[3], 64);
  __m512 c0[16], c1[16];
  for (int half = 0; half < 2; ++half) {  // columns 0-15 are tiles 0, 1; 16-31 are tiles 2, 3
    const int cols_h = std::min(16, cols - 16 * half);
    if (cols_h <= 0) break;
    for (int j = 0; j < 16; ++j) {
      c0[j] = _mm512_load_ps(acc[2 * half][j]);
      c1[j] = _mm512_load_ps(acc[2 * half + 1][j]);
    }
    store_tile<16>(c0, c1, C + 16 * half * ldc, ldc, beta, rows, cols_h, epi);
  }
}

void gemm_columns(ptrdiff_t M, ptrdiff_t j0, ptrdiff_t n, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                  const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc,
                  GemmEpilogue epilogue) {
  configure_tiles();
  auto& buf = thread_pack_buffers<uint16_t, uint32_t>();
  const ptrdiff_t kp_max = round_up((std::min(K, kKC) + 1) / 2, kTilePairs);
  grow(buf.b, round_up(n, kNR) * kp_max);
  grow(buf.a, round_up(std::min(M, kMC), kMR) * kp_max * 2);
  for (ptrdiff_t pc = 0; pc < K; pc += kKC) {
    const ptrdiff_t kc = std::min(kKC, K - pc), kp_pad = round_up((kc + 1) / 2, kTilePairs);
    const float beta_pc = pc == 0 ? beta : 1.0f;
    const float* bias_pc = pc == 0 ? epilogue.bias : nullptr;
    const Activation f_pc = pc + kc == K ? epilogue.f : Activation::kIdentity;
    pack_bt(buf.b.data(), B, rs_b, cs_b, pc, kc, j0, n, kp_pad);
    for (ptrdiff_t ic = 0; ic < M; ic += kMC) {
      const ptrdiff_t mc = std::min(kMC, M - ic);
      pack_a_bf16(buf.a.data(), A, rs_a, cs_a, ic, mc, pc, kc, kp_pad);
      for (ptrdiff_t jr = 0; jr < n; jr += kNR) {
        const int cols = int(std::min<ptrdiff_t>(kNR, n - jr));
        const uint32_t* bt0 = buf.b.data() + jr * kp_pad;
        const uint32_t* bt1 = bt0 + 16 * kp_pad;
        for (ptrdiff_t ir = 0; ir < mc; ir += kMR) {
          const int rows = int(std::min<ptrdiff_t>(kMR, mc - ir));
          const uint16_t* a = buf.a.data() + ir * kp_pad * 2;
          _tile_zero(0);
          _tile_zero(1);
          _tile_zero(2);
          _tile_zero(3);
          for (ptrdiff_t p0 = 0; p0 < kp_pad; p0 += kTilePairs) {
            _tile_loadd(4, bt0 + p0, kp_pad * 4);
            _tile_loadd(5, bt1 + p0, kp_pad * 4);
            _tile_loadd(6, a + p0 * 64, 128);
            _tile_loadd(7, a + p0 * 64 + 32, 128);
            _tile_dpbf16ps(0, 4, 6);
            _tile_dpbf16ps(1, 4, 7);
            _tile_dpbf16ps(2, 5, 6);
            _tile_dpbf16ps(3, 5, 7);
          }
          const TileEpilogue epi{bias_pc ? bias_pc + ic + ir : nullptr, f_pc};
          store_block(C + ic + ir + (j0 + jr) * ldc, ldc, beta_pc, rows, cols, epi);
        }
      }
    }
  }
}

}  // namespace

namespace detail {

void gemm_bf16_amx(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                   const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads,
                   GemmEpilogue epilogue) {
  for_column_tiles(M, N, K, kNR, threads, [&](ptrdiff_t j0, ptrdiff_t n) {
    gemm_columns(M, j0, n, K, A, rs_a, cs_a, B, rs_b, cs_b, beta, C, ldc, epilogue);
  });
}

// Four independent accumulators (tiles 0-3) over the same two operand tiles: each tdpbf16ps
// is 16 x 16 x 32 multiply-adds.
double amx_tile_loop(long iters, float& sink) {
  configure_tiles();
  alignas(64) uint16_t ones[16 * 32];
  for (auto& v : ones) v = 0x3F80;  // bf16 1.0
  _tile_loadd(4, ones, 64);
  _tile_loadd(5, ones, 64);
  _tile_zero(0);
  _tile_zero(1);
  _tile_zero(2);
  _tile_zero(3);
  for (long it = 0; it < iters; ++it) {
    _tile_dpbf16ps(0, 4, 5);
    _tile_dpbf16ps(1, 4, 5);
    _tile_dpbf16ps(2, 4, 5);
    _tile_dpbf16ps(3, 4, 5);
  }
  alignas(64) float out[16 * 16];
  _tile_stored(0, out, 64);
  sink = out[0];
  return 4.0 * 2.0 * 16 * 16 * 32 * static_cast<double>(iters);
}

}  // namespace detail
}  // namespace qmp::kernels
