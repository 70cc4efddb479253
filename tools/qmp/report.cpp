// `qmp report DIR...`: rliable's statistics over the runs found below the given directories
// (rl/io/report.hpp): IQM, mean, median and optimality gap with stratified-bootstrap CIs, the
// probability of improvement, per-task success, sample efficiency, AUC and performance
// profiles. --plots OUT also writes report.json, report.csv and a README.md page, and draws
// the figures with tools/plot_report.py (Debian's /usr/bin/python3 with matplotlib).
#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "rl/config/index_list.hpp"
#include "rl/io/report.hpp"
#include "rl/io/run_dir.hpp"
#include "sim/io/data_path.hpp"
#include "tools/qmp/commands.hpp"

namespace qmp::cli {

namespace {

namespace fs = std::filesystem;

// More than any env has: select_tasks names a task the runs lack; this only bounds the list.
constexpr uint64_t kMaxTasks = 100000;

struct ReportCliOptions {
  std::vector<std::string> dirs, compare;
  std::string format = "md", plots, group_by, tasks;
  rl::io::ReportOptions report;
};

std::pair<std::string, std::string> parse_pair(const std::string& s) {
  const size_t colon = s.find(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == s.size() || s.find(':', colon + 1) != std::string::npos)
    throw std::invalid_argument("--compare '" + s + "': expected X:Y, two method names, e.g. qmp:separated");
  return {s.substr(0, colon), s.substr(colon + 1)};
}

// tools/plot_report.py: $QMP_PLOT_SCRIPT, else the data root's (sim/io/data_path.hpp).
std::string plot_script() {
  try {
    return sim::io::data_path("tools/plot_report.py", "", "QMP_PLOT_SCRIPT");
  } catch (const sim::io::DataNotFound& e) {
    throw std::runtime_error(std::string(e.what()) + "; the tables are written, the figures are not");
  }
}

void run_plot_script(const std::string& json_path, const std::string& out_dir) {
  const std::string script = plot_script();
  const char* python = "/usr/bin/python3";  // Debian's: the one with python3-matplotlib
  if (::access(python, X_OK) != 0) throw std::runtime_error("--plots: /usr/bin/python3 not found (tools/setup.sh installs it)");
  std::fflush(stdout);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("--plots: fork failed");
  if (pid == 0) {
    ::dup2(2, 1);  // its file list goes to stderr, so stdout keeps only the report
    // Absolute paths: a directory named like a flag ("-x") must not read as one.
    std::vector<std::string> args = {python, script, std::filesystem::absolute(json_path).string(),
                                     "--out=" + std::filesystem::absolute(out_dir).string()};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(python, argv.data());
    std::perror("execv /usr/bin/python3");
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error("--plots: " + script + " failed (its error is above); the tables are in " + out_dir);
}

// A name as tools/plot_report.py writes it into a file name: [A-Za-z0-9._-], others as '_'.
std::string file_part(std::string s) {
  for (char& c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-')) c = '_';
  return s;
}

// The page of --plots: the tables, then every figure of every env.
std::string figures_page(const std::vector<rl::io::EnvReport>& reports, const std::string& tables,
                         const std::vector<std::string>& dirs, const std::string& command) {
  std::string o = "# qmp report\n\nRuns: ";
  for (size_t i = 0; i < dirs.size(); ++i) o += (i ? ", " : "") + ("`" + dirs[i] + "`");
  o += ". Files: `report.json` (everything below, and the performance profiles), `report.csv`.\n\n";
  if (!command.empty()) o += "Made by:\n\n```sh\n" + command + "\n```\n\n";
  for (const rl::io::EnvReport& e : reports) {
    const std::string env = file_part(e.env);
    o += fmt::format("## Figures: {}\n\n", e.env);
    o += fmt::format("IQM learning curves (95% CI bands):\n\n![](curves_{0}.png)\n\n", env);
    o += fmt::format("Mean learning curves (95% CI bands; they move while most scores are 0 and the IQM is flat):\n\n"
                     "![](curves_mean_{0}.png)\n\n",
                     env);
    o += fmt::format("Per-task success (mean over runs, 95% CI):\n\n![](tasks_{0}.png)\n\n", env);
    o += fmt::format("Interval estimates at the report point{1}:\n\n![](intervals_{0}.png)\n\n", env,
                     e.window_steps.empty() ? "" : " (below: of each run's success averaged over the window)");
    if (!e.improvements.empty()) o += fmt::format("Probability of improvement:\n\n![](improvement_{0}.png)\n\n", env);
    o += fmt::format("Performance profiles:\n\n![](profile_{0}.png)\n\n", env);
    if (std::any_of(e.methods.begin(), e.methods.end(), [](const rl::io::MethodReport& m) { return !m.learner_curves.empty(); }))
      o += fmt::format("The learner: entropy coefficient alpha, entropy (-log pi), their product (the soft target's bonus "
                       "per step) and mean Q1, each the mean over tasks and runs (95% CI):\n\n![](learner_{0}.png)\n\n",
                       env);
    for (const rl::io::MethodReport& m : e.methods)
      if (!m.mixture.empty())
        o += fmt::format("Mixture of {1} (row i: share of task i's data chosen from policy j), averaged over training and runs:\n\n"
                         "![](mixture_{0}_{2}.png)\n\n", env, m.method, file_part(m.method));
  }
  return o + tables;
}

void run_report(const ReportCliOptions& o) {
  rl::io::ReportOptions opt = o.report;
  opt.command = command_line();
  for (const std::string& c : o.compare) opt.compare.push_back(parse_pair(c));
  std::vector<std::string> notes;
  std::vector<rl::io::RunCurve> runs = rl::io::find_runs(o.dirs, &notes, opt.score);
  for (const std::string& n : notes) std::fprintf(stderr, "qmp report: note: %s\n", n.c_str());
  if (!o.group_by.empty()) rl::io::group_runs_by(runs, o.group_by);
  if (!o.tasks.empty()) {
    std::vector<uint64_t> tasks;
    try {
      tasks = rl::config::parse_index_list(o.tasks, "task", kMaxTasks);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("--tasks '" + o.tasks + "': " + e.what());
    }
    rl::io::select_tasks(runs, tasks);
  }
  const std::vector<rl::io::EnvReport> reports = rl::io::build_report(runs, opt);
  const std::string md = rl::io::format_markdown(reports, opt);
  const bool plots = !o.plots.empty();
  // Each format once, for stdout and the plot directory alike.
  const std::string csv = o.format == "csv" || plots ? rl::io::format_csv(reports) : "";
  const std::string json = o.format == "json" || plots ? rl::io::format_json(reports, opt) : "";
  std::fputs((o.format == "md" ? md : o.format == "csv" ? csv : json).c_str(), stdout);
  if (!plots) return;
  rl::io::make_dirs(o.plots);
  const std::string json_path = o.plots + "/report.json";
  rl::io::write_atomic(json_path, json);
  rl::io::write_atomic(o.plots + "/report.csv", csv);
  rl::io::write_atomic(o.plots + "/README.md", figures_page(reports, md, o.dirs, opt.command));
  run_plot_script(json_path, o.plots);
  std::fprintf(stderr, "qmp report: figures and tables in %s/README.md\n", o.plots.c_str());
}

}  // namespace

void add_report_command(CLI::App& app) {
  auto o = std::make_shared<ReportCliOptions>();
  CLI::App* c = app.add_subcommand(
      "report", "rliable statistics over runs: IQM, mean, median, optimality gap with bootstrap CIs, P(X > Y), curves");
  c->add_option("dirs", o->dirs, "run directories or directories holding runs")->required();
  c->add_option("--format", o->format, "md (tables), csv (long form) or json (everything, for tools/plot_report.py)")
      ->check(CLI::IsMember({"md", "csv", "json"}));
  c->add_option("--at-steps", o->report.at_steps, "report at this evaluation (env steps) instead of the last common one")
      ->check(CLI::PositiveNumber);
  c->add_option("--reps", o->report.bootstrap.reps, "bootstrap replications (default 50000)")->check(CLI::Range(100, 10000000));
  c->add_option("--seed", o->report.bootstrap.seed, "seed of the bootstrap's counter-based generator (default 0)")
      ->check(seed_number());
  c->add_option("--confidence", o->report.bootstrap.confidence, "confidence level of the intervals (default 0.95)")
      ->check(finite_number())
      ->check(CLI::Range(0.5, 0.999));
  c->add_option("--threshold", o->report.threshold, "success level for 'env steps until the IQM reaches' (default 0.5)")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1.0));
  c->add_option("--window", o->report.window,
                 "share of the budget at the end whose evaluations give each task's averaged success and the test for "
                 "policies that changed between them (default 0.2; 0: none)")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1.0));
  c->add_option("--change-level", o->report.change_level,
                 "p-value at or below which a run's policy for a task counts as changed within the window (default 0.01)")
      ->check(finite_number())
      ->check(CLI::Range(0.0001, 0.5));
  c->add_option("--score", o->report.score,
                 "success (success_task<t>, the env's rule; default) or subgoal (subgoal_task<t>: the Reacher under the "
                 "authors' rule, an episode counting once it reaches a subgoal)")
      ->check(CLI::IsMember({"success", "subgoal"}));
  c->add_option("--compare", o->compare, "method pair X:Y for P(X > Y), repeatable (default: qmp against every other)");
  c->add_option("--group-by", o->group_by,
                 "split each method's runs by a config value, e.g. sac.precision: methods become qmp/fp32, qmp/bf16; "
                 "several keys joined by commas (a sweep's grid) append a value each");
  c->add_option("--tasks", o->tasks,
                 "report on these tasks only, e.g. 4-9 or 0,2,5-7 (the env's task indices): every statistic is over them");
  c->add_option("--plots", o->plots, "also write report.json, report.csv, the figures and a README.md page into DIR")
      ->check(non_empty());
  c->callback([o] { run_report(*o); });
}

}  // namespace qmp::cli
