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
