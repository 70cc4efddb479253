// `qmp bench`: the throughput numbers in one table, with the peers measured in the same run.
//
// Why it runs the Google Benchmark binaries (bench/qmp_bench_sim, qmp_bench_rl) as children
// instead of linking their bodies: the peers' best settings are environment variables that
// glibc and OpenBLAS read once at process start (GLIBC_TUNABLES, OPENBLAS_NUM_THREADS,
// PEERS.md), so a peer at its best settings needs its own process anyway; libtorch and MuJoCo
// are compiled into those binaries only when found; and the bodies stay in one place, measured
// the same way whether a user runs `qmp bench` or the binaries by hand. qmp bench picks the
// rows with --benchmark_filter, reads their JSON (every repetition, not Google Benchmark's
// aggregates), and reports medians and spread. The trainer end to end runs in this process
// (rl::train at each family's preset) and PyTorch through /usr/bin/python3.
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "kernels/cpu.hpp"
#include "kernels/gemm_backend.hpp"
#include "kernels/peak.hpp"
#include "rl/config/train_config.hpp"
#include "rl/io/run_dir.hpp"
#include "rl/io/run_lock.hpp"
#include "rl/trainer/trainer.hpp"
#include "sim/registry.hpp"
#include "sim/io/data_path.hpp"
#include "tools/qmp/commands.hpp"
#include "tools/qmp/run_timing.hpp"
#include "tools/qmp/spawn.hpp"

namespace qmp::cli {

namespace {

using nlohmann::json;

constexpr const char* kDefaultFamilies = "maze,reacher,manipulation,point";

struct BenchOptions {
  bool quick = false, full = false, markdown = false, no_peers = false;
  std::string families = kDefaultFamilies, threads, json_path, bench_dir;
};

// How much measuring each mode does. --full: the repetitions docs/PERFORMANCE.md quotes
// (5, as bench/run_sac_bench.sh's REPS=5 and PY_SECONDS=1.5).
struct Mode {
  const char* name;
  int reps;
  double min_time;    // seconds per Google Benchmark repetition
  double py_seconds;  // seconds per PyTorch repetition
  int rounds;         // trainer: update rounds measured after the warm-up
  double peak_seconds;
  bool every_row;     // PyTorch at every (shape, T, threads) and in bf16 autocast, and the FP32 trainer;
                      // else PyTorch at the headline rows only
  std::vector<int> qswitch_n;
  std::string threads;  // default --threads
};
const Mode kQuick{"quick", 3, 0.05, 0.3, 3, 0.1, false, {1024}, "2"};
const Mode kDefault{"default", 3, 0.2, 0.7, 3, 0.2, false, {1024, 4096}, "1,2"};
const Mode kFull{"full", 5, 0.5, 1.5, 5, 0.3, true, {1024, 4096}, "1,2"};

const int kEnvSizes[] = {64, 1024, 4096};
const int kSacTasks[] = {1, 5, 10};
// PEERS.md: libtorch's and PyTorch's best settings on these machines.
const std::vector<std::string> kPeerBest = {
    "OPENBLAS_NUM_THREADS=1",
    "GLIBC_TUNABLES=glibc.malloc.mmap_threshold=16777216:glibc.malloc.trim_threshold=1073741824"};
const char* const kPeerBestText =
    "OPENBLAS_NUM_THREADS=1, GLIBC_TUNABLES=glibc.malloc.mmap_threshold=16777216:glibc.malloc.trim_threshold="
    "1073741824, torch threads = the row's threads";

// Per family: its env-step benchmark, its physics peer, its SAC shape and Q-switch task count.
struct FamilyBench {
  const char* family;
  const char* env_bench;   // BM_<name>/N:<n>/threads:<t>
  const char* peer_bench;  // "" for none; N, threads (and steps) follow
  const char* peer_suffix;
  double peer_items_per_env_step;
  const char* peer_name;
  const char* sac_shape;  // bench/rl/sac_shapes.hpp, "" for none
  int qswitch_tasks;
};
const FamilyBench kFamilies[] = {
    {"maze", "BM_MazeEnvStep", "BM_MujocoMazeStep", "", 1.0,
     "MuJoCo 2.2.2 (Debian, SSE2) on D4RL's maze2d-large XML, one mjData per thread", "maze", 10},
    {"reacher", "BM_ReacherEnvStep", "BM_MujocoArmStep", "/steps:4", 4.0,
     "MuJoCo 2.2.2 (Debian, SSE2) mj_step x 4 (the frame skip) on arm6.xml, physics only, one mjData per thread",
     "reacher", 5},
    {"manipulation", "BM_ManipulationEnvStep", "BM_MujocoManipulationStep", "", 1.0,
     "MuJoCo 2.2.2 (Debian, SSE2) mj_step x 5 (the frame skip) on door_drawer.xml with its contacts, physics only, "
     "one mjData per thread, warm start kept per instance",
     "manipulation", 4},
    {"point", "BM_PointEnvStep", "", "", 1.0, "", "", 4},
};

struct Stat {
  std::vector<double> v;
  bool empty() const { return v.empty(); }
  double median() const {
    if (v.empty()) return NAN;
    std::vector<double> s = v;
    std::sort(s.begin(), s.end());
    const size_t n = s.size();
    return n % 2 ? s[n / 2] : 0.5 * (s[n / 2 - 1] + s[n / 2]);
  }
  double lo() const { return v.empty() ? NAN : *std::min_element(v.begin(), v.end()); }
  double hi() const { return v.empty() ? NAN : *std::max_element(v.begin(), v.end()); }
  json to_json() const {
    if (v.empty()) return nullptr;
    return {{"median", median()}, {"min", lo()}, {"max", hi()}, {"n", v.size()}, {"samples", v}};
  }
};

std::string fmt_rate(double x) {
  char b[48];
  if (!std::isfinite(x)) return "-";
  if (std::abs(x) >= 1e6) std::snprintf(b, sizeof b, "%.2fM", x / 1e6);
  else if (std::abs(x) >= 1e4) std::snprintf(b, sizeof b, "%.1fk", x / 1e3);
  else std::snprintf(b, sizeof b, "%.0f", x);
  return b;
}
// "4.43M ±3%": the median and half the range over the repetitions, relative to the median.
std::string fmt_stat(const Stat& s) {
  if (s.empty()) return "-";
  const double m = s.median();
  char b[32];
  std::snprintf(b, sizeof b, " ±%.0f%%", m > 0 ? 50.0 * (s.hi() - s.lo()) / m : 0.0);
  return fmt_rate(m) + b;
}
std::string fmt_ratio(double a, double b) {
  if (!(a > 0) || !(b > 0)) return "-";
  char s[32];
  std::snprintf(s, sizeof s, "%.1fx", a / b);
  return s;
}
std::string fmt_pct(double x) {
  if (!std::isfinite(x)) return "-";
  char s[32];
  std::snprintf(s, sizeof s, "%.0f%%", x);
  return s;
}

struct Table {
  std::string title;
  std::vector<std::string> notes;
  std::vector<std::string> head;
  std::vector<std::vector<std::string>> rows;
};

// Characters on screen, not bytes: "±" is two bytes of UTF-8.
size_t display_width(const std::string& s) {
  return size_t(std::count_if(s.begin(), s.end(), [](char c) { return (static_cast<unsigned char>(c) & 0xC0) != 0x80; }));
}

void print_table(const Table& t, bool markdown, const std::string& produced_by) {
  if (markdown) {
    std::printf("\n### %s\n\n%s\n\n", t.title.c_str(), produced_by.c_str());
    for (const std::string& n : t.notes) std::printf("- %s\n", n.c_str());
    std::printf("\n|");
    for (const auto& h : t.head) std::printf(" %s |", h.c_str());
    std::printf("\n|");
    for (size_t k = 0; k < t.head.size(); ++k) std::printf("---|");
    std::printf("\n");
    for (const auto& r : t.rows) {
      std::printf("|");
      for (const auto& c : r) std::printf(" %s |", c.c_str());
      std::printf("\n");
    }
    return;
  }
  std::vector<size_t> w(t.head.size(), 0);
  for (size_t k = 0; k < t.head.size(); ++k) w[k] = display_width(t.head[k]);
  for (const auto& r : t.rows)
    for (size_t k = 0; k < r.size() && k < w.size(); ++k) w[k] = std::max(w[k], display_width(r[k]));
  std::printf("\n%s\n", t.title.c_str());
  for (const std::string& n : t.notes) std::printf("  %s\n", n.c_str());
  auto line = [&](const std::vector<std::string>& r) {
    std::printf(" ");
    for (size_t k = 0; k < w.size(); ++k) {
      const std::string cell = k < r.size() ? r[k] : "";
      const int pad = k + 1 < w.size() ? int(w[k] - display_width(cell)) : 0;  // no trailing blanks
      std::printf(" %s%*s", cell.c_str(), pad, "");
    }
    std::printf("\n");
  };
  line(t.head);
  for (const auto& r : t.rows) line(r);
}

std::vector<int> parse_threads(const std::string& text) {
  std::vector<int> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const long v = std::strtol(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || v < 1 || v > 64)
      throw CLI::ValidationError("--threads", "expected a comma-separated list of thread counts in [1, 64], got '" +
                                                  text + "'");
    if (std::find(out.begin(), out.end(), int(v)) == out.end()) out.push_back(int(v));
  }
  if (out.empty()) throw CLI::ValidationError("--threads", "expected at least one thread count, got '" + text + "'");
  return out;
}

std::vector<const FamilyBench*> parse_families(const std::string& text) {
  std::vector<const FamilyBench*> out;
  std::stringstream ss(text);
  std::string item;
  std::string known;
  for (const FamilyBench& f : kFamilies) known += (known.empty() ? "" : ", ") + std::string(f.family);
  while (std::getline(ss, item, ',')) {
    const auto it = std::find_if(std::begin(kFamilies), std::end(kFamilies),
                                 [&](const FamilyBench& f) { return item == f.family; });
    if (it == std::end(kFamilies))
      throw CLI::ValidationError("--families", "unknown family '" + item + "' (expected some of: " + known + ")");
    if (std::find(out.begin(), out.end(), &*it) == out.end()) out.push_back(&*it);
  }
  if (out.empty()) throw CLI::ValidationError("--families", "expected at least one of: " + known);
  return out;
}

std::string join(const std::vector<int>& v, const char* sep) {
  std::string s;
  for (int x : v) s += (s.empty() ? "" : sep) + std::to_string(x);
  return s;
}

// ---- running the benchmark binaries ------------------------------------------------------

struct GbRun {
  std::map<std::string, std::vector<json>> runs;  // run_name -> its repetitions
  json context;
  bool ok = false;
  Stat field(const std::string& run_name, const char* key) const {
    Stat s;
    const auto it = runs.find(run_name);
    if (it == runs.end()) return s;
    for (const json& r : it->second)
      if (r.contains(key) && r[key].is_number()) s.v.push_back(r[key].get<double>());
    return s;
  }
};

class Runner {
 public:
  Runner(std::string bench_dir, std::string tmp, const Mode& mode) : dir_(std::move(bench_dir)), tmp_(std::move(tmp)), mode_(mode) {}

  // One binary, one filter, every repetition in its JSON; random interleaving, so that drift
  // in a shared machine's load spreads over all rows instead of landing on a few.
  GbRun google_benchmark(const std::string& binary, const std::string& filter, const std::vector<std::string>& env,
                         const std::string& tag) {
    GbRun r;
    const std::string out = tmp_ + "/" + tag + ".json", log = tmp_ + "/" + tag + ".log";
    std::fprintf(stderr, "qmp bench: %s (%s) ...\n", tag.c_str(), binary.c_str());
    const int code = run_program({dir_ + "/" + binary, "--benchmark_filter=" + filter,
                                  "--benchmark_repetitions=" + std::to_string(mode_.reps),
                                  "--benchmark_min_time=" + std::to_string(mode_.min_time),
                                  "--benchmark_enable_random_interleaving=true", "--benchmark_out=" + out,
                                  "--benchmark_out_format=json"},
                                 env, log, true);
    if (code != 0 || !rl::io::file_exists(out)) {
      // The log goes with the temporary directory: show its end now.
      std::string tail = rl::io::file_exists(log) ? rl::io::read_file(log) : "";
      if (tail.size() > 600) tail = "..." + tail.substr(tail.size() - 600);
      std::fprintf(stderr, "qmp bench: %s exited with %d; its output ends:\n%s\n", binary.c_str(), code, tail.c_str());
      return r;
    }
    const json doc = json::parse(rl::io::read_file(out), nullptr, false);
    if (doc.is_discarded()) return r;
    r.context = doc.value("context", json::object());
    for (const json& b : doc.value("benchmarks", json::array())) {
      if (b.value("run_type", "") != "iteration") continue;
      std::string name = b.value("run_name", "");
      const size_t rt = name.find("/real_time");
      if (rt != std::string::npos) name.erase(rt);
      r.runs[name].push_back(b);
    }
    r.ok = true;
    return r;
  }

  // bench/peers/sac_pytorch.py at the best settings: one child per row; its repetitions' rates.
  Stat pytorch(const std::string& script, const std::string& shape, int tasks, int threads, bool bf16) {
    Stat s;
    const std::string out = tmp_ + "/pytorch.jsonl";
    std::vector<std::string> args = {"/usr/bin/python3", script, "--shape", shape, "--tasks", std::to_string(tasks),
                                     "--threads", std::to_string(threads), "--seconds", std::to_string(mode_.py_seconds),
                                     "--repetitions", std::to_string(mode_.reps), "--label", "best"};
    if (bf16) args.insert(args.end(), {"--autocast", "bf16"});
    if (run_program(args, kPeerBest, out, false) != 0) return s;
    const json j = json::parse(rl::io::read_file(out), nullptr, false);
    if (j.is_discarded() || !j.contains("task_updates_per_s")) return s;
    for (const json& x : j["task_updates_per_s"]) s.v.push_back(x.get<double>());
    return s;
  }

 private:
  std::string dir_, tmp_;
  const Mode& mode_;
};

// ---- the trainer end to end --------------------------------------------------------------

struct TrainerRow {
  Stat rate;            // env steps/s per measured round, evaluation excluded
  double update_share = NAN;
  int64_t env_steps = 0;
  std::string backend;
};

// The family's preset (its Table 1 settings) with a budget of the replay warm-up and `rounds`
// update rounds after it; progress.csv gets one row per round (eval.interval), and each row
// after the warm-up is one sample of env steps / (the row's stage seconds without eval).
// precision: "auto" (the preset's, what `qmp train` runs) or "fp32".
TrainerRow trainer_rate(const std::string& family, int threads, int rounds, const std::string& precision,
                        const std::string& tmp) {
  rl::TrainConfig c = rl::resolve_config(family, "qmp", "", {});
  const UpdateRhythm rhythm = update_rhythm(c, 2000);
  const int64_t per_row = rhythm.round, warm = rhythm.warm, steps = warm + per_row * rounds;
  c = rl::resolve_config(family, "qmp", "",
                         {"train.env_steps=" + std::to_string(steps), "eval.interval=" + std::to_string(per_row),
                          "eval.episodes=1", "train.checkpoint_every=0", "train.threads=" + std::to_string(threads),
                          "sac.precision=" + precision});
  const std::string dir = tmp + "/train-" + family + "-" + std::to_string(threads) + "-" + precision;
  std::filesystem::remove_all(dir);
  rl::TrainHooks hooks;
  std::fprintf(stderr, "qmp bench: trainer, %s qmp, %d thread%s, %lld env steps ...\n", family.c_str(), threads,
               threads == 1 ? "" : "s", (long long)steps);
  rl::train(c, dir, false, hooks);
  TrainerRow row;
  row.env_steps = steps;
  row.backend = rl::choose_run_backend(c.sac, "", false, "").name;
  double update = 0, total = 0;
  int64_t prev_steps = 0;
  for (const auto& v : read_progress_rows(dir + "/progress.csv", {"env_steps", "sim_s", "policy_s", "qswitch_s",
                                                                  "replay_s", "update_s"})) {
    const int64_t at = int64_t(v.at("env_steps"));
    const double s = v.at("sim_s") + v.at("policy_s") + v.at("qswitch_s") + v.at("replay_s") + v.at("update_s");
    if (prev_steps >= warm && s > 0) {
      row.rate.v.push_back(double(at - prev_steps) / s);
      update += v.at("update_s");
      total += s;
    }
    prev_steps = at;
  }
  row.update_share = total > 0 ? update / total : NAN;
  std::filesystem::remove_all(dir);
  return row;
}

void run(const BenchOptions& o) {
  const Mode& mode = o.quick ? kQuick : o.full ? kFull : kDefault;
  const std::vector<int> threads = parse_threads(o.threads.empty() ? mode.threads : o.threads);
  const std::vector<const FamilyBench*> families = parse_families(o.families);
  if (!o.json_path.empty()) rl::io::check_output_path(o.json_path);
  std::string bench_dir = o.bench_dir;
  if (bench_dir.empty()) {
    // The build tree's bench/ beside this qmp (build/<preset>/qmp, build/<preset>/bench/).
    std::error_code ec;
    const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
    bench_dir = ec ? "" : (self.parent_path() / "bench").string();
  }
  for (const char* b : {"qmp_bench_sim", "qmp_bench_rl"})
    if (bench_dir.empty() || ::access((bench_dir + "/" + b).c_str(), X_OK) != 0)
      throw std::runtime_error(std::string("--bench-dir: no executable ") + b + " in '" +
                               (bench_dir.empty() ? std::string("bench/ beside this qmp") : bench_dir) +
                               "' (build it: cmake --build --preset release --target qmp_bench_sim qmp_bench_rl)");
  std::string py_script;  // the PyTorch peer (share/qmp/tools/sac_pytorch.py); none: that peer is skipped
  try {
    py_script = sim::io::data_path("tools/sac_pytorch.py");
  } catch (const sim::io::DataNotFound&) {
  }
  const TempDir tmp_dir("qmp-bench");  // the children's JSON and logs, and the trainer runs
  const std::string& tmp = tmp_dir.path();
  Runner runner(bench_dir, tmp, mode);
  const std::string thr_re = "(" + join(threads, "|") + ")";
  std::string produced_by = std::string("Produced by `qmp bench") + (o.quick ? " --quick" : o.full ? " --full" : "") +
                            " --markdown" + (o.families != kDefaultFamilies ? " --families " + o.families : "") +
                            (o.threads.empty() ? "" : " --threads " + o.threads) + "`, " + rl::io::utc_now() + ", " +
                            kernels::cpu_info().model + ".";

  // ---- the machine ---------------------------------------------------------------------
  json J;
  J["time_utc"] = rl::io::utc_now();
  J["produced_by"] = produced_by;
  J["mode"] = mode.name;
  J["repetitions"] = mode.reps;
  J["threads"] = threads;
  const kernels::CpuInfo& cpu = kernels::cpu_info();
  json machine = {{"cpu", cpu.model}, {"isa", kernels::simd_isa_name()}, {"avx512_bf16", cpu.avx512_bf16},
                  {"amx_bf16", cpu.amx_bf16_cpu}, {"cores", omp_get_max_threads()}};
  std::string backends, chosen = rl::choose_run_backend(rl::SacSection{}, "", false, "").name;
  json peaks = json::array();
  std::vector<std::string> peak_lines;
  for (const kernels::BackendStatus& b : kernels::gemm_backends()) {
    if (!b.available) continue;
    backends += (backends.empty() ? "" : ", ") + std::string(b.backend->name) + (chosen == b.backend->name ? " (default)" : "");
    std::string line = std::string(b.backend->unit) + ":";
    for (int t : threads) {
      const double g = b.backend->peak_gflops(t, mode.peak_seconds);
      peaks.push_back({{"backend", b.backend->name}, {"unit", b.backend->unit}, {"threads", t}, {"gflops", g}});
      line += " " + fmt_rate(g) + " GFLOP/s on " + std::to_string(t) + " thread" + (t == 1 ? "" : "s") + ";";
    }
    line.pop_back();
    peak_lines.push_back(line);
  }
  machine["backends"] = backends;
  machine["peaks"] = peaks;
  J["machine"] = machine;
  if (o.markdown) std::printf("## qmp bench (%s)\n\n%s\n\n", mode.name, produced_by.c_str());
  std::printf("%sCPU: %s; vector ISA %s%s%s; %d cores\n", o.markdown ? "- " : "", cpu.model.c_str(),
              kernels::simd_isa_name(), cpu.avx512_bf16 ? ", AVX512_BF16" : "", cpu.amx_bf16_cpu ? ", AMX-BF16" : "",
              omp_get_max_threads());
  std::printf("%sGEMM backends: %s\n", o.markdown ? "- " : "", backends.c_str());
  for (const std::string& l : peak_lines) std::printf("%sPeak, %s\n", o.markdown ? "- " : "", l.c_str());
  std::printf("%sMedians of %d repetitions (%s mode), ±: half the range over them, relative to the median.\n",
              o.markdown ? "- " : "", mode.reps, mode.name);
  std::fflush(stdout);

  // ---- env steps -----------------------------------------------------------------------
  std::string env_re, n_re = "(64|1024|4096)";
  for (const FamilyBench* f : families) {
    env_re += (env_re.empty() ? "" : "|") + std::string(f->env_bench);
    if (*f->peer_bench && !o.no_peers) env_re += "|" + std::string(f->peer_bench);
  }
  const GbRun sim_run = runner.google_benchmark("qmp_bench_sim", "^(" + env_re + ")/N:" + n_re + "/threads:" + thr_re + "/(steps:4/)?real_time", {}, "env_steps");
  Table env_t{"Env steps/s per family (batched env step with random actions, auto-reset)", {}, {"family", "N", "threads", "qmp env steps/s", "peer", "peer env steps/s", "qmp / peer"}, {}};
  json jenv = json::array();
  for (const FamilyBench* f : families) {
    if (*f->peer_bench) env_t.notes.push_back(std::string(f->family) + " peer: " + f->peer_name);
    for (int t : threads)
      for (int n : kEnvSizes) {
        const std::string suffix = "/N:" + std::to_string(n) + "/threads:" + std::to_string(t);
        const Stat q = sim_run.field(f->env_bench + suffix, "items_per_second");
        Stat p = sim_run.field(std::string(f->peer_bench) + suffix + f->peer_suffix, "items_per_second");
        for (double& x : p.v) x /= f->peer_items_per_env_step;
        const std::string peer = !*f->peer_bench ? "none" : p.empty() ? "not built" : "MuJoCo";
        env_t.rows.push_back({f->family, std::to_string(n), std::to_string(t), fmt_stat(q), peer, fmt_stat(p),
                              fmt_ratio(q.median(), p.median())});
        jenv.push_back({{"family", f->family}, {"n_env", n}, {"threads", t}, {"qmp", q.to_json()},
                        {"peer", *f->peer_bench ? f->peer_name : ""}, {"peer_rate", p.to_json()},
                        {"ratio", p.empty() || q.empty() ? json(nullptr) : json(q.median() / p.median())}});
      }
  }
  J["env_steps"] = jenv;
  print_table(env_t, o.markdown, produced_by);
  std::fflush(stdout);

  // ---- SAC updates ---------------------------------------------------------------------
  std::string shape_re;
  for (const FamilyBench* f : families)
    if (*f->sac_shape) shape_re += (shape_re.empty() ? "" : "|") + std::string(f->sac_shape);
  json jsac = json::array();
  if (!shape_re.empty()) {
    const std::string grid = "/(" + shape_re + ")/T:(1|5|10)/threads:" + thr_re + "/";
    const GbRun q_run = runner.google_benchmark("qmp_bench_rl", "^sac_update/qmp[-a-z0-9]*" + grid, {}, "sac_qmp");
    GbRun lt_run;
    if (!o.no_peers) lt_run = runner.google_benchmark("qmp_bench_rl", "^sac_update/libtorch" + grid, kPeerBest, "sac_libtorch");
    std::vector<std::string> impls;  // "qmp" (fp32) and "qmp-<backend>" present in the run
    for (const auto& [name, reps] : q_run.runs) {
      const std::string impl = name.substr(11, name.find('/', 11) - 11);
      if (std::find(impls.begin(), impls.end(), impl) == impls.end()) impls.push_back(impl);
    }
    std::sort(impls.begin(), impls.end());
    const bool have_py = !o.no_peers && !py_script.empty() && ::access("/usr/bin/python3", X_OK) == 0;
    Table t{"SAC task-updates/s (2 x 256 tanh, twin critics, auto-alpha; one task per thread at a time)", {}, {}, {}};
    t.notes.push_back("% of peak: GFLOP/s over the FP32 FMA peak measured in the same process, for the row's threads.");
    t.notes.push_back(std::string("Peers at PEERS.md's best settings: ") + kPeerBestText + ".");
    if (!o.no_peers && lt_run.runs.empty())
      t.notes.push_back("libtorch: not in qmp_bench_rl (built only where libtorch is found).");
    if (!have_py) t.notes.push_back("PyTorch: not run (no /usr/bin/python3 or bench/peers/sac_pytorch.py, or --no-peers).");
    else if (!mode.every_row) t.notes.push_back("PyTorch: the headline rows only (maze T = 10, reacher T = 5); --full runs every row and bf16 autocast.");
    t.head = {"shape", "T", "threads"};
    for (const std::string& i : impls) {
      const std::string be = i == "qmp" ? "fp32" : i.substr(4);
      t.head.push_back("qmp " + be + (be == chosen ? " (default)" : ""));
      t.head.push_back("% of peak");
    }
    t.head.insert(t.head.end(), {"libtorch best", "PyTorch best"});
    if (mode.every_row && cpu.avx512_bf16) t.head.push_back("PyTorch bf16 autocast");
    t.head.insert(t.head.end(), {"qmp default / libtorch", "qmp default / PyTorch"});
    for (const FamilyBench* f : families) {
      if (!*f->sac_shape) continue;
      for (int T : kSacTasks)
        for (int th : threads) {
          const std::string key = std::string(f->sac_shape) + "/T:" + std::to_string(T) + "/threads:" + std::to_string(th);
          std::vector<std::string> row = {f->sac_shape, std::to_string(T), std::to_string(th)};
          json jr = {{"shape", f->sac_shape}, {"tasks", T}, {"threads", th}};
          double qdef = NAN;
          for (const std::string& i : impls) {
            const Stat ups = q_run.field("sac_update/" + i + "/" + key, "task_updates_per_s");
            const Stat pk = q_run.field("sac_update/" + i + "/" + key, "peak_pct");
            row.push_back(fmt_stat(ups));
            row.push_back(fmt_pct(pk.median()));
            const std::string be = i == "qmp" ? "fp32" : i.substr(4);
            jr["qmp"][be] = {{"task_updates_per_s", ups.to_json()}, {"peak_pct", pk.empty() ? json(nullptr) : json(pk.median())}};
            if (be == chosen) qdef = ups.median();
          }
          const Stat lt = lt_run.field("sac_update/libtorch/" + key, "task_updates_per_s");
          const bool headline = (std::string(f->sac_shape) == "maze" && T == 10) || (std::string(f->sac_shape) == "reacher" && T == 5);
          Stat py, py16;
          if (have_py && (mode.every_row || headline)) {
            std::fprintf(stderr, "qmp bench: PyTorch %s T=%d threads=%d ...\n", f->sac_shape, T, th);
            py = runner.pytorch(py_script, f->sac_shape, T, th, false);
            if (mode.every_row && cpu.avx512_bf16) py16 = runner.pytorch(py_script, f->sac_shape, T, th, true);
          }
          row.push_back(fmt_stat(lt));
          row.push_back(fmt_stat(py));
          if (mode.every_row && cpu.avx512_bf16) row.push_back(fmt_stat(py16));
          row.push_back(fmt_ratio(qdef, lt.median()));
          row.push_back(fmt_ratio(qdef, py.median()));
          jr["libtorch_best"] = lt.to_json();
          jr["pytorch_best"] = py.to_json();
          jr["pytorch_bf16_autocast"] = py16.to_json();
          jr["default_backend"] = chosen;
          t.rows.push_back(row);
          jsac.push_back(jr);
        }
    }
    print_table(t, o.markdown, produced_by);
    std::fflush(stdout);
  }
  J["sac"] = jsac;

  // ---- Q-switch share ------------------------------------------------------------------
  {
    std::string fam_re;
    for (const FamilyBench* f : families) fam_re += (fam_re.empty() ? "" : "|") + std::string(f->family);
    const GbRun g = runner.google_benchmark("qmp_bench_rl", "^qswitch_step/(" + fam_re + ")/T:[0-9]+/N:(" +
                                                                join(mode.qswitch_n, "|") + ")/threads:" + thr_re + "/min/real_time",
                                            {}, "qswitch");
    Table t{"Q-switch share of a QMP collection step (policy inference + Q-switch + env step)", {},
            {"family", "T", "N", "threads", "Q-switch share", "QMP overhead over Separated", "env steps/s"}, {}};
    t.notes.push_back("Q-switch: task i's critics score all T proposals on its instances; overhead: (policy + Q-switch - own-policy inference) / step.");
    json jq = json::array();
    for (const FamilyBench* f : families)
      for (int n : mode.qswitch_n)
        for (int th : threads) {
          const std::string name = "qswitch_step/" + std::string(f->family) + "/T:" + std::to_string(f->qswitch_tasks) +
                                   "/N:" + std::to_string(n) + "/threads:" + std::to_string(th) + "/min";
          const Stat share = g.field(name, "qswitch_share"), over = g.field(name, "qmp_overhead_share"),
                     rate = g.field(name, "env_steps_per_s");
          t.rows.push_back({f->family, std::to_string(f->qswitch_tasks), std::to_string(n), std::to_string(th),
                            fmt_pct(100 * share.median()), fmt_pct(100 * over.median()), fmt_stat(rate)});
          jq.push_back({{"family", f->family}, {"tasks", f->qswitch_tasks}, {"n_env", n}, {"threads", th},
                        {"qswitch_share", share.to_json()}, {"qmp_overhead_share", over.to_json()},
                        {"env_steps_per_s", rate.to_json()}});
        }
    J["qswitch"] = jq;
    print_table(t, o.markdown, produced_by);
    std::fflush(stdout);
  }

  // ---- the trainer end to end ----------------------------------------------------------
  {
    Table t{"Trainer end to end: QMP at each family's Table 1 preset (rl/presets/<family>.toml)", {},
            {"family", "threads", "backend", "env steps/s", "update share", "rounds"}, {}};
    t.notes.push_back("After the replay warm-up, one sample per update round (grouped to >= 2000 env steps): env steps over the "
                      "round's stage seconds, evaluation excluded (eval.episodes = 1, checkpoints off).");
    // --full adds FP32 at the most threads, against the default backend (PERFORMANCE.md's
    // fp32 / bf16 rows of the maze run).
    std::vector<std::string> precisions = {"auto"};
    if (mode.every_row && chosen != "fp32") precisions.push_back("fp32");
    json jt = json::array();
    for (const FamilyBench* f : families)
      for (int th : threads)
        for (const std::string& p : precisions) {
          if (p != "auto" && th != *std::max_element(threads.begin(), threads.end())) continue;
          const TrainerRow r = trainer_rate(f->family, th, mode.rounds, p, tmp);
          t.rows.push_back({f->family, std::to_string(th), r.backend, fmt_stat(r.rate),
                            fmt_pct(100 * r.update_share), std::to_string(r.rate.v.size())});
          jt.push_back({{"family", f->family}, {"threads", th}, {"backend", r.backend}, {"env_steps", r.env_steps},
                        {"env_steps_per_s", r.rate.to_json()}, {"update_share", r.update_share}});
        }
    J["trainer"] = jt;
    print_table(t, o.markdown, produced_by);
  }
  J["peer_settings"] = {{"libtorch", kPeerBestText}, {"pytorch", std::string(kPeerBestText) + ", /usr/bin/python3"},
                        {"mujoco", "Debian 2.2.2 (SSE2 build), one mjData per thread"}};
  if (!o.json_path.empty()) {
    rl::io::write_atomic(o.json_path, J.dump(2) + "\n");
    std::printf("\nwrote %s\n", o.json_path.c_str());
  }
}

}  // namespace

void add_bench_command(CLI::App& app) {
  auto o = std::make_shared<BenchOptions>();
  CLI::App* c = app.add_subcommand(
      "bench", "Throughput: env steps/s, SAC task-updates/s (% of peak), Q-switch share, trainer end to end, with peers");
  CLI::Option* quick = c->add_flag("--quick", o->quick, "about a minute on 2 cores: 3 short repetitions, 2 threads, headline peers");
  c->add_flag("--full", o->full, "the repetitions docs/PERFORMANCE.md quotes (5), 1 and 2 threads, every peer row")->excludes(quick);
  c->add_option("--families", o->families, std::string("comma-separated env families (default ") + kDefaultFamilies + ")");
  c->add_option("--threads", o->threads, "comma-separated thread counts (default 2 with --quick, else 1,2)");
  c->add_option("--json", o->json_path, "also write every sample as JSON to FILE")->check(non_empty());
  c->add_flag("--markdown", o->markdown, "print the tables as markdown (docs/PERFORMANCE.md)");
  c->add_flag("--no-peers", o->no_peers, "skip MuJoCo, libtorch and PyTorch");
  c->add_option("--bench-dir", o->bench_dir, "where qmp_bench_sim and qmp_bench_rl are (default: bench/ beside qmp)")
      ->check(non_empty());
  c->callback([o] {
    // Flag values are checked before anything runs, so a typo costs no measuring.
    parse_threads(o->threads.empty() ? "1" : o->threads);
    parse_families(o->families);
    run(*o);
  });
}

}  // namespace qmp::cli
