#include "rl/io/run_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <stdexcept>

namespace qmp::rl::io {

namespace {

std::string read_all(int fd) {
  std::string s;
  char buf[256];
  ::lseek(fd, 0, SEEK_SET);
  for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0;) s.append(buf, size_t(n));
  while (!s.empty() && (s.back() == '\n' || s.back() == '\0')) s.pop_back();
  return s;
}

std::string holder_description() {
  return "qmp train, pid " + std::to_string(::getpid()) + " on " + host_name() + ", since " + utc_now();
}

}  // namespace

std::string host_name() {
  char host[256] = "?";
  ::gethostname(host, sizeof host - 1);
  return host;
}

std::string utc_now() {
  char when[32] = "?";
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  if (::gmtime_r(&now, &tm)) std::strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return when;
}

bool run_lock_held(const std::string& dir) {
  const int fd = ::open((dir + "/train.lock").c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool held = ::flock(fd, LOCK_SH | LOCK_NB) != 0;
  ::close(fd);
  return held;
}

RunLock::RunLock(const std::string& dir) : path_(dir + "/train.lock") {
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw std::runtime_error(path_ + ": cannot create the run's lock file: " + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    const std::string holder = read_all(fd_);
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK)
      throw RunInUseError(dir + ": in use by another process (" + (holder.empty() ? "unknown" : holder) +
                               "); wait for it to finish or stop it");
    throw std::runtime_error(path_ + ": cannot lock: " + std::strerror(err));
  }
  // A holder that exited normally emptied the file; text left here is from one that died.
  taken_over_from_ = read_all(fd_);
  const std::string me = holder_description() + "\n";
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, me.data(), me.size(), 0) != ssize_t(me.size()))
    throw std::runtime_error(path_ + ": cannot write the run's lock file: " + std::strerror(errno));
}

RunLock::~RunLock() {
  if (fd_ < 0) return;
  // Emptied, not removed: removing a locked file lets a second process lock a new one beside it.
  if (::ftruncate(fd_, 0) != 0) {
  }
  ::close(fd_);
}

int remove_stale_temporaries(const std::string& dir) {
  namespace fs = std::filesystem;
  int removed = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    const size_t at = name.rfind(".tmp.");
    if (at == std::string::npos || at + 5 == name.size()) continue;
    if (name.find_first_not_of("0123456789", at + 5) != std::string::npos) continue;
    if (e.is_regular_file(ec) && fs::remove(e.path(), ec)) ++removed;
  }
  return removed;
}

}  // namespace qmp::rl::io
