// The AMX driver (gemm_amx_driver.hpp) on a scalar emulation of the four tile operations it
// uses, so that its packing, blocking and index arithmetic are tested on any AVX512_BF16 CPU
// (tests/kernels/gemm_backend_test.cpp), not only where AMX exists. tdpbf16ps is emulated from
// its definition: Ct[m][n] += At[m][2p] * Bt[p][2n] + At[m][2p + 1] * Bt[p][2n + 1] for each
// pair p, with the bf16 products exact in fp32.
//
// Compiled with -mavx512bf16 (the driver packs with the bf16 conversions); never AMX.
#include <cstdint>
#include <cstring>

#include "kernels/gemm_amx_driver.hpp"
#include "kernels/gemm_kernels.hpp"

namespace qmp::kernels {
namespace {

float bf16_to_float(uint16_t h) {
  const uint32_t u = uint32_t(h) << 16;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

struct EmulatedTiles {
  float acc[4][16][16];  // [accumulator][m = column j][n = row i]
  void configure() {}
  void release() {}
  void zero() { std::memset(acc, 0, sizeof acc); }
  // One tdpbf16ps: At rows m of 16 words (pairs) at `at_stride` bytes, Bt rows p of 16 words
  // (one pair per n) at 128 bytes.
  void dp(float (&c)[16][16], const uint32_t* at, ptrdiff_t at_stride, const uint16_t* bt) {
    for (int m = 0; m < 16; ++m) {
      const uint32_t* a_row = at + m * (at_stride / 4);  // a word: the pair (low = even k, high = odd k)
      for (int p = 0; p < 16; ++p) {
        const uint16_t* b_row = bt + p * 64;  // 128 bytes per pair row
        const float a0 = bf16_to_float(uint16_t(a_row[p] & 0xFFFFu)), a1 = bf16_to_float(uint16_t(a_row[p] >> 16));
        for (int n = 0; n < 16; ++n) c[m][n] += a0 * bf16_to_float(b_row[2 * n]) + a1 * bf16_to_float(b_row[2 * n + 1]);
      }
    }
  }
  void step(const uint32_t* bt0, const uint32_t* bt1, ptrdiff_t bt_stride, const uint16_t* a) {
    dp(acc[0], bt0, bt_stride, a);
    dp(acc[1], bt0, bt_stride, a + 32);
    dp(acc[2], bt1, bt_stride, a);
    dp(acc[3], bt1, bt_stride, a + 32);
  }
  void store(float (&out)[4][16][16]) { std::memcpy(out, acc, sizeof acc); }
};

}  // namespace

namespace detail {

void gemm_bf16_amx_emulated(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                            const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc,
                            int threads, GemmEpilogue epilogue) {
  amx::gemm<EmulatedTiles>(M, N, K, A, rs_a, cs_a, nullptr, B, rs_b, cs_b, beta, C, ldc, threads, epilogue);
}

void gemm_bf16_amx_emulated_packed(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const uint16_t* packed_a, const float* B, ptrdiff_t rs_b,
                                   ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads, GemmEpilogue epilogue) {
  amx::gemm<EmulatedTiles>(M, N, K, nullptr, 0, 0, packed_a, B, rs_b, cs_b, beta, C, ldc, threads, epilogue);
}

}  // namespace detail
}  // namespace qmp::kernels
