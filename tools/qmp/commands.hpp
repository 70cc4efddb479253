// The qmp binary's subcommands: each lives in its own file and adds itself to the app.
#pragma once

#include <CLI/CLI.hpp>

namespace qmp::cli {

// `qmp info`: build configuration, CPU features, threads, and the measured FMA peak.
void add_info_command(CLI::App& app);
// `qmp eval`: scripted expert or random policy, K episodes per task, success/return/length.
void add_eval_command(CLI::App& app);

}  // namespace qmp::cli
