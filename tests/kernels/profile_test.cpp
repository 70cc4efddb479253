// kernels/profile.hpp against known sleeps: a counter accumulates what was slept, a region's
// barrier is the fast thread's wait for the slow one, and each thread's accounts sum to the
// profile's window. Sleeps only lengthen under load, so the bounds are tight below, loose above.
#include "kernels/profile.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <chrono>
#include <thread>

namespace {

namespace prof = qmp::kernels::profile;

void sleep_ms(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

constexpr double kSlack = 0.25;  // seconds a loaded machine may add

TEST(Profile, TimedCounterAccumulatesAKnownSleep) {
  prof::start();
  for (int k = 0; k < 3; ++k) {
    const prof::Timed t(prof::Counter::kProduct);
    sleep_ms(10);
  }
  {
    const prof::Timed outer(prof::Counter::kOptimiser);
    const prof::Timed inner(prof::Counter::kOptimiser);  // nested: counted once
    sleep_ms(20);
  }
  prof::stop();
  const prof::Report r = prof::report();
  ASSERT_GE(r.per_thread.size(), 1u);
  const double product = r.per_thread[0].counter[int(prof::Counter::kProduct)];
  const double optimiser = r.per_thread[0].counter[int(prof::Counter::kOptimiser)];
  EXPECT_GE(product, 0.030);
  EXPECT_LT(product, 0.030 + kSlack);
  EXPECT_GE(optimiser, 0.020);
  EXPECT_LT(optimiser, 0.020 + kSlack);
  EXPECT_GE(r.window, product + optimiser);
}

TEST(Profile, OffRecordsNothing) {
  prof::start();
  prof::stop();
  {
    const prof::Timed t(prof::Counter::kProduct);
    const prof::Region region("off");
    sleep_ms(5);
  }
  const prof::Report r = prof::report();
  EXPECT_EQ(r.per_thread[0].counter[int(prof::Counter::kProduct)], 0.0);
  EXPECT_TRUE(r.regions.empty());
}

TEST(Profile, RegionSplitsWorkAndBarrierPerThread) {
  prof::start();
  int team = 1;
  {
    const prof::Region region("test.region");
#pragma omp parallel num_threads(2)
    {
      const prof::ThreadWork work;
      team = omp_get_num_threads();
      sleep_ms(omp_get_thread_num() == 0 ? 20 : 80);
    }
  }
  sleep_ms(30);  // serial on thread 0, idle on thread 1
  prof::stop();
  if (team < 2) GTEST_SKIP() << "OpenMP gave one thread";
  const prof::Report r = prof::report();
  ASSERT_EQ(r.threads, 2);
  ASSERT_EQ(r.regions.size(), 1u);
  const prof::RegionStats& g = r.regions[0];
  EXPECT_EQ(g.label, "test.region");
  EXPECT_EQ(g.count, 1);
  EXPECT_GE(g.work[0], 0.020);
  EXPECT_GE(g.work[1], 0.080);
  EXPECT_LT(g.work[1], 0.080 + kSlack);
  // Thread 0 finished its 20 ms and waited for thread 1's 80.
  EXPECT_GE(g.barrier[0], 0.080 - g.work[0] - 0.005);
  // The slow thread waits only for the region's end to reach the thread that started it.
  EXPECT_LT(g.barrier[1], g.barrier[0]);
  EXPECT_LT(g.barrier[1], kSlack);
  EXPECT_GE(g.wall, 0.080);
  EXPECT_GE(r.per_thread[0].serial, 0.030);
  EXPECT_GE(r.per_thread[1].idle, 0.030);
  EXPECT_EQ(r.per_thread[1].serial, 0.0);
  for (const prof::ThreadStats& s : r.per_thread)
    EXPECT_NEAR(s.work + s.barrier + s.serial + s.idle, r.window, 1e-9);
}

TEST(Profile, SpanKeepsTheCountersAndBusyTimeInsideIt) {
  prof::start();
  {
    const prof::Span span(prof::SpanKind::kUpdate);
    {
      const prof::Timed t(prof::Counter::kProduct);
      sleep_ms(15);
    }
    const prof::Region region("test.span");
#pragma omp parallel num_threads(2)
    {
      const prof::ThreadWork work;
      sleep_ms(10);
    }
  }
  {
    const prof::Timed t(prof::Counter::kProduct);  // outside the span
    sleep_ms(10);
  }
  prof::stop();
  const prof::Report r = prof::report();
  const prof::SpanStats& s = r.spans[int(prof::SpanKind::kUpdate)];
  EXPECT_EQ(s.count, 1);
  EXPECT_GE(s.counter[int(prof::Counter::kProduct)], 0.015);
  // Not the product outside it.
  EXPECT_LE(s.counter[int(prof::Counter::kProduct)], r.per_thread[0].counter[int(prof::Counter::kProduct)] - 0.010);
  EXPECT_GE(s.wall, 0.025);
  EXPECT_GE(s.busy, 0.025);  // the serial 15 ms plus at least one thread's 10
  EXPECT_LE(s.busy, 2 * s.wall + 1e-9);
}

}  // namespace
