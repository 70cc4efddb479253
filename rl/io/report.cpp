#include "rl/io/report.hpp"

#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>
#include <stdexcept>

#include "rl/io/run_dir.hpp"

namespace qmp::rl::io {

namespace fs = std::filesystem;

double t95(int dof) {
  static const double q[] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
                             2.201,  2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
                             2.080,  2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042};
  if (dof < 1) return 0;
  if (dof <= 30) return q[dof - 1];
  return 1.960 + 2.4 / dof;  // close to the exact value above 30
}

namespace {

// A TOML string value of `key` under `[section]` in config.toml (enough for env/method).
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

RunInfo read_run(const fs::path& dir, long long at_steps) {
  RunInfo r;
  r.dir = dir.string();
  const fs::path summary = dir / "summary.json";
  if (fs::exists(dir / "config.toml")) {
    const std::string cfg = read_file((dir / "config.toml").string());
    r.env = config_value(cfg, "env", "name");
    r.method = config_value(cfg, "train", "method");
    const std::string s = config_value(cfg, "train", "seed");
    r.seed = s.empty() ? 0 : std::stoull(s);
  }
  if (fs::exists(summary) && at_steps <= 0) {
    const auto j = nlohmann::json::parse(read_file(summary.string()));
    r.final_success = j.at("final_success_mean").get<double>();
    r.env_steps = j.at("env_steps").get<long long>();
    r.wall_s = j.at("wall_s").get<double>();
    r.method = j.value("method", r.method);
    r.env = j.value("env", r.env);
    r.finished = true;
    return r;
  }
  // Unfinished: the last row of progress.csv.
  std::istringstream in(read_file((dir / "progress.csv").string()));
  std::string header, line, last;
  std::getline(in, header);
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (at_steps > 0 && std::stoll(line.substr(0, line.find(','))) > at_steps) break;
    last = line;
  }
  if (last.empty()) return r;
  std::vector<std::string> h, v;
  std::string x;
  for (std::istringstream hs(header); std::getline(hs, x, ',');) h.push_back(x);
  for (std::istringstream vs(last); std::getline(vs, x, ',');) v.push_back(x);
  for (size_t k = 0; k < h.size() && k < v.size(); ++k) {
    if (h[k] == "success_mean") r.final_success = std::stod(v[k]);
    if (h[k] == "env_steps") r.env_steps = std::stoll(v[k]);
    if (h[k] == "wall_s") r.wall_s = std::stod(v[k]);
  }
  r.finished = at_steps > 0 && r.env_steps == at_steps;
  return r;
}

}  // namespace

std::vector<RunInfo> find_runs(const std::vector<std::string>& paths, long long at_steps) {
  std::vector<RunInfo> out;
  for (const std::string& p : paths) {
    if (!fs::exists(p)) throw std::invalid_argument(p + ": no such directory");
    size_t before = out.size();
    if (fs::exists(fs::path(p) / "progress.csv")) {
      out.push_back(read_run(p, at_steps));
      continue;
    }
    std::vector<fs::path> dirs;
    for (const auto& e : fs::recursive_directory_iterator(p))
      if (e.is_regular_file() && e.path().filename() == "progress.csv") dirs.push_back(e.path().parent_path());
    std::sort(dirs.begin(), dirs.end());
    for (const auto& d : dirs) out.push_back(read_run(d, at_steps));
    if (out.size() == before) throw std::invalid_argument(p + ": holds no run (no progress.csv below it)");
  }
  return out;
}

std::vector<MethodRow> summarize(const std::vector<RunInfo>& runs) {
  std::map<std::pair<std::string, std::string>, std::vector<const RunInfo*>> groups;
  for (const RunInfo& r : runs) groups[{r.env, r.method}].push_back(&r);
  std::vector<MethodRow> rows;
  for (const auto& [key, rs] : groups) {
    MethodRow m;
    m.env = key.first;
    m.method = key.second;
    m.n = static_cast<int>(rs.size());
    double s = 0, w = 0;
    m.min_env_steps = 1e300;
    for (const RunInfo* r : rs) {
      s += r->final_success;
      w += r->wall_s;
      m.unfinished += r->finished ? 0 : 1;
      m.min_env_steps = std::min(m.min_env_steps, double(r->env_steps));
    }
    m.mean = s / m.n;
    m.mean_wall_s = w / m.n;
    if (m.n > 1) {
      double v = 0;
      for (const RunInfo* r : rs) v += (r->final_success - m.mean) * (r->final_success - m.mean);
      const double sd = std::sqrt(v / (m.n - 1));
      m.half_width = t95(m.n - 1) * sd / std::sqrt(double(m.n));
    }
    rows.push_back(m);
  }
  std::sort(rows.begin(), rows.end(), [](const MethodRow& a, const MethodRow& b) {
    return a.env != b.env ? a.env < b.env : a.mean > b.mean;
  });
  return rows;
}

std::string format_table(const std::vector<MethodRow>& rows, bool md) {
  std::string out;
  if (md) {
    out += "| env | method | seeds | final success (mean) | 95% interval | env steps | wall (s, mean) |\n";
    out += "|---|---|---|---|---|---|---|\n";
  } else {
    out += fmt::format("{:<8} {:<18} {:<13}  {:>8}  {:>17}  {:>10}  {:>9}\n", "env", "method", "seeds", "success",
                       "95% interval", "env steps", "wall s");
  }
  for (const MethodRow& r : rows) {
    const std::string seeds = std::to_string(r.n) + (r.unfinished ? fmt::format(" ({} running)", r.unfinished) : "");
    const std::string iv = r.n > 1 ? fmt::format("[{:.3f}, {:.3f}]", std::max(0.0, r.mean - r.half_width),
                                                 std::min(1.0, r.mean + r.half_width))
                                   : "(1 seed)";
    if (md)
      out += fmt::format("| {} | {} | {} | {:.3f} | {} | {:.0f} | {:.0f} |\n", r.env, r.method, seeds, r.mean, iv,
                         r.min_env_steps, r.mean_wall_s);
    else
      out += fmt::format("{:<8} {:<18} {:<13}  {:>8.3f}  {:>17}  {:>10.0f}  {:>9.0f}\n", r.env, r.method, seeds, r.mean,
                         iv, r.min_env_steps, r.mean_wall_s);
  }
  return out;
}

}  // namespace qmp::rl::io
