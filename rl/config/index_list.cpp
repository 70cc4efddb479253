#include "rl/config/index_list.hpp"

#include <algorithm>
#include <stdexcept>

namespace qmp::rl::config {

bool is_index_text(const std::string& s) {
  const bool digits = !s.empty() && s.size() <= 19 && s.find_first_not_of("0123456789") == std::string::npos;
  return digits && (s.size() < 19 || s <= "9223372036854775807");
}

std::vector<uint64_t> parse_index_list(const std::string& text, const std::string& noun, uint64_t max_count) {
  const std::string expected = "expected A-B (A <= B), A, or a comma list of those (e.g. 0-4,7), each in [0, 2^63), "
                               "at most " + std::to_string(max_count) + " " + noun + "s in all";
  std::vector<uint64_t> out;
  size_t start = 0;
  for (;;) {
    const size_t comma = text.find(',', start);
    const std::string part = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    const size_t dash = part.find('-');
    const std::string a = part.substr(0, dash), b = dash == std::string::npos ? a : part.substr(dash + 1);
    if (!is_index_text(a) || !is_index_text(b) || std::stoull(b) < std::stoull(a) ||
        std::stoull(b) - std::stoull(a) >= max_count - out.size())
      throw std::invalid_argument(expected);
    for (uint64_t s = std::stoull(a);; ++s) {  // to b inclusive, without wrapping at 2^64 - 1
      out.push_back(s);
      if (s == std::stoull(b)) break;
    }
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  std::vector<uint64_t> sorted = out;
  std::sort(sorted.begin(), sorted.end());
  if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end())
    throw std::invalid_argument(noun + " " + std::to_string(*std::adjacent_find(sorted.begin(), sorted.end())) +
                                " is given twice");
  return out;
}

}  // namespace qmp::rl::config
