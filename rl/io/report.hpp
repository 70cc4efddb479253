// Reading run directories back: final success per run, grouped by (env, method), with the
// mean and a 95% t-interval over seeds. `qmp report` prints it; tools/plot_runs.py draws the
// curves from the same files.
#pragma once

#include <string>
#include <vector>

namespace qmp::rl::io {

struct RunInfo {
  std::string dir, env, method;
  unsigned long long seed = 0;
  double final_success = 0;  // summary.json, or the last progress.csv row of an unfinished run
  long long env_steps = 0;
  double wall_s = 0;
  bool finished = false;
};

// Every run directory (one holding progress.csv) at or below each path. Throws naming a path
// that does not exist or holds no run. at_steps > 0: each run's evaluation at that many env
// steps (progress.csv row), instead of its final one; a run that has not reached it counts
// with its last row and as unfinished.
std::vector<RunInfo> find_runs(const std::vector<std::string>& paths, long long at_steps = 0);

struct MethodRow {
  std::string env, method;
  int n = 0, unfinished = 0;
  double mean = 0, half_width = 0;  // 95% t-interval: mean +- half_width (0 for n = 1)
  double min_env_steps = 0, mean_wall_s = 0;
};
std::vector<MethodRow> summarize(const std::vector<RunInfo>& runs);

// Two-sided 95% quantile of Student's t with dof degrees of freedom (dof >= 1).
double t95(int dof);

// The table as text (markdown when `markdown`).
std::string format_table(const std::vector<MethodRow>& rows, bool markdown);

}  // namespace qmp::rl::io
