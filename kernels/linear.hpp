// A fully connected layer and its activations, forward and backward, on column-major blocks
// with the batch in columns:
//   X (in x B), W (out x in), b (out), Y (out x B).
// Each fast kernel (Eigen products) has a plain-loop `_ref` twin; tests compare the two, and
// the twins are templates so gradients can be checked against finite differences in double.
#pragma once

#include <cstddef>

#include "kernels/activation.hpp"

namespace qmp::kernels {

// Y = f(W X + b 1^T).   Y: (out x B) ld_y; W: (out x in) ld_w; X: (in x B) ld_x; b: (out)
// `threads` > 1 lets the float product split its columns across threads (outside a parallel
// region only; the result is bit-identical either way). The bias and f are applied as the
// product writes Y (the float GEMM's epilogue), equal to activation_forward afterwards.
template <class T>
void linear_forward(T* Y, ptrdiff_t ld_y, const T* W, ptrdiff_t ld_w, const T* b, const T* X, ptrdiff_t ld_x,
                    ptrdiff_t out, ptrdiff_t in, ptrdiff_t B, int threads = 1, Activation f = Activation::kIdentity);

// dW = beta dW + dY X^T;  db = beta db + dY 1;  dX = W^T dY (skipped when dX is null).
// beta = 0 overwrites, beta = 1 accumulates (a trunk shared by several heads).
template <class T>
void linear_backward(T* dX, ptrdiff_t ld_dx, T* dW, ptrdiff_t ld_dw, T* db, const T* dY, ptrdiff_t ld_dy,
                     const T* W, ptrdiff_t ld_w, const T* X, ptrdiff_t ld_x, ptrdiff_t out, ptrdiff_t in, ptrdiff_t B,
                     T beta, int threads = 1);

// dX = W^T dY alone: the input gradient without the parameter gradients (e.g. the actor loss
// through a critic). linear_backward uses it for its dX.
template <class T>
void linear_backward_input(T* dX, ptrdiff_t ld_dx, const T* W, ptrdiff_t ld_w, const T* dY, ptrdiff_t ld_dy,
                           ptrdiff_t out, ptrdiff_t in, ptrdiff_t B, int threads = 1);

// In place: A = f(A) on the (rows x B) block. Float tanh on AVX-512 is qmp's own vector
// kernel (at most 3.4e-7 from std::tanh: kernels/simd_math.hpp); otherwise Eigen's.
template <class T>
void activation_forward(T* A, ptrdiff_t ld, ptrdiff_t rows, ptrdiff_t B, Activation f);

// In place: dA = dA * f'(.) where f' is computed from the activation's output A
// (tanh' = 1 - A^2, relu' = [A > 0]).
template <class T>
void activation_backward(T* dA, ptrdiff_t ld_d, const T* A, ptrdiff_t ld_a, ptrdiff_t rows, ptrdiff_t B, Activation f);

// ---- reference twins: triple loops, no Eigen -------------------------------------------
template <class T>
void linear_forward_ref(T* Y, ptrdiff_t ld_y, const T* W, ptrdiff_t ld_w, const T* b, const T* X, ptrdiff_t ld_x,
                        ptrdiff_t out, ptrdiff_t in, ptrdiff_t B);
template <class T>
void linear_backward_ref(T* dX, ptrdiff_t ld_dx, T* dW, ptrdiff_t ld_dw, T* db, const T* dY, ptrdiff_t ld_dy,
                         const T* W, ptrdiff_t ld_w, const T* X, ptrdiff_t ld_x, ptrdiff_t out, ptrdiff_t in,
                         ptrdiff_t B, T beta);
// std::tanh / max(0, x) element by element.
template <class T>
void activation_forward_ref(T* A, ptrdiff_t ld, ptrdiff_t rows, ptrdiff_t B, Activation f);

}  // namespace qmp::kernels
