#include "rl/io/run_dir.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <limits>
#include <vector>

#include "sim/io/text_file.hpp"

namespace qmp::rl::io {

void check_output_path(const std::string& path) {
  namespace fs = std::filesystem;
  if (path.empty()) throw std::runtime_error("output path is empty");
  // The rename would replace a device node, a FIFO or a symlink with a regular file.
  std::error_code ec;
  const fs::file_status st = fs::symlink_status(path, ec);
  if (!ec && fs::exists(st) && !fs::is_regular_file(st))
    throw std::runtime_error(path + ": exists and is not a regular file (" +
                             (fs::is_symlink(st) ? "a symlink" : fs::is_directory(st) ? "a directory" : "a device, FIFO or socket") +
                             "); refusing to replace it");
}

void write_atomic(const std::string& path, const std::string& bytes) {
  check_output_path(path);
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path + ": cannot create " + tmp + ": " + std::strerror(errno));
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      throw std::runtime_error(path + ": write failed (disk full?)");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string err = std::strerror(errno);
    std::remove(tmp.c_str());
    throw std::runtime_error(path + ": cannot rename into place: " + err);
  }
}

std::string read_file(const std::string& path) {
  return sim::io::read_text_file(path, std::numeric_limits<size_t>::max() / 2, "file");
}

bool file_exists(const std::string& path) { return std::filesystem::exists(path); }

void make_dirs(const std::string& path) {
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec) throw std::runtime_error(path + ": cannot create directory: " + ec.message());
}

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> out;
  std::string x;
  for (std::istringstream in(line); std::getline(in, x, ',');) out.push_back(x);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

void put_string(std::ostream& os, const std::string& s) {
  put(os, uint64_t(s.size()));
  os.write(s.data(), static_cast<std::streamsize>(s.size()));
}

std::string get_string(std::istream& is, const char* what) {
  const uint64_t n = get<uint64_t>(is, what);
  // A length past the end of the stream is damage; allocating it first could take gigabytes.
  const std::streampos here = is.tellg();
  is.seekg(0, std::ios::end);
  const std::streampos end = is.tellg();
  is.seekg(here);
  if (here < 0 || end < 0 || n > uint64_t(end - here))
    throw std::runtime_error(std::string(what) + ": corrupt string length " + std::to_string(n) + " (past the end)");
  std::string s(n, '\0');
  is.read(s.data(), static_cast<std::streamsize>(n));
  if (!is) throw std::runtime_error(std::string(what) + ": file ended early");
  return s;
}

RunState run_state(const std::string& dir) {
  const bool summary = file_exists(dir + "/summary.json"), checkpoint = file_exists(dir + "/checkpoint.bin");
  if (summary) return checkpoint ? RunState::kFinished : RunState::kFinishedWithoutCheckpoint;
  if (checkpoint) return RunState::kCheckpointed;
  return file_exists(dir + "/progress.csv") ? RunState::kStarted : RunState::kEmpty;
}

}  // namespace qmp::rl::io
