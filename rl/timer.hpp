// Stage timers: every stage of the update and of the training loop is timed, so a profile on
// two cores reads as a table of stages.
#pragma once

#include <chrono>
#include <deque>
#include <utility>

namespace qmp::rl {

class Stopwatch {
 public:
  Stopwatch() : t0_(std::chrono::steady_clock::now()) {}
  // Seconds since construction or the previous lap().
  double lap() {
    const auto t = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(t - t0_).count();
    t0_ = t;
    return s;
  }

 private:
  std::chrono::steady_clock::time_point t0_;
};

// A rate over the last `window` seconds, for progress lines: after a change of load (another
// job on the cores, a run paused with SIGSTOP, a slow start) the ETA follows within one window,
// where an average since the start would carry the change for the rest of the run.
class RecentRate {
 public:
  explicit RecentRate(double window_s) : window_s_(window_s) {}

  // `total` (a running count) was reached at time `t` (seconds, any origin; t non-decreasing).
  void add(double t, double total) {
    samples_.emplace_back(t, total);
    // Keep the newest sample at or before t - window as the front: the rate spans a full window.
    while (samples_.size() > 2 && samples_[1].first <= t - window_s_) samples_.pop_front();
  }
  // Per second, from the front sample to the newest; 0 before two samples span any time.
  double per_second() const {
    if (samples_.size() < 2) return 0.0;
    const double dt = samples_.back().first - samples_.front().first;
    return dt > 0 ? (samples_.back().second - samples_.front().second) / dt : 0.0;
  }

 private:
  double window_s_;
  std::deque<std::pair<double, double>> samples_;  // (t, total), oldest first
};

}  // namespace qmp::rl
