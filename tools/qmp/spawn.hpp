// Child `qmp` processes for the commands that run several runs (train --seeds, sweep).
#pragma once

#include <sys/types.h>

#include <string>
#include <vector>

namespace qmp::cli {

// Starts this binary with `args` (args[0] is the program name), its stdout and stderr going to
// `log_path` (appended to, or truncated). The child dies with this process, so a killed parent
// leaves no child holding a run directory. Returns the child's pid; throws if fork fails.
pid_t spawn_self(std::vector<std::string> args, const std::string& log_path, bool append);

}  // namespace qmp::cli

namespace qmp::cli {

// Runs `args` (args[0] is looked up on PATH) with `extra_env` ("NAME=VALUE") added to this
// process's environment, waits for it, and returns its exit status (-1 if a signal ended it,
// 127 if it could not start). Its stdout goes to `out_path` ("" keeps ours), stderr with it when
// `with_stderr`. The child dies with this process.
int run_program(const std::vector<std::string>& args, const std::vector<std::string>& extra_env,
                const std::string& out_path, bool with_stderr);

}  // namespace qmp::cli
