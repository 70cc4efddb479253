// Single-precision matrix product C = A B + beta C with arbitrary strides, the hot spot of
// every learner. On AVX-512 builds it is a packed, register-blocked kernel (BLIS-style: a
// 32 x 12 micro-tile of C lives in 24 zmm registers while A and B stream from packed panels);
// elsewhere it falls back to Eigen.
//
// Determinism: every element of C is accumulated over k in the same order whatever the
// thread count, because threads only ever split whole micro-tiles.
//
// Shapes: C (M x N) column-major with leading dimension ldc; element (i, k) of A is
// A[i * rs_a + k * cs_a], element (k, j) of B is B[k * rs_b + j * cs_b]. So a column-major A is
// (rs_a, cs_a) = (1, ld) and its transpose is (ld, 1).
#pragma once

#include <cstddef>

#include "kernels/activation.hpp"

namespace qmp::kernels {

// What the product does as it writes C: C = f(A B + beta C + bias 1^T), bias (M) added to every
// column (null: none). The AVX-512 kernel applies it to each tile while the tile is still in
// registers, which saves a bias pass and an activation pass over C; f is the same vector code
// as activation_forward's, so the result is bit-identical to applying it afterwards.
struct GemmEpilogue {
  const float* bias = nullptr;
  Activation f = Activation::kIdentity;
};

// beta = 0 overwrites C (never reads it, so C may hold garbage); beta = 1 accumulates.
// `threads` > 1 splits the columns of C across that many OpenMP threads when called outside a
// parallel region; inside one it always runs on the calling thread.
void sgemm(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, const float* B,
           ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads = 1,
           GemmEpilogue epilogue = {});

// Plain triple loop (double accumulation, std::tanh): the reference twin.
void sgemm_ref(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, const float* B,
               ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, GemmEpilogue epilogue = {});

// True when sgemm uses the packed AVX-512 kernel (else Eigen).
bool sgemm_is_native();

}  // namespace qmp::kernels
