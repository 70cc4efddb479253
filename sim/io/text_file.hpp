#pragma once
// Reading an input file (a maze layout, an MJCF model, a config) at the boundary: a bounded
// size, and only regular files, so /dev/zero, a FIFO or a huge file is a named error and
// never an endless read or an exhausted memory.
#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace qmp::sim::io {

struct InputFileError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The limits every reader of that kind of file uses.
inline constexpr std::size_t kMaxConfigBytes = std::size_t(1) << 20;  // presets, config.toml, maze TOML
inline constexpr std::size_t kMaxModelBytes = std::size_t(16) << 20;  // MJCF models

// Text from an input made safe to echo in an error, which stays one line whatever the input
// holds: newlines, tabs and other control characters become escapes (\n, \t, \x01).
std::string one_line(std::string_view text);

// Names joined for a message, e.g. "maze, reacher, point".
std::string join(const std::vector<std::string>& names, const char* sep = ", ");

// Returns the whole file. Throws InputFileError, naming the path and `what` (e.g. "maze file"),
// when the path is missing, not a regular file, unreadable, or larger than max_bytes.
std::string read_text_file(const std::string& path, std::size_t max_bytes, const std::string& what);

}  // namespace qmp::sim::io
