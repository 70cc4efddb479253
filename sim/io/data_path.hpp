#pragma once
// Where qmp's read-only data lives: presets, maze layouts, MJCF models and scripts, in one tree
// laid out as an install's share/qmp:
//   presets/<env>[-<variant>].toml   maze/<layout>.toml   models/<model>.xml   tools/plot_report.py
// The build tree has the same tree (build/<preset>/share/qmp, links into the sources made at
// configure time), so a binary finds its data the same way built or installed, from any working
// directory, and no source path is compiled in.
#include <stdexcept>
#include <string>

namespace qmp::sim::io {

struct DataNotFound : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// The environment variable naming a data root (a directory laid out as share/qmp).
inline constexpr const char* kDataDirEnv = "QMP_DATA_DIR";

// `relative` (e.g. "maze/large_maze.toml", or "presets" for a directory) found, in this order:
//   1. `explicit_path`, when non-empty (it must exist; it is returned as given);
//   2. the environment variable `override_env` (e.g. QMP_PRESET_DIR), when named and set: it
//      names `relative` itself;
//   3. $QMP_DATA_DIR/<relative>, when QMP_DATA_DIR is set;
//   4. <dir>/share/qmp/<relative> for <dir> the running binary's directory and each directory
//      above it, then the same from the shared object holding this code (a Python module):
//      the build tree and any install prefix (<prefix>/bin/qmp -> <prefix>/share/qmp).
// A set variable is authoritative: if what it names is missing, that is the error. Throws
// DataNotFound listing every place it looked and how to point qmp at the data.
std::string data_path(const std::string& relative, const std::string& explicit_path = "",
                      const char* override_env = nullptr);

}  // namespace qmp::sim::io
