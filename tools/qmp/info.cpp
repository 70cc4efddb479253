#include <omp.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "kernels/cpu.hpp"
#include "kernels/gemm_backend.hpp"
#include "kernels/peak.hpp"
#include "rl/build_info.hpp"
#include "rl/config/train_config.hpp"
#include "rl/trainer/trainer.hpp"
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
  CLI::App* cmd = app.add_subcommand("info", "Print the CPU, its vector ISA, the GEMM backends (available, chosen, each one's measured peak)");
  cmd->add_option("--threads", opt->threads, "Threads for the peak measurement (0: 1 and all cores)")->check(CLI::Range(0, 1024));
  cmd->add_option("--seconds", opt->seconds, "Seconds per peak measurement")->check(finite_number())->check(CLI::Range(0.01, 60.0));
  cmd->callback([opt] {
    const kernels::CpuInfo& cpu = kernels::cpu_info();
    std::printf("qmp %s (commit %s)\n", QMP_VERSION_STRING, rl::build_commit());
    std::printf("CPU        : %s\n", cpu.model.c_str());
    std::printf("caches     : L1d %zu KiB, L2 %zu KiB, L3 %zu MiB\n", cpu.l1d_bytes >> 10, cpu.l2_bytes >> 10,
                cpu.l3_bytes >> 20);
    std::printf("vector ISA : %s (%d float lanes)\n", kernels::simd_isa_name(), kernels::simd_float_lanes());
    std::printf("cores      : %d (OpenMP max threads)\n", omp_get_max_threads());
    // What `qmp train` picks with sac.precision = auto (and QMP_GEMM_BACKEND, when set).
    std::string chosen;
    try {
      chosen = rl::choose_run_backend(rl::SacSection{}, "", false, "").name;
    } catch (const std::exception& e) {
      chosen = std::string("none (") + e.what() + ")";
    }
    std::printf("GEMM backend for sac.precision = auto (%s where the CPU has it%s): %s\n", rl::kAutoPrecision,
                kernels::env_backend_name() ? "; QMP_GEMM_BACKEND set" : "", chosen.c_str());
    const int max_t = omp_get_max_threads();
    std::vector<int> counts;
    if (opt->threads > 0) counts = {opt->threads};
    else counts = max_t > 1 ? std::vector<int>{1, max_t} : std::vector<int>{1};
    for (const kernels::BackendStatus& b : kernels::gemm_backends()) {
      std::printf("  %-12s %-5s %s", b.backend->name, kernels::precision_name(b.backend->precision),
                  b.available ? "available" : "not available: ");
      if (!b.available) {
        std::printf("%s\n", b.why_not.c_str());
        continue;
      }
      std::printf("\n");
      for (int t : counts)
        std::printf("      peak, %s, %d thread%s: %.1f GFLOP/s\n", b.backend->unit, t, t == 1 ? " " : "s",
                    b.backend->peak_gflops(t, opt->seconds));
    }
  });
}

}  // namespace qmp::cli
