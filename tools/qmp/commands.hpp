// The qmp binary's subcommands: each lives in its own file and adds itself to the app.
#pragma once

#include <CLI/CLI.hpp>

namespace qmp::cli {

// `qmp info`: build configuration, CPU features, threads, and the measured FMA peak.
void add_info_command(CLI::App& app);
// `qmp eval`: scripted expert or random policy, K episodes per task, success/return/length.
void add_eval_command(CLI::App& app);
// `qmp train`: one method on one env, one seed or a range of seeds; writes a run directory.
void add_train_command(CLI::App& app);
// `qmp report`: final success per method over seeds, with a 95% interval.
void add_report_command(CLI::App& app);

}  // namespace qmp::cli
