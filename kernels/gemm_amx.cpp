// bf16 products with fp32 accumulation on AMX tiles (tdpbf16ps): the arithmetic contract of
// gemm_bf16.cpp (inputs rounded to bf16 by the same packing, fp32 accumulators, fp32 epilogue).
// The driver (layout, blocking, packing, epilogue) is kernels/gemm_amx_driver.hpp, shared with
// the scalar emulation the tests run on any AVX512_BF16 CPU; this file holds only the tile
// operations.
//
// Tile configuration: loaded at the start of each product on each thread. Once per thread
// would be enough for qmp alone, but another library in the process (oneDNN under libtorch, in
// the benchmarks) loads its own palette between our calls; ldtilecfg costs far less than the
// smallest product routed here.
//
// Compiled with -mamx-tile -mamx-bf16 -mavx512bf16; run only after amx_permitted().
#include <immintrin.h>

#include <cstddef>
#include <cstdint>

#include "kernels/gemm_amx_driver.hpp"
#include "kernels/gemm_kernels.hpp"

namespace qmp::kernels {
namespace {

struct alignas(64) TileConfig {
  uint8_t palette = 1;
  uint8_t start_row = 0;
  uint8_t reserved[14] = {};
  uint16_t colsb[16] = {};
  uint8_t rows[16] = {};
};
static_assert(sizeof(TileConfig) == 64 && offsetof(TileConfig, colsb) == 16 && offsetof(TileConfig, rows) == 48,
              "ldtilecfg's 64-byte layout");

// Every tile 16 rows x 64 bytes: accumulators 0-3 (16 x 16 fp32), B^T halves 4-5 (16 columns x
// 16 pairs), A halves 6-7 (16 pairs x 16 rows x 2 bf16).
void configure_tiles() {
  TileConfig cfg;
  for (int t = 0; t < 8; ++t) {
    cfg.rows[t] = 16;
    cfg.colsb[t] = 64;
  }
  _tile_loadconfig(&cfg);
}

struct AmxTiles {
  void configure() { configure_tiles(); }
  // Released after each product, so that an idle thread's 8 KiB of tile state is not saved on
  // every context switch.
  void release() { _tile_release(); }
  void zero() {
    _tile_zero(0);
    _tile_zero(1);
    _tile_zero(2);
    _tile_zero(3);
  }
  void step(const uint32_t* bt0, const uint32_t* bt1, ptrdiff_t bt_stride, const uint16_t* a) {
    _tile_loadd(4, bt0, bt_stride);
    _tile_loadd(5, bt1, bt_stride);
    _tile_loadd(6, a, 128);
    _tile_loadd(7, a + 32, 128);
    _tile_dpbf16ps(0, 4, 6);
    _tile_dpbf16ps(1, 4, 7);
    _tile_dpbf16ps(2, 5, 6);
    _tile_dpbf16ps(3, 5, 7);
  }
  void store(float (&acc)[4][16][16]) {
    _tile_stored(0, acc[0], 64);
    _tile_stored(1, acc[1], 64);
    _tile_stored(2, acc[2], 64);
    _tile_stored(3, acc[3], 64);
  }
};

}  // namespace

namespace detail {

void gemm_bf16_amx(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                   const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads,
                   GemmEpilogue epilogue) {
  amx::gemm<AmxTiles>(M, N, K, A, rs_a, cs_a, nullptr, B, rs_b, cs_b, beta, C, ldc, threads, epilogue);
}

void gemm_bf16_amx_packed(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const uint16_t* packed_a, const float* B, ptrdiff_t rs_b,
                          ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads, GemmEpilogue epilogue) {
  amx::gemm<AmxTiles>(M, N, K, nullptr, 0, 0, packed_a, B, rs_b, cs_b, beta, C, ldc, threads, epilogue);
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
  _tile_release();
  sink = out[0];
  return 4.0 * 2.0 * 16 * 16 * 32 * static_cast<double>(iters);
}

}  // namespace detail
}  // namespace qmp::kernels
