// A run directory's files with what differs between identical runs taken out (the timings),
// so tests can compare runs for bit-identity: same seed on other threads, resumed, batched.
#pragma once

#include <nlohmann/json.hpp>

#include <sstream>
#include <string>
#include <vector>

namespace qmp::test {

// progress.csv without its timing columns (env_steps_per_s and every "*_s" column).
inline std::string without_timing(const std::string& csv) {
  std::istringstream in(csv);
  std::string line, out;
  std::vector<bool> keep;
  bool header = true;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::string c;
    for (std::istringstream ls(line); std::getline(ls, c, ',');) cells.push_back(c);
    if (header) {
      for (const auto& h : cells) keep.push_back(!(h.size() > 2 && h.compare(h.size() - 2, 2, "_s") == 0));
      header = false;
    }
    for (size_t k = 0; k < cells.size(); ++k)
      if (k < keep.size() && keep[k]) out += cells[k] + ",";
    out += "\n";
  }
  return out;
}

// summary.json without its wall time, rate and thread count.
inline std::string summary_without_timing(const std::string& json_text) {
  nlohmann::json j = nlohmann::json::parse(json_text);
  // sessions: which process made the steps (threads, host, start time), not what they are.
  for (const char* k : {"wall_s", "env_steps_per_s", "threads", "sessions"}) j.erase(k);
  return j.dump(1);
}

// config.toml without the lines that start with `key_eq` (e.g. "threads = ").
inline std::string config_without_key(const std::string& toml, const std::string& key_eq) {
  std::istringstream in(toml);
  std::string line, out;
  while (std::getline(in, line))
    if (line.rfind(key_eq, 0) != 0) out += line + "\n";
  return out;
}

// config.toml without its train.threads line (results do not depend on it).
inline std::string config_without_threads(const std::string& toml) { return config_without_key(toml, "threads = "); }

// config.toml as a build from before sac.log_std_clamp existed wrote it.
inline std::string config_without_log_std_clamp(const std::string& toml) {
  return config_without_key(toml, "log_std_clamp = ");
}

}  // namespace qmp::test
