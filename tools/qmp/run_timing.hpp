// What `qmp bench` and `qmp profile` read back from a short training run.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "rl/config/train_config.hpp"

namespace qmp::cli {

// progress.csv, one map per row from column name to value; throws naming the file and column
// when one of `required` is missing.
std::vector<std::map<std::string, double>> read_progress_rows(const std::string& path,
                                                              const std::vector<std::string>& required);

// A config's update rhythm in env steps over all tasks: `round` between updates, grouped to at
// least `min_round` env steps (the point task's rounds are 64), and the replay warm-up rounded up
// to whole rounds.
struct UpdateRhythm {
  int64_t round = 0, warm = 0;
};
UpdateRhythm update_rhythm(const rl::TrainConfig& c, int64_t min_round);

// A new directory under the system's temporary directory (PREFIX-XXXXXX), removed with all it
// holds when this goes out of scope, also on an error, unless keep() was called.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix);
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  void keep() { keep_ = true; }

 private:
  std::string path_;
  bool keep_ = false;
};

}  // namespace qmp::cli
