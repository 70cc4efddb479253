#include "kernels/profile.hpp"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <mutex>

namespace qmp::kernels::profile {

namespace {

constexpr int kCounters = static_cast<int>(Counter::kCount);

// One cache line per thread, written only by that thread.
struct alignas(64) ThreadSlot {
  double work = 0;  // seconds in ThreadWork scopes (top-level regions only)
  double counter[kCounters] = {};
  int timed_depth = 0;  // nested Timed scopes count once
};
ThreadSlot g_slots[kMaxThreads];

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
int slot_index() {
  const int t = omp_get_thread_num();
  return t < kMaxThreads ? t : -1;
}

// Written by the thread that ends a top-level region or span, under the mutex (top-level
// regions may be started by several non-OpenMP threads at once).
struct Totals {
  std::mutex mutex;
  double t_start = 0, t_stop = 0;
  double regions_wall = 0;  // all top-level regions, for spans
  std::vector<RegionStats> regions;
  std::vector<double> region_share;  // (kMaxThreads) wall of regions each thread worked in
  SpanStats spans[static_cast<int>(SpanKind::kCount)];
};
Totals& totals() {
  static Totals t;
  return t;
}

}  // namespace

namespace {

void region_done(const char* label, double wall, const double* work_before) {
  Totals& T = totals();
  const std::lock_guard<std::mutex> lock(T.mutex);
  auto it = std::find_if(T.regions.begin(), T.regions.end(),
                         [&](const RegionStats& r) { return r.label == label; });
  if (it == T.regions.end()) {
    T.regions.push_back(RegionStats{label, 0, 0, std::vector<double>(kMaxThreads), std::vector<double>(kMaxThreads)});
    it = T.regions.end() - 1;
  }
  ++it->count;
  it->wall += wall;
  T.regions_wall += wall;
  for (int t = 0; t < kMaxThreads; ++t) {
    const double w = g_slots[t].work - work_before[t];
    if (w <= 0) continue;  // not in this region's team, or given no iterations: idle
    it->work[t] += w;
    it->barrier[t] += std::max(0.0, wall - w);
    T.region_share[t] += wall;
  }
}

void span_done(SpanKind kind, double wall, const double* counters_before, const double* work_before,
               double regions_before) {
  Totals& T = totals();
  const std::lock_guard<std::mutex> lock(T.mutex);
  SpanStats& s = T.spans[static_cast<int>(kind)];
  ++s.count;
  s.wall += wall;
  // The caller's time outside the span's parallel regions is serial work it did itself.
  s.busy += std::max(0.0, wall - (T.regions_wall - regions_before));
  for (int t = 0; t < kMaxThreads; ++t) {
    s.busy += g_slots[t].work - work_before[t];
    for (int c = 0; c < kCounters; ++c) s.counter[c] += g_slots[t].counter[c] - counters_before[t * kCounters + c];
  }
}

double regions_wall() {
  Totals& T = totals();
  const std::lock_guard<std::mutex> lock(T.mutex);
  return T.regions_wall;
}

}  // namespace

// ---- the scopes ---------------------------------------------------------------------------

void Timed::begin(Counter c) {
  slot_ = slot_index();
  if (slot_ < 0 || g_slots[slot_].timed_depth++ > 0) return;
  counter_ = static_cast<int>(c);
  t0_ = now_s();
}
void Timed::end() {
  ThreadSlot& s = g_slots[slot_];
  --s.timed_depth;
  if (counter_ >= 0) s.counter[counter_] += now_s() - t0_;
}

void ThreadWork::begin() {
  // Only the threads of a top-level region: work in nested regions is inside their parent's.
  if (omp_get_level() != 1) return;
  slot_ = slot_index();
  if (slot_ >= 0) t0_ = now_s();
}
void ThreadWork::end() { g_slots[slot_].work += now_s() - t0_; }

void Region::begin(const char* label) {
  if (omp_get_level() != 0) return;
  label_ = label;
  for (int t = 0; t < kMaxThreads; ++t) work0_[t] = g_slots[t].work;
  t0_ = now_s();
}
void Region::end() { region_done(label_, now_s() - t0_, work0_); }

void Span::begin() {
  if (omp_get_level() != 0) return;
  on_ = true;
  for (int t = 0; t < kMaxThreads; ++t) {
    work0_[t] = g_slots[t].work;
    for (int c = 0; c < kCounters; ++c) counters0_[t * kCounters + c] = g_slots[t].counter[c];
  }
  regions0_ = regions_wall();
  t0_ = now_s();
}
void Span::end() { span_done(kind_, now_s() - t0_, counters0_, work0_, regions0_); }

void start() {
  Totals& T = totals();
  {
    const std::lock_guard<std::mutex> lock(T.mutex);
    T.regions.clear();
    T.region_share.assign(kMaxThreads, 0.0);
    T.regions_wall = 0;
    for (SpanStats& s : T.spans) s = SpanStats{};
    for (ThreadSlot& s : g_slots) s = ThreadSlot{};
    T.t_start = now_s();
    T.t_stop = 0;
  }
  detail::g_enabled.store(true, std::memory_order_relaxed);
}

void stop() {
  detail::g_enabled.store(false, std::memory_order_relaxed);
  Totals& T = totals();
  const std::lock_guard<std::mutex> lock(T.mutex);
  T.t_stop = now_s();
}

Report report() {
  Totals& T = totals();
  const std::lock_guard<std::mutex> lock(T.mutex);
  Report r;
  r.window = (T.t_stop > 0 ? T.t_stop : now_s()) - T.t_start;
  int n = 1;
  for (int t = 0; t < kMaxThreads; ++t)
    if (g_slots[t].work > 0 || (t < static_cast<int>(T.region_share.size()) && T.region_share[t] > 0)) n = t + 1;
  r.threads = n;
  r.per_thread.resize(n);
  for (const RegionStats& g : T.regions) {
    RegionStats c = g;
    c.work.resize(n);
    c.barrier.resize(n);
    for (int t = 0; t < n; ++t) {
      r.per_thread[t].work += g.work[t];
      r.per_thread[t].barrier += g.barrier[t];
    }
    r.regions.push_back(std::move(c));
  }
  std::sort(r.regions.begin(), r.regions.end(), [](const RegionStats& a, const RegionStats& b) { return a.wall > b.wall; });
  for (int t = 0; t < n; ++t) {
    ThreadStats& s = r.per_thread[t];
    for (int c = 0; c < kCounters; ++c) s.counter[c] = g_slots[t].counter[c];
    // Thread 0 runs the serial code between regions (and every region it started but worked
    // in through nobody, e.g. a one-thread region), the others wait for the next region.
    const double outside = std::max(0.0, r.window - s.work - s.barrier);
    (t == 0 ? s.serial : s.idle) = outside;
  }
  std::copy(std::begin(T.spans), std::end(T.spans), std::begin(r.spans));
  return r;
}

}  // namespace qmp::kernels::profile
