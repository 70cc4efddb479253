// Reading run directories back and summarising them with rliable's statistics
// (rl/stats/rliable.hpp): `qmp report` prints these; tools/plot_report.py draws the figures from
// the JSON. Runs are grouped by env, then by method; the score of a run on a task is its success
// rate at one evaluation (progress.csv's success_task<t> columns).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "rl/stats/rliable.hpp"

namespace qmp::rl::io {

// The learner's state that `qmp report` follows beside success (RunCurve::learner): progress.csv's
// alpha, entropy (-log pi of the sampled actions) and qf1_values (mean Q1 over the sampled
// batches), each averaged over the interval's updates and over tasks, and alpha * entropy of those
// means, the soft target's bonus per step: while it is larger than a step's cost, continuing an
// episode is worth more than ending it (docs/RESULTS.md, "the entropy bonus pays for not reaching
// the goal").
inline constexpr std::array<const char*, 4> kLearnerSeries = {"alpha", "entropy", "alpha_x_entropy", "qf1_values"};

// One run directory, as written by `qmp train`.
struct RunCurve {
  std::string dir, env, method;
  uint64_t seed = 0;
  int n_task = 0;                            // tasks in `success`: the env's, or the subset select_tasks kept
  int env_tasks = 0;                         // tasks the run's env has (progress.csv's success columns)
  std::vector<int> task_ids;                 // (n_task) the env's index of each task in `success`
  std::vector<int64_t> steps;                // env steps of each evaluation (progress.csv rows)
  std::vector<std::vector<double>> success;  // (rows x n_task)
  std::vector<double> wall_s;                // (rows) wall time at each evaluation
  std::vector<std::vector<double>> mixture;  // (rows x n_task^2), empty unless a mixture method
  // (rows x n_task) stages completed per episode (progress.csv's stages_task<t>: envs of several
  // stages, the Reacher), empty when the run has none.
  std::vector<std::vector<double>> stages;
  // (rows x kLearnerSeries) empty when progress.csv lacks alpha, entropy or qf1_values; a row is
  // NaN throughout when its interval made no gradient step (grad_steps did not grow: the columns
  // hold zeros then) or a value is not finite.
  std::vector<std::vector<double>> learner;
  // (rows) how many of the run's critics were over the largest soft return their rewards allow
  // at each evaluation (progress.csv's critics_over_bound: overestimating or diverging); empty
  // when the run's progress.csv lacks the column (runs trained before 2026-12-24).
  std::vector<int> critics_over_bound;
  bool finished = false;                     // summary.json exists
  std::string config_toml;                   // its config.toml, as read (for group_runs_by)
  int eval_episodes = 0;                     // config.toml's [eval] episodes (per task per evaluation); 0: not recorded
  // From summary.json: each training session's build and GEMM backend, "<commit> (<backend>)";
  // for a run that predates the session record, the one build its summary names; empty while
  // unfinished.
  std::vector<std::string> builds;
  int64_t blowups = -1;  // summary.json's count of env instances reset after a numerical blow-up; -1: unknown
};

// Every run directory (one holding progress.csv) at or below each path, sorted by path, each
// once however often the paths name it. A run with no evaluation yet (a header-only
// progress.csv) is left out, and named in `notes` when given, as is a repeated run.
// Throws naming a path that does not exist or holds no run, or a file that is malformed.
// `score` picks the columns read as a run's per-task score: "success" (success_task<t>, the
// env's own rule) or "subgoal" (subgoal_task<t>, which runs of envs with several stages have:
// the Reacher under the authors' rule, an episode counting once it reaches a subgoal).
std::vector<RunCurve> find_runs(const std::vector<std::string>& paths, std::vector<std::string>* notes = nullptr,
                                const std::string& score = "success");
RunCurve read_run(const std::string& dir, const std::string& score = "success");
// read_run's two parsers, on text (for tests and fuzzing); `source` names the file in errors.
// config.toml gives env, method and seed; progress.csv the curves. Throw naming file and line.
void parse_run_config(const std::string& toml, const std::string& source, RunCurve& r);
void parse_progress_csv(const std::string& csv, const std::string& source, RunCurve& r, const std::string& score = "success");
// summary.json's builds (RunCurve::builds): its `sessions`, else its `build_commit`, else
// "unrecorded"; and its `blowups`. Throws naming the file and the field on malformed JSON or a
// field of the wrong type.
void parse_run_summary(const std::string& json, const std::string& source, RunCurve& r);

// Splits each method's runs by config values: method becomes "<method>/<value>", e.g.
// "qmp/bf16" for key "sac.precision", so that runs of one method trained differently compare
// like methods. Several keys, comma-separated (a sweep's grid), append a value each in their
// order: "qswitch.score,qswitch.warmup" makes "qmp/mean/375". Throws naming the run's
// config.toml when it lacks a key.
void group_runs_by(std::vector<RunCurve>& runs, const std::string& dotted_keys);

// Keeps only the given tasks (the env's indices, e.g. 4-9 for the maze's medium and long ones)
// in every run, so that every statistic is over runs x those tasks. The mixture is dropped: a
// subset of its rows is not a mixture over the tasks kept; so is the learner series (means over
// all tasks). Throws naming the first run whose env lacks one of the tasks.
void select_tasks(std::vector<RunCurve>& runs, const std::vector<uint64_t>& tasks);

// Below this many runs per method, percentile-bootstrap intervals are too narrow to judge by:
// the report notes it, and gives no significance verdict.
constexpr size_t kMinRunsToJudge = 5;

struct ReportOptions {
  stats::BootstrapOptions bootstrap;
  int64_t at_steps = 0;  // 0: the last evaluation every run of the env has
  double threshold = 0.5;  // success level for "env steps to reach"
  std::vector<std::pair<std::string, std::string>> compare;  // (x, y) pairs; empty: the default
  int profile_points = 101;  // tau = 0, 1/(n-1), ..., 1
  std::string score = "success";  // the columns the runs were read with (find_runs), for the titles
  // The window: the evaluations in the last `window` share of at_steps, over which each task's
  // success is averaged and each run tested for a policy that changed between them
  // (rl/stats/dispersion.hpp, flagged at p <= change_level, the bootstrap's reps and seed). 0: none.
  double window = 0.2;
  double change_level = 0.01;
  std::string command;  // the command line that made the report, recorded in its JSON; empty: none
};

// Fewer evaluations in the window than this and it is not reported (a note says why).
constexpr size_t kMinWindowEvaluations = 3;

struct Aggregates {
  stats::Interval iqm, mean, median, optimality_gap;
};

struct MethodReport {
  std::string method;
  std::vector<const RunCurve*> runs;
  Aggregates final_point;                          // at at_steps
  Aggregates auc;                                  // of each run's normalised area under its curve
  stats::Scores auc_scores;                        // (runs x tasks) those areas
  stats::Scores final_scores;                      // (runs x tasks) success at at_steps
  std::vector<stats::Interval> per_task_final;     // (n_task) mean over runs at at_steps
  std::vector<stats::Interval> per_task_stages;    // (n_task) stages completed at at_steps; empty unless every run has them
  std::vector<stats::Interval> curve_iqm, curve_mean;  // (steps)
  std::vector<std::vector<stats::Interval>> task_curves;  // (n_task x steps)
  std::optional<int64_t> steps_to_threshold;        // first step whose IQM >= threshold
  std::optional<int64_t> steps_to_threshold_lower;  // first step whose IQM CI lower bound >= threshold
  std::vector<double> tau;                          // performance profile at at_steps
  std::vector<stats::Interval> profile;             // (tau)
  std::vector<double> mixture;                      // (n_task^2) mean over rows and runs, or empty
  // (kLearnerSeries x steps) mean over the runs with a value at that evaluation, with its
  // bootstrap CI; NaN where no run has one; empty unless every run has the learner columns.
  std::vector<std::vector<stats::Interval>> learner_curves;
  std::vector<std::string> builds;                  // every distinct RunCurve::builds entry, sorted
  // Over the window (EnvReport::window_steps): each run's success per task averaged over its
  // evaluations (window_scores, runs x tasks), their aggregates, and per task their mean over
  // runs (CI); the runs tested for a policy change (those whose config records eval.episodes and
  // whose rates are whole counts of it) and those whose policy changed. Empty without a window.
  stats::Scores window_scores;
  Aggregates window;
  std::vector<stats::Interval> per_task_window;
  std::vector<int> window_tested, window_changed;
};

struct Improvement {
  std::string x, y;
  stats::Interval p;      // P(X > Y) of the success at at_steps
  stats::Interval p_auc;  // P(X > Y) of the area under the curve up to at_steps
  std::optional<stats::Interval> p_window;  // P(X > Y) of the success averaged over the window, if any
};

struct EnvReport {
  std::string env;
  int n_task = 0;
  int env_tasks = 0;          // the env's own task count (n_task unless a subset was selected)
  std::vector<int> task_ids;  // (n_task) the env's index of each reported task
  int64_t at_steps = 0;
  std::vector<int64_t> steps;  // evaluations every run of the env has, up to at_steps
  std::vector<int64_t> window_steps;  // those in the window (ReportOptions::window); empty: none reported
  std::vector<MethodReport> methods;
  std::vector<Improvement> improvements;
  std::vector<std::string> notes;  // e.g. runs that have not reached the last evaluation
};

// Groups the runs and computes every statistic. Throws on inconsistent inputs (an env whose runs
// disagree on the task count, an at_steps that is not a common evaluation, an unknown method in
// `compare`), naming what is wrong. The reports point into `runs`, which must outlive them.
std::vector<EnvReport> build_report(const std::vector<RunCurve>& runs, const ReportOptions& opt);

// Normalised area under one task's success curve over steps[0..k]: the trapezoid area divided
// by (steps[k] - steps[0]); the value itself for a single evaluation.
double normalised_auc(const std::vector<int64_t>& steps, const std::vector<double>& values);

std::string format_markdown(const std::vector<EnvReport>& reports, const ReportOptions& opt);
std::string format_csv(const std::vector<EnvReport>& reports);
std::string format_json(const std::vector<EnvReport>& reports, const ReportOptions& opt);

}  // namespace qmp::rl::io
