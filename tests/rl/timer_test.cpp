#include "rl/timer.hpp"

#include <gtest/gtest.h>

namespace qmp::rl {
namespace {

TEST(RecentRate, IsZeroUntilTwoSamplesSpanTime) {
  RecentRate r(60.0);
  EXPECT_EQ(r.per_second(), 0.0);
  r.add(5.0, 100.0);
  EXPECT_EQ(r.per_second(), 0.0);
  r.add(5.0, 200.0);  // no time has passed
  EXPECT_EQ(r.per_second(), 0.0);
  r.add(7.0, 300.0);
  EXPECT_DOUBLE_EQ(r.per_second(), 100.0);  // (300 - 100) / (7 - 5)
}

TEST(RecentRate, FollowsAChangeOfSpeedWithinOneWindow) {
  // 100/s for 1000 s, then 10/s (another job took the cores): an average since the start still
  // says 79/s after 300 s more; the rate over the last 60 s says 10/s.
  RecentRate r(60.0);
  double total = 0;
  for (int t = 0; t <= 1000; ++t, total += 100) r.add(t, total);
  EXPECT_DOUBLE_EQ(r.per_second(), 100.0);
  total -= 100;
  for (int t = 1001; t <= 1300; ++t) r.add(t, total += 10);
  EXPECT_DOUBLE_EQ(r.per_second(), 10.0);
  EXPECT_NEAR(total / 1300.0, 79.2, 0.1);  // what the average since the start would say
}

TEST(RecentRate, SpansAtLeastTheWindowWhenSamplesAreSparse) {
  // Samples 50 s apart with a 60 s window: the rate spans the last two intervals (100 s), not one.
  RecentRate r(60.0);
  r.add(0, 0);
  r.add(50, 500);    // 10/s
  r.add(100, 1500);  // 20/s
  EXPECT_DOUBLE_EQ(r.per_second(), 15.0);  // from t = 0: no sample at or before t = 40 but 0
  r.add(150, 2500);                        // 20/s; the front moves to t = 50 (at or before 90)
  EXPECT_DOUBLE_EQ(r.per_second(), 20.0);
}

}  // namespace
}  // namespace qmp::rl
