// `qmp profile`: trains briefly and says where the time went, on the threads it ran on.
//
//   trainer stages      the timing columns of progress.csv (sim, policy, qswitch, replay, update,
//                       eval), summed, against the run's wall time in summary.json
//   inside the update   kernels/profile.hpp's counters over every Sac::update: products against
//                       the optimiser against the rest (elementwise work), in thread-seconds
//   per thread          work in parallel regions, barrier wait, serial code, idle
//   --perf              the same training again under `perf record -g -e cpu-clock`, top symbols
//
// The instrumented run and the perf run are separate, so perf sees the run without the
// profiler's clock reads (which cost ~nothing, but perf should not see them at all).
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "kernels/cpu.hpp"
#include "kernels/profile.hpp"
#include "rl/config/train_config.hpp"
#include "rl/io/run_dir.hpp"
#include "rl/timer.hpp"
#include "rl/trainer/trainer.hpp"
#include "tools/qmp/commands.hpp"
#include "tools/qmp/run_timing.hpp"
#include "tools/qmp/spawn.hpp"
#include "tools/qmp/registry_help.hpp"

namespace qmp::cli {

namespace {

namespace prof = kernels::profile;
using nlohmann::json;

struct ProfileOptions {
  std::string env, method, preset, out, json_path;
  int64_t env_steps = 0;
  int threads = 2;
  std::vector<std::string> sets;
  bool perf = false;
  int perf_top = 25;
};

const char* const kStages[] = {"sim", "policy", "qswitch", "replay", "update", "eval"};

// Seconds per stage summed over progress.csv's rows (its timing columns).
std::map<std::string, double> stage_seconds(const std::string& csv_path) {
  std::vector<std::string> cols;
  for (const char* s : kStages) cols.push_back(std::string(s) + "_s");
  std::map<std::string, double> sum;
  for (const auto& row : read_progress_rows(csv_path, cols))
    for (const char* s : kStages) sum[s] += row.at(std::string(s) + "_s");
  return sum;
}

std::string pct(double part, double whole) {
  char b[32];
  std::snprintf(b, sizeof b, "%5.1f%%", whole > 0 ? 100.0 * part / whole : 0.0);
  return b;
}

// `perf record` of the same training as a child `qmp train`; returns the top symbols.
json perf_run(const ProfileOptions& o, const std::vector<std::string>& sets, const std::string& dir) {
  json j;
  rl::io::make_dirs(dir);
  if (::access("/usr/bin/perf", X_OK) != 0 && std::system("command -v perf >/dev/null 2>&1") != 0) {
    std::printf("\n--perf: perf is not installed here (Debian: apt-get install linux-perf); skipped\n");
    j["error"] = "perf not found";
    return j;
  }
  const std::string data = dir + "/perf.data", log = dir + "/perf.log";
  // The binary's real path: /proc/self/exe would name perf in the child.
  std::vector<std::string> args = {"perf", "record", "-g", "-e", "cpu-clock", "-o", data, "--",
                                   std::filesystem::read_symlink("/proc/self/exe").string(), "train", "--quiet", "--env", o.env, "--method", o.method,
                                   "--out", dir + "/perf-run"};
  if (!o.preset.empty()) args.insert(args.end(), {"--preset", o.preset});
  for (const std::string& s : sets) args.insert(args.end(), {"--set", s});
  std::printf("\nperf record -g -e cpu-clock of the same training (qmp train, %s) ...\n", log.c_str());
  if (run_program(args, {}, log, true) != 0) {
    std::printf("--perf: perf record failed; see %s\n", log.c_str());
    j["error"] = "perf record failed, see " + log;
    return j;
  }
  const std::string report = dir + "/perf-report.txt";
  run_program({"perf", "report", "-i", data, "--stdio", "--no-children", "--sort", "symbol", "--percent-limit", "0.3"},
              {}, report, false);
  std::istringstream in(rl::io::file_exists(report) ? rl::io::read_file(report) : "");
  std::string line;
  json top = json::array();
  std::printf("top symbols (self time, software clock):\n");
  while (std::getline(in, line) && int(top.size()) < o.perf_top) {
    // Lines such as "    12.34%  [.] qmp::kernels::(anonymous namespace)::kernel_32x12"
    const size_t p = line.find('%');
    if (line.empty() || line[0] == '#' || p == std::string::npos || line.find("[") == std::string::npos) continue;
    const double share = std::atof(line.c_str());
    if (share <= 0 || line.find_first_not_of(" 0123456789.") != p) continue;
    std::string sym = line.substr(line.find(']', p) + 1);
    sym.erase(0, sym.find_first_not_of(' '));
    // perf pads the symbol column with blanks and empty ("-") columns.
    const auto trim = [](std::string& x) { x.erase(x.find_last_not_of(' ') + 1); };
    trim(sym);
    while (sym.size() >= 2 && sym.compare(sym.size() - 2, 2, " -") == 0) {
      sym.resize(sym.size() - 2);
      trim(sym);
    }
    std::printf("  %6.2f%%  %s\n", share, sym.c_str());
    top.push_back({{"percent", share}, {"symbol", sym}});
  }
#ifndef QMP_FRAME_POINTERS_BUILD
  std::printf("(call graphs need frame pointers: build with `cmake --preset profile` for them)\n");
#endif
  j["data"] = data;
  j["top"] = top;
  return j;
}

void run(const ProfileOptions& o) {
  if (!o.json_path.empty()) rl::io::check_output_path(o.json_path);
  std::vector<std::string> sets = {"train.checkpoint_every=0", "train.threads=" + std::to_string(o.threads)};
  sets.insert(sets.end(), o.sets.begin(), o.sets.end());
  rl::TrainConfig cfg = rl::resolve_config(o.env, o.method, o.preset, sets);  // config errors first
  // The default budget: the replay warm-up and three update rounds (of at least 2000 env
  // steps: the point task's are 64), so that the update shows.
  const UpdateRhythm rhythm = update_rhythm(cfg, 2000);
  const int64_t steps = o.env_steps > 0                         ? o.env_steps
                        : sets_key(o.sets, "train.env_steps") ? cfg.train.env_steps
                                                              : rhythm.warm + 3 * rhythm.round;
  sets.push_back("train.env_steps=" + std::to_string(steps));
  if (!sets_key(o.sets, "eval.interval")) sets.insert(sets.begin(), "eval.interval=" + std::to_string(steps));
  cfg = rl::resolve_config(o.env, o.method, o.preset, sets);

  // The run directory: --out, or a temporary one removed at the end (kept with --perf).
  const bool temporary = o.out.empty();
  std::optional<TempDir> tmp;
  if (temporary) tmp.emplace("qmp-profile");
  const std::string dir = temporary ? tmp->path() : o.out;
  const std::string run_dir = dir + (temporary ? "/run" : "");
  rl::TrainHooks hooks;
  std::printf("qmp profile: %s %s, %lld env steps, %d thread%s, on %s\n", o.env.c_str(), o.method.c_str(),
              (long long)steps, o.threads, o.threads == 1 ? "" : "s", kernels::cpu_info().model.c_str());
  std::fflush(stdout);
  prof::start();
  rl::Stopwatch clock;
  const rl::TrainResult res = rl::train(cfg, run_dir, false, hooks);
  const double measured = clock.lap();
  prof::stop();
  const prof::Report rep = prof::report();

  const json summary = json::parse(rl::io::read_file(run_dir + "/summary.json"));
  const double wall = summary.at("wall_s").get<double>();
  const std::string backend = rl::choose_run_backend(cfg.sac, "", false, "").name;
  std::map<std::string, double> st = stage_seconds(run_dir + "/progress.csv");
  double staged = 0;
  for (const char* s : kStages) staged += st[s];
  const double agree = wall > 0 ? staged / wall : 0;

  json j;
  j["env"] = o.env;
  j["method"] = o.method;
  j["env_steps"] = res.env_steps;
  j["threads"] = o.threads;
  j["cpu"] = kernels::cpu_info().model;
  j["wall_s"] = wall;
  j["measured_wall_s"] = measured;
  j["env_steps_per_s"] = wall > 0 ? double(res.env_steps) / wall : 0.0;
  json js;
  for (const char* s : kStages) js[std::string(s) + "_s"] = st[s];
  js["untimed_s"] = wall - staged;
  j["stages"] = js;
  j["stages_total_s"] = staged;
  j["stages_over_wall"] = agree;

  std::printf("wall %.2f s (summary.json), %.0f env steps/s\n\n", wall, j["env_steps_per_s"].get<double>());
  std::printf("Trainer stages (progress.csv)     seconds   share of wall\n");
  for (const char* s : kStages) std::printf("  %-30s %8.3f   %s\n", s, st[s], pct(st[s], wall).c_str());
  std::printf("  %-30s %8.3f   %s\n", "untimed (setup, CSV, segments)", wall - staged, pct(wall - staged, wall).c_str());
  std::printf("  sum of the stages %.3f s = %.1f%% of the wall time%s\n\n", staged, 100 * agree,
              std::abs(agree - 1) <= 0.05 ? " (within 5%)" : " (NOT within 5%: the untimed part is large)");

  // Inside the update, thread-seconds: every thread's time while Sac::update ran.
  const prof::SpanStats& up = rep.spans[int(prof::SpanKind::kUpdate)];
  double sampling = 0, split_products = 0, update_wait = 0;
  for (const prof::RegionStats& r : rep.regions) {
    double w = 0, b = 0;
    for (size_t t = 0; t < r.work.size(); ++t) w += r.work[t], b += r.barrier[t];
    if (r.label == "sac.sample") sampling += w;
    if (r.label == "sac.sample" || r.label == "sac.update" || r.label == "gemm.split") update_wait += b;
    if (r.label == "gemm.split")  // thread 0's share is inside its own product timer
      for (size_t t = 1; t < r.work.size(); ++t) split_products += r.work[t];
  }
  const double capacity = up.wall * rep.threads;
  const double products = up.counter[int(prof::Counter::kProduct)] + split_products;
  const double optimiser = up.counter[int(prof::Counter::kOptimiser)];
  const double elementwise = std::max(0.0, up.busy - products - optimiser - sampling);
  const double not_busy = std::max(0.0, capacity - up.busy);
  json ju = {{"calls", up.count},          {"wall_s", up.wall},          {"thread_s", capacity},
             {"products_s", products},     {"optimiser_s", optimiser},   {"sampling_s", sampling},
             {"elementwise_s", elementwise}, {"barrier_s", update_wait}, {"not_busy_s", not_busy}};
  j["update"] = ju;
  std::printf("Inside the update: %ld calls of Sac::update, %.3f s wall x %d threads = %.3f thread-seconds\n", up.count,
              up.wall, rep.threads, capacity);
  std::printf("  %-58s %8.3f   %s\n", "products (GEMMs, with their fused bias + activation)", products,
              pct(products, capacity).c_str());
  std::printf("  %-58s %8.3f   %s\n", "optimiser (Adam, Polyak)", optimiser, pct(optimiser, capacity).c_str());
  std::printf("  %-58s %8.3f   %s\n", "replay sampling and noise", sampling, pct(sampling, capacity).c_str());
  std::printf("  %-58s %8.3f   %s\n", "elementwise and the rest (losses, tanh-Gaussian, copies)", elementwise,
              pct(elementwise, capacity).c_str());
  std::printf("  %-58s %8.3f   %s\n", "waiting (barriers, threads without a unit)", not_busy,
              pct(not_busy, capacity).c_str());
  std::printf("\n");

  std::printf("Per thread over the run (%.3f s)    work   barrier    serial      idle\n", rep.window);
  json jt = json::array();
  for (int t = 0; t < rep.threads; ++t) {
    const prof::ThreadStats& s = rep.per_thread[t];
    std::printf("  thread %-2d                     %8.3f  %8.3f  %8.3f  %8.3f   (%s %s %s %s)\n", t, s.work, s.barrier,
                s.serial, s.idle, pct(s.work, rep.window).c_str(), pct(s.barrier, rep.window).c_str(),
                pct(s.serial, rep.window).c_str(), pct(s.idle, rep.window).c_str());
    jt.push_back({{"thread", t}, {"work_s", s.work}, {"barrier_s", s.barrier}, {"serial_s", s.serial},
                  {"idle_s", s.idle}, {"products_s", s.counter[int(prof::Counter::kProduct)]},
                  {"optimiser_s", s.counter[int(prof::Counter::kOptimiser)]}});
  }
  j["per_thread"] = jt;
  j["window_s"] = rep.window;
  std::printf("  (work: inside parallel regions; barrier: waiting for the other threads at a region's end;\n"
              "   serial: thread 0 outside regions; idle: the other threads outside regions)\n\n");
  std::printf("Parallel regions                 calls    wall s");
  for (int t = 0; t < rep.threads; ++t) std::printf("   t%d work  t%d wait", t, t);
  std::printf("\n");
  json jr = json::array();
  for (const prof::RegionStats& r : rep.regions) {
    std::printf("  %-28s %7ld  %8.3f", r.label.c_str(), r.count, r.wall);
    for (int t = 0; t < rep.threads; ++t) std::printf("  %8.3f  %8.3f", r.work[t], r.barrier[t]);
    std::printf("\n");
    jr.push_back({{"label", r.label}, {"calls", r.count}, {"wall_s", r.wall}, {"work_s", r.work}, {"barrier_s", r.barrier}});
  }
  j["regions"] = jr;
  j["backend"] = backend;

  if (o.perf) j["perf"] = perf_run(o, sets, dir + "/perf");
  if (!o.json_path.empty()) {
    rl::io::write_atomic(o.json_path, j.dump(2) + "\n");
    std::printf("\nwrote %s\n", o.json_path.c_str());
  }
  if (temporary && o.perf) {
    tmp->keep();
    std::printf("perf data kept in %s\n", dir.c_str());
  }
}

}  // namespace

void add_profile_command(CLI::App& app) {
  auto o = std::make_shared<ProfileOptions>();
  CLI::App* c = app.add_subcommand(
      "profile", "Train briefly and print where the time goes: trainer stages, inside the update, per thread");
  c->add_option("--env", o->env, "env family: " + env_names())->required();
  c->add_option("--method", o->method, "method: " + method_names())->required();
  c->add_option("--env-steps", o->env_steps,
                "env steps over all tasks (default: the replay warm-up of the preset and 3 update rounds)")
      ->check(CLI::Range(int64_t(1), int64_t(1) << 40));
  c->add_option("--threads", o->threads, "threads (default 2)")->check(CLI::Range(1, 1024));
  c->add_option("--set", o->sets, "override a config field, KEY=VALUE (as qmp train); repeatable");
  c->add_option("--preset", o->preset, "preset name or TOML path (as qmp train)");
  c->add_option("--out", o->out, "keep the run in this directory (default: a temporary one, removed)")->check(non_empty());
  c->add_option("--json", o->json_path, "also write the profile as JSON to FILE")->check(non_empty());
  c->add_flag("--perf", o->perf, "also run the training under `perf record -g -e cpu-clock` and print the top symbols");
  c->add_option("--perf-top", o->perf_top, "symbols to print with --perf (default 25)")->check(CLI::Range(1, 1000));
  c->callback([o] { run(*o); });
}

}  // namespace qmp::cli
