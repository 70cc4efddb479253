#include "sim/io/text_file.hpp"

#include <filesystem>
#include <fstream>
#include <system_error>

namespace qmp::sim::io {

std::string join(const std::vector<std::string>& names, const char* sep) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : sep) + n;
  return s;
}

std::string one_line(std::string_view text) {
  std::string out;
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '\n') out += "\\n";
    else if (c == '\r') out += "\\r";
    else if (c == '\t') out += "\\t";
    else if (c < 0x20 || c == 0x7f) {
      static const char hex[] = "0123456789abcdef";
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 15];
    } else {
      out += ch;
    }
  }
  return out;
}

std::string read_text_file(const std::string& path, std::size_t max_bytes, const std::string& what) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) throw InputFileError(path + ": cannot open " + what + " (no such file)");
  if (fs::is_directory(st)) throw InputFileError(path + ": is a directory, expected a " + what);
  if (!fs::is_regular_file(st)) throw InputFileError(path + ": not a regular file, expected a " + what);
  const auto size = fs::file_size(path, ec);
  if (!ec && size > max_bytes)
    throw InputFileError(path + ": " + what + " is " + std::to_string(size) + " bytes, more than the limit of " +
                         std::to_string(max_bytes));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputFileError(path + ": cannot open " + what);
  // Read in chunks up to one byte past the limit, so a file that grew after the size check is
  // still caught without reading it all.
  std::string text;
  if (!ec) text.reserve(static_cast<std::size_t>(size) + 1);
  char chunk[1 << 16];
  while (in && text.size() <= max_bytes) {
    in.read(chunk, sizeof chunk);
    text.append(chunk, static_cast<std::size_t>(in.gcount()));
  }
  if (in.bad()) throw InputFileError(path + ": read error in " + what);
  if (text.size() > max_bytes)
    throw InputFileError(path + ": " + what + " is more than the limit of " + std::to_string(max_bytes) + " bytes");
  return text;
}

}  // namespace qmp::sim::io
