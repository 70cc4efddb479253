#include "sim/io/toml_text.hpp"

#include "sim/io/text_file.hpp"

namespace qmp::sim::io {

bool parse_toml(std::string_view text, const std::string& source, toml::table& out, std::string* error) {
  try {
    out = toml::parse(text, source);
    return true;
  } catch (const toml::parse_error& e) {
    *error = source + ":" + std::to_string(e.source().begin.line) + ":" + std::to_string(e.source().begin.column) +
             ": TOML syntax error: " + one_line(e.description());
    return false;
  }
}

}  // namespace qmp::sim::io
