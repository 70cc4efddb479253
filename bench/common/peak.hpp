// Helpers every benchmark uses to report GFLOP/s and its share of the measured peak.
#pragma once

#include <benchmark/benchmark.h>

namespace qmp::bench {

// Measures the FMA peak on 1 and 2 threads and adds it to the benchmark context
// (fma_peak_1t_gflops, fma_peak_2t_gflops).
void record_machine_context();

// Peak (GFLOP/s) measured in this run for `threads` threads.
double peak_gflops(int threads);

// Sets the rate counters GFLOP (shown as GFLOP/s) and peak_pct (percent of the `threads`-thread
// FMA peak measured in this run, shown with a "/s" suffix that Google Benchmark adds to rates).
void report_flops(benchmark::State& state, double flops_per_iter, int threads);

// Runs `threads` OpenMP threads for the body of a benchmark; restores the previous count.
struct ThreadScope {
  explicit ThreadScope(int threads);
  ~ThreadScope();
  int previous;
};

}  // namespace qmp::bench
