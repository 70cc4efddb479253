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

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)), tmp_(path_ + ".tmp." + std::to_string(::getpid())) {
  check_output_path(path_);
  out_.open(tmp_, std::ios::binary | std::ios::trunc);
  if (!out_) throw std::runtime_error(path_ + ": cannot create " + tmp_ + ": " + std::strerror(errno));
}

AtomicFile::~AtomicFile() {
  if (committed_) return;
  out_.close();
  std::remove(tmp_.c_str());
}

void AtomicFile::commit() {
  out_.flush();
  const bool written = static_cast<bool>(out_);
  out_.close();
  // On a throw the destructor removes the temporary.
  if (!written || out_.fail()) throw std::runtime_error(path_ + ": write failed (disk full?)");
  if (std::rename(tmp_.c_str(), path_.c_str()) != 0)
    throw std::runtime_error(path_ + ": cannot rename into place: " + std::strerror(errno));
  committed_ = true;
}

void write_atomic(const std::string& path, const std::string& bytes) {
  AtomicFile f(path);
  f.out().write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  f.commit();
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
