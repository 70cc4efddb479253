// The machine's measured peaks: an FMA-throughput loop and one large SGEMM, on 1 and 2 threads.
#include <benchmark/benchmark.h>
#include <omp.h>

#include "common/peak.hpp"
#include "kernels/peak.hpp"

namespace {

void BM_FmaPeak(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  double gflops = 0;
  for (auto _ : state) gflops = qmp::kernels::measure_fma_peak_gflops(threads, 0.05);
  state.counters["GFLOP/s"] = gflops;
}
BENCHMARK(BM_FmaPeak)->Arg(1)->Arg(2)->Iterations(5)->UseRealTime();

}  // namespace
