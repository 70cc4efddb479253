#include "rl/config/train_config.hpp"

#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "kernels/gemm_backend.hpp"
#include "rl/io/run_dir.hpp"
#include "rl/methods/method.hpp"
#include "sim/io/data_path.hpp"
#include "sim/io/text_file.hpp"
#include "sim/registry.hpp"
#include "sim/io/toml_text.hpp"

namespace qmp::rl {

namespace {

// One config field: its dotted key, where it lives, and its accepted values. Every reader and
// writer goes through this table, so a key cannot be read but not written or validated.
enum class Kind { kInt, kInt64, kUint64, kDouble, kString, kIntList, kMatrix };
struct Field {
  std::string key;
  Kind kind;
  void* ptr;
  double lo = -std::numeric_limits<double>::infinity(), hi = std::numeric_limits<double>::infinity();
  std::vector<std::string> choices = {};  // kString: accepted values (empty: any)
};

std::vector<std::string> backend_choices() {
  std::vector<std::string> names = {"auto"};
  for (const kernels::BackendStatus& b : kernels::gemm_backends()) names.push_back(b.backend->name);
  return names;
}

std::vector<Field> fields(TrainConfig& c) {
  const double inf = std::numeric_limits<double>::infinity();
  return {
      {"env.name", Kind::kString, &c.env.name, 0, 0, sim::env_family_names()},
      {"env.n_per_task", Kind::kInt, &c.env.n_per_task, 1, 65536},
      {"train.method", Kind::kString, &c.train.method, 0, 0, method_names()},
      {"train.seed", Kind::kUint64, &c.train.seed, 0, inf},
      {"train.env_steps", Kind::kInt64, &c.train.env_steps, 1, 1e13},
      {"train.min_buffer", Kind::kInt, &c.train.min_buffer, 1, 1e9},
      {"train.steps_per_update", Kind::kInt, &c.train.steps_per_update, 1, 1e9},
      {"train.grad_steps", Kind::kInt, &c.train.grad_steps, 0, 1e9},
      {"train.replay_capacity", Kind::kInt64, &c.train.replay_capacity, 1, 1e9},
      {"train.checkpoint_every", Kind::kInt, &c.train.checkpoint_every, 0, 1e9},
      {"train.threads", Kind::kInt, &c.train.threads, 0, 1024},
      {"sac.hidden", Kind::kIntList, &c.sac.hidden, 1, 65536},
      {"sac.activation", Kind::kString, &c.sac.activation, 0, 0, {"tanh", "relu"}},
      {"sac.batch_size", Kind::kInt, &c.sac.batch_size, 1, 1 << 20},
      {"sac.lr", Kind::kDouble, &c.sac.lr, 0, 1},
      {"sac.gamma", Kind::kDouble, &c.sac.gamma, 0, 1},
      {"sac.polyak_keep", Kind::kDouble, &c.sac.polyak_keep, 0, 1},
      {"sac.init_log_alpha", Kind::kDouble, &c.sac.init_log_alpha, -20, 20},
      {"sac.log_std_clamp", Kind::kString, &c.sac.log_std_clamp, 0, 0, {"hard", "pass-inward"}},
      {"sac.precision", Kind::kString, &c.sac.precision, 0, 0, {"auto", "fp32", "bf16"}},
      {"sac.backend", Kind::kString, &c.sac.backend, 0, 0, backend_choices()},
      {"eval.interval", Kind::kInt64, &c.eval.interval, 1, 1e13},
      {"eval.episodes", Kind::kInt, &c.eval.episodes, 1, 100000},
      {"qswitch.score", Kind::kString, &c.qswitch.score, 0, 0, {"sampled", "mean"}},
      {"qswitch.critic", Kind::kString, &c.qswitch.critic, 0, 0, {"min", "q1"}},
      {"qswitch.warmup", Kind::kInt, &c.qswitch.warmup, 0, 1e9},
      {"qswitch.hold", Kind::kInt, &c.qswitch.hold, 1, 1e6},
      {"qswitch.domain", Kind::kMatrix, &c.qswitch.domain, 0, 1e9},
      {"dnc.beta", Kind::kDouble, &c.dnc.beta, 0, 1e6},
      {"dnc.kl_states", Kind::kString, &c.dnc.kl_states, 0, 0, {"mixed", "own"}},
      {"dnc.distill_every", Kind::kDouble, &c.dnc.distill_every, 1e-6, 1},
      {"dnc.distill_steps", Kind::kInt, &c.dnc.distill_steps, 0, 1e7},
  };
}

using sim::io::join;

std::string fmt_num(double v) {
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

[[noreturn]] void fail(const std::string& source, const std::string& key, const std::string& what) {
  std::string msg = source + ": " + key + ": " + what;
  std::replace_if(msg.begin(), msg.end(), [](char c) { return c == '\n' || c == '\r'; }, ' ');  // one line (issue 15)
  throw std::invalid_argument(msg);
}

// A TOML basic string: quote and backslash escaped, and control characters (which a basic
// string may not hold raw, tab aside) as \u00XX, so any value reads back as itself.
std::string quoted(const std::string& v) {
  std::string s = "\"";
  for (char ch : v) {
    const auto u = static_cast<unsigned char>(ch);
    if (ch == '"' || ch == '\\') {
      s += '\\';
      s += ch;
    } else if ((u < 0x20 && ch != '\t') || u == 0x7f) {
      char esc[8];
      std::snprintf(esc, sizeof esc, "\\u%04X", unsigned(u));
      s += esc;
    } else {
      s += ch;
    }
  }
  return s + "\"";
}

std::string range_text(const Field& f) {
  return "a value in [" + fmt_num(f.lo) + ", " + fmt_num(f.hi) + "]";
}

void check_range(const Field& f, double v, const std::string& source) {
  if (!(v >= f.lo && v <= f.hi)) fail(source, f.key, "expected " + range_text(f) + ", got " + fmt_num(v));
  // Real-valued settings reach the learner as float: one that would flush to zero there is not
  // the value asked for.
  if (f.kind == Kind::kDouble && v != 0 && std::abs(v) < std::numeric_limits<float>::min())
    fail(source, f.key, "expected 0 or a value a float holds (magnitude at least 1.2e-38), got " + fmt_num(v));
}

double number_of(const Field& f, const toml::node& n, const std::string& source, bool integral) {
  if (auto i = n.value_exact<int64_t>()) return double(*i);
  if (!integral)
    if (auto d = n.value_exact<double>()) return *d;
  fail(source, f.key, std::string("expected ") + (integral ? "an integer" : "a number"));
}

void set_field(const Field& f, const toml::node& n, const std::string& source) {
  switch (f.kind) {
    case Kind::kInt: {
      const double v = number_of(f, n, source, true);
      check_range(f, v, source);
      *static_cast<int*>(f.ptr) = int(v);
      break;
    }
    case Kind::kInt64: {
      const double v = number_of(f, n, source, true);
      check_range(f, v, source);
      *static_cast<int64_t*>(f.ptr) = *n.value_exact<int64_t>();
      break;
    }
    case Kind::kUint64: {
      const double v = number_of(f, n, source, true);
      check_range(f, v, source);
      *static_cast<uint64_t*>(f.ptr) = uint64_t(*n.value_exact<int64_t>());
      break;
    }
    case Kind::kDouble: {
      const double v = number_of(f, n, source, false);
      check_range(f, v, source);
      *static_cast<double*>(f.ptr) = v;
      break;
    }
    case Kind::kString: {
      auto s = n.value_exact<std::string>();
      if (!s) fail(source, f.key, "expected a string" + (f.choices.empty() ? "" : " (one of: " + join(f.choices) + ")"));
      if (!f.choices.empty() && std::find(f.choices.begin(), f.choices.end(), *s) == f.choices.end())
        fail(source, f.key, "expected one of: " + join(f.choices) + ", got '" + *s + "'");
      *static_cast<std::string*>(f.ptr) = *s;
      break;
    }
    case Kind::kIntList: {
      const toml::array* a = n.as_array();
      if (!a || a->empty()) fail(source, f.key, "expected a non-empty array of integers, e.g. [256, 256]");
      std::vector<int> out;
      for (const toml::node& e : *a) {
        const double v = number_of(f, e, source, true);
        check_range(f, v, source);
        out.push_back(int(v));
      }
      *static_cast<std::vector<int>*>(f.ptr) = out;
      break;
    }
    case Kind::kMatrix: {
      const toml::array* a = n.as_array();
      if (!a) fail(source, f.key, "expected an array of arrays of numbers (n_task x n_task), or []");
      std::vector<std::vector<double>> out;
      for (const toml::node& row : *a) {
        const toml::array* r = row.as_array();
        if (!r) fail(source, f.key, "expected an array of arrays of numbers (n_task x n_task)");
        std::vector<double> vals;
        for (const toml::node& e : *r) {
          const double v = number_of(f, e, source, false);
          check_range(f, v, source);
          vals.push_back(v);
        }
        out.push_back(vals);
      }
      *static_cast<std::vector<std::vector<double>>*>(f.ptr) = out;
      break;
    }
  }
}

std::string toml_value(const Field& f) {
  switch (f.kind) {
    case Kind::kInt: return std::to_string(*static_cast<const int*>(f.ptr));
    case Kind::kInt64: return std::to_string(*static_cast<const int64_t*>(f.ptr));
    case Kind::kUint64: return std::to_string(*static_cast<const uint64_t*>(f.ptr));
    case Kind::kDouble: {
      std::string s = fmt_num(*static_cast<const double*>(f.ptr));
      if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // keep it a TOML float
      return s;
    }
    case Kind::kString: return quoted(*static_cast<const std::string*>(f.ptr));
    case Kind::kIntList: {
      std::string s = "[";
      for (int v : *static_cast<const std::vector<int>*>(f.ptr)) s += (s.size() > 1 ? ", " : "") + std::to_string(v);
      return s + "]";
    }
    case Kind::kMatrix: {
      std::string s = "[";
      for (const auto& row : *static_cast<const std::vector<std::vector<double>>*>(f.ptr)) {
        s += (s.size() > 1 ? ", [" : "[");
        for (size_t k = 0; k < row.size(); ++k) s += (k ? ", " : "") + fmt_num(row[k]);
        s += "]";
      }
      return s + "]";
    }
  }
  return "";
}

// Applies every leaf of table t (prefix: dotted path so far) to the config.
void apply_table(TrainConfig& cfg, const toml::table& t, const std::string& prefix, const std::string& source,
                 const std::string& method, bool in_method) {
  auto fs = fields(cfg);
  for (const auto& [k, node] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (!in_method && key == "method") {
      const toml::table* mt = node.as_table();
      if (!mt) fail(source, key, "expected tables [method.<name>]");
      continue;  // applied last, below
    }
    if (key.rfind("env.", 0) == 0 && key != "env.name" && key != "env.n_per_task") {
      // Family options are strings checked by the family itself (it names an unknown one).
      if (auto s = node.value<std::string>()) {
        cfg.env.options[key.substr(4)] = *s;
        continue;
      }
      if (node.is_table()) fail(source, key, "unknown key (env options are env.<option> = \"value\")");
      if (auto i = node.value_exact<int64_t>()) {
        cfg.env.options[key.substr(4)] = std::to_string(*i);
        continue;
      }
      if (auto d = node.value_exact<double>()) {
        cfg.env.options[key.substr(4)] = fmt_num(*d);
        continue;
      }
      fail(source, key, "expected a string or a number (an env option)");
    }
    auto it = std::find_if(fs.begin(), fs.end(), [&](const Field& f) { return f.key == key; });
    if (it != fs.end()) {
      set_field(*it, node, source);
      continue;
    }
    if (const toml::table* sub = node.as_table()) {
      const bool known_section = std::any_of(fs.begin(), fs.end(), [&](const Field& f) { return f.key.rfind(key + ".", 0) == 0; });
      if (!known_section) fail(source, key, "unknown section (expected one of: env, train, sac, eval, qswitch, dnc, method)");
      apply_table(cfg, *sub, key, source, method, in_method);
      continue;
    }
    fail(source, key, "unknown key (known keys: " + join(TrainConfig::keys()) + ")");
  }
  if (!in_method && !method.empty() && prefix.empty()) {
    if (const toml::table* mt = t["method"].as_table())
      if (const toml::table* m = (*mt)[method].as_table()) apply_table(cfg, *m, "", source + " [method." + method + "]", method, true);
  }
}

}  // namespace

std::vector<std::string> TrainConfig::keys() {
  TrainConfig c;
  std::vector<std::string> out;
  for (const Field& f : fields(c)) out.push_back(f.key);
  out.push_back("env.<option>");
  return out;
}

void TrainConfig::validate() const {
  TrainConfig copy = *this;
  const std::string src = "config";
  for (const Field& f : fields(copy)) {
    switch (f.kind) {
      case Kind::kInt: check_range(f, *static_cast<int*>(f.ptr), src); break;
      case Kind::kInt64: check_range(f, double(*static_cast<int64_t*>(f.ptr)), src); break;
      case Kind::kDouble: check_range(f, *static_cast<double*>(f.ptr), src); break;
      case Kind::kString: {
        const auto& s = *static_cast<std::string*>(f.ptr);
        if (!f.choices.empty() && std::find(f.choices.begin(), f.choices.end(), s) == f.choices.end())
          fail(src, f.key, "expected one of: " + join(f.choices) + ", got '" + s + "'");
        break;
      }
      case Kind::kIntList:
        if (static_cast<std::vector<int>*>(f.ptr)->empty()) fail(src, f.key, "expected a non-empty array");
        for (int v : *static_cast<std::vector<int>*>(f.ptr)) check_range(f, v, src);
        break;
      default: break;
    }
  }
  const auto& d = qswitch.domain;
  for (size_t i = 0; i < d.size(); ++i) {
    if (d[i].size() != d.size())
      fail(src, "qswitch.domain", "expected a square matrix, row " + std::to_string(i) + " has " +
                                      std::to_string(d[i].size()) + " entries for " + std::to_string(d.size()) + " rows");
    double s = 0;
    for (double v : d[i]) s += v;
    if (!(s > 0)) fail(src, "qswitch.domain", "row " + std::to_string(i) + " must have a positive sum");
  }
}

std::string TrainConfig::to_toml() const {
  TrainConfig copy = *this;
  std::string out = "# qmp train: the resolved, complete config of this run\n";
  std::string section;
  for (const Field& f : fields(copy)) {
    const std::string sec = f.key.substr(0, f.key.find('.'));
    if (sec != section) {
      out += "\n[" + sec + "]\n";
      section = sec;
      if (sec == "env")
        for (const auto& [k, v] : env.options) out += k + " = " + quoted(v) + "\n";
    }
    out += f.key.substr(f.key.find('.') + 1) + " = " + toml_value(f) + "\n";
  }
  return out;
}

ConfigDifference first_difference(const TrainConfig& a, const TrainConfig& b, const std::vector<std::string>& ignored) {
  TrainConfig ca = a, cb = b;
  const std::vector<Field> fa = fields(ca), fb = fields(cb);
  auto is_ignored = [&](const std::string& key) { return std::find(ignored.begin(), ignored.end(), key) != ignored.end(); };
  for (size_t k = 0; k < fa.size(); ++k) {
    if (is_ignored(fa[k].key)) continue;
    const std::string va = toml_value(fa[k]), vb = toml_value(fb[k]);
    if (va != vb) return {fa[k].key, va, vb};
  }
  for (const auto* opts : {&a.env.options, &b.env.options})
    for (const auto& [k, v] : *opts) {
      const auto ia = a.env.options.find(k), ib = b.env.options.find(k);
      const std::string va = ia == a.env.options.end() ? "(unset)" : quoted(ia->second);
      const std::string vb = ib == b.env.options.end() ? "(unset)" : quoted(ib->second);
      if (va != vb && !is_ignored("env." + k)) return {"env." + k, va, vb};
    }
  return {};
}

void apply_toml(TrainConfig& cfg, const std::string& text, const std::string& source, const std::string& method) {
  toml::table t;
  std::string syntax_error;
  if (!sim::io::parse_toml(text, source, t, &syntax_error)) throw std::invalid_argument(syntax_error);
  apply_table(cfg, t, "", source, method, false);
}

void apply_toml_file(TrainConfig& cfg, const std::string& path, const std::string& method) {
  std::string text;
  try {
    text = sim::io::read_text_file(path, sim::io::kMaxConfigBytes, "config file");
  } catch (const sim::io::InputFileError& e) {
    throw std::invalid_argument(e.what());
  }
  apply_toml(cfg, text, path, method);
}

namespace {

// Keys whose default changed after builds had begun writing config.toml without them: the value
// those builds trained with. A key enters here when its default changes.
constexpr std::pair<const char*, const char*> kRecordedDefaults[] = {
    {"sac.log_std_clamp", "hard"},  // pass-inward since 2026-12-25; the key exists since e3d068f
};

void apply_recorded_defaults(TrainConfig& cfg) {
  for (const auto& [key, value] : kRecordedDefaults) apply_set(cfg, std::string(key) + "=" + value);
}

// Env family options that change results: today's default (what complete_env_options writes
// out) and the value a recorded config without the option was trained with.
struct EnvOptionDefault {
  const char* env;
  const char* option;
  const char* today;
  const char* recorded;
};
constexpr EnvOptionDefault kEnvOptionDefaults[] = {
    // MuJoCo's soft limit for the door and the drawer since 2026-12-25; the inelastic stop before.
    {"manipulation", "joint_limits", "soft", "stop"},
};

// After the document: its env family's options it lacks, as the builds that wrote it ran them.
void apply_recorded_env_options(TrainConfig& cfg) {
  for (const EnvOptionDefault& d : kEnvOptionDefaults)
    if (cfg.env.name == d.env && !cfg.env.options.contains(d.option)) cfg.env.options[d.option] = d.recorded;
}

}  // namespace

std::string recorded_default(const std::string& dotted_key, const std::string& env_name) {
  for (const auto& [key, value] : kRecordedDefaults)
    if (dotted_key == key) return value;
  for (const EnvOptionDefault& d : kEnvOptionDefaults)
    if (env_name == d.env && dotted_key == std::string("env.") + d.option) return d.recorded;
  return "";
}

void complete_env_options(TrainConfig& cfg) {
  for (const EnvOptionDefault& d : kEnvOptionDefaults)
    if (cfg.env.name == d.env && !cfg.env.options.contains(d.option)) cfg.env.options[d.option] = d.today;
}

void apply_recorded_toml(TrainConfig& cfg, const std::string& toml_text, const std::string& source) {
  apply_recorded_defaults(cfg);  // then the document's own keys over them
  apply_toml(cfg, toml_text, source);
  apply_recorded_env_options(cfg);
}

void apply_recorded_toml_file(TrainConfig& cfg, const std::string& path) {
  apply_recorded_defaults(cfg);
  apply_toml_file(cfg, path);
  apply_recorded_env_options(cfg);
}

void apply_set(TrainConfig& cfg, const std::string& kv) {
  const size_t eq = kv.find('=');
  if (eq == std::string::npos || eq == 0)
    throw std::invalid_argument("--set '" + kv + "': expected KEY=VALUE, e.g. sac.batch_size=64");
  const std::string key = kv.substr(0, eq), value = kv.substr(eq + 1);
  // The value as TOML if it parses (numbers, arrays, quoted strings), else a bare string.
  toml::table t;
  std::string doc = "v = " + value;
  try {
    t = toml::parse(doc);
  } catch (const toml::parse_error&) {
    toml::table s{{"v", value}};
    std::ostringstream os;
    os << s;
    doc = os.str();
    t = toml::parse(doc);
  }
  // Rebuild as a nested table at the dotted key so that apply_table does all the checking.
  toml::table root;
  toml::table* cur = &root;
  size_t start = 0;
  while (true) {
    const size_t dot = key.find('.', start);
    const std::string part = key.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (part.empty()) throw std::invalid_argument("--set " + key + ": malformed key");
    if (dot == std::string::npos) {
      cur->insert_or_assign(part, *t["v"].node());
      break;
    }
    cur->insert_or_assign(part, toml::table{});
    cur = cur->get(part)->as_table();
    start = dot + 1;
  }
  if (key.rfind("method", 0) == 0) throw std::invalid_argument("--set " + key + ": unknown key (use --method NAME)");
  apply_table(cfg, root, "", "--set", "", false);
}

std::string preset_dir() {
  const std::string d = sim::io::data_path("presets", "", "QMP_PRESET_DIR");
  if (!std::filesystem::is_directory(d)) throw std::invalid_argument(d + ": the presets must be a directory");
  return d;
}

std::string preset_path(const std::string& env, const std::string& variant) {
  const std::string p = preset_dir() + "/" + env + (variant.empty() ? "" : "-" + variant) + ".toml";
  if (!std::filesystem::exists(p))
    throw std::invalid_argument("preset '" + env + (variant.empty() ? "" : "-" + variant) + "': no file " + p);
  return p;
}

}  // namespace qmp::rl
