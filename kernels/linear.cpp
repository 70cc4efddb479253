#include "kernels/linear.hpp"

#include <cmath>
#include <type_traits>

#include "kernels/cpu.hpp"
#include "kernels/dense.hpp"
#include "kernels/gemm_backend.hpp"
#include "kernels/gemm_kernels.hpp"

namespace qmp::kernels {

template <class T>
void linear_forward(T* Y, ptrdiff_t ld_y, const T* W, ptrdiff_t ld_w, const T* b, const T* X, ptrdiff_t ld_x,
                    ptrdiff_t out, ptrdiff_t in, ptrdiff_t B, int threads, Activation f) {
  if constexpr (std::is_same_v<T, float>) {
    gemm(out, B, in, W, 1, ld_w, X, 1, ld_x, 0.0f, Y, ld_y, threads, GemmEpilogue{b, f});
  } else {
    configure_eigen();
    auto y = map(Y, out, B, ld_y);
    // Bias first, then accumulate the product into it: one pass over Y instead of two.
    const Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, 1>> bias(b, out);
    for (ptrdiff_t j = 0; j < B; ++j) y.col(j) = bias;
    y.noalias() += cmap(W, out, in, ld_w) * cmap(X, in, B, ld_x);
    activation_forward(Y, ld_y, out, B, f);
  }
}

template <class T>
void linear_backward_input(T* dX, ptrdiff_t ld_dx, const T* W, ptrdiff_t ld_w, const T* dY, ptrdiff_t ld_dy,
                           ptrdiff_t out, ptrdiff_t in, ptrdiff_t B, int threads) {
  // dX = W^T dY (W read transposed).
  if constexpr (std::is_same_v<T, float>) {
    gemm(in, B, out, W, ld_w, 1, dY, 1, ld_dy, 0.0f, dX, ld_dx, threads);
  } else {
    configure_eigen();
    map(dX, in, B, ld_dx).noalias() = cmap(W, out, in, ld_w).transpose() * cmap(dY, out, B, ld_dy);
  }
}

template <class T>
void linear_backward(T* dX, ptrdiff_t ld_dx, T* dW, ptrdiff_t ld_dw, T* db, const T* dY, ptrdiff_t ld_dy,
                     const T* W, ptrdiff_t ld_w, const T* X, ptrdiff_t ld_x, ptrdiff_t out, ptrdiff_t in, ptrdiff_t B,
                     T beta, int threads) {
  configure_eigen();
  auto dy = cmap(dY, out, B, ld_dy);
  // dW = beta dW + dY X^T (X read transposed).
  if constexpr (std::is_same_v<T, float>) {
    gemm(out, in, B, dY, 1, ld_dy, X, ld_x, 1, beta, dW, ld_dw, threads);
  } else {
    auto dw = map(dW, out, in, ld_dw);
    if (beta == T(0)) {
      dw.noalias() = dy * cmap(X, in, B, ld_x).transpose();
    } else {
      if (beta != T(1)) dw *= beta;
      dw.noalias() += dy * cmap(X, in, B, ld_x).transpose();
    }
  }
  Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, 1>> dbias(db, out);
  if (beta == T(0)) dbias.noalias() = dy.rowwise().sum();
  else dbias = beta * dbias + dy.rowwise().sum();
  if (dX) linear_backward_input(dX, ld_dx, W, ld_w, dY, ld_dy, out, in, B, threads);
}


template <class T>
void activation_forward(T* A, ptrdiff_t ld, ptrdiff_t rows, ptrdiff_t B, Activation f) {
  if (f == Activation::kIdentity) return;
  for (ptrdiff_t j = 0; j < B; ++j) {
    T* a = A + j * ld;
    if (f == Activation::kTanh) {
      if constexpr (std::is_same_v<T, float>) {
        if (cpu_info().avx512) {  // the GEMM epilogue's vector tanh, so fused == unfused
          detail::tanh_avx512(a, rows);
          continue;
        }
      }
      auto col = Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>>(a, rows);
      col = col.tanh();
    } else {
      for (ptrdiff_t i = 0; i < rows; ++i) a[i] = a[i] > T(0) ? a[i] : T(0);
    }
  }
}

template <class T>
void activation_forward_ref(T* A, ptrdiff_t ld, ptrdiff_t rows, ptrdiff_t B, Activation f) {
  if (f == Activation::kIdentity) return;
  for (ptrdiff_t j = 0; j < B; ++j)
    for (ptrdiff_t i = 0; i < rows; ++i) {
      T& a = A[i + j * ld];
      a = f == Activation::kTanh ? std::tanh(a) : (a > T(0) ? a : T(0));
    }
}

template <class T>
void activation_backward(T* dA, ptrdiff_t ld_d, const T* A, ptrdiff_t ld_a, ptrdiff_t rows, ptrdiff_t B, Activation f) {
  if (f == Activation::kIdentity) return;
  for (ptrdiff_t j = 0; j < B; ++j) {
    T* d = dA + j * ld_d;
    const T* a = A + j * ld_a;
    if (f == Activation::kTanh) {
      for (ptrdiff_t i = 0; i < rows; ++i) d[i] *= T(1) - a[i] * a[i];
    } else {
      for (ptrdiff_t i = 0; i < rows; ++i) d[i] = a[i] > T(0) ? d[i] : T(0);
    }
  }
}

template <class T>
void linear_forward_ref(T* Y, ptrdiff_t ld_y, const T* W, ptrdiff_t ld_w, const T* b, const T* X, ptrdiff_t ld_x,
                        ptrdiff_t out, ptrdiff_t in, ptrdiff_t B) {
  for (ptrdiff_t j = 0; j < B; ++j)
    for (ptrdiff_t o = 0; o < out; ++o) {
      double s = b[o];
      for (ptrdiff_t k = 0; k < in; ++k) s += double(W[o + k * ld_w]) * double(X[k + j * ld_x]);
      Y[o + j * ld_y] = T(s);
    }
}

template <class T>
void linear_backward_ref(T* dX, ptrdiff_t ld_dx, T* dW, ptrdiff_t ld_dw, T* db, const T* dY, ptrdiff_t ld_dy,
                         const T* W, ptrdiff_t ld_w, const T* X, ptrdiff_t ld_x, ptrdiff_t out, ptrdiff_t in,
                         ptrdiff_t B, T beta) {
  for (ptrdiff_t o = 0; o < out; ++o) {
    double sb = 0;
    for (ptrdiff_t j = 0; j < B; ++j) sb += dY[o + j * ld_dy];
    db[o] = T(double(beta) * db[o] + sb);
    for (ptrdiff_t k = 0; k < in; ++k) {
      double s = 0;
      for (ptrdiff_t j = 0; j < B; ++j) s += double(dY[o + j * ld_dy]) * double(X[k + j * ld_x]);
      dW[o + k * ld_dw] = T(double(beta) * dW[o + k * ld_dw] + s);
    }
  }
  if (!dX) return;
  for (ptrdiff_t j = 0; j < B; ++j)
    for (ptrdiff_t k = 0; k < in; ++k) {
      double s = 0;
      for (ptrdiff_t o = 0; o < out; ++o) s += double(W[o + k * ld_w]) * double(dY[o + j * ld_dy]);
      dX[k + j * ld_dx] = T(s);
    }
}

#define QMP_INSTANTIATE_LINEAR(T)                                                                                     \
  template void linear_forward<T>(T*, ptrdiff_t, const T*, ptrdiff_t, const T*, const T*, ptrdiff_t, ptrdiff_t,       \
                                  ptrdiff_t, ptrdiff_t, int, Activation);                                              \
  template void linear_backward<T>(T*, ptrdiff_t, T*, ptrdiff_t, T*, const T*, ptrdiff_t, const T*, ptrdiff_t,       \
                                   const T*, ptrdiff_t, ptrdiff_t, ptrdiff_t, ptrdiff_t, T, int);                      \
  template void linear_backward_input<T>(T*, ptrdiff_t, const T*, ptrdiff_t, const T*, ptrdiff_t, ptrdiff_t,         \
                                         ptrdiff_t, ptrdiff_t, int);                                                   \
  template void activation_forward<T>(T*, ptrdiff_t, ptrdiff_t, ptrdiff_t, Activation);                               \
  template void activation_forward_ref<T>(T*, ptrdiff_t, ptrdiff_t, ptrdiff_t, Activation);                           \
  template void activation_backward<T>(T*, ptrdiff_t, const T*, ptrdiff_t, ptrdiff_t, ptrdiff_t, Activation);         \
  template void linear_forward_ref<T>(T*, ptrdiff_t, const T*, ptrdiff_t, const T*, const T*, ptrdiff_t, ptrdiff_t,   \
                                      ptrdiff_t, ptrdiff_t);                                                           \
  template void linear_backward_ref<T>(T*, ptrdiff_t, T*, ptrdiff_t, T*, const T*, ptrdiff_t, const T*, ptrdiff_t,   \
                                       const T*, ptrdiff_t, ptrdiff_t, ptrdiff_t, ptrdiff_t, T);
QMP_INSTANTIATE_LINEAR(float)
QMP_INSTANTIATE_LINEAR(double)
#undef QMP_INSTANTIATE_LINEAR

}  // namespace qmp::kernels
