#include "rl/io/report.hpp"

#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "rl/config/train_config.hpp"
#include "rl/io/run_dir.hpp"
#include "rl/stats/dispersion.hpp"
#include "sim/io/text_file.hpp"

namespace qmp::rl::io {

namespace fs = std::filesystem;
using stats::Interval;
using stats::Scores;

namespace {

// A progress.csv row is about 1 KB; this is a million evaluations.
constexpr size_t kMaxProgressBytes = size_t(1) << 30;

// A TOML string value of `key` under `[section]` in config.toml (enough for env/method/seed).
std::string config_value(const std::string& toml, const std::string& section, const std::string& key) {
  std::istringstream in(toml);
  std::string line, cur;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '[') {
      cur = line.substr(1, line.find(']') - 1);
      continue;
    }
    if (cur != section || line.rfind(key + " =", 0) != 0) continue;
    std::string v = line.substr(line.find('=') + 1);
    v.erase(0, v.find_first_not_of(" \"'"));
    v.erase(v.find_last_not_of(" \"'") + 1);
    return v;
  }
  return "";
}

double parse_number(const std::string& text, const std::string& file, int line, const std::string& column) {
  try {
    size_t used = 0;
    const double v = std::stod(text, &used);
    if (used == text.size()) return v;
  } catch (const std::exception&) {
  }
  throw std::runtime_error(fmt::format("{}: line {}, column {}: expected a number, got '{}'", file, line,
                                       sim::io::one_line(column), sim::io::one_line(text.substr(0, 60))));
}

// A config.toml value that must be a whole number in [min, max] (digits only: no sign, no
// exponent); the error names the file, the field and `expected`.
uint64_t whole_number(const std::string& text, uint64_t min, uint64_t max, const std::string& source, const char* field,
                      const char* expected) {
  uint64_t v = 0;
  const char* end = text.data() + text.size();
  const auto [stop, ec] = std::from_chars(text.data(), end, v);
  if (text.empty() || ec != std::errc() || stop != end || v < min || v > max)
    throw std::runtime_error(fmt::format("{}: {}: expected {}, got '{}'", source, field, expected,
                                         sim::io::one_line(text.substr(0, 60))));
  return v;
}

}  // namespace

void parse_run_config(const std::string& toml, const std::string& source, RunCurve& r) {
  r.config_toml = toml;
  r.env = config_value(toml, "env", "name");
  r.method = config_value(toml, "train", "method");
  if (r.env.empty() || r.method.empty()) throw std::runtime_error(source + ": expected [env] name and [train] method");
  const std::string seed = config_value(toml, "train", "seed");
  r.seed = seed.empty() ? 0 : whole_number(seed, 0, UINT64_MAX, source, "[train] seed", "a whole number below 2^64");
  const std::string episodes = config_value(toml, "eval", "episodes");
  r.eval_episodes = episodes.empty() ? 0 : int(whole_number(episodes, 1, INT_MAX, source, "[eval] episodes",
                                                            "a whole number >= 1"));
}

void parse_progress_csv(const std::string& csv, const std::string& csv_path, RunCurve& r, const std::string& score) {
  if (score != "success" && score != "subgoal")
    throw std::invalid_argument("score '" + score + "': expected success or subgoal");
  const std::string score_prefix = score + "_task";
  std::istringstream in(csv);
  std::string line;
  if (!std::getline(in, line)) throw std::runtime_error(csv_path + ": empty (expected a header line)");
  const std::vector<std::string> header = split_csv_line(line);
  int col_steps = -1, col_wall = -1, col_grad = -1, col_critics = -1;
  std::array<int, 3> col_learner = {-1, -1, -1};  // alpha, entropy, qf1_values
  std::vector<int> col_success, col_stages;
  std::map<std::pair<int, int>, int> col_mix;
  for (int k = 0; k < int(header.size()); ++k) {
    const std::string& h = header[k];
    int i = 0, j = 0;
    if (h == "env_steps") col_steps = k;
    else if (h == "wall_s") col_wall = k;
    else if (h == "grad_steps") col_grad = k;
    else if (h == "critics_over_bound") col_critics = k;
    else if (h == "alpha") col_learner[0] = k;
    else if (h == "entropy") col_learner[1] = k;
    else if (h == "qf1_values") col_learner[2] = k;
    else if (h.rfind(score_prefix, 0) == 0) col_success.push_back(k);
    else if (h.rfind("stages_task", 0) == 0) col_stages.push_back(k);
    else if (std::sscanf(h.c_str(), "mix_%d_%d", &i, &j) == 2) col_mix[{i, j}] = k;
  }
  r.n_task = r.env_tasks = int(col_success.size());
  if (col_steps < 0 || r.n_task == 0)
    throw std::runtime_error(csv_path + ": header lacks env_steps or " + score_prefix + "<t> columns" +
                             (score == "subgoal" ? " (only runs of envs with several stages, the Reacher, have them)" : ""));
  r.task_ids.resize(r.n_task);
  for (int t = 0; t < r.n_task; ++t) r.task_ids[t] = t;
  // A mixture method writes mix_<i>_<j> for every pair of tasks, and nothing else counts as one.
  bool mixture = int(col_mix.size()) == r.n_task * r.n_task;
  for (const auto& [ij, k] : col_mix) mixture &= ij.first >= 0 && ij.first < r.n_task && ij.second >= 0 && ij.second < r.n_task;
  const bool learner = std::all_of(col_learner.begin(), col_learner.end(), [](int k) { return k >= 0; });
  double last_grad_steps = 0;
  for (int row = 2; std::getline(in, line); ++row) {
    if (line.empty()) continue;
    const std::vector<std::string> v = split_csv_line(line);
    if (v.size() != header.size())
      throw std::runtime_error(fmt::format("{}: line {}: {} fields, the header has {}", csv_path, row, v.size(), header.size()));
    const double steps = parse_number(v[col_steps], csv_path, row, "env_steps");
    if (!(steps >= 0 && steps < 9.2e18 && steps == std::floor(steps)))
      throw std::runtime_error(fmt::format("{}: line {}, column env_steps: expected a whole number of steps, got {}",
                                           csv_path, row, sim::io::one_line(v[col_steps])));
    r.steps.push_back(int64_t(steps));
    std::vector<double> s(r.n_task);
    for (int t = 0; t < r.n_task; ++t) s[t] = parse_number(v[col_success[t]], csv_path, row, header[col_success[t]]);
    for (int t = 0; t < r.n_task; ++t)
      if (!(s[t] >= 0.0 && s[t] <= 1.0))
        throw std::runtime_error(fmt::format("{}: line {}, column {}: a success rate must be in [0, 1], got {}", csv_path,
                                             row, sim::io::one_line(header[col_success[t]]),
                                             sim::io::one_line(v[col_success[t]])));
    r.success.push_back(std::move(s));
    if (col_stages.size() == size_t(r.n_task)) {
      std::vector<double> st(r.n_task);
      for (int t = 0; t < r.n_task; ++t) {
        st[t] = parse_number(v[col_stages[t]], csv_path, row, header[col_stages[t]]);
        if (!(st[t] >= 0.0))
          throw std::runtime_error(fmt::format("{}: line {}, column {}: stages completed must be at least 0, got {}",
                                               csv_path, row, sim::io::one_line(header[col_stages[t]]),
                                               sim::io::one_line(v[col_stages[t]])));
      }
      r.stages.push_back(std::move(st));
    }
    r.wall_s.push_back(col_wall >= 0 ? parse_number(v[col_wall], csv_path, row, "wall_s") : 0.0);
    if (mixture) {
      std::vector<double> m(size_t(r.n_task) * r.n_task);
      for (const auto& [ij, k] : col_mix) m[size_t(ij.first) * r.n_task + ij.second] = parse_number(v[k], csv_path, row, header[k]);
      r.mixture.push_back(std::move(m));
    }
    if (learner) {
      const double alpha = parse_number(v[col_learner[0]], csv_path, row, "alpha");
      const double entropy = parse_number(v[col_learner[1]], csv_path, row, "entropy");
      const double q1 = parse_number(v[col_learner[2]], csv_path, row, "qf1_values");
      const double grad = col_grad >= 0 ? parse_number(v[col_grad], csv_path, row, "grad_steps") : last_grad_steps + 1;
      std::vector<double> l = {alpha, entropy, alpha * entropy, q1};
      if (!(grad > last_grad_steps) || !std::all_of(l.begin(), l.end(), [](double x) { return std::isfinite(x); }))
        l.assign(l.size(), std::nan(""));
      static_assert(kLearnerSeries.size() == 4);
      r.learner.push_back(std::move(l));
      last_grad_steps = grad;
    }
    if (col_critics >= 0) {
      const double n = parse_number(v[col_critics], csv_path, row, "critics_over_bound");
      if (!(n >= 0 && n <= 1e6 && n == std::floor(n)))
        throw std::runtime_error(fmt::format("{}: line {}, column critics_over_bound: expected a whole number >= 0, got {}",
                                             csv_path, row, sim::io::one_line(v[col_critics])));
      r.critics_over_bound.push_back(int(n));
    }
    if (r.steps.size() > 1 && r.steps.back() <= r.steps[r.steps.size() - 2])
      throw std::runtime_error(fmt::format("{}: line {}: env_steps {} does not increase", csv_path, row, r.steps.back()));
  }
}

void parse_run_summary(const std::string& text, const std::string& source, RunCurve& r) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(source + ": not JSON: " + sim::io::one_line(e.what()));
  }
  if (!j.is_object()) throw std::runtime_error(source + ": expected a JSON object");
  auto string_field = [&](const nlohmann::json& o, const char* key, const std::string& where) {
    const auto it = o.find(key);
    if (it == o.end()) return std::string();
    if (!it->is_string()) throw std::runtime_error(source + ": " + where + key + ": expected a string");
    return sim::io::one_line(it->get<std::string>().substr(0, 80));
  };
  r.blowups = -1;
  if (const auto it = j.find("blowups"); it != j.end()) {
    if (!it->is_number_integer() || it->get<int64_t>() < 0)
      throw std::runtime_error(source + ": blowups: expected a whole number >= 0");
    r.blowups = it->get<int64_t>();
  }
  r.builds.clear();
  if (const auto sessions = j.find("sessions"); sessions != j.end()) {
    if (!sessions->is_array()) throw std::runtime_error(source + ": sessions: expected an array");
    for (size_t k = 0; k < sessions->size(); ++k) {
      const nlohmann::json& e = (*sessions)[k];
      const std::string where = fmt::format("sessions[{}].", k);
      if (!e.is_object()) throw std::runtime_error(source + ": " + where.substr(0, where.size() - 1) + ": expected an object");
      const std::string commit = string_field(e, "build_commit", where), backend = string_field(e, "backend", where);
      r.builds.push_back((commit.empty() ? "unrecorded" : commit) + (backend.empty() ? "" : " (" + backend + ")"));
    }
  }
  if (r.builds.empty()) {
    const std::string commit = string_field(j, "build_commit", "");
    // A summary from before the session record names only the build that wrote it, the last one.
    r.builds.push_back(commit.empty() ? "unrecorded" : commit + " (the last build; sessions not recorded)");
  }
}

RunCurve read_run(const std::string& dir_text, const std::string& score) {
  const fs::path dir(dir_text);
  RunCurve r;
  r.dir = dir_text;
  const std::string config_path = (dir / "config.toml").string();
  if (!fs::exists(config_path)) throw std::runtime_error(config_path + ": missing (every run directory has one)");
  parse_run_config(sim::io::read_text_file(config_path, sim::io::kMaxConfigBytes, "run config"), config_path, r);
  const std::string summary_path = (dir / "summary.json").string();
  r.finished = fs::exists(summary_path);
  if (r.finished)
    parse_run_summary(sim::io::read_text_file(summary_path, sim::io::kMaxConfigBytes, "run summary"), summary_path, r);
  const std::string csv_path = (dir / "progress.csv").string();
  parse_progress_csv(sim::io::read_text_file(csv_path, kMaxProgressBytes, "progress file"), csv_path, r, score);
  return r;
}

void group_runs_by(std::vector<RunCurve>& runs, const std::string& dotted_keys) {
  // SECTION.KEY[,SECTION.KEY...]: each checked before any run is renamed.
  // Every comma-separated piece, an empty one (a stray or trailing comma) included.
  std::vector<std::pair<std::string, std::string>> keys;
  for (size_t start = 0;;) {
    const size_t end = std::min(dotted_keys.find(',', start), dotted_keys.size());
    const std::string k = dotted_keys.substr(start, end - start);
    const size_t dot = k.find('.');
    if (dot == std::string::npos || dot == 0 || dot + 1 == k.size())
      throw std::invalid_argument("--group-by '" + dotted_keys + "': '" + k +
                                  "' is not SECTION.KEY (several joined by commas), e.g. sac.precision");
    keys.emplace_back(k.substr(0, dot), k.substr(dot + 1));
    if (end == dotted_keys.size()) break;
    start = end + 1;
  }
  std::vector<std::string> suffixes;  // every run's, before any is renamed
  for (const RunCurve& r : runs) {
    std::string suffix;
    for (const auto& [section, key] : keys) {
      std::string v = config_value(r.config_toml, section, key);
      if (v.empty())  // a run from before the key existed
        v = recorded_default(section + "." + key, config_value(r.config_toml, "env", "name"));
      if (v.empty())
        throw std::runtime_error((fs::path(r.dir) / "config.toml").string() + ": no " + section + "." + key +
                                 " to group by (--group-by)");
      suffix += "/" + v;
    }
    suffixes.push_back(std::move(suffix));
  }
  for (size_t k = 0; k < runs.size(); ++k) runs[k].method += suffixes[k];
}

void select_tasks(std::vector<RunCurve>& runs, const std::vector<uint64_t>& tasks) {
  if (tasks.empty()) throw std::invalid_argument("--tasks: expected at least one task");
  for (RunCurve& r : runs) {
    std::vector<int> keep;  // columns of r.success
    for (uint64_t t : tasks) {
      const auto it = t < uint64_t(r.env_tasks) ? std::find(r.task_ids.begin(), r.task_ids.end(), int(t)) : r.task_ids.end();
      if (it == r.task_ids.end())
        throw std::invalid_argument(fmt::format("--tasks: {}: env {} has no task {} (its tasks: 0-{})", r.dir, r.env, t,
                                                r.env_tasks - 1));
      keep.push_back(int(it - r.task_ids.begin()));
    }
    std::vector<int> ids;
    for (int k : keep) ids.push_back(r.task_ids[k]);
    for (auto* rows : {&r.success, &r.stages})
      for (std::vector<double>& row : *rows) {
        std::vector<double> kept;
        for (int k : keep) kept.push_back(row[k]);
        row = std::move(kept);
      }
    r.task_ids = std::move(ids);
    r.n_task = int(r.task_ids.size());
    r.mixture.clear();
    r.learner.clear();  // progress.csv's learner columns are means over all tasks, not over these
  }
}

std::vector<RunCurve> find_runs(const std::vector<std::string>& paths, std::vector<std::string>* notes,
                                const std::string& score) {
  std::vector<RunCurve> out;
  std::set<fs::path> seen;
  auto add = [&](const fs::path& dir) {
    if (!seen.insert(fs::weakly_canonical(dir)).second) {
      if (notes) notes->push_back(dir.string() + ": named more than once; counted once");
      return;
    }
    RunCurve r = read_run(dir.string(), score);
    if (r.steps.empty()) {
      if (notes) notes->push_back(dir.string() + ": no evaluation yet; left out");
      return;
    }
    out.push_back(std::move(r));
  };
  for (const std::string& p : paths) {
    if (!fs::exists(p)) throw std::invalid_argument(p + ": no such directory");
    if (fs::exists(fs::path(p) / "progress.csv")) {
      add(p);
      continue;
    }
    std::vector<fs::path> dirs;
    for (const auto& e : fs::recursive_directory_iterator(p))
      if (e.is_regular_file() && e.path().filename() == "progress.csv") dirs.push_back(e.path().parent_path());
    if (dirs.empty()) throw std::invalid_argument(p + ": holds no run (no progress.csv below it)");
    std::sort(dirs.begin(), dirs.end());
    for (const auto& d : dirs) add(d);
  }
  if (out.empty()) throw std::invalid_argument("no run with an evaluation found (every run found was left out)");
  return out;
}

double normalised_auc(const std::vector<int64_t>& steps, const std::vector<double>& values) {
  if (steps.empty() || steps.size() != values.size())
    throw std::invalid_argument("normalised_auc: expected as many values as steps (at least one)");
  if (steps.size() == 1) return values[0];
  double area = 0;
  for (size_t k = 1; k < steps.size(); ++k) area += 0.5 * (values[k] + values[k - 1]) * double(steps[k] - steps[k - 1]);
  return area / double(steps.back() - steps.front());
}

namespace {

// The row of `run` at env step `step` (it is known to exist).
size_t row_at(const RunCurve& run, int64_t step) {
  return size_t(std::lower_bound(run.steps.begin(), run.steps.end(), step) - run.steps.begin());
}

// Each run's row at `step` of `curve` (RunCurve::success, or ::stages).
Scores scores_at(const std::vector<const RunCurve*>& runs, int64_t step, int n_task,
                 std::vector<std::vector<double>> RunCurve::*curve = &RunCurve::success) {
  Scores s(int(runs.size()), n_task);
  for (size_t r = 0; r < runs.size(); ++r) {
    const std::vector<double>& row = (runs[r]->*curve)[row_at(*runs[r], step)];
    for (int t = 0; t < n_task; ++t) s.at(int(r), t) = row[t];
  }
  return s;
}

Aggregates aggregates_of(const std::vector<Interval>& v) { return {v[0], v[1], v[2], v[3]}; }

// Each task's mean over runs.
void task_mean_statistics(const Scores& s, double* out) {
  const std::vector<double> per_task = stats::task_means(s);
  std::copy(per_task.begin(), per_task.end(), out);
}

// IQM, mean, median, optimality gap, then each task's mean over runs.
void point_statistics(const Scores& s, double* out) {
  out[0] = stats::iqm(s);
  out[1] = stats::mean(s);
  out[2] = stats::median(s);
  out[3] = stats::optimality_gap(s);
  task_mean_statistics(s, out + 4);
}

// Success rates as counts of `episodes` per evaluation, when every one is a whole count (a rate
// the trainer wrote) and episodes is known (>= 1); none otherwise.
std::optional<std::vector<int>> success_counts(const std::vector<double>& rates, int episodes) {
  if (episodes < 1) return std::nullopt;
  std::vector<int> counts;
  for (double rate : rates) {
    const double c = rate * episodes;
    if (std::abs(c - std::round(c)) > 1e-6 * episodes) return std::nullopt;
    counts.push_back(int(std::round(c)));
  }
  return counts;
}

// MethodReport's window statistics; `next_test` numbers the dispersion tests of the report.
void window_statistics(MethodReport& m, const EnvReport& env, const ReportOptions& opt, uint32_t& next_test) {
  const int T = env.n_task, R = int(m.runs.size());
  Scores mean_over_window(R, T);
  m.window_tested.assign(T, 0);
  m.window_changed.assign(T, 0);
  std::vector<double> rates(env.window_steps.size());
  for (int r = 0; r < R; ++r)
    for (int t = 0; t < T; ++t) {
      const RunCurve& run = *m.runs[r];
      for (size_t k = 0; k < rates.size(); ++k) rates[k] = run.success[row_at(run, env.window_steps[k])][t];
      double sum = 0;
      for (double rate : rates) sum += rate;
      mean_over_window.at(r, t) = sum / double(rates.size());
      const uint32_t test_index = next_test++;
      const std::optional<std::vector<int>> counts = success_counts(rates, run.eval_episodes);
      if (!counts) continue;
      ++m.window_tested[t];
      const stats::DispersionTest d = stats::binomial_dispersion_test(*counts, run.eval_episodes, opt.bootstrap.seed,
                                                                      test_index, opt.bootstrap.reps);
      m.window_changed[t] += d.p_value <= opt.change_level;
    }
  const std::vector<Interval> iv = stats::stratified_bootstrap(mean_over_window, point_statistics, 4 + T, opt.bootstrap);
  m.window = aggregates_of(iv);
  m.per_task_window.assign(iv.begin() + 4, iv.end());
  m.window_scores = std::move(mean_over_window);
}

MethodReport report_method(const std::string& method, std::vector<const RunCurve*> runs, const EnvReport& env,
                           const ReportOptions& opt, uint32_t& next_test) {
  MethodReport m;
  m.method = method;
  m.runs = std::move(runs);
  std::set<std::string> builds;
  for (const RunCurve* r : m.runs) builds.insert(r->builds.begin(), r->builds.end());
  m.builds.assign(builds.begin(), builds.end());
  const int T = env.n_task, K = int(env.steps.size());
  const int n_point = 4 + T;
  m.curve_iqm.resize(K);
  m.curve_mean.resize(K);
  m.task_curves.assign(T, std::vector<Interval>(K));
  for (int k = 0; k < K; ++k) {
    const Scores s = scores_at(m.runs, env.steps[k], T);
    const std::vector<Interval> iv = stats::stratified_bootstrap(s, point_statistics, n_point, opt.bootstrap);
    m.curve_iqm[k] = iv[0];
    m.curve_mean[k] = iv[1];
    for (int t = 0; t < T; ++t) m.task_curves[t][k] = iv[4 + t];
    if (k == K - 1) {  // steps end at at_steps
      m.final_scores = s;
      m.final_point = aggregates_of(iv);
      m.per_task_final.assign(iv.begin() + 4, iv.end());
    }
    if (!m.steps_to_threshold && iv[0].estimate >= opt.threshold) m.steps_to_threshold = env.steps[k];
    if (!m.steps_to_threshold_lower && iv[0].lo >= opt.threshold) m.steps_to_threshold_lower = env.steps[k];
  }

  if (!env.window_steps.empty()) window_statistics(m, env, opt, next_test);

  // Stages completed per episode at the final point, per task, when every run recorded them.
  if (std::all_of(m.runs.begin(), m.runs.end(), [](const RunCurve* r) { return !r->stages.empty(); }))
    m.per_task_stages = stats::stratified_bootstrap(scores_at(m.runs, env.steps.back(), T, &RunCurve::stages),
                                                    task_mean_statistics, T, opt.bootstrap);

  // Performance profile at the final point.
  const int P = std::max(2, opt.profile_points);
  for (int p = 0; p < P; ++p) m.tau.push_back(double(p) / (P - 1));
  m.profile = stats::stratified_bootstrap(
      m.final_scores,
      [&](const Scores& s, double* out) {
        for (int p = 0; p < P; ++p) out[p] = stats::fraction_above(s, m.tau[p]);
      },
      P, opt.bootstrap);

  // Area under each run's curve per task, then the same aggregates.
  Scores auc(int(m.runs.size()), T);
  std::vector<double> curve(K);
  for (size_t r = 0; r < m.runs.size(); ++r)
    for (int t = 0; t < T; ++t) {
      for (int k = 0; k < K; ++k) curve[k] = m.runs[r]->success[row_at(*m.runs[r], env.steps[k])][t];
      auc.at(int(r), t) = normalised_auc(env.steps, curve);
    }
  m.auc = aggregates_of(stats::stratified_bootstrap(auc, point_statistics, n_point, opt.bootstrap));
  m.auc_scores = std::move(auc);

  // The learner's series: at each evaluation, the mean over the runs that made updates before it.
  if (std::all_of(m.runs.begin(), m.runs.end(), [](const RunCurve* r) { return !r->learner.empty(); })) {
    const int S = int(kLearnerSeries.size());
    m.learner_curves.assign(S, std::vector<Interval>(K));
    for (int k = 0; k < K; ++k) {
      std::vector<const std::vector<double>*> rows;
      for (const RunCurve* r : m.runs)
        if (const std::vector<double>& row = r->learner[row_at(*r, env.steps[k])]; std::isfinite(row[0])) rows.push_back(&row);
      std::vector<Interval> iv(S, Interval{std::nan(""), std::nan(""), std::nan("")});
      if (!rows.empty()) {
        Scores s(int(rows.size()), S);  // one column per series: each resampled over runs alone
        for (size_t r = 0; r < rows.size(); ++r)
          for (int c = 0; c < S; ++c) s.at(int(r), c) = (*rows[r])[c];
        iv = stats::stratified_bootstrap(s, task_mean_statistics, S, opt.bootstrap);
      }
      for (int c = 0; c < S; ++c) m.learner_curves[c][k] = iv[c];
    }
  }

  // Mixture: the mean over every evaluation interval up to at_steps and over runs.
  bool all_mixture = true;
  for (const RunCurve* r : m.runs) all_mixture &= !r->mixture.empty();
  if (all_mixture) {
    m.mixture.assign(size_t(T) * T, 0.0);
    for (const RunCurve* r : m.runs) {
      const size_t rows = row_at(*r, env.at_steps) + 1;
      for (size_t k = 0; k < rows; ++k)
        for (size_t e = 0; e < m.mixture.size(); ++e) m.mixture[e] += r->mixture[k][e] / double(rows * m.runs.size());
    }
  }
  return m;
}

std::vector<std::pair<std::string, std::string>> default_pairs(const std::vector<MethodReport>& methods) {
  std::vector<std::pair<std::string, std::string>> out;
  auto it = std::find_if(methods.begin(), methods.end(), [](const MethodReport& m) { return m.method == "qmp"; });
  const std::string x = it != methods.end() ? it->method : methods.front().method;
  for (const MethodReport& m : methods)
    if (m.method != x) out.emplace_back(x, m.method);
  return out;
}

// "0-4,7": sorted numbers with runs of consecutive ones as ranges.
std::string ranges_text(std::vector<uint64_t> s) {
  std::sort(s.begin(), s.end());
  std::string out;
  for (size_t i = 0; i < s.size();) {
    size_t j = i;
    while (j + 1 < s.size() && s[j + 1] == s[j] + 1) ++j;
    out += (out.empty() ? "" : ",") + (j > i ? fmt::format("{}-{}", s[i], s[j]) : std::to_string(s[i]));
    i = j + 1;
  }
  return out;
}

bool is_task_subset(const EnvReport& e) { return e.n_task != e.env_tasks; }

std::string tasks_text(const EnvReport& e) {
  return ranges_text(std::vector<uint64_t>(e.task_ids.begin(), e.task_ids.end()));
}

std::string steps_label(int64_t s) {
  if (s >= 1000000 && s % 10000 == 0) return fmt::format("{:g}M", double(s) / 1e6);
  if (s >= 1000 && s % 1000 == 0) return fmt::format("{}k", s / 1000);
  return std::to_string(s);
}

// Which runs had a critic over the largest soft return its rewards allow (overestimating or
// diverging, rl/critic_bound.hpp) at evaluations up to `at_steps`: "a critic ... at 7 evaluations
// of 1 run (seed 3 at 375k-525k)"; empty when none did.
std::string critics_over_bound_text(const std::vector<const RunCurve*>& runs, int64_t at_steps) {
  int evaluations = 0, n_runs = 0;
  std::string which;
  for (const RunCurve* r : runs) {
    int n = 0;
    int64_t first = 0, last = 0;
    for (size_t k = 0; k < r->critics_over_bound.size() && r->steps[k] <= at_steps; ++k)
      if (r->critics_over_bound[k] > 0) {
        if (n++ == 0) first = r->steps[k];
        last = r->steps[k];
      }
    if (n == 0) continue;
    evaluations += n;
    ++n_runs;
    which += fmt::format("{}seed {} at {}", which.empty() ? "" : "; ", r->seed,
                         first == last ? steps_label(first) : steps_label(first) + "-" + steps_label(last));
  }
  if (n_runs == 0) return "";
  return fmt::format("a critic was above the largest soft return its rewards allow (overestimating or diverging) "
                     "at {} evaluation{} of {} run{} ({}; progress.csv critics_over_bound)",
                     evaluations, evaluations == 1 ? "" : "s", n_runs, n_runs == 1 ? "" : "s", which);
}

}  // namespace

std::vector<EnvReport> build_report(const std::vector<RunCurve>& runs, const ReportOptions& opt) {
  if (!(opt.window >= 0 && opt.window <= 1))
    throw std::invalid_argument(fmt::format("window {}: expected a share of the budget in [0, 1]", opt.window));
  std::map<std::string, std::map<std::string, std::vector<const RunCurve*>>> groups;
  for (const RunCurve& r : runs) {
    if (r.steps.empty()) throw std::runtime_error(r.dir + "/progress.csv: no evaluation yet");
    groups[r.env][r.method].push_back(&r);
  }
  std::vector<EnvReport> out;
  for (auto& [env_name, by_method] : groups) {
    EnvReport env;
    env.env = env_name;
    const RunCurve* first = by_method.begin()->second.front();
    env.n_task = first->n_task;
    env.env_tasks = first->env_tasks;
    env.task_ids = first->task_ids;
    // The evaluations every run has.
    std::set<int64_t> common(first->steps.begin(), first->steps.end());
    int64_t shortest = first->steps.back(), longest = shortest;
    for (const auto& [method, rs] : by_method)
      for (const RunCurve* r : rs) {
        if (r->n_task != env.n_task)
          throw std::runtime_error(fmt::format("{}: {} tasks, but {} has {} (both env {})", r->dir, r->n_task, first->dir,
                                               env.n_task, env_name));
        if (r->task_ids != env.task_ids || r->env_tasks != env.env_tasks)
          throw std::runtime_error(fmt::format("{}: its tasks differ from {}'s (both env {})", r->dir, first->dir, env_name));
        std::set<int64_t> keep;
        for (int64_t s : r->steps)
          if (common.count(s)) keep.insert(s);
        common.swap(keep);
        shortest = std::min(shortest, r->steps.back());
        longest = std::max(longest, r->steps.back());
        if (!r->finished) env.notes.push_back(r->dir + ": unfinished (no summary.json), last evaluation at " +
                                              steps_label(r->steps.back()) + " env steps");
      }
    if (common.empty()) throw std::runtime_error("env " + env_name + ": its runs share no evaluation step");
    env.at_steps = opt.at_steps > 0 ? opt.at_steps : *common.rbegin();
    if (!common.count(env.at_steps)) {
      std::string avail;
      for (int64_t s : common) avail += (avail.empty() ? "" : ", ") + std::to_string(s);
      throw std::invalid_argument(fmt::format("--at-steps {}: not an evaluation that every {} run has (common: {})",
                                              opt.at_steps, env_name, avail));
    }
    for (int64_t s : common)
      if (s <= env.at_steps) env.steps.push_back(s);
    if (shortest < longest && opt.at_steps == 0)
      env.notes.push_back(fmt::format("runs end between {} and {} env steps; the statistics use {}, the last evaluation all have",
                                      steps_label(shortest), steps_label(longest), steps_label(env.at_steps)));
    if (is_task_subset(env))
      env.notes.push_back(fmt::format("tasks {} of the env's {} only (--tasks): every statistic is over runs x these "
                                      "tasks; the mixture is not shown for a subset", tasks_text(env), env.env_tasks));
    if (opt.window > 0) {
      const double from = double(env.at_steps) * (1 - opt.window);
      for (int64_t s : env.steps)
        if (double(s) > from) env.window_steps.push_back(s);
      if (env.window_steps.size() < kMinWindowEvaluations) {
        env.notes.push_back(fmt::format("the last {:g}% of {} holds {} evaluation{}; the window statistics need {}",
                                        100 * opt.window, steps_label(env.at_steps), env.window_steps.size(),
                                        env.window_steps.size() == 1 ? "" : "s", kMinWindowEvaluations));
        env.window_steps.clear();
      }
    }
    uint32_t next_test = 0;
    for (auto& [method, rs] : by_method) {
      if (rs.size() < kMinRunsToJudge)
        env.notes.push_back(fmt::format("{}: {} run{}; bootstrap intervals over fewer than {} runs are too narrow "
                                        "(zero-width for one run), so read them as descriptive only",
                                        method, rs.size(), rs.size() == 1 ? "" : "s", kMinRunsToJudge));
      env.methods.push_back(report_method(method, rs, env, opt, next_test));
    }
    for (const MethodReport& m : env.methods) {
      int64_t total = 0, runs_with = 0;
      for (const RunCurve* r : m.runs)
        if (r->blowups > 0) total += r->blowups, ++runs_with;
      if (runs_with > 0)
        env.notes.push_back(fmt::format("{}: {} env instance blow-up{} in {} run{} (each instance was reset and its "
                                        "transition dropped; summary.json blowups)",
                                        m.method, total, total == 1 ? "" : "s", runs_with, runs_with == 1 ? "" : "s"));
    }
    for (const MethodReport& m : env.methods)
      if (const std::string text = critics_over_bound_text(m.runs, env.at_steps); !text.empty())
        env.notes.push_back(m.method + ": " + text);
    // Runs of one comparison trained by different builds: a learner change between them, or
    // another GEMM backend's rounding, is then part of the difference.
    for (const MethodReport& m : env.methods)
      if (m.builds != env.methods.front().builds) {
        env.notes.push_back("the methods' runs were trained by different builds (Runs table): a change to the learner "
                            "between those commits would be part of any difference");
        break;
      }

    auto find = [&](const std::string& name) -> const MethodReport* {
      for (const MethodReport& m : env.methods)
        if (m.method == name) return &m;
      return nullptr;
    };
    const auto pairs = opt.compare.empty() ? default_pairs(env.methods) : opt.compare;
    for (const auto& [x, y] : pairs) {
      const MethodReport *mx = find(x), *my = find(y);
      if (!mx || !my) {
        if (!opt.compare.empty() && groups.size() == 1)
          throw std::invalid_argument(fmt::format("--compare {}:{}: env {} has no runs of method '{}'", x, y, env_name,
                                                  mx ? y : x));
        continue;  // with several envs a pair may exist in only some of them
      }
      env.improvements.push_back(
          {x, y,
           stats::probability_of_improvement_interval(mx->final_scores, my->final_scores, opt.bootstrap),
           stats::probability_of_improvement_interval(mx->auc_scores, my->auc_scores, opt.bootstrap),
           env.window_steps.empty() ? std::nullopt
                                    : std::optional(stats::probability_of_improvement_interval(
                                          mx->window_scores, my->window_scores, opt.bootstrap))});
    }
    out.push_back(std::move(env));
  }
  return out;
}

// ---- output -------------------------------------------------------------------------------

namespace {

std::string iv(const Interval& i) { return fmt::format("{:.3f} [{:.3f}, {:.3f}]", i.estimate, i.lo, i.hi); }

std::string seeds_text(const std::vector<const RunCurve*>& runs) {
  std::vector<uint64_t> s;
  for (const RunCurve* r : runs) s.push_back(r->seed);
  return ranges_text(std::move(s));
}

}  // namespace

namespace {

// A markdown table: the header, its rule, then one line per row.
class MdTable {
 public:
  explicit MdTable(const std::vector<std::string>& header) {
    row(header);
    text_ += "|";
    for (size_t k = 0; k < header.size(); ++k) text_ += "---|";
    text_ += "\n";
  }
  MdTable& row(const std::vector<std::string>& cells) {
    text_ += "|";
    for (const std::string& c : cells) text_ += " " + c + " |";
    text_ += "\n";
    return *this;
  }
  const std::string& text() const { return text_; }

 private:
  std::string text_;
};

// "last 20%": the window's name in the tables.
std::string window_label(const ReportOptions& opt) { return fmt::format("last {:g}%", 100 * opt.window); }

std::string aggregates_table(const EnvReport& e, const ReportOptions& opt) {
  const bool window = !e.window_steps.empty();
  std::vector<std::string> header = {"method", "runs", "IQM", "mean", "median", "optimality gap", "AUC (IQM)", "AUC (mean)"};
  if (window) header.insert(header.end(), {window_label(opt) + " (IQM)", window_label(opt) + " (mean)"});
  MdTable t(header);
  for (const MethodReport& m : e.methods) {
    std::vector<std::string> cells = {m.method,          std::to_string(m.runs.size()), iv(m.final_point.iqm),
                                      iv(m.final_point.mean), iv(m.final_point.median), iv(m.final_point.optimality_gap),
                                      iv(m.auc.iqm),     iv(m.auc.mean)};
    if (window) cells.insert(cells.end(), {iv(m.window.iqm), iv(m.window.mean)});
    t.row(cells);
  }
  return t.text();
}

std::string improvement_table(const EnvReport& e, const ReportOptions& opt) {
  auto runs_of = [&](const std::string& method) {
    for (const MethodReport& m : e.methods)
      if (m.method == method) return m.runs.size();
    return size_t(0);
  };
  auto verdict = [&](const Improvement& p, const Interval& i) {
    if (std::min(runs_of(p.x), runs_of(p.y)) < kMinRunsToJudge)
      return fmt::format("not judged: fewer than {} runs", kMinRunsToJudge);
    return i.lo > 0.5 ? p.x + " better (CI above 0.5)"
           : i.hi < 0.5 ? p.y + " better (CI below 0.5)"
                        : std::string("no significant difference (CI holds 0.5)");
  };
  const bool window = !e.window_steps.empty();
  std::vector<std::string> header = {"X", "Y", "P(X > Y), success", "at this confidence", "P(X > Y), AUC", "at this confidence"};
  if (window) header.insert(header.end(), {"P(X > Y), " + window_label(opt), "at this confidence"});
  MdTable t(header);
  for (const Improvement& p : e.improvements) {
    std::vector<std::string> cells = {p.x, p.y, iv(p.p), verdict(p, p.p), iv(p.p_auc), verdict(p, p.p_auc)};
    if (window && p.p_window) cells.insert(cells.end(), {iv(*p.p_window), verdict(p, *p.p_window)});
    t.row(cells);
  }
  return t.text();
}

// One row per method of a per-task statistic (MethodReport::per_task_final, ::per_task_stages);
// methods without it are left out.
std::string per_task_table(const EnvReport& e, std::vector<Interval> MethodReport::*per_task = &MethodReport::per_task_final) {
  std::vector<std::string> header = {"method"};
  for (int id : e.task_ids) header.push_back(fmt::format("task {}", id));
  MdTable t(header);
  for (const MethodReport& m : e.methods) {
    if ((m.*per_task).empty()) continue;
    std::vector<std::string> cells = {m.method};
    for (const Interval& x : m.*per_task) cells.push_back(iv(x));
    t.row(cells);
  }
  return t.text();
}

// Per task: the window's mean success and how many runs' policies changed within it.
std::string window_table(const EnvReport& e) {
  std::vector<std::string> header = {"method"};
  for (int id : e.task_ids) header.push_back(fmt::format("task {}", id));
  MdTable t(header);
  for (const MethodReport& m : e.methods) {
    std::vector<std::string> cells = {m.method};
    for (size_t k = 0; k < m.per_task_window.size(); ++k) {
      const int untested = int(m.runs.size()) - m.window_tested[k];
      cells.push_back(iv(m.per_task_window[k]) +
                      (m.window_tested[k] == 0 ? ", untested"
                                               : fmt::format(", {}/{} changed", m.window_changed[k], m.window_tested[k])) +
                      (untested > 0 && m.window_tested[k] > 0 ? fmt::format(" ({} untested)", untested) : ""));
    }
    t.row(cells);
  }
  return t.text();
}

bool any_stages(const EnvReport& e) {
  return std::any_of(e.methods.begin(), e.methods.end(), [](const MethodReport& m) { return !m.per_task_stages.empty(); });
}

std::string efficiency_table(const EnvReport& e) {
  std::vector<std::string> header = {"env steps"};
  for (const MethodReport& m : e.methods) header.push_back(m.method);
  MdTable t(header);
  for (size_t k = 0; k < e.steps.size(); ++k) {
    std::vector<std::string> cells = {steps_label(e.steps[k])};
    for (const MethodReport& m : e.methods) cells.push_back(iv(m.curve_iqm[k]));
    t.row(cells);
  }
  return t.text();
}

std::string threshold_table(const EnvReport& e) {
  auto label = [](const std::optional<int64_t>& s) { return s ? steps_label(*s) : std::string("-"); };
  MdTable t({"method", "IQM estimate", "CI lower bound"});
  for (const MethodReport& m : e.methods) t.row({m.method, label(m.steps_to_threshold), label(m.steps_to_threshold_lower)});
  return t.text();
}

std::string builds_text(const std::vector<std::string>& builds) {
  std::string out;
  for (const std::string& b : builds) out += (out.empty() ? "" : "; ") + b;
  return out.empty() ? "-" : out;
}

std::string runs_table(const EnvReport& e) {
  MdTable t({"method", "runs", "seeds", "last evaluation (env steps)", "wall s at the report point (mean)", "blow-ups",
             "builds"});
  for (const MethodReport& m : e.methods) {
    int64_t lo = INT64_MAX, hi = 0;
    double wall = 0;
    int64_t blowups = 0;
    for (const RunCurve* r : m.runs) {
      blowups = blowups < 0 || r->blowups < 0 ? -1 : blowups + r->blowups;
      lo = std::min(lo, r->steps.back());
      hi = std::max(hi, r->steps.back());
      wall += r->wall_s[row_at(*r, e.at_steps)] / double(m.runs.size());
    }
    t.row({m.method, std::to_string(m.runs.size()), seeds_text(m.runs),
           lo == hi ? steps_label(lo) : steps_label(lo) + "-" + steps_label(hi), fmt::format("{:.0f}", wall),
           blowups < 0 ? "-" : std::to_string(blowups), builds_text(m.builds)});
  }
  return t.text();
}

}  // namespace

std::string format_markdown(const std::vector<EnvReport>& reports, const ReportOptions& opt) {
  const std::string ci = fmt::format("{:g}% stratified-bootstrap CI, {} replications", 100 * opt.bootstrap.confidence,
                                     opt.bootstrap.reps);
  std::string o;
  for (const EnvReport& e : reports) {
    const std::string at = steps_label(e.at_steps);
    o += is_task_subset(e) ? fmt::format("## {}: success at {} env steps (tasks {} of {})\n\n", e.env, at, tasks_text(e), e.env_tasks)
                           : fmt::format("## {}: success at {} env steps ({} tasks)\n\n", e.env, at, e.n_task);
    if (opt.score == "subgoal")
      o += "Success here is the authors' rule (progress.csv's subgoal_task<t>): an episode counts once a step reaches "
           "the goal of its stage, i.e. its first subgoal.\n\n";
    const std::string window = e.window_steps.empty() ? "" : window_label(opt);
    o += fmt::format("Aggregates over runs x tasks ({}); AUC is each run's success averaged over its curve to {}{}:\n\n",
                     ci, at,
                     window.empty() ? ""
                                    : fmt::format("; {} is its success averaged over the {} evaluations from {} (below)",
                                                  window, e.window_steps.size(), steps_label(e.window_steps.front()))) +
         aggregates_table(e, opt);
    if (!e.improvements.empty())
      o += fmt::format("\nProbability of improvement, of the success at {}, of the AUC{} (Mann-Whitney U over runs, "
                       "averaged over tasks; {}):\n\n",
                       at, window.empty() ? "" : " and of the " + window + " mean", ci) +
           improvement_table(e, opt);
    o += fmt::format("\nPer-task success at {} (mean over runs, {}):\n\n", at, ci) + per_task_table(e);
    if (any_stages(e))
      o += fmt::format("\nStages completed per episode at {} (mean over runs, {}):\n\n", at, ci) +
           per_task_table(e, &MethodReport::per_task_stages);
    if (!e.window_steps.empty())
      o += fmt::format("\nOver the last {:g}% of the budget ({} evaluations, {} to {} env steps), per task: the success "
                       "averaged over those evaluations (mean over runs, {}), and the runs whose policy for the task "
                       "changed between them (its successes spread wider than one unchanging policy's would at the "
                       "run's eval.episodes: Pearson dispersion, parametric bootstrap, p <= {:g}; untested: no "
                       "eval.episodes in its config.toml). A changing policy makes one evaluation a draw from a moving "
                       "target, which more evaluation episodes will not steady: read this mean or the AUC instead.\n\n",
                       100 * opt.window, e.window_steps.size(), steps_label(e.window_steps.front()),
                       steps_label(e.window_steps.back()), ci, opt.change_level) +
           window_table(e);
    o += fmt::format("\nSample efficiency: IQM at each evaluation ({}):\n\n", ci) + efficiency_table(e);
    o += fmt::format("\nEnv steps until the IQM reaches {:g} (first evaluation; \"-\": not within {}):\n\n", opt.threshold,
                     at) + threshold_table(e);
    o += "\nRuns:\n\n" + runs_table(e);
    for (const std::string& n : e.notes) o += "\nNote: " + n + "\n";
    o += "\n";
  }
  return o;
}

std::string format_csv(const std::vector<EnvReport>& reports) {
  std::string o = "env,method,statistic,env_steps,tau,estimate,lo,hi\n";
  auto row = [&](const std::string& env, const std::string& method, const std::string& stat, int64_t steps,
                 const std::string& tau, const Interval& i) {
    o += fmt::format("{},{},{},{},{},{},{},{}\n", env, method, stat, steps, tau, i.estimate, i.lo, i.hi);
  };
  for (const EnvReport& e : reports) {
    for (const MethodReport& m : e.methods) {
      const Aggregates* all[] = {&m.final_point, &m.auc, &m.window};
      const char* prefix[] = {"", "auc_", "window_"};
      for (int a = 0; a < (m.per_task_window.empty() ? 2 : 3); ++a) {
        row(e.env, m.method, std::string(prefix[a]) + "iqm", e.at_steps, "", all[a]->iqm);
        row(e.env, m.method, std::string(prefix[a]) + "mean", e.at_steps, "", all[a]->mean);
        row(e.env, m.method, std::string(prefix[a]) + "median", e.at_steps, "", all[a]->median);
        row(e.env, m.method, std::string(prefix[a]) + "optimality_gap", e.at_steps, "", all[a]->optimality_gap);
      }
      for (size_t k = 0; k < e.steps.size(); ++k) {
        row(e.env, m.method, "curve_iqm", e.steps[k], "", m.curve_iqm[k]);
        row(e.env, m.method, "curve_mean", e.steps[k], "", m.curve_mean[k]);
        for (int t = 0; t < e.n_task; ++t)
          row(e.env, m.method, fmt::format("task{}", e.task_ids[t]), e.steps[k], "", m.task_curves[t][k]);
      }
      for (size_t t = 0; t < m.per_task_stages.size(); ++t)
        row(e.env, m.method, fmt::format("stages_task{}", e.task_ids[t]), e.at_steps, "", m.per_task_stages[t]);
      for (size_t t = 0; t < m.per_task_window.size(); ++t)
        row(e.env, m.method, fmt::format("window_task{}", e.task_ids[t]), e.at_steps, "", m.per_task_window[t]);
      for (size_t p = 0; p < m.tau.size(); ++p) row(e.env, m.method, "profile", e.at_steps, fmt::format("{:g}", m.tau[p]), m.profile[p]);
      for (size_t c = 0; c < m.learner_curves.size(); ++c)
        for (size_t k = 0; k < e.steps.size(); ++k)
          row(e.env, m.method, std::string("learner_") + kLearnerSeries[c], e.steps[k], "", m.learner_curves[c][k]);
    }
    for (const Improvement& p : e.improvements) {
      row(e.env, p.x + ">" + p.y, "probability_of_improvement", e.at_steps, "", p.p);
      row(e.env, p.x + ">" + p.y, "auc_probability_of_improvement", e.at_steps, "", p.p_auc);
      if (p.p_window) row(e.env, p.x + ">" + p.y, "window_probability_of_improvement", e.at_steps, "", *p.p_window);
    }
  }
  return o;
}

std::string format_json(const std::vector<EnvReport>& reports, const ReportOptions& opt) {
  using nlohmann::json;
  auto jv = [](const Interval& i) { return json{{"estimate", i.estimate}, {"lo", i.lo}, {"hi", i.hi}}; };
  auto jlist = [&](const std::vector<Interval>& v) {
    json a = json::array();
    for (const Interval& i : v) a.push_back(jv(i));
    return a;
  };
  auto jagg = [&](const Aggregates& a) {
    return json{{"iqm", jv(a.iqm)}, {"mean", jv(a.mean)}, {"median", jv(a.median)}, {"optimality_gap", jv(a.optimality_gap)}};
  };
  auto jopt = [](const std::optional<int64_t>& s) { return s ? json(*s) : json(nullptr); };
  json root{{"generator", "qmp report"},
            {"confidence", opt.bootstrap.confidence},
            {"reps", opt.bootstrap.reps},
            {"seed", opt.bootstrap.seed},
            {"threshold", opt.threshold},
            {"window", opt.window},
            {"change_level", opt.change_level},
            {"score", opt.score},
            {"envs", json::array()}};
  if (!opt.command.empty()) root["command"] = opt.command;
  for (const EnvReport& e : reports) {
    // The figures' title: the env, its task subset, the score when it is not the env's own.
    std::string title = e.env;
    if (is_task_subset(e)) title += fmt::format(" (tasks {} of {})", tasks_text(e), e.env_tasks);
    if (opt.score == "subgoal") title += ", authors' success rule";
    json je{{"env", e.env}, {"title", title}, {"n_task", e.n_task}, {"env_tasks", e.env_tasks}, {"task_ids", e.task_ids},
            {"at_steps", e.at_steps}, {"steps", e.steps}, {"window_steps", e.window_steps},
            {"methods", json::array()}, {"improvement", json::array()}, {"notes", e.notes}};
    for (const MethodReport& m : e.methods) {
      json runs = json::array();
      for (const RunCurve* r : m.runs)
        runs.push_back({{"dir", r->dir}, {"seed", r->seed}, {"env_steps", r->steps.back()}, {"wall_s", r->wall_s.back()}});
      json tasks = json::array();
      for (const auto& c : m.task_curves) tasks.push_back(jlist(c));
      json profile{{"tau", m.tau}, {"fraction", json::array()}, {"lo", json::array()}, {"hi", json::array()}};
      for (const Interval& p : m.profile) {
        profile["fraction"].push_back(p.estimate);
        profile["lo"].push_back(p.lo);
        profile["hi"].push_back(p.hi);
      }
      json mixture = nullptr;
      if (!m.mixture.empty()) {
        mixture = json::array();
        for (int i = 0; i < e.n_task; ++i)
          mixture.push_back(std::vector<double>(m.mixture.begin() + i * e.n_task, m.mixture.begin() + (i + 1) * e.n_task));
      }
      json learner = nullptr;  // NaN estimates are written as null
      if (!m.learner_curves.empty()) {
        learner = json::object();
        for (size_t c = 0; c < m.learner_curves.size(); ++c) learner[kLearnerSeries[c]] = jlist(m.learner_curves[c]);
      }
      je["methods"].push_back({{"method", m.method},
                               {"runs", runs},
                               {"builds", m.builds},
                               {"final", jagg(m.final_point)},
                               {"auc", jagg(m.auc)},
                               {"per_task_final", jlist(m.per_task_final)},
                               {"per_task_stages", jlist(m.per_task_stages)},
                               {"window", {{"aggregates", m.per_task_window.empty() ? json(nullptr) : jagg(m.window)},
                                           {"per_task", jlist(m.per_task_window)},
                                           {"tested", m.window_tested},
                                           {"changed", m.window_changed}}},
                               {"curve", {{"iqm", jlist(m.curve_iqm)}, {"mean", jlist(m.curve_mean)}}},
                               {"task_curves", tasks},
                               {"steps_to_threshold", {{"iqm", jopt(m.steps_to_threshold)}, {"iqm_lower", jopt(m.steps_to_threshold_lower)}}},
                               {"profile", profile},
                               {"mixture", mixture},
                               {"learner", learner}});
    }
    for (const Improvement& p : e.improvements)
      je["improvement"].push_back({{"x", p.x}, {"y", p.y}, {"estimate", p.p.estimate}, {"lo", p.p.lo}, {"hi", p.p.hi},
                                   {"auc", jv(p.p_auc)}, {"window", p.p_window ? jv(*p.p_window) : json(nullptr)}});
    root["envs"].push_back(je);
  }
  return root.dump(1) + "\n";
}

}  // namespace qmp::rl::io
