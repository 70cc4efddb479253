// Dense building blocks shared by every kernel: column-major float/double maps with an
// explicit leading dimension, padding rules, and the one-time Eigen configuration.
//
// Convention: an activation block is (features x batch), column-major, one column per sample.
#pragma once

#include <Eigen/Core>
#include <cstddef>

namespace qmp::kernels {

template <class T>
using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor>;
template <class T>
using MatMap = Eigen::Map<Mat<T>, Eigen::Unaligned, Eigen::OuterStride<>>;
template <class T>
using CMatMap = Eigen::Map<const Mat<T>, Eigen::Unaligned, Eigen::OuterStride<>>;

template <class T>
inline MatMap<T> map(T* data, ptrdiff_t rows, ptrdiff_t cols, ptrdiff_t ld) {
  return MatMap<T>(data, rows, cols, Eigen::OuterStride<>(ld));
}
template <class T>
inline CMatMap<T> cmap(const T* data, ptrdiff_t rows, ptrdiff_t cols, ptrdiff_t ld) {
  return CMatMap<T>(data, rows, cols, Eigen::OuterStride<>(ld));
}

// Floats per 64-byte cache line: tensors start on a line and columns are padded to whole lines.
constexpr ptrdiff_t kLineFloats = 16;

inline constexpr ptrdiff_t round_up(ptrdiff_t n, ptrdiff_t m) { return (n + m - 1) / m * m; }

// Leading dimension for a column of `rows` floats: a whole number of cache lines, plus one
// extra line when that lands on a multiple of 256 floats (1 KiB), where columns alias in the
// L1 sets (bench/kernels/gemm_bench.cpp measures the effect; see docs/PERFORMANCE.md).
ptrdiff_t padded_ld(ptrdiff_t rows);

// Must run before the first product: tells Eigen this CPU's cache sizes. With Eigen 3.4's
// defaults a K = 256 product runs at a fraction of peak here (docs/PERFORMANCE.md). Every
// kernel entry point calls it; it is cheap after the first call.
void configure_eigen();

}  // namespace qmp::kernels
