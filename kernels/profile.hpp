// Where the time goes on two cores (`qmp profile`): per-thread accumulators of steady_clock
// reads, taken only while profiling is on. It lives in kernels/ because the products it times
// are here, and sim/ and rl/ mark their parallel regions with it too.
//
//   Region      around a top-level parallel region, on the thread that starts it: its wall time,
//               per label ("sac.update", "maze.step", ...)
//   ThreadWork  inside the region's per-thread body: that thread's working time. A thread's
//               barrier wait in a region is the region's wall minus its work there.
//   Timed       a scope whose time goes to one counter of the calling thread (products, optimiser)
//   Span        a scope on the calling thread (Sac::update) that keeps the counters' deltas
//
// Off (the default), each of these is one relaxed atomic load and a branch: nothing is read
// from the clock and nothing is written.
#pragma once

#include <omp.h>

#include <atomic>
#include <string>
#include <vector>

namespace qmp::kernels::profile {

inline constexpr int kMaxThreads = 64;  // threads beyond this are not accounted

enum class Counter : int { kProduct = 0, kOptimiser, kCount };
enum class SpanKind : int { kUpdate = 0, kCount };

namespace detail {
inline std::atomic<bool> g_enabled{false};
}  // namespace detail

inline bool enabled() { return detail::g_enabled.load(std::memory_order_relaxed); }

// Zeroes every accumulator and starts (or stops) accounting. Call outside parallel regions.
void start();
void stop();

// The scopes' constructors and destructors test enabled() inline and do the rest out of line,
// in profile.cpp: they are also used from the per-ISA product files (kernels/CMakeLists.txt),
// which must not share inline code that the compiler may vectorise for their ISA.
class Timed {
 public:
  explicit Timed(Counter c) {
    if (enabled()) begin(c);
  }
  ~Timed() {
    if (slot_ >= 0) end();
  }
  Timed(const Timed&) = delete;
  Timed& operator=(const Timed&) = delete;

 private:
  void begin(Counter c);
  void end();
  int slot_ = -1, counter_ = -1;
  double t0_ = 0;
};

class ThreadWork {
 public:
  ThreadWork() {
    if (enabled()) begin();
  }
  ~ThreadWork() {
    if (slot_ >= 0) end();
  }
  ThreadWork(const ThreadWork&) = delete;
  ThreadWork& operator=(const ThreadWork&) = delete;

 private:
  void begin();
  void end();
  int slot_ = -1;
  double t0_ = 0;
};

// `label` must outlive the profile (a string literal).
class Region {
 public:
  explicit Region(const char* label) {
    if (enabled()) begin(label);
  }
  ~Region() {
    if (label_) end();
  }
  Region(const Region&) = delete;
  Region& operator=(const Region&) = delete;

 private:
  void begin(const char* label);
  void end();
  const char* label_ = nullptr;
  double t0_ = 0;
  double work0_[kMaxThreads];
};

class Span {
 public:
  explicit Span(SpanKind kind) : kind_(kind) {
    if (enabled()) begin();
  }
  ~Span() {
    if (on_) end();
  }
  Span(const Span&) = delete;
  Span& operator=(const Span&) = delete;

 private:
  static constexpr int kCounters = static_cast<int>(Counter::kCount);
  void begin();
  void end();
  SpanKind kind_;
  bool on_ = false;
  double t0_ = 0, regions0_ = 0;
  double work0_[kMaxThreads];
  double counters0_[kMaxThreads * kCounters];
};

// ---- the results (read after stop()) ------------------------------------------------------

struct RegionStats {
  std::string label;
  long count = 0;
  double wall = 0;                 // seconds, on the thread that started it
  std::vector<double> work;        // (threads) seconds of ThreadWork per thread
  std::vector<double> barrier;     // (threads) wall - work, for threads that worked in it
};

struct ThreadStats {
  double work = 0;     // in parallel regions
  double barrier = 0;  // waiting at the end of regions it worked in
  double serial = 0;   // thread 0 only: outside parallel regions (the serial code)
  double idle = 0;     // outside the regions it worked in (threads > 0)
  double counter[static_cast<int>(Counter::kCount)] = {};
};

struct SpanStats {
  long count = 0;
  double wall = 0;                                          // on the calling thread
  double busy = 0;                                          // thread-seconds: work + the caller's serial time
  double counter[static_cast<int>(Counter::kCount)] = {};  // thread-seconds
};

struct Report {
  double window = 0;  // seconds between start() and stop()
  int threads = 0;    // threads that did any work (at least 1)
  std::vector<RegionStats> regions;
  std::vector<ThreadStats> per_thread;  // (threads); each sums to window
  SpanStats spans[static_cast<int>(SpanKind::kCount)];
};

Report report();

}  // namespace qmp::kernels::profile
