#include "sim/io/data_path.hpp"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <system_error>
#include <vector>

#include "sim/io/text_file.hpp"

namespace qmp::sim::io {

namespace fs = std::filesystem;

namespace {

// The directories the data root is searched from: the running binary's, then the shared
// object's that holds this code when that is another file (qmp linked into a Python module).
std::vector<fs::path> binary_dirs() {
  std::vector<fs::path> dirs;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec && exe.is_absolute()) dirs.push_back(exe.parent_path());
  // For the main program glibc gives its argv[0], which may be relative (to a directory the
  // process may have left): only an absolute name is a place to look.
  Dl_info info{};
  if (::dladdr(reinterpret_cast<void*>(&binary_dirs), &info) != 0 && info.dli_fname &&
      fs::path(info.dli_fname).is_absolute()) {
    const fs::path so = fs::weakly_canonical(info.dli_fname, ec);
    if (!ec && so != exe) dirs.push_back(so.parent_path());
  }
  return dirs;
}

}  // namespace

std::string data_path(const std::string& relative, const std::string& explicit_path, const char* override_env) {
  std::error_code ec;
  if (!explicit_path.empty()) {
    if (fs::exists(explicit_path, ec)) return explicit_path;
    throw DataNotFound(explicit_path + ": no such file or directory (given for " + relative + ")");
  }
  if (override_env) {
    if (const char* v = std::getenv(override_env); v && *v) {
      if (fs::exists(v, ec)) return v;
      throw DataNotFound(std::string(override_env) + "=" + v + ": no such file or directory (it names " + relative + ")");
    }
  }
  if (const char* root = std::getenv(kDataDirEnv); root && *root) {
    const fs::path p = fs::path(root) / relative;
    if (fs::exists(p, ec)) return p.string();
    throw DataNotFound(std::string(kDataDirEnv) + "=" + root + ": no " + relative + " there (expected the share/qmp layout: " +
                       "presets/, maze/, models/)");
  }
  std::vector<std::string> looked;
  for (const fs::path& start : binary_dirs())
    for (fs::path d = start;; d = d.parent_path()) {
      const fs::path p = d / "share" / "qmp" / relative;
      if (fs::exists(p, ec)) return p.string();
      looked.push_back(p.string());
      if (d == d.root_path() || d.empty()) break;
    }
  const std::string where = join(looked);
  throw DataNotFound("cannot find qmp's " + relative + " (looked in: " + (where.empty() ? "nowhere" : where) +
                     (override_env ? std::string("; ") + override_env + " is unset" : std::string()) + "; " +
                     kDataDirEnv + " is unset): set " + kDataDirEnv +
                     " to a directory laid out as share/qmp, or install qmp (cmake --install)");
}

}  // namespace qmp::sim::io
