// The qmp binary's subcommands: each lives in its own file and adds itself to the app.
#pragma once

#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "rl/config/index_list.hpp"

namespace qmp::cli {

// CLI11's Range lets NaN through (every comparison with NaN is false); check this first.
inline CLI::Validator finite_number() {
  return CLI::Validator(
      [](std::string& s) {
        char* end = nullptr;
        const double v = std::strtod(s.c_str(), &end);
        return end != s.c_str() && *end == '\0' && std::isfinite(v) ? std::string() : "expected a finite number";
      },
      "FINITE");
}

// A seed is a plain decimal in [0, 2^63), the range of a TOML integer (config.toml records it).
inline CLI::Validator seed_number() {
  return CLI::Validator(
      [](std::string& s) {
        return rl::config::is_index_text(s) ? std::string() : "expected a seed, a whole number in [0, 2^63)";
      },
      "SEED");
}

// Whether the --set list sets `key` (KEY=VALUE).
inline bool sets_key(const std::vector<std::string>& sets, const std::string& key) {
  for (const std::string& s : sets)
    if (s.rfind(key + "=", 0) == 0) return true;
  return false;
}

// An output path must name something.
inline CLI::Validator non_empty() {
  return CLI::Validator([](std::string& s) { return s.empty() ? std::string("expected a non-empty path") : std::string(); },
                        "PATH");
}

// The command line as given, "qmp" first, each argument shell-quoted where it needs it: for
// outputs that record how they were made (`qmp report --plots`). Set once by main().
void set_command_line(int argc, char** argv);
const std::string& command_line();

// `qmp info`: build configuration, CPU features, threads, and the measured FMA peak.
void add_info_command(CLI::App& app);
// `qmp eval`: scripted expert or random policy, K episodes per task, success/return/length.
void add_eval_command(CLI::App& app);
// `qmp train`: one method on one env, one seed or a range of seeds; writes a run directory.
void add_train_command(CLI::App& app);
// `qmp report`: final success per method over seeds, with a 95% interval.
void add_report_command(CLI::App& app);
// `qmp sweep`: a grid of runs from a TOML spec, resumable after any interruption.
void add_sweep_command(CLI::App& app);
// `qmp bench`: the throughput table (env steps, SAC updates, Q-switch share, trainer) with peers.
void add_bench_command(CLI::App& app);
// `qmp profile`: a short training run, timed by stage, inside the update, and per thread.
void add_profile_command(CLI::App& app);
// `qmp model`: info (the tree, joints, masses, actuators of an MJCF file) and check (our
// dynamics against MuJoCo on it, when built with MuJoCo).
void add_model_command(CLI::App& app);

}  // namespace qmp::cli
