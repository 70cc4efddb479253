#pragma once
// Parsing TOML text at the boundary, with a syntax error located and kept on one line.
#include <string>
#include <string_view>

#include <toml++/toml.h>

namespace qmp::sim::io {

// Parses `text` (named `source` in messages). On a syntax error returns false and sets *error to
// "source:line:column: TOML syntax error: what toml++ says", one line (toml++ echoes the input,
// which may hold anything). Each caller throws its own error type with it.
bool parse_toml(std::string_view text, const std::string& source, toml::table& out, std::string* error);

}  // namespace qmp::sim::io
