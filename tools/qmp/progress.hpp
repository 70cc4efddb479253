// How the qmp commands show a run's progress on a terminal or in a log: the trainer reports
// (rl::TrainProgress), and this decides what a line looks like.
#pragma once

#include <string>

#include "rl/trainer/trainer.hpp"

namespace qmp::cli {

// "42s", "3m07s", "2h05m"; "?" for a negative, non-finite or absurd duration.
std::string duration(double seconds);

// Progress to stdout and notes to stderr. On a terminal (unless plain) the step lines rewrite
// one line; in a log every evaluation is a line of its own.
rl::ProgressSink terminal_progress(bool plain);

}  // namespace qmp::cli
