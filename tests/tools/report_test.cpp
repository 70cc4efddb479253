// qmp report's arithmetic: the t quantiles and the per-method mean and 95% interval.
#include <gtest/gtest.h>

#include <cmath>

#include "rl/io/report.hpp"

namespace qmp::rl::io {
namespace {

TEST(Report, TQuantilesAndIntervals) {
  EXPECT_DOUBLE_EQ(t95(1), 12.706);
  EXPECT_DOUBLE_EQ(t95(2), 4.303);
  EXPECT_NEAR(t95(1000), 1.96, 0.01);
  std::vector<RunInfo> runs;
  for (double s : {0.2, 0.4, 0.6}) runs.push_back(RunInfo{"d", "maze", "qmp", 0, s, 100, 10, true});
  runs.push_back(RunInfo{"d", "maze", "separated", 0, 0.5, 50, 5, false});
  const auto rows = summarize(runs);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].method, "separated");  // sorted by mean, best first
  EXPECT_EQ(rows[0].unfinished, 1);
  EXPECT_EQ(rows[0].half_width, 0.0);
  EXPECT_NEAR(rows[1].mean, 0.4, 1e-12);
  EXPECT_NEAR(rows[1].half_width, 4.303 * 0.2 / std::sqrt(3.0), 1e-12);  // sd 0.2 over 3 seeds
  const std::string md = format_table(rows, true);
  EXPECT_NE(md.find("| maze | qmp | 3 | 0.400 |"), std::string::npos) << md;
}

}  // namespace
}  // namespace qmp::rl::io
