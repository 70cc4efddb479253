// Whole-number lists as text ("0-4,7"): the parser behind --seeds, a sweep's seeds and
// qmp report --tasks. (Its seed form: tests/rl/sweep/sweep_test.cpp.)
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "rl/config/index_list.hpp"

namespace qmp::rl::config {
namespace {

TEST(IndexList, RangesAndCommaListsInTheOrderWritten) {
  EXPECT_EQ(parse_index_list("4-9", "task", 100), (std::vector<uint64_t>{4, 5, 6, 7, 8, 9}));
  EXPECT_EQ(parse_index_list("7,0-1", "task", 100), (std::vector<uint64_t>{7, 0, 1}));
  EXPECT_EQ(parse_index_list("0-9", "task", 10).size(), 10u);
  EXPECT_THROW(parse_index_list("0-10", "task", 10), std::invalid_argument);  // 11 > max_count
  for (const char* bad : {"", " 1", "1 ", "+1", "1e2", "4-", "9-4", "1;2"})
    EXPECT_THROW(parse_index_list(bad, "task", 100), std::invalid_argument) << bad;
}

TEST(IndexList, MessagesUseTheNoun) {
  try {
    parse_index_list("4-9,5", "task", 100);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "task 5 is given twice");
  }
  try {
    parse_index_list("x", "task", 20);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("at most 20 tasks in all"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace qmp::rl::config
