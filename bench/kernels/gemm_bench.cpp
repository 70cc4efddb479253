// Eigen SGEMM at the learner's shapes: the effect of the cache-size hint and of padding the
// leading dimension away from powers of two. These decide kernels::configure_eigen() and
// kernels::padded_ld().
#include <benchmark/benchmark.h>
#include <omp.h>

#include <vector>

#include "common/peak.hpp"
#include "kernels/cpu.hpp"
#include "kernels/dense.hpp"
#include "kernels/gemm.hpp"
#include "kernels/gemm_backend.hpp"
#include "kernels/gemm_kernels.hpp"
#include "kernels/rng.hpp"

namespace {

using qmp::kernels::cmap;
using qmp::kernels::map;

struct Operands {
  std::vector<float> a, b, c;
  Operands(int m, int n, int k, int ld) : a(size_t(ld) * k), b(size_t(ld) * n), c(size_t(ld) * n) {
    qmp::kernels::fill_uniform(a.data(), a.size(), -1, 1, 1, 1, 0);
    qmp::kernels::fill_uniform(b.data(), b.size(), -1, 1, 1, 2, 0);
  }
};

// args: m = n = k, ld, cache hint (1/0)
void BM_SgemmEigen1T(benchmark::State& state) {
  const int n = int(state.range(0)), ld = int(state.range(1));
  const bool hint = state.range(2) != 0;
  if (hint) Eigen::setCpuCacheSizes(64 << 10, 1 << 20, 32 << 20);
  else Eigen::setCpuCacheSizes(32 << 10, 512 << 10, 16 << 20);  // roughly Eigen's own guess
  Operands op(n, n, n, ld);
  auto A = cmap(op.a.data(), n, n, ld);
  auto B = cmap(op.b.data(), n, n, ld);
  auto C = map(op.c.data(), n, n, ld);
  for (auto _ : state) {
    C.noalias() = A * B;
    benchmark::DoNotOptimize(op.c.data());
  }
  qmp::bench::report_flops(state, 2.0 * n * n * n, 1);
  Eigen::setCpuCacheSizes(64 << 10, 1 << 20, 32 << 20);
}
BENCHMARK(BM_SgemmEigen1T)
    ->ArgNames({"n", "ld", "hint"})
    ->Args({256, 256, 0})
    ->Args({256, 256, 1})
    ->Args({256, 272, 1})
    ->Args({1024, 1024, 1})
    ->Args({1024, 1040, 1});

// Ten independent 256^3 products, OpenMP across products (one product per thread at a time).
void BM_SgemmTenProducts(benchmark::State& state) {
  const int threads = int(state.range(0)), ld = int(state.range(1));
  qmp::kernels::configure_eigen();
  constexpr int kN = 256, kProducts = 10;
  std::vector<Operands> ops;
  for (int i = 0; i < kProducts; ++i) ops.emplace_back(kN, kN, kN, ld);
  qmp::bench::ThreadScope scope(threads);
  for (auto _ : state) {
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int i = 0; i < kProducts; ++i) {
      map(ops[i].c.data(), kN, kN, ld).noalias() = cmap(ops[i].a.data(), kN, kN, ld) * cmap(ops[i].b.data(), kN, kN, ld);
    }
    benchmark::ClobberMemory();
  }
  qmp::bench::report_flops(state, 2.0 * kN * kN * kN * kProducts, threads);
}
BENCHMARK(BM_SgemmTenProducts)->ArgNames({"threads", "ld"})->Args({1, 272})->Args({2, 256})->Args({2, 272})->UseRealTime();

}  // namespace

namespace {

// qmp's packed AVX-512 kernel against Eigen on the three product forms a layer needs:
// form 0: C = A B (forward), 1: C = A B^T (dW = dY X^T), 2: C = A^T B (dX = W^T dY).
void BM_SgemmForms(benchmark::State& state) {
  const int n = int(state.range(0)), form = int(state.range(1)), impl = int(state.range(2));
  const int ld = int(qmp::kernels::padded_ld(n));
  qmp::kernels::configure_eigen();
  Operands op(n, n, n, ld);
  auto A = cmap(op.a.data(), n, n, ld);
  auto B = cmap(op.b.data(), n, n, ld);
  auto C = map(op.c.data(), n, n, ld);
  for (auto _ : state) {
    if (impl == 0) {
      if (form == 0) C.noalias() = A * B;
      else if (form == 1) C.noalias() = A * B.transpose();
      else C.noalias() = A.transpose() * B;
    } else {
      const ptrdiff_t rs_a = form == 2 ? ld : 1, cs_a = form == 2 ? 1 : ld;
      const ptrdiff_t rs_b = form == 1 ? ld : 1, cs_b = form == 1 ? 1 : ld;
      qmp::kernels::sgemm(n, n, n, op.a.data(), rs_a, cs_a, op.b.data(), rs_b, cs_b, 0.0f, op.c.data(), ld);
    }
    benchmark::DoNotOptimize(op.c.data());
  }
  qmp::bench::report_flops(state, 2.0 * n * n * n, 1);
  state.SetLabel(impl == 0 ? "eigen" : "qmp");
}
BENCHMARK(BM_SgemmForms)->ArgNames({"n", "form", "impl"})->ArgsProduct({{256}, {0, 1, 2}, {0, 1}});

}  // namespace

namespace {

// One large SGEMM (1024^3) on 1 and 2 threads: the practical peak of a product on this machine,
// beside the FMA loop's theoretical one (peak_bench.cpp).
void BM_SgemmLarge(benchmark::State& state) {
  const int n = 1024, threads = int(state.range(0));
  const int ld = int(qmp::kernels::padded_ld(n));
  Operands op(n, n, n, ld);
  for (auto _ : state) {
    qmp::kernels::sgemm(n, n, n, op.a.data(), 1, ld, op.b.data(), 1, ld, 0.0f, op.c.data(), ld, threads);
    benchmark::DoNotOptimize(op.c.data());
  }
  qmp::bench::report_flops(state, 2.0 * n * n * n, threads);
}
BENCHMARK(BM_SgemmLarge)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime();

}  // namespace

namespace {

// The backend of benchmark argument 0 (its index in gemm_backends()), or null after marking the
// benchmark skipped with the reason this CPU cannot run it.
const qmp::kernels::GemmBackend* backend_or_skip(benchmark::State& state) {
  const auto all = qmp::kernels::gemm_backends();
  const auto& st = all.at(size_t(state.range(0)));
  if (!st.available) state.SkipWithError(("skipped: " + st.why_not).c_str());
  return st.available ? st.backend : nullptr;
}

// Every backend this CPU runs, on the three product forms of a layer at the learner's shapes:
// form 0: C = A B (forward: M = out, N = batch, K = in), 1: C = A B^T (dW: M = out, N = in,
// K = batch), 2: C = A^T B (dX: M = in, N = batch, K = out). One thread (the learner runs one
// network per thread). `peak_pct` is against this run's FP32 FMA peak, so a bf16 figure above
// 100 is possible (BM_BackendPeak gives each backend's own instruction peak).
// args: backend (0 fp32, 1 bf16-avx512, 2 bf16-amx), form, width (out = in), batch
void BM_GemmBackend(benchmark::State& state) {
  const qmp::kernels::GemmBackend* backend = backend_or_skip(state);
  if (!backend) return;
  const qmp::kernels::GemmBackend& be = *backend;
  const int form = int(state.range(1)), w = int(state.range(2)), batch = int(state.range(3));
  const int M = w, N = form == 1 ? w : batch, K = form == 1 ? batch : w;
  const int ld = int(qmp::kernels::padded_ld(std::max(w, batch)));
  Operands op(ld, ld, ld, ld);
  const ptrdiff_t rs_a = form == 2 ? ld : 1, cs_a = form == 2 ? 1 : ld;
  const ptrdiff_t rs_b = form == 1 ? ld : 1, cs_b = form == 1 ? 1 : ld;
  for (auto _ : state) {
    be.gemm(M, N, K, op.a.data(), rs_a, cs_a, op.b.data(), rs_b, cs_b, 0.0f, op.c.data(), ld, 1, {});
    benchmark::DoNotOptimize(op.c.data());
  }
  qmp::bench::report_flops(state, 2.0 * M * N * K, 1);
  state.SetLabel(be.name);
}
BENCHMARK(BM_GemmBackend)
    ->ArgNames({"backend", "form", "width", "batch"})
    ->ArgsProduct({{0, 1, 2}, {0, 1, 2}, {256}, {256, 32}});

// The instruction peaks `qmp info` prints: FP32 FMA, vdpbf16ps, AMX tdpbf16ps; 1 thread.
void BM_BackendPeak(benchmark::State& state) {
  const qmp::kernels::GemmBackend* backend = backend_or_skip(state);
  if (!backend) return;
  double g = 0;
  for (auto _ : state) g = backend->peak_gflops(1, 0.05);
  state.counters["GFLOP/s"] = g;
  state.SetLabel(backend->unit);
}
BENCHMARK(BM_BackendPeak)->ArgName("backend")->DenseRange(0, 2)->Iterations(3);

}  // namespace

namespace {

// The depth below which bf16 does not pay (kernels::kBf16MinDepth): the bf16 kernel called
// directly (below the threshold the backend would hand the product to FP32) against FP32, on a
// layer's forward at batch 256 with its tanh epilogue, K = the input width.
// args: kernel (0 fp32, 1 bf16-avx512 directly), K
void BM_SmallDepth(benchmark::State& state) {
  if (state.range(0) == 1 && !qmp::kernels::cpu_info().avx512_bf16) {
    state.SkipWithError("skipped: no AVX512_BF16");
    return;
  }
  const int M = 256, N = 256, K = int(state.range(1)), ld = 272;
  Operands op(ld, ld, ld, ld);
  std::vector<float> bias(M, 0.1f);
  const qmp::kernels::GemmEpilogue epi{bias.data(), qmp::kernels::Activation::kTanh};
  for (auto _ : state) {
    if (state.range(0) == 0) qmp::kernels::sgemm(M, N, K, op.a.data(), 1, ld, op.b.data(), 1, ld, 0.0f, op.c.data(), ld, 1, epi);
    else qmp::kernels::detail::gemm_bf16_avx512(M, N, K, op.a.data(), 1, ld, op.b.data(), 1, ld, 0.0f, op.c.data(), ld, 1, epi);
    benchmark::DoNotOptimize(op.c.data());
  }
  qmp::bench::report_flops(state, 2.0 * M * N * K, 1);
  state.SetLabel(state.range(0) == 0 ? "fp32" : "bf16-avx512 (direct)");
}
BENCHMARK(BM_SmallDepth)->ArgNames({"kernel", "K"})->ArgsProduct({{0, 1}, {4, 6, 8, 12, 16, 25, 32, 64}});

}  // namespace

namespace {

// Products with fewer than 16 rows, at the shapes a SAC update runs (batch 256, hidden 256):
// form 0: an output layer's forward, C (M x 256) = W (M x 256) H (the critic's M = 1, an actor's
// M = 2 act); form 1: its weight gradient dW (M x 256) = dY H^T; form 2: a few-input layer's
// input gradient dX (M x 256) = W^T dY with W (256 x M). qmp's small-rows kernel (impl 1, what
// sgemm runs for M < 16) against the Eigen products it replaced (impl 0).
void BM_SmallRows(benchmark::State& state) {
  const int M = int(state.range(0)), form = int(state.range(1)), impl = int(state.range(2));
  if (impl == 1 && !qmp::kernels::cpu_info().avx512) {
    state.SkipWithError("skipped: no AVX-512");
    return;
  }
  const int n = 256, ld = 272;
  qmp::kernels::configure_eigen();
  Operands op(ld, ld, ld, ld);
  // form 0: A = W col-major (M x n, ld 16), B = H (n x n) col-major; 1: A = dY (M x n), B = H^T
  // (row-major view of H); 2: A = W^T (W is n x M col-major, ld), B = dY (n x n) col-major.
  const ptrdiff_t lda = form == 2 ? ld : 16;
  const ptrdiff_t rs_a = form == 2 ? lda : 1, cs_a = form == 2 ? 1 : lda;
  const ptrdiff_t rs_b = form == 1 ? ld : 1, cs_b = form == 1 ? 1 : ld;
  auto C = map(op.c.data(), M, n, 16);
  for (auto _ : state) {
    if (impl == 0) {
      if (form == 0) C.noalias() = cmap(op.a.data(), M, n, lda) * cmap(op.b.data(), n, n, ld);
      else if (form == 1) C.noalias() = cmap(op.a.data(), M, n, lda) * cmap(op.b.data(), n, n, ld).transpose();
      else C.noalias() = cmap(op.a.data(), n, M, lda).transpose() * cmap(op.b.data(), n, n, ld);
    } else {
      qmp::kernels::sgemm(M, n, n, op.a.data(), rs_a, cs_a, op.b.data(), rs_b, cs_b, 0.0f, op.c.data(), 16);
    }
    benchmark::DoNotOptimize(op.c.data());
  }
  qmp::bench::report_flops(state, 2.0 * M * n * n, 1);
  state.SetLabel(impl == 0 ? "eigen" : "qmp small-rows");
}
BENCHMARK(BM_SmallRows)->ArgNames({"M", "form", "impl"})->ArgsProduct({{1, 4, 6, 8, 12}, {0, 1, 2}, {0, 1}});

}  // namespace
