// Eigen SGEMM at the learner's shapes: the effect of the cache-size hint and of padding the
// leading dimension away from powers of two. These decide kernels::configure_eigen() and
// kernels::padded_ld().
#include <benchmark/benchmark.h>
#include <omp.h>

#include <vector>

#include "common/peak.hpp"
#include "kernels/dense.hpp"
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
