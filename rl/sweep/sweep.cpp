#include "rl/sweep/sweep.hpp"

#include <xxhash.h>

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <stdexcept>

#include "rl/config/index_list.hpp"
#include "rl/io/run_dir.hpp"
#include "rl/io/run_lock.hpp"
#include "rl/trainer/trainer.hpp"
#include "sim/io/text_file.hpp"
#include "sim/io/toml_text.hpp"

namespace qmp::rl::sweep {

namespace fs = std::filesystem;

std::vector<uint64_t> parse_seed_list(const std::string& text) {
  return config::parse_index_list(text, "seed", kMaxSeeds);
}

namespace {

[[noreturn]] void fail(const std::string& source, const std::string& key, const std::string& what) {
  throw std::invalid_argument(source + ": " + key + ": " + what);
}

std::vector<std::string> string_list(const toml::table& t, const char* key, const std::string& source) {
  const toml::array* a = t[key].as_array();
  if (!a || a->empty()) fail(source, key, "expected a non-empty array of names, e.g. [\"reacher\"]");
  std::vector<std::string> out;
  for (const toml::node& n : *a) {
    const auto s = n.value_exact<std::string>();
    if (!s || s->empty()) fail(source, key, "expected names (strings)");
    out.push_back(*s);
  }
  return out;
}

std::vector<uint64_t> seed_list(const toml::table& t, const std::string& source) {
  const toml::node* n = t.get("seeds");
  if (!n) fail(source, "seeds", "missing (e.g. seeds = [0, 1, 2] or seeds = \"0-19\")");
  std::vector<uint64_t> out;
  if (const auto text = n->value_exact<std::string>()) {
    try {
      return parse_seed_list(*text);
    } catch (const std::invalid_argument& e) {
      fail(source, "seeds", std::string(e.what()) + ", got \"" + *text + "\"");
    }
  }
  const toml::array* a = n->as_array();
  if (!a || a->empty()) fail(source, "seeds", "expected a non-empty array of seeds or \"A-B\"");
  for (const toml::node& x : *a) {
    const auto v = x.value_exact<int64_t>();
    if (!v || *v < 0) fail(source, "seeds", "expected whole numbers >= 0");
    out.push_back(uint64_t(*v));
  }
  return out;
}

// A TOML value as the text --set takes: a string bare at the top (quoted inside an array),
// numbers in their shortest exact form (3e-4 stays 0.0003, which also names the directory).
std::string set_value(const toml::node& n, bool top = true) {
  if (const auto s = n.value_exact<std::string>()) return top ? *s : "\"" + *s + "\"";
  if (const auto i = n.value_exact<int64_t>()) return std::to_string(*i);
  if (const auto d = n.value_exact<double>()) return fmt::format("{}", *d);
  if (const auto b = n.value_exact<bool>()) return *b ? "true" : "false";
  if (const toml::array* a = n.as_array()) {
    std::string out = "[";
    for (const toml::node& x : *a) out += (out.size() > 1 ? "," : "") + set_value(x, false);
    return out + "]";
  }
  throw std::invalid_argument("a table or date cannot be a --set value");
}

// A grid point as a directory name: "sac.lr=0.001,sac.batch_size=64", with '/' kept out.
std::string point_name(const std::vector<std::string>& sets) {
  std::string out;
  for (const std::string& s : sets) out += (out.empty() ? "" : ",") + s;
  for (char& c : out)
    if (c == '/' || c == ' ' || c == '"' || c == '\'' || c == '[' || c == ']') c = '_';
  return out;
}

}  // namespace

SweepSpec parse_sweep_spec(const std::string& text, const std::string& source) {
  toml::table t;
  std::string syntax_error;
  if (!sim::io::parse_toml(text, source, t, &syntax_error)) throw std::invalid_argument(syntax_error);
  for (const auto& [k, v] : t) {
    const std::string key(k.str());
    if (key != "envs" && key != "methods" && key != "seeds" && key != "env_steps" && key != "preset" && key != "set" &&
        key != "grid")
      fail(source, key, "unknown key (expected envs, methods, seeds, env_steps, preset, [set] or [grid])");
  }
  auto value_text = [&](const toml::node& n, const std::string& key) {
    try {
      return set_value(n);
    } catch (const std::invalid_argument& e) {
      fail(source, key, std::string("expected a value --set takes: ") + e.what());
    }
  };
  SweepSpec s;
  s.envs = string_list(t, "envs", source);
  s.methods = string_list(t, "methods", source);
  s.seeds = seed_list(t, source);
  const auto steps = t["env_steps"].value_exact<int64_t>();
  if (!steps || *steps <= 0) fail(source, "env_steps", "expected a positive whole number (the budget of every cell)");
  s.env_steps = *steps;
  if (const toml::node* p = t.get("preset")) {
    const auto v = p->value_exact<std::string>();
    if (!v) fail(source, "preset", "expected a preset name or a TOML path, as --preset takes");
    s.preset = *v;
  }
  if (const toml::node* n = t.get("set")) {
    const toml::table* set = n->as_table();
    if (!set) fail(source, "set", "expected a table of \"KEY\" = value");
    for (const auto& [k, v] : *set) {
      if (v.is_table() || (v.is_array() && v.as_array()->is_array_of_tables()))
        fail(source, "set." + std::string(k.str()), "expected a value; write dotted keys quoted, e.g. \"eval.interval\" = 50000");
      s.sets.push_back(std::string(k.str()) + "=" + value_text(v, "set." + std::string(k.str())));
    }
  }
  if (const toml::node* n = t.get("grid")) {
    const toml::table* grid = n->as_table();
    if (!grid) fail(source, "grid", "expected a table of \"KEY\" = [values]");
    for (const auto& [k, v] : *grid) {
      const toml::array* a = v.as_array();
      if (!a || a->empty()) fail(source, "grid." + std::string(k.str()), "expected a non-empty array of values");
      std::vector<std::string> values;
      for (const toml::node& x : *a) values.push_back(value_text(x, "grid." + std::string(k.str())));
      s.grid.emplace_back(std::string(k.str()), std::move(values));
    }
  }
  return s;
}

SweepSpec load_sweep_spec(const std::string& path) {
  try {
    return parse_sweep_spec(sim::io::read_text_file(path, sim::io::kMaxConfigBytes, "sweep spec"), path);
  } catch (const sim::io::InputFileError& e) {
    throw std::invalid_argument(e.what());
  }
}

std::vector<Cell> expand(const SweepSpec& spec) {
  // The grid's points: the cartesian product of its keys' values, first key slowest.
  std::vector<std::vector<std::string>> points = {{}};
  for (const auto& [key, values] : spec.grid) {
    std::vector<std::vector<std::string>> next;
    for (const auto& p : points)
      for (const std::string& v : values) {
        next.push_back(p);
        next.back().push_back(key + "=" + v);
      }
    points = std::move(next);
  }
  std::vector<Cell> cells;
  for (const std::string& env : spec.envs)
    for (const std::string& method : spec.methods)
      for (const auto& point : points)
        for (uint64_t seed : spec.seeds) {
          Cell c;
          c.env = env;
          c.method = method;
          c.seed = seed;
          c.point = point;
          c.sets = spec.sets;
          c.sets.insert(c.sets.end(), point.begin(), point.end());
          std::vector<std::string> sets = c.sets;
          sets.push_back("train.seed=" + std::to_string(seed));
          TrainConfig cfg;
          try {
            cfg = resolve_config(env, method, spec.preset, sets);
          } catch (const std::exception& e) {
            throw std::invalid_argument(fmt::format("cell {}/{} seed {}: {}", env, method, seed, e.what()));
          }
          c.config = cfg;
          // The id is of what the cell computes: not its budget (which may grow) or threads.
          cfg.train.env_steps = 1;
          cfg.train.threads = 0;
          const std::string resolved = cfg.to_toml();
          c.id = fmt::format("{:016x}", XXH3_64bits(resolved.data(), resolved.size()));
          c.dir = env + "/" + method + (point.empty() ? "" : "/" + point_name(point)) + "/seed" + std::to_string(seed);
          cells.push_back(std::move(c));
        }
  return cells;
}

std::vector<size_t> start_order(const std::vector<Cell>& cells) {
  // A seed's rank is its first appearance in expand's order, which follows the spec's seed list.
  std::map<uint64_t, size_t> rank;
  for (const Cell& c : cells) rank.emplace(c.seed, rank.size());
  std::vector<size_t> order(cells.size());
  std::iota(order.begin(), order.end(), size_t(0));
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return rank.at(cells[a].seed) < rank.at(cells[b].seed); });
  return order;
}

const char* state_name(CellState s) {
  switch (s) {
    case CellState::kPending: return "pending";
    case CellState::kInterrupted: return "interrupted";
    case CellState::kRunning: return "running";
    case CellState::kDone: return "done";
  }
  return "?";
}

CellStatus cell_status(const std::string& dir, int64_t budget) {
  CellStatus st;
  if (!fs::exists(dir + "/config.toml")) return st;
  if (io::run_lock_held(dir)) {
    st.state = CellState::kRunning;
    st.env_steps = last_evaluation_steps(dir);  // its trainer writes progress.csv whole: safe to read
    return st;
  }
  st.finished = fs::exists(dir + "/summary.json");
  if (st.finished) {
    try {
      st.env_steps = nlohmann::json::parse(io::read_file(dir + "/summary.json")).at("env_steps").get<int64_t>();
    } catch (const std::exception&) {
      st.finished = false;  // unreadable: treat as a run to resume, whose trainer will say what is wrong
    }
  }
  // An interrupted run counts its evaluations so far, so a resumed sweep's rate starts from them.
  if (!st.finished) st.env_steps = last_evaluation_steps(dir);
  st.state = st.finished && st.env_steps >= budget ? CellState::kDone : CellState::kInterrupted;
  return st;
}

ConfigDifference cell_config_difference(const Cell& cell, const std::string& dir) {
  const std::string path = dir + "/config.toml";
  if (!fs::exists(path)) return {};
  TrainConfig stored;
  apply_recorded_toml(stored, io::read_file(path), path);
  std::vector<std::string> may_change = {"train.env_steps", "train.threads", "sac.backend"};
  if (cell.config.sac.precision == "auto") may_change.push_back("sac.precision");
  return first_difference(stored, cell.config, may_change);
}

int64_t last_evaluation_steps(const std::string& dir) {
  // Only the file's tail is read: a sweep asks this of every unfinished cell every few seconds,
  // and progress.csv is written whole (renamed into place), so its tail holds a whole last row.
  std::ifstream in(dir + "/progress.csv", std::ios::binary | std::ios::ate);
  if (!in) return 0;
  const std::streamoff size = in.tellg(), from = std::max<std::streamoff>(0, size - 16384);
  std::string tail(size_t(size - from), '\0');
  in.seekg(from);
  in.read(tail.data(), std::streamsize(tail.size()));
  while (!tail.empty() && (tail.back() == '\n' || tail.back() == '\r')) tail.pop_back();
  const size_t start = tail.rfind('\n');
  if (start == std::string::npos) return 0;  // the header alone: no evaluation yet
  const std::string last = tail.substr(start + 1);
  try {
    return std::stoll(last.substr(0, last.find(',')));
  } catch (const std::exception&) {
    return 0;
  }
}

}  // namespace qmp::rl::sweep
