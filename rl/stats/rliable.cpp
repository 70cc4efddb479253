#include "rl/stats/rliable.hpp"
#include "kernels/rng_streams.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "kernels/rng.hpp"
#include "sim/batch.hpp"

namespace qmp::rl::stats {

namespace {

void require_nonempty(const Scores& s, const char* what) {
  if (s.n_run < 1 || s.n_task < 1 || s.v.size() != size_t(s.n_run) * s.n_task)
    throw std::invalid_argument(std::string(what) + ": expected a non-empty runs x tasks score matrix, got " +
                                std::to_string(s.n_run) + " x " + std::to_string(s.n_task) + " with " +
                                std::to_string(s.v.size()) + " values");
}

}  // namespace

std::vector<double> task_means(const Scores& s) {
  require_nonempty(s, "task_means");
  std::vector<double> m(s.n_task, 0.0);
  for (int r = 0; r < s.n_run; ++r)
    for (int t = 0; t < s.n_task; ++t) m[t] += s.at(r, t);
  for (double& x : m) x /= s.n_run;
  return m;
}

double mean(const Scores& s) {
  require_nonempty(s, "mean");
  double sum = 0;
  for (double m : task_means(s)) sum += m;
  return sum / s.n_task;
}

double median(const Scores& s) {
  require_nonempty(s, "median");
  std::vector<double> m = task_means(s);
  std::sort(m.begin(), m.end());
  return percentile_sorted(m, 0.5);
}

double iqm(const Scores& s) {
  require_nonempty(s, "iqm");
  std::vector<double> x = s.v;
  std::sort(x.begin(), x.end());
  const size_t cut = x.size() / 4;
  double sum = 0;
  for (size_t i = cut; i < x.size() - cut; ++i) sum += x[i];
  return sum / double(x.size() - 2 * cut);
}

double optimality_gap(const Scores& s, double gamma) {
  require_nonempty(s, "optimality_gap");
  double sum = 0;
  for (double x : s.v) sum += std::min(x, gamma);
  return gamma - sum / double(s.v.size());
}

double fraction_above(const Scores& s, double tau) {
  require_nonempty(s, "fraction_above");
  int above = 0;
  for (double x : s.v) above += x > tau;
  // Every task has the same number of runs, so the mean over tasks is the pooled fraction.
  return double(above) / double(s.v.size());
}

double probability_of_improvement(const Scores& x, const Scores& y) {
  require_nonempty(x, "probability_of_improvement (x)");
  require_nonempty(y, "probability_of_improvement (y)");
  if (x.n_task != y.n_task)
    throw std::invalid_argument("probability_of_improvement: x has " + std::to_string(x.n_task) + " tasks, y has " +
                                std::to_string(y.n_task));
  double sum = 0;
  for (int t = 0; t < x.n_task; ++t) {
    double u = 0;  // Mann-Whitney U of x against y: pairs with x > y, ties as one half
    for (int i = 0; i < x.n_run; ++i)
      for (int j = 0; j < y.n_run; ++j) {
        const double a = x.at(i, t), b = y.at(j, t);
        u += a > b ? 1.0 : (a == b ? 0.5 : 0.0);
      }
    sum += u / (double(x.n_run) * y.n_run);
  }
  return sum / x.n_task;
}

double percentile_sorted(std::span<const double> sorted, double q) {
  if (sorted.empty()) throw std::invalid_argument("percentile_sorted: no values");
  const double pos = std::clamp(q, 0.0, 1.0) * double(sorted.size() - 1);
  const size_t i = size_t(std::floor(pos));
  if (i + 1 >= sorted.size()) return sorted.back();
  const double f = pos - double(i);
  return sorted[i] + f * (sorted[i + 1] - sorted[i]);
}

void stratified_resample(const Scores& s, uint64_t seed, uint32_t stream_index, uint64_t rep, Scores& out) {
  out.n_run = s.n_run;
  out.n_task = s.n_task;
  out.v.resize(s.v.size());
  // Replication `rep` owns stream (kBootstrap, rep); the stream index offsets the counter, so
  // independent score matrices never share draws.
  kernels::RngStream rng(seed, kernels::streams::kBootstrap(uint64_t(rep)),
                         uint64_t(stream_index) << 40);
  for (int t = 0; t < s.n_task; ++t)
    for (int r = 0; r < s.n_run; ++r) out.at(r, t) = s.at(int(rng.below(uint32_t(s.n_run))), t);
}

namespace {

void check_options(const BootstrapOptions& opt) {
  if (opt.reps < 1) throw std::invalid_argument("bootstrap: reps must be >= 1, got " + std::to_string(opt.reps));
  if (!(opt.confidence > 0 && opt.confidence < 1))
    throw std::invalid_argument("bootstrap: confidence must be in (0, 1), got " + std::to_string(opt.confidence));
}

// Below this many resampled scores a bootstrap runs on one thread: waking a thread team costs
// more than a few hundred small replications (qmp report's per-evaluation curves with --reps
// 100, the fuzz target), and far more on a loaded machine. The replications do not depend on
// the thread count, so neither do the intervals.
constexpr int64_t kParallelBootstrapScores = int64_t(1) << 16;

bool parallel_worth_it(int reps, const Scores& s) { return int64_t(reps) * int64_t(s.v.size()) >= kParallelBootstrapScores; }

// lo/hi of each statistic from its replications: values is (reps x n_out), replication-major.
std::vector<Interval> percentile_intervals(std::vector<double>& values, int reps, int n_out, const double* estimate,
                                           double confidence) {
  std::vector<Interval> out(n_out);
  std::vector<double> col(reps);
  const double a = (1 - confidence) / 2;
  for (int k = 0; k < n_out; ++k) {
    for (int b = 0; b < reps; ++b) col[b] = values[size_t(b) * n_out + k];
    std::sort(col.begin(), col.end());
    out[k] = {estimate[k], percentile_sorted(col, a), percentile_sorted(col, 1 - a)};
  }
  return out;
}

}  // namespace

std::vector<Interval> stratified_bootstrap(const Scores& s, const MultiStatistic& stat, int n_out,
                                           const BootstrapOptions& opt, uint32_t stream_index) {
  require_nonempty(s, "stratified_bootstrap");
  check_options(opt);
  std::vector<double> estimate(n_out);
  stat(s, estimate.data());
  std::vector<double> values(size_t(opt.reps) * n_out);
#pragma omp parallel if (parallel_worth_it(opt.reps, s))
  {
    Scores resampled;
#pragma omp for schedule(static)
    for (int b = 0; b < opt.reps; ++b) {
      stratified_resample(s, opt.seed, stream_index, uint64_t(b), resampled);
      stat(resampled, values.data() + size_t(b) * n_out);
    }
  }
  return percentile_intervals(values, opt.reps, n_out, estimate.data(), opt.confidence);
}

Interval stratified_bootstrap(const Scores& s, const std::function<double(const Scores&)>& stat,
                              const BootstrapOptions& opt, uint32_t stream_index) {
  return stratified_bootstrap(
      s, [&](const Scores& x, double* out) { *out = stat(x); }, 1, opt, stream_index)[0];
}

Interval probability_of_improvement_interval(const Scores& x, const Scores& y, const BootstrapOptions& opt) {
  check_options(opt);
  const double estimate = probability_of_improvement(x, y);
  std::vector<double> values(opt.reps);
#pragma omp parallel if (parallel_worth_it(opt.reps, x) || parallel_worth_it(opt.reps, y))
  {
    Scores rx, ry;
#pragma omp for schedule(static)
    for (int b = 0; b < opt.reps; ++b) {
      stratified_resample(x, opt.seed, 1, uint64_t(b), rx);
      stratified_resample(y, opt.seed, 2, uint64_t(b), ry);
      values[b] = probability_of_improvement(rx, ry);
    }
  }
  return percentile_intervals(values, opt.reps, 1, &estimate, opt.confidence)[0];
}

}  // namespace qmp::rl::stats
