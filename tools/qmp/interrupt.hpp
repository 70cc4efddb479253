// SIGINT and SIGTERM as requests to stop, for the commands that train (train, sweep): the first
// stops each run at its next checkpoint, so no work is lost; the second stops at once (each run's
// last checkpoint is then what --resume continues from); a third ends the process as the signal
// would. A supervising qmp (sweep, train --seeds) passes each signal on to its children, and a
// child counts a signal that comes twice within a second once: a Ctrl-C reaches the whole
// process group, the child directly and again through its parent.
#pragma once

#include <sys/types.h>

#include <stdexcept>
#include <string>

#include "rl/trainer/trainer.hpp"

namespace qmp::cli {

void install_interrupt_handlers();

int interrupt_count();   // requests so far (signals more than a second apart)
int interrupt_signal();  // the first one's signal number (0: none yet)
std::string interrupt_name();  // "SIGINT", "SIGTERM" ("" before any)

// What the trainer polls (rl::TrainHooks::stop_request).
rl::TrainHooks::Stop stop_requested();

// A supervisor's children, to pass signals on to (at most 4096 at a time). A child registered
// after a signal gets it at once.
void forward_interrupts_to(pid_t child);
void stop_forwarding_to(pid_t child);

// The exit status of a process that stopped on a request: 128 + the signal, as the shell
// reports a process the signal ended (130 for SIGINT, 143 for SIGTERM).
int interrupted_exit_code();
bool is_interrupted_exit_code(int code);

// Thrown by a command that stopped on a request; main prints it and exits with exit_code.
struct Interrupted : std::runtime_error {
  explicit Interrupted(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace qmp::cli
