#include "rl/trainer/checkpoint_state.hpp"

#include <sstream>

#include "rl/io/checkpoint.hpp"
#include "rl/io/run_dir.hpp"

namespace qmp::rl {

namespace {

// The counters in file order, as (state field) pointers, so write and read cannot disagree.
std::vector<int64_t CheckpointState::*> counters() {
  return {&CheckpointState::env_steps, &CheckpointState::iteration,  &CheckpointState::grad_steps,
          &CheckpointState::steps_since_update, &CheckpointState::next_eval, &CheckpointState::n_evals,
          &CheckpointState::segment,   &CheckpointState::n_distill,  &CheckpointState::steps_at_last_eval,
          &CheckpointState::blowups};
}

// A training session's strings in file order, as the counters above.
std::vector<std::string TrainingSession::*> session_texts() {
  return {&TrainingSession::build_commit, &TrainingSession::backend, &TrainingSession::host,
          &TrainingSession::started_utc};
}

}  // namespace

std::string write_checkpoint(const CheckpointState& s, const Sac& sac, const std::vector<ReplayBuffer>& replay) {
  std::ostringstream os(std::ios::binary);
  io::put_string(os, s.config_toml);
  io::put_string(os, s.backend);
  for (auto field : counters()) io::put(os, s.*field);
  io::put(os, s.wall_s);
  io::put(os, s.last_distill_kl);
  io::put(os, s.gate_counter);
  sac.save(os);
  for (const ReplayBuffer& rb : replay) rb.save(os);
  io::put_string(os, s.csv);
  io::put(os, uint64_t(s.sessions.size()));
  for (const TrainingSession& t : s.sessions) {
    io::put(os, t.from_env_steps);
    for (auto text : session_texts()) io::put_string(os, t.*text);
    io::put(os, t.threads);
  }
  return io::seal_checkpoint(os.str());
}

CheckpointState read_checkpoint(const std::string& bytes, const std::string& path, Sac& sac,
                                std::vector<ReplayBuffer>& replay,
                                const std::function<void(const CheckpointState&)>& check_head) {
  const io::CheckpointPayload checkpoint = io::open_checkpoint(bytes, path);
  std::istringstream is(checkpoint.payload, std::ios::binary);
  const char* what = path.c_str();
  CheckpointState s;
  s.version = checkpoint.version;
  s.config_toml = io::get_string(is, what);
  s.backend = checkpoint.version == 1 ? "fp32" : io::get_string(is, what);
  if (check_head) check_head(s);
  for (auto field : counters()) s.*field = io::get<int64_t>(is, what);
  s.wall_s = io::get<double>(is, what);
  s.last_distill_kl = io::get<double>(is, what);
  s.gate_counter = io::get<uint64_t>(is, what);
  try {
    sac.load(is);
    for (ReplayBuffer& rb : replay) rb.load(is);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  s.csv = io::get_string(is, what);
  if (checkpoint.version >= 4) {
    const uint64_t n = io::get<uint64_t>(is, what);
    // A session takes at least its first env step, four string lengths and the thread count, so a
    // damaged count cannot allocate more sessions than the file could hold.
    constexpr size_t kMinSessionBytes = 8 + 4 * 8 + 4;
    if (n > checkpoint.payload.size() / kMinSessionBytes) throw std::runtime_error(path + ": corrupt training-session count");
    s.sessions.resize(n);
    for (TrainingSession& t : s.sessions) {
      t.from_env_steps = io::get<int64_t>(is, what);
      for (auto text : session_texts()) t.*text = io::get_string(is, what);
      t.threads = io::get<int32_t>(is, what);
    }
  }
  if (is.peek() != std::char_traits<char>::eof()) throw std::runtime_error(path + ": bytes after the end of the checkpoint");
  return s;
}

}  // namespace qmp::rl
