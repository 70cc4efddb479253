#include "tools/qmp/run_timing.hpp"

#include <stdlib.h>

#include <algorithm>
#include <filesystem>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

#include "rl/io/run_dir.hpp"
#include "sim/registry.hpp"

namespace qmp::cli {

std::vector<std::map<std::string, double>> read_progress_rows(const std::string& path,
                                                              const std::vector<std::string>& required) {
  std::istringstream in(rl::io::read_file(path));
  std::string line, cell;
  std::getline(in, line);
  std::vector<std::string> head;
  for (std::stringstream ss(line); std::getline(ss, cell, ',');) head.push_back(cell);
  for (const std::string& r : required)
    if (std::find(head.begin(), head.end(), r) == head.end()) throw std::runtime_error(path + ": no column " + r);
  std::vector<std::map<std::string, double>> rows;
  while (std::getline(in, line)) {
    std::map<std::string, double>& row = rows.emplace_back();
    std::stringstream ss(line);
    for (size_t k = 0; k < head.size() && std::getline(ss, cell, ','); ++k) row[head[k]] = std::atof(cell.c_str());
  }
  return rows;
}

UpdateRhythm update_rhythm(const rl::TrainConfig& c, int64_t min_round) {
  const int n_task = sim::find_env_family(c.env.name).make(1, 0, c.env.options)->n_task();
  const int64_t update = int64_t(c.train.steps_per_update) * n_task;
  UpdateRhythm r;
  r.round = update * std::max<int64_t>(1, (min_round + update - 1) / update);
  r.warm = (int64_t(c.train.min_buffer) * n_task + r.round - 1) / r.round * r.round;
  return r;
}

TempDir::TempDir(const std::string& prefix) {
  std::string tmpl = (std::filesystem::temp_directory_path() / (prefix + "-XXXXXX")).string();
  if (!::mkdtemp(tmpl.data())) throw std::runtime_error("cannot create a temporary directory " + tmpl);
  path_ = tmpl;
}

TempDir::~TempDir() {
  std::error_code ec;
  if (!keep_) std::filesystem::remove_all(path_, ec);
}

}  // namespace qmp::cli
