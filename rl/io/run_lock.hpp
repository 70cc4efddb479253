// One process at a time per run directory. The lock is an flock on DIR/train.lock, which the
// kernel drops when its holder dies (even by kill -9); the file names the holder, so a refusal
// can say who holds it, and a lock left by a dead process is taken over and reported.
#pragma once

#include <stdexcept>
#include <string>

namespace qmp::rl::io {

// The directory is locked by another live process (a sweep on another rank, another terminal).
// `qmp train` exits with kExitRunInUse for it, so a sweep can tell a lost claim from a failure.
struct RunInUseError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
inline constexpr int kExitRunInUse = 75;  // EX_TEMPFAIL

class RunLock {
 public:
  // Takes the lock on `dir` (which must exist), or throws naming the process that holds it.
  explicit RunLock(const std::string& dir);
  ~RunLock();
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;

  // Non-empty when the lock was left by a process that is gone: what that process was.
  const std::string& taken_over_from() const { return taken_over_from_; }

 private:
  int fd_ = -1;
  std::string path_, taken_over_from_;
};

// Whether a live process holds `dir`'s lock now (a probe: it takes nothing).
bool run_lock_held(const std::string& dir);

// This host's name and the time now as ISO 8601 UTC, for the records of who ran what, when.
std::string host_name();
std::string utc_now();

// Removes the temporaries (NAME.tmp.PID) that write_atomic leaves when its process is killed
// mid-write. Call only while holding the directory's RunLock. Returns how many were removed.
int remove_stale_temporaries(const std::string& dir);

}  // namespace qmp::rl::io
