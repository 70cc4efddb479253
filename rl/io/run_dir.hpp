// Run directories: every file is written whole to a temporary beside it and renamed into
// place, so an interrupted run never leaves a half-written config, CSV, summary or checkpoint.
#pragma once

#include <cstdint>
#include <fstream>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

namespace qmp::rl::io {

// A file written in pieces to path.tmp.<pid> and renamed into place by commit(); destroyed
// uncommitted (an exception on the way), it removes the temporary, so `path` is either the old
// file or the whole new one. For output too large to hold in memory first (`qmp eval --record`).
class AtomicFile {
 public:
  explicit AtomicFile(std::string path);  // throws naming the path if it cannot be written
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile();
  std::ostream& out() { return out_; }
  void commit();  // throws naming the path (a failed write, the rename)

 private:
  std::string path_, tmp_;
  std::ofstream out_;
  bool committed_ = false;
};

// Writes `bytes` to `path` via path.tmp.<pid> + rename. Throws naming the path.
void write_atomic(const std::string& path, const std::string& bytes);
// Throws unless write_atomic may write `path`: it is not empty, and nothing but a regular file
// sits there (the rename would replace a device, a FIFO or a symlink). For checking early.
void check_output_path(const std::string& path);
// The whole file; throws naming the path if it is missing, not a regular file or unreadable.
std::string read_file(const std::string& path);
bool file_exists(const std::string& path);
// Creates the directory and its parents; throws naming the path on failure.
void make_dirs(const std::string& path);
// The comma-separated cells of one progress.csv line (a trailing comma ends an empty cell).
std::vector<std::string> split_csv_line(const std::string& line);

// Where a run directory is in its life, from the files it holds (train.lock aside).
enum class RunState {
  kEmpty,                      // no progress.csv: nothing trained (a config.toml may be there)
  kStarted,                    // progress.csv, no checkpoint yet: killed before its first one
  kCheckpointed,               // checkpoint.bin, no summary.json: resumable
  kFinished,                   // summary.json and checkpoint.bin: done, and extendable
  kFinishedWithoutCheckpoint,  // summary.json only (train.checkpoint_every = 0)
};
RunState run_state(const std::string& dir);

// Plain binary values for checkpoints.
template <class V>
void put(std::ostream& os, const V& v) {
  os.write(reinterpret_cast<const char*>(&v), sizeof(V));
}
template <class V>
V get(std::istream& is, const char* what = "checkpoint") {
  V v{};
  is.read(reinterpret_cast<char*>(&v), sizeof(V));
  if (!is) throw std::runtime_error(std::string(what) + ": file ended early");
  return v;
}
void put_string(std::ostream& os, const std::string& s);
std::string get_string(std::istream& is, const char* what = "checkpoint");

}  // namespace qmp::rl::io
