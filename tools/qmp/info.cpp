#include <omp.h>

#include <cstdio>
#include <string>

#include "kernels/peak.hpp"
#include "tools/qmp/commands.hpp"

namespace qmp::cli {

namespace {
struct InfoOptions {
  int threads = 0;
  double seconds = 0.2;
};
}  // namespace

void add_info_command(CLI::App& app) {
  auto opt = std::make_shared<InfoOptions>();
  CLI::App* cmd = app.add_subcommand("info", "Print the build configuration, the CPU's vector ISA and the measured FP32 FMA peak");
  cmd->add_option("--threads", opt->threads, "Threads for the peak measurement (0: 1 and all cores)")->check(CLI::Range(0, 1024));
  cmd->add_option("--seconds", opt->seconds, "Seconds per peak measurement")->check(CLI::Range(0.01, 60.0));
  cmd->callback([opt] {
    std::printf("qmp %s\n", QMP_VERSION_STRING);
    std::printf("vector ISA : %s (%d float lanes)\n", kernels::simd_isa_name(), kernels::simd_float_lanes());
    std::printf("cores      : %d (OpenMP max threads)\n", omp_get_max_threads());
    auto report = [&](int t) {
      const double g = kernels::measure_fma_peak_gflops(t, opt->seconds);
      std::printf("FP32 FMA peak, %d thread%s : %.1f GFLOP/s\n", t, t == 1 ? " " : "s", g);
    };
    if (opt->threads > 0) {
      report(opt->threads);
    } else {
      report(1);
      if (omp_get_max_threads() > 1) report(omp_get_max_threads());
    }
  });
}

}  // namespace qmp::cli
