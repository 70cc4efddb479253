// Running the built qmp binary from a test, as a user would, and reading what it wrote.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace qmp::test {

struct QmpOut {
  int code = 0;      // the exit status, or -1 if a signal ended it
  std::string text;  // stdout and stderr together
};

// The qmp target's file ($<TARGET_FILE:qmp>, tests/CMakeLists.txt): the test depends on it, so
// it is always built first and a test never skips for want of it.
inline std::string qmp_binary() { return QMP_BINARY; }

// `qmp ARGS` through the shell (so ARGS may quote), with stderr folded into the text.
inline QmpOut run_qmp(const std::string& args) {
  QmpOut o;
  FILE* p = ::popen((qmp_binary() + " " + args + " 2>&1").c_str(), "r");
  if (!p) return {-1, "popen failed"};
  std::array<char, 4096> buf;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) o.text.append(buf.data(), n);
  const int status = ::pclose(p);
  o.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return o;
}

inline int count_lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A temporary file's path, one per process: ctest runs tests in parallel, other checkouts too.
inline std::string temp_file(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("qmp_" + std::to_string(::getpid()) + "_" + name)).string();
}

inline void spit(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

// progress.csv without its timing columns (env_steps_per_s and after): what a run computes,
// which must be the same bit for bit however it was interrupted and resumed.
inline std::string deterministic_columns(const std::string& csv) {
  std::istringstream in(csv);
  std::string line, out;
  long keep = -1;
  while (std::getline(in, line)) {
    if (keep < 0) keep = std::count(line.begin(), line.begin() + long(line.find(",env_steps_per_s")), ',');
    std::istringstream cells(line);
    std::string cell;
    for (long k = 0; k <= keep && std::getline(cells, cell, ','); ++k) out += cell + ",";
    out += "\n";
  }
  return out;
}

}  // namespace qmp::test
