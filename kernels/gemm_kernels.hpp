// Internal: the per-ISA product kernels behind kernels/gemm_backend.hpp. Each lives in its own
// source file compiled with that ISA's -m flags (kernels/CMakeLists.txt); call one only when
// cpu_info() says the CPU has it. Arguments and layout are sgemm's (kernels/gemm.hpp); M >= 1,
// N >= 1, K >= 1.
#pragma once

#include <cstddef>
#include <cstdint>

#include "kernels/gemm.hpp"

namespace qmp::kernels::detail {

// FP32, packed 32 x 12 register tiles (gemm_avx512.cpp).
void sgemm_avx512(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                  const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads,
                  GemmEpilogue epilogue);
// In place tanh of n floats with the epilogue's vector code (gemm_avx512.cpp).
void tanh_avx512(float* a, ptrdiff_t n);
double fp32_fma_loop(long iters, float& sink);  // flops done

// FP32 for 1 <= M <= kSmallRowsMax rows with B column- or row-major (rs_b or cs_b = 1); any N,
// K >= 1, any A strides (gemm_small.cpp). Returns false, touching nothing, for other shapes.
constexpr int kSmallRowsMax = 15;
bool sgemm_small_rows_avx512(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                             const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc,
                             GemmEpilogue epilogue);

// bf16 inputs, fp32 accumulation with vdpbf16ps (gemm_bf16.cpp).
void gemm_bf16_avx512(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                      const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc,
                      int threads, GemmEpilogue epilogue);
double bf16_dot_loop(long iters, float& sink);
// A whole A operand (M x K) packed once for either bf16 kernel (gemm_bf16_pack.hpp's layout;
// both kernels read it), and the products from it: the bf16 kernels' contract with A given packed.
ptrdiff_t bf16_packed_a_elements(ptrdiff_t M, ptrdiff_t K);  // uint16 elements
void bf16_pack_a(ptrdiff_t M, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, uint16_t* dst);
void gemm_bf16_avx512_packed(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const uint16_t* packed_a, const float* B,
                             ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads,
                             GemmEpilogue epilogue);
// Round to bf16 and back with the hardware's conversion (vcvtneps2bf16): for tests' references.
void round_to_bf16_avx512(const float* x, float* y, ptrdiff_t n);

// bf16 inputs, fp32 accumulation on AMX tiles (gemm_amx.cpp). Needs amx_permitted().
void gemm_bf16_amx(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                   const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads,
                   GemmEpilogue epilogue);
void gemm_bf16_amx_packed(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const uint16_t* packed_a, const float* B,
                          ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads,
                          GemmEpilogue epilogue);
double amx_tile_loop(long iters, float& sink);
// The AMX driver on scalar-emulated tiles (gemm_amx_emulated.cpp): needs only AVX512_BF16.
// For tests of the driver's layout and blocking on CPUs without AMX; slow.
void gemm_bf16_amx_emulated(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                            const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc,
                            int threads, GemmEpilogue epilogue);
void gemm_bf16_amx_emulated_packed(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const uint16_t* packed_a, const float* B,
                                   ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads,
                                   GemmEpilogue epilogue);

}  // namespace qmp::kernels::detail
