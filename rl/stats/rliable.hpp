// Aggregate statistics of RL results with honest intervals, after rliable (Agarwal et al. 2021,
// "Deep RL at the Edge of the Statistical Precipice"). Every statistic is a free function of a
// score matrix (runs x tasks); intervals come from the stratified bootstrap, which resamples
// runs with replacement within each task, independently per task.
//
// The bootstrap draws from the counter-based generator (kernels/rng.hpp): replication k of a
// score matrix uses stream (kBootstrap, k), so the same seed gives the same interval whatever
// the order or number of threads the replications are computed in.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace qmp::rl::stats {

// Scores of n_run runs on n_task tasks: at(r, t) = v[r * n_task + t].
struct Scores {
  int n_run = 0, n_task = 0;
  std::vector<double> v;

  Scores() = default;
  Scores(int runs, int tasks) : n_run(runs), n_task(tasks), v(size_t(runs) * tasks, 0.0) {}
  double at(int r, int t) const { return v[size_t(r) * n_task + t]; }
  double& at(int r, int t) { return v[size_t(r) * n_task + t]; }
};

// ---- point estimates --------------------------------------------------------------------

// Each task's mean over runs: (n_task).
std::vector<double> task_means(const Scores& s);
// Mean over tasks of each task's mean over runs.
double mean(const Scores& s);
// Median over tasks of each task's mean over runs (rliable's aggregate_median).
double median(const Scores& s);
// Interquartile mean: the 25% trimmed mean of all runs x tasks scores, pooled. As
// scipy.stats.trim_mean(x, 0.25): floor(n / 4) scores cut from each end of the sorted list.
double iqm(const Scores& s);
// Mean shortfall below gamma: gamma - mean(min(score, gamma)). Lower is better.
double optimality_gap(const Scores& s, double gamma = 1.0);
// Mean over tasks of the fraction of runs whose score exceeds tau (the run-score distribution;
// a performance profile is this as a function of tau).
double fraction_above(const Scores& s, double tau);
// P(X > Y): for each task, the Mann-Whitney U statistic of x's runs against y's, over
// n_x * n_y (a tie counts one half), then the mean over tasks. x and y have the same tasks.
double probability_of_improvement(const Scores& x, const Scores& y);

// Percentile of sorted values with linear interpolation between order statistics (numpy's
// default "linear" method). q in [0, 1].
double percentile_sorted(std::span<const double> sorted, double q);

// ---- stratified bootstrap ---------------------------------------------------------------

struct Interval {
  double estimate = 0, lo = 0, hi = 0;
};

struct BootstrapOptions {
  int reps = 50000;
  double confidence = 0.95;
  uint64_t seed = 0;
};

// A vector-valued statistic: writes n_out values for one score matrix.
using MultiStatistic = std::function<void(const Scores&, double* out)>;

// Percentile intervals of n_out statistics computed from the same replications: the
// estimates on s itself, lo/hi the (1 - confidence) / 2 and (1 + confidence) / 2 percentiles
// over the replications. `stream_index` keeps the replications of different score matrices
// apart when they must be independent (e.g. the two methods of a comparison).
std::vector<Interval> stratified_bootstrap(const Scores& s, const MultiStatistic& stat, int n_out,
                                           const BootstrapOptions& opt, uint32_t stream_index = 0);

// One scalar statistic.
Interval stratified_bootstrap(const Scores& s, const std::function<double(const Scores&)>& stat,
                              const BootstrapOptions& opt, uint32_t stream_index = 0);

// P(X > Y) with x and y resampled independently, each stratified by task.
Interval probability_of_improvement_interval(const Scores& x, const Scores& y, const BootstrapOptions& opt);

// Resamples s into out (same shape): within each task, n_run draws with replacement, from
// replication `rep`'s stream. Exposed so tests can check the stratification.
void stratified_resample(const Scores& s, uint64_t seed, uint32_t stream_index, uint64_t rep, Scores& out);

}  // namespace qmp::rl::stats
