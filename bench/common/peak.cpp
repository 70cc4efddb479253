#include "common/peak.hpp"

#include <omp.h>

#include <string>

#include "kernels/peak.hpp"

namespace qmp::bench {

void record_machine_context() {
  benchmark::AddCustomContext("simd_isa", qmp::kernels::simd_isa_name());
  benchmark::AddCustomContext("omp_max_threads", std::to_string(omp_get_max_threads()));
  benchmark::AddCustomContext("fma_peak_1t_gflops", std::to_string(peak_gflops(1)));
  benchmark::AddCustomContext("fma_peak_2t_gflops", std::to_string(peak_gflops(2)));
}

double peak_gflops(int threads) { return qmp::kernels::fma_peak_gflops(threads); }

void report_flops(benchmark::State& state, double flops_per_iter, int threads) {
  const double total = flops_per_iter * static_cast<double>(state.iterations());
  state.counters["GFLOP"] = benchmark::Counter(total * 1e-9, benchmark::Counter::kIsRate);
  // kIsRate divides by the elapsed seconds: (flops / peak_flops_per_s * 100) / s = percent.
  state.counters["peak_pct"] =
      benchmark::Counter(total * 1e-9 / peak_gflops(threads) * 100.0, benchmark::Counter::kIsRate);
}

ThreadScope::ThreadScope(int threads) : previous(omp_get_max_threads()) { omp_set_num_threads(threads); }
ThreadScope::~ThreadScope() { omp_set_num_threads(previous); }

}  // namespace qmp::bench
