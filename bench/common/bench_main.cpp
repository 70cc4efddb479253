// Shared main for every qmp benchmark binary: prints the machine context and the FMA peak
// measured in this same run, so every kernel's GFLOP/s can be read as a share of it.
#include <benchmark/benchmark.h>
#include <omp.h>

#include <cstdio>

#include "common/peak.hpp"
#include "kernels/peak.hpp"

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  qmp::bench::record_machine_context();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
