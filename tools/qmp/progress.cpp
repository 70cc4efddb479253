#include "tools/qmp/progress.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>

namespace qmp::cli {

std::string duration(double s) {
  if (!(s >= 0) || s > 1e9) return "?";
  const int64_t t = int64_t(s + 0.5);
  if (t >= 3600) return fmt::format("{}h{:02}m", t / 3600, (t / 60) % 60);
  if (t >= 60) return fmt::format("{}m{:02}s", t / 60, t % 60);
  return fmt::format("{}s", t);
}

rl::ProgressSink terminal_progress(bool plain) {
  const bool tty = !plain && ::isatty(STDOUT_FILENO);
  return [tty](const rl::TrainProgress& p) {
    using Kind = rl::TrainProgress::Kind;
    if (p.kind == Kind::kNote) {
      fmt::print(stderr, "qmp: note: {}: {}\n", p.dir, p.text);
      return;
    }
    if (p.kind == Kind::kStart || !p.text.empty()) {
      if (tty) std::printf("\r%-100s\r", "");
      std::printf("%s%s\n", p.kind == Kind::kStart ? "" : (p.dir + ": ").c_str(), p.text.c_str());
      std::fflush(stdout);
      return;
    }
    const bool final = p.kind == Kind::kFinished;
    if (!tty && p.kind == Kind::kStep) return;
    const std::string line = fmt::format("{} {} seed {}: step {}/{}  success {:.3f}  {:.0f} env steps/s  ETA {}", p.env,
                                         p.method, p.seed, p.env_steps, p.env_steps_total, p.success,
                                         p.env_steps_per_s, final ? "done" : duration(p.eta_s));
    if (tty) {
      std::printf("\r%-100s", line.c_str());
      if (final) std::printf("\n");
    } else {
      std::printf("%s\n", line.c_str());
    }
    std::fflush(stdout);
  };
}

}  // namespace qmp::cli
