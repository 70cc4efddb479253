// Lists of whole numbers written as text, as seeds ("0-4,7") and task subsets ("4-9") are
// given on the command line and in sweep specs.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace qmp::rl::config {

// A whole number in [0, 2^63) (a TOML integer) in plain decimal digits: no sign, no spaces, no
// exponent. CLI11 alone would read "-1" as 2^64 - 1 and "" as 0.
bool is_index_text(const std::string& s);

// "A-B" (inclusive), "A", or a comma list of those ("0-4,7"), in the order written. Each is a
// whole number in [0, 2^63) (a TOML integer); at most `max_count` in all, none twice. Throws
// std::invalid_argument saying what was expected, with `noun` ("seed", "task") in its message.
std::vector<uint64_t> parse_index_list(const std::string& text, const std::string& noun, uint64_t max_count);

}  // namespace qmp::rl::config
