// FP32 products on AVX-512: a packed, register-blocked kernel (BLIS-style: a 32 x 12 micro-tile
// of C lives in 24 zmm registers while A and B stream from packed panels). Compiled with its own
// AVX-512 flags (kernels/CMakeLists.txt) and called only when cpu_info().avx512.
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <vector>

#include "kernels/dense.hpp"
#include "kernels/gemm_kernels.hpp"
#include "kernels/gemm_tile.hpp"

namespace qmp::kernels {
namespace {

constexpr int kMR = 32;   // rows of a micro-tile: two zmm vectors
constexpr int kNR = 12;   // columns of a micro-tile: 24 accumulators + 2 A vectors + 1 broadcast
constexpr ptrdiff_t kKC = 256;  // depth of a packed block: a 32 x 256 A panel is 32 KiB (L1)
constexpr ptrdiff_t kMC = 256;  // rows of a packed A block: 256 x 256 floats = 256 KiB (L2)

// Packs rows [i0, i0 + mc) x depth [k0, k0 + kc) of A into kMR-row panels, k-major inside a
// panel, zero-padding the last panel's rows.
void pack_a(float* __restrict dst, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, ptrdiff_t i0, ptrdiff_t mc,
            ptrdiff_t k0, ptrdiff_t kc) {
  for (ptrdiff_t ip = 0; ip < mc; ip += kMR) {
    const ptrdiff_t rows = std::min<ptrdiff_t>(kMR, mc - ip);
    float* panel = dst + ip * kc;
    const float* a = A + (i0 + ip) * rs_a + k0 * cs_a;
    if (rs_a == 1 && rows == kMR) {
      // Column-major A: each k is 32 contiguous floats.
      for (ptrdiff_t k = 0; k < kc; ++k) {
        _mm512_storeu_ps(panel + k * kMR, _mm512_loadu_ps(a + k * cs_a));
        _mm512_storeu_ps(panel + k * kMR + 16, _mm512_loadu_ps(a + k * cs_a + 16));
      }
    } else if (cs_a == 1 && rows == kMR) {
      // Row-major A (a transposed column-major matrix): 16 x 16 blocks transposed in registers.
      ptrdiff_t k = 0;
      for (; k + 16 <= kc; k += 16) {
        transpose_16x16(panel + k * kMR, kMR, a + k, rs_a);
        transpose_16x16(panel + k * kMR + 16, kMR, a + 16 * rs_a + k, rs_a);
      }
      for (; k < kc; ++k)
        for (ptrdiff_t r = 0; r < kMR; ++r) panel[k * kMR + r] = a[r * rs_a + k];
    } else if (cs_a == 1) {
      // Row-major A, ragged panel: walk each row contiguously.
      for (ptrdiff_t r = 0; r < kMR; ++r) {
        if (r < rows) {
          const float* src = a + r * rs_a;
          for (ptrdiff_t k = 0; k < kc; ++k) panel[k * kMR + r] = src[k];
        } else {
          for (ptrdiff_t k = 0; k < kc; ++k) panel[k * kMR + r] = 0.0f;
        }
      }
    } else {
      for (ptrdiff_t k = 0; k < kc; ++k)
        for (ptrdiff_t r = 0; r < kMR; ++r) panel[k * kMR + r] = r < rows ? a[r * rs_a + k * cs_a] : 0.0f;
    }
  }
}

// Packs depth [k0, k0 + kc) x columns [j0, j0 + nc) of B into kNR-column panels, k-major inside
// a panel, zero-padding the last panel's columns.
void pack_b(float* __restrict dst, const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, ptrdiff_t k0, ptrdiff_t kc,
            ptrdiff_t j0, ptrdiff_t nc) {
  for (ptrdiff_t jp = 0; jp < nc; jp += kNR) {
    const ptrdiff_t cols = std::min<ptrdiff_t>(kNR, nc - jp);
    float* panel = dst + jp * kc;
    const float* b = B + k0 * rs_b + (j0 + jp) * cs_b;
    if (rs_b == 1) {
      // Column-major B: read each column contiguously.
      for (ptrdiff_t c = 0; c < kNR; ++c) {
        if (c < cols) {
          const float* src = b + c * cs_b;
          for (ptrdiff_t k = 0; k < kc; ++k) panel[k * kNR + c] = src[k];
        } else {
          for (ptrdiff_t k = 0; k < kc; ++k) panel[k * kNR + c] = 0.0f;
        }
      }
    } else if (cs_b == 1 && cols == kNR) {
      for (ptrdiff_t k = 0; k < kc; ++k) std::memcpy(panel + k * kNR, b + k * rs_b, kNR * sizeof(float));
    } else {
      for (ptrdiff_t k = 0; k < kc; ++k)
        for (ptrdiff_t c = 0; c < kNR; ++c) panel[k * kNR + c] = c < cols ? b[k * rs_b + c * cs_b] : 0.0f;
    }
  }
}

// How the micro-kernel reads B's element (k, j) of a tile.
enum class BRead {
  kPacked,     // b[k * kNR + j]: a packed, zero-padded panel
  kColMajor,   // b[k + j * ldb]: 12 columns as 12 sequential streams that stay in L1
  kRowMajor,   // b[k * ldb + j]: 12 contiguous floats per k (B is a transposed matrix)
};

// C[0:rows, 0:cols] = f(acc + beta C + bias) over one 32 x 12 tile of depth kc. A comes from a packed
// panel. Reading full tiles of B in place saves packing (a transpose of all of B) per product.
// A is read from a packed panel (lda = kMR) or, when it is column-major with a full 32-row
// panel, in place (lda = its leading dimension).
// kNC columns are computed (12, or 8 / 4 for a ragged last tile, which would otherwise spend
// up to two thirds of its FMAs on padding: N = 256 is 21 whole tiles and 4 columns).
template <BRead kRead, int kNC = kNR>
inline void micro_kernel(ptrdiff_t kc, const float* __restrict a, ptrdiff_t lda, const float* __restrict b,
                         ptrdiff_t ldb, float* C, ptrdiff_t ldc, float beta, int rows, int cols, TileEpilogue epi) {
  __m512 c0[kNC], c1[kNC];
#pragma GCC unroll 12
  for (int j = 0; j < kNC; ++j) {
    c0[j] = _mm512_setzero_ps();
    c1[j] = _mm512_setzero_ps();
  }
  for (ptrdiff_t k = 0; k < kc; ++k) {
    const __m512 a0 = _mm512_loadu_ps(a + k * lda);
    const __m512 a1 = _mm512_loadu_ps(a + k * lda + 16);
#pragma GCC unroll 12
    for (int j = 0; j < kNC; ++j) {
      const float bkj = kRead == BRead::kPacked ? b[k * kNR + j] : kRead == BRead::kColMajor ? b[k + j * ldb] : b[k * ldb + j];
      const __m512 bj = _mm512_set1_ps(bkj);
      c0[j] = _mm512_fmadd_ps(a0, bj, c0[j]);
      c1[j] = _mm512_fmadd_ps(a1, bj, c1[j]);
    }
  }
  store_tile<kNC>(c0, c1, C, ldc, beta, rows, cols, epi);
}

// One tile, with the narrowest kernel that covers its columns.
template <BRead kRead>
inline void tile(ptrdiff_t kc, const float* a, ptrdiff_t lda, const float* b, ptrdiff_t ldb, float* C, ptrdiff_t ldc,
                 float beta, int rows, int cols, TileEpilogue epi) {
  if (cols > 8) micro_kernel<kRead, 12>(kc, a, lda, b, ldb, C, ldc, beta, rows, cols, epi);
  else if (cols > 4) micro_kernel<kRead, 8>(kc, a, lda, b, ldb, C, ldc, beta, rows, cols, epi);
  else micro_kernel<kRead, 4>(kc, a, lda, b, ldb, C, ldc, beta, rows, cols, epi);
}

// Columns [j0, j0 + n) of C on the calling thread.
void sgemm_columns(ptrdiff_t M, ptrdiff_t j0, ptrdiff_t n, ptrdiff_t K, const float* A, ptrdiff_t rs_a,
                   ptrdiff_t cs_a, const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc,
                   GemmEpilogue epilogue) {
  auto& buf = thread_pack_buffers<float, float>();
  const ptrdiff_t n_pad = round_up(n, kNR);
  const ptrdiff_t kc_max = std::min(K, kKC);
  grow(buf.b, n_pad * kc_max);
  grow(buf.a, round_up(std::min(M, kMC), kMR) * kc_max);
  for (ptrdiff_t pc = 0; pc < K; pc += kKC) {
    const ptrdiff_t kc = std::min(kKC, K - pc);
    const float beta_pc = pc == 0 ? beta : 1.0f;
    // The bias joins in the first block of depth, the activation waits for the last.
    const float* bias_pc = pc == 0 ? epilogue.bias : nullptr;
    const Activation f_pc = pc + kc == K ? epilogue.f : Activation::kIdentity;
    // Full tiles of a column-major B are read in place; the ragged last tile (or a B in any
    // other layout) is packed, zero-padded to 12 columns.
    const bool direct_b = rs_b == 1 || cs_b == 1;
    const ptrdiff_t n_direct = direct_b ? n / kNR * kNR : 0;
    if (n_direct < n) pack_b(buf.b.data(), B, rs_b, cs_b, pc, kc, j0 + n_direct, n - n_direct);
    for (ptrdiff_t ic = 0; ic < M; ic += kMC) {
      const ptrdiff_t mc = std::min(kMC, M - ic);
      // A column-major A is read in place when its rows fill whole panels (no pack at all);
      // otherwise (a transposed A, a ragged last panel) it is packed.
      const bool direct_a = rs_a == 1 && mc % kMR == 0;
      if (!direct_a) pack_a(buf.a.data(), A, rs_a, cs_a, ic, mc, pc, kc);
      for (ptrdiff_t jr = 0; jr < n; jr += kNR) {
        const int cols = int(std::min<ptrdiff_t>(kNR, n - jr));
        float* c_tile = C + ic + (j0 + jr) * ldc;
        const float* bd = B + pc * rs_b + (j0 + jr) * cs_b;
        for (ptrdiff_t ir = 0; ir < mc; ir += kMR) {
          const float* ap = direct_a ? A + (ic + ir) + pc * cs_a : buf.a.data() + ir * kc;
          const ptrdiff_t lda = direct_a ? cs_a : kMR;
          const int rows = int(std::min<ptrdiff_t>(kMR, mc - ir));
          const TileEpilogue epi{bias_pc ? bias_pc + ic + ir : nullptr, f_pc};
          if (jr >= n_direct)
            tile<BRead::kPacked>(kc, ap, lda, buf.b.data() + (jr - n_direct) * kc, 0, c_tile + ir, ldc, beta_pc, rows, cols, epi);
          else if (rs_b == 1)
            tile<BRead::kColMajor>(kc, ap, lda, bd, cs_b, c_tile + ir, ldc, beta_pc, rows, cols, epi);
          else
            tile<BRead::kRowMajor>(kc, ap, lda, bd, rs_b, c_tile + ir, ldc, beta_pc, rows, cols, epi);
        }
      }
    }
  }
}

}  // namespace

namespace detail {

void sgemm_avx512(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                  const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads,
                  GemmEpilogue epilogue) {
  for_column_tiles(M, N, K, kNR, threads, [&](ptrdiff_t j0, ptrdiff_t n) {
    sgemm_columns(M, j0, n, K, A, rs_a, cs_a, B, rs_b, cs_b, beta, C, ldc, epilogue);
  });
}

void tanh_avx512(float* a, ptrdiff_t n) {
  ptrdiff_t i = 0;
  for (; i + 16 <= n; i += 16) _mm512_storeu_ps(a + i, simd::tanh16(_mm512_loadu_ps(a + i)));
  if (i < n) {
    const __mmask16 m = first(n - i);
    _mm512_mask_storeu_ps(a + i, m, simd::tanh16(_mm512_maskz_loadu_ps(m, a + i)));
  }
}

// 12 independent chains hide the FMA latency (4 cycles) on 2 ports with room to spare.
double fp32_fma_loop(long iters, float& sink) {
  constexpr int kChains = 12;
  __m512 acc[kChains];
  for (int c = 0; c < kChains; ++c) acc[c] = _mm512_set1_ps(1.0f + 1e-3f * c);
  const __m512 mul = _mm512_set1_ps(0.999999f), add = _mm512_set1_ps(1e-7f);
  for (long it = 0; it < iters; ++it) {
#pragma GCC unroll 12
    for (int c = 0; c < kChains; ++c) acc[c] = _mm512_fmadd_ps(acc[c], mul, add);
  }
  float s = 0;
  for (int c = 0; c < kChains; ++c) s += _mm512_reduce_add_ps(acc[c]);
  sink = s;
  return 2.0 * 16 * kChains * static_cast<double>(iters);
}

}  // namespace detail
}  // namespace qmp::kernels
