// A trainer's checkpoint: its counters, the learner and the replay buffers, inside the checksummed
// envelope of rl/io/checkpoint.hpp. One writer and one reader, so the trainer and the fuzz
// target (tests/fuzz/checkpoint_fuzz.cpp) read the same format.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "rl/replay.hpp"
#include "rl/sac.hpp"

namespace qmp::rl {

// One stretch of training by one process, from `from_env_steps` to the next session's start
// (or the run's end): which build, backend, thread count and host made those env steps. A
// session killed before its next checkpoint is not listed; its steps were redone by the next.
struct TrainingSession {
  int64_t from_env_steps = 0;
  std::string build_commit, backend, host, started_utc;
  int32_t threads = 0;
};

// Everything but the learner and the buffers, in file order.
struct CheckpointState {
  int version = 0;          // of the file's format (rl/io/checkpoint.hpp)
  std::string config_toml;  // the config the run was written with
  std::string backend;      // its GEMM backend ("fp32" in version-1 files, which predate backends)
  int64_t env_steps = 0, iteration = 0, grad_steps = 0, steps_since_update = 0, next_eval = 0, n_evals = 0,
          segment = 0, n_distill = 0, steps_at_last_eval = 0, blowups = 0;
  double wall_s = 0, last_distill_kl = 0;
  uint64_t gate_counter = 0;
  std::string csv;  // progress.csv as of the checkpoint
  std::vector<TrainingSession> sessions;  // oldest first; empty before version 4
};

// The checkpoint file's bytes (sealed: version, size, checksum).
std::string write_checkpoint(const CheckpointState& state, const Sac& sac, const std::vector<ReplayBuffer>& replay);

// Reads a checkpoint file's bytes into state, sac and replay (which must have the run's shapes).
// `check_head` sees the state once its config and backend are read, before the learner is, so
// a checkpoint of another run is reported as such rather than as a shape mismatch. Throws
// std::runtime_error naming `path`.
CheckpointState read_checkpoint(const std::string& bytes, const std::string& path, Sac& sac,
                                std::vector<ReplayBuffer>& replay,
                                const std::function<void(const CheckpointState&)>& check_head);

}  // namespace qmp::rl
