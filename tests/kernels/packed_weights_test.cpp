// Weights packed once for the bf16 kernels (kernels/packed_weights.hpp): products from the packed
// copy are bit for bit those that pack per call, on every bf16 backend this CPU runs and on the
// AMX driver's emulated tiles; a copy goes stale the moment its block's parameters may change,
// and a stale copy is never used.
#include "kernels/packed_weights.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "kernels/cpu.hpp"
#include "kernels/gemm_kernels.hpp"
#include "kernels/rng.hpp"

namespace qmp::kernels {
namespace {

struct Shape {
  int M, N, K;
  bool a_transposed;  // A read as the transpose of a column-major matrix (rs = ld, cs = 1)
};
// The networks' forms (W, W^T at 256), ragged and odd shapes, K over two depth blocks, M over two
// row blocks.
const Shape kShapes[] = {{256, 256, 256, false}, {256, 256, 256, true}, {255, 37, 33, false}, {47, 29, 31, true},
                         {64, 30, 1031, false},  {300, 50, 600, true},  {16, 1, 16, false}};

using PackedFn = void (*)(ptrdiff_t, ptrdiff_t, ptrdiff_t, const uint16_t*, const float*, ptrdiff_t, ptrdiff_t, float,
                          float*, ptrdiff_t, int, GemmEpilogue);

void expect_packed_equals_unpacked(const char* name, GemmFn unpacked, PackedFn packed) {
  for (const Shape& s : kShapes) {
    const ptrdiff_t lda = (s.a_transposed ? s.K : s.M) + 3, ldb = s.K + 1, ldc = s.M + 2;
    std::vector<float> A(size_t(lda) * (s.a_transposed ? s.M : s.K)), B(size_t(ldb) * s.N), bias(s.M);
    fill_uniform(A.data(), A.size(), -1, 1, 3, 1, 0);
    fill_uniform(B.data(), B.size(), -1, 1, 3, 2, 0);
    fill_uniform(bias.data(), bias.size(), -1, 1, 3, 3, 0);
    const ptrdiff_t rs = s.a_transposed ? lda : 1, cs = s.a_transposed ? 1 : lda;
    std::vector<uint16_t> panels(size_t(detail::bf16_packed_a_elements(s.M, s.K)));
    detail::bf16_pack_a(s.M, s.K, A.data(), rs, cs, panels.data());
    for (int threads : {1, 2}) {
      const GemmEpilogue epi{bias.data(), Activation::kTanh};
      std::vector<float> c0(size_t(ldc) * s.N, 0.5f), c1 = c0;
      unpacked(s.M, s.N, s.K, A.data(), rs, cs, B.data(), 1, ldb, 0.5f, c0.data(), ldc, threads, epi);
      packed(s.M, s.N, s.K, panels.data(), B.data(), 1, ldb, 0.5f, c1.data(), ldc, threads, epi);
      ASSERT_EQ(0, std::memcmp(c0.data(), c1.data(), c0.size() * sizeof(float)))
          << name << " " << s.M << "x" << s.N << "x" << s.K << (s.a_transposed ? " (A^T)" : "") << " threads "
          << threads;
    }
  }
}

TEST(PackedWeights, PackedProductsAreBitIdenticalToPerProductPacking) {
  if (!cpu_info().avx512_bf16) GTEST_SKIP() << "no AVX512_BF16 on " << cpu_info().model << ": no bf16 backend runs";
  expect_packed_equals_unpacked("bf16-avx512", detail::gemm_bf16_avx512, detail::gemm_bf16_avx512_packed);
  // The AMX driver reads the same packed layout; here on emulated tiles, so it runs on any AVX512_BF16 CPU.
  expect_packed_equals_unpacked("amx-emulated", detail::gemm_bf16_amx_emulated, detail::gemm_bf16_amx_emulated_packed);
  for (const BackendStatus& st : gemm_backends()) {
    if (!st.backend->pack_a) continue;
    if (!st.available) {
      std::printf("[ SKIPPED  ] packed products on %s: %s\n", st.backend->name, st.why_not.c_str());
      continue;
    }
    expect_packed_equals_unpacked(st.backend->name, st.backend->gemm, st.backend->gemm_packed_a);
  }
}

// A block with a 40 x 33 weight (both orientations suit bf16), a 40-vector and an 8 x 5 weight
// (neither suits).
struct Block {
  ParamLayout layout;
  TensorView W, b, w_small;
  ParamBlock<float> block;
  Block() {
    W = layout.add("W", 40, 33);
    b = layout.add("b", 40, 1);
    w_small = layout.add("w_small", 8, 5);
    block = ParamBlock<float>(layout);
    fill_uniform(block.params(), block.size(), -1, 1, 9, 1, 0);
  }
  const float* w() const { return std::as_const(block).params() + W.offset; }
};

TEST(PackedWeights, FindsOnlyFreshPackedMatricesOfTheActiveBackend) {
  if (!cpu_info().avx512_bf16) GTEST_SKIP() << "no AVX512_BF16 on " << cpu_info().model;
  Block k;
  PackedWeights packed(k.block);
  packed.refresh();  // on fp32 (the default): nothing to pack
  EXPECT_EQ(packed.find(k.w(), 1, k.W.ld, 40, 33), nullptr);
  EXPECT_EQ(packed.packed_bytes(), 0u);
  ScopedGemmBackend bf16(gemm_backend("bf16-avx512"));
  EXPECT_EQ(packed.find(k.w(), 1, k.W.ld, 40, 33), nullptr) << "packed for fp32, used on bf16";
  packed.refresh();
  EXPECT_EQ(packed.refreshes(), 1);
  EXPECT_NE(packed.find(k.w(), 1, k.W.ld, 40, 33), nullptr);      // W
  EXPECT_NE(packed.find(k.w(), k.W.ld, 1, 33, 40), nullptr);      // W^T
  EXPECT_EQ(packed.find(k.w(), 1, k.W.ld, 40, 32), nullptr);      // another shape
  EXPECT_EQ(packed.find(k.w() + 1, 1, k.W.ld, 40, 33), nullptr);  // another pointer
  const float* small = std::as_const(k.block).params() + k.w_small.offset;
  EXPECT_EQ(packed.find(small, 1, k.w_small.ld, 8, 5), nullptr);  // too small for bf16: not packed
  packed.refresh();
  EXPECT_EQ(packed.refreshes(), 1) << "nothing changed, so nothing repacked";
  k.block.params()[k.W.offset] += 1.0f;  // a change
  EXPECT_EQ(packed.find(k.w(), 1, k.W.ld, 40, 33), nullptr) << "stale copy offered";
  packed.refresh();
  EXPECT_EQ(packed.refreshes(), 2);
  EXPECT_NE(packed.find(k.w(), 1, k.W.ld, 40, 33), nullptr);
  PackedWeights forward_only(k.block, true, false);
  forward_only.refresh();
  EXPECT_NE(forward_only.find(k.w(), 1, k.W.ld, 40, 33), nullptr);
  EXPECT_EQ(forward_only.find(k.w(), k.W.ld, 1, 33, 40), nullptr);
}

// Through kernels::gemm in a scope: the packed copy is taken while fresh, and after the weights
// change (without a refresh) the product still sees the new weights.
TEST(PackedWeights, ScopedProductsUseTheCopyOnlyWhileFresh) {
  if (!cpu_info().avx512_bf16) GTEST_SKIP() << "no AVX512_BF16 on " << cpu_info().model;
  ScopedGemmBackend bf16(gemm_backend("bf16-avx512"));
  Block k;
  PackedWeights packed(k.block);
  packed.refresh();
  const int N = 21;
  std::vector<float> X(33 * N), c_plain(40 * N), c_scoped(40 * N);
  fill_uniform(X.data(), X.size(), -1, 1, 9, 2, 0);
  auto product = [&](float* c) { gemm(40, N, 33, k.w(), 1, k.W.ld, X.data(), 1, 33, 0.0f, c, 40); };
  product(c_plain.data());
  {
    const UsePackedWeights use{&packed};
    EXPECT_NE(find_packed_a(k.w(), 1, k.W.ld, 40, 33), nullptr);
    product(c_scoped.data());
    EXPECT_EQ(0, std::memcmp(c_plain.data(), c_scoped.data(), c_plain.size() * sizeof(float)));
    for (ptrdiff_t c = 0; c < 33; ++c) k.block.params()[k.W.offset + c * k.W.ld] *= -2.0f;  // no refresh
    EXPECT_EQ(find_packed_a(k.w(), 1, k.W.ld, 40, 33), nullptr);
    product(c_scoped.data());
  }
  EXPECT_EQ(find_packed_a(k.w(), 1, k.W.ld, 40, 33), nullptr) << "the scope ended";
  product(c_plain.data());
  EXPECT_EQ(0, std::memcmp(c_plain.data(), c_scoped.data(), c_plain.size() * sizeof(float)))
      << "a product in the scope used the stale copy";
}

}  // namespace
}  // namespace qmp::kernels
