// `qmp train`: one method on one env family, one seed (or a range of seeds run side by side as
// child processes, one directory per seed). The loop, config and outputs are rl::train's; this
// file is the command line around it.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "rl/config/train_config.hpp"
#include "rl/io/run_dir.hpp"
#include "rl/trainer/trainer.hpp"
#include "tools/qmp/commands.hpp"
#include "tools/qmp/registry_help.hpp"
#include "tools/qmp/spawn.hpp"

namespace qmp::cli {

namespace {

struct TrainOptions {
  std::string env, method, preset, out, seeds;
  uint64_t seed = 0;
  bool seed_given = false;
  int64_t env_steps = 0;
  int threads = 0;
  std::vector<std::string> sets;
  bool resume = false, quiet = false, plain = false, allow_backend_change = false;
};

std::pair<uint64_t, uint64_t> parse_range(const std::string& s) {
  const size_t dash = s.find('-');
  const std::string a = s.substr(0, dash), b = dash == std::string::npos ? a : s.substr(dash + 1);
  if (!is_seed_text(a) || !is_seed_text(b) || std::stoull(b) < std::stoull(a))
    throw std::invalid_argument("--seeds '" + s + "': expected A-B, two seeds with A <= B, e.g. 0-4 (or one seed)");
  constexpr uint64_t kMaxSeeds = 100000;  // one child process and directory each
  if (std::stoull(b) - std::stoull(a) >= kMaxSeeds)
    throw std::invalid_argument("--seeds '" + s + "': at most " + std::to_string(kMaxSeeds) + " seeds at once");
  return {std::stoull(a), std::stoull(b)};
}

// What --resume takes: the run's config.toml is the config, so flags that would change it are
// refused rather than silently ignored.
void check_resume_flags(const TrainOptions& o) {
  std::vector<std::string> refused;
  if (!o.env.empty()) refused.push_back("--env");
  if (!o.method.empty()) refused.push_back("--method");
  if (o.seed_given) refused.push_back("--seed");
  if (!o.preset.empty()) refused.push_back("--preset");
  if (!o.sets.empty()) refused.push_back("--set");
  if (refused.empty()) return;
  std::string names;
  for (const std::string& r : refused) names += (names.empty() ? "" : ", ") + r;
  throw std::invalid_argument("--resume continues the run with its own config.toml, so " + names +
                              " cannot change it (with --resume: --env-steps to extend, --threads, "
                              "--allow-backend-change, --quiet, --plain)");
}

bool sets_key(const std::vector<std::string>& sets, const std::string& key) {
  for (const std::string& s : sets)
    if (s.rfind(key + "=", 0) == 0) return true;
  return false;
}

// Runs one child `qmp train ...` per seed, at most `jobs` at a time; each child's output goes
// to its directory's train.log. Returns the number of failed children.
int run_seeds(const TrainOptions& o, const std::vector<std::string>& base_args) {
  const auto [a, b] = parse_range(o.seeds);
  const int jobs = o.threads > 0 ? o.threads : std::max(1u, std::thread::hardware_concurrency());
  rl::io::make_dirs(o.out);
  std::map<pid_t, uint64_t> running;
  int failed = 0;
  auto wait_one = [&] {
    int status = 0;
    const pid_t pid = ::wait(&status);
    if (pid <= 0) return;
    const uint64_t s = running[pid];
    running.erase(pid);
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    if (!ok) ++failed;
    std::printf("qmp train: seed %llu %s (%s/seed%llu/train.log)\n", (unsigned long long)s, ok ? "done" : "FAILED",
                o.out.c_str(), (unsigned long long)s);
    std::fflush(stdout);
  };
  for (uint64_t s = a;; ++s) {  // to b inclusive, without wrapping when b is 2^64 - 1
    while (static_cast<int>(running.size()) >= jobs) wait_one();
    const std::string dir = o.out + "/seed" + std::to_string(s);
    rl::io::make_dirs(dir);
    std::vector<std::string> args = base_args;
    for (const std::string& x : {std::string("--seed"), std::to_string(s), std::string("--out"), dir,
                                 std::string("--threads"), std::string("1"), std::string("--plain")})
      args.push_back(x);
    const pid_t pid = spawn_self(args, dir + "/train.log", o.resume);
    running[pid] = s;
    std::printf("qmp train: seed %llu started (pid %d) -> %s\n", (unsigned long long)s, int(pid), dir.c_str());
    if (s == b) break;
  }
  while (!running.empty()) wait_one();
  return failed;
}

void run(const TrainOptions& o, const std::vector<std::string>& base_args) {
  if (o.resume) check_resume_flags(o);
  if (o.seed_given && sets_key(o.sets, "train.seed"))
    throw std::invalid_argument("--seed and --set train.seed: give one of them");
  if (!o.seeds.empty()) {
    if (o.seed_given) throw std::invalid_argument("--seed and --seeds: give one of them");
    if (!o.resume) rl::resolve_config(o.env, o.method, o.preset, o.sets);  // config errors before any child starts
    const int failed = run_seeds(o, base_args);
    if (failed) throw std::runtime_error(std::to_string(failed) + " seed run(s) failed; see their train.log");
    return;
  }
  rl::TrainHooks hooks;
  hooks.quiet = o.quiet;
  hooks.force_plain = o.plain;
  hooks.allow_backend_change = o.allow_backend_change;
  rl::TrainConfig cfg;
  if (o.resume) {
    cfg.train.threads = o.threads;
    hooks.resume_env_steps = o.env_steps;
  } else {
    if (o.env.empty()) throw std::invalid_argument("--env is required (one of: " + env_names() + ")");
    if (o.method.empty()) throw std::invalid_argument("--method is required (one of: " + method_names() + ")");
    std::vector<std::string> sets = o.sets;
    if (o.seed_given) sets.push_back("train.seed=" + std::to_string(o.seed));
    if (o.env_steps > 0) sets.push_back("train.env_steps=" + std::to_string(o.env_steps));
    if (o.threads > 0) sets.push_back("train.threads=" + std::to_string(o.threads));
    cfg = rl::resolve_config(o.env, o.method, o.preset, sets);
  }
  rl::train(cfg, o.out, o.resume, hooks);
}

}  // namespace

void add_train_command(CLI::App& app) {
  auto o = std::make_shared<TrainOptions>();
  CLI::App* c = app.add_subcommand("train", "train one method on one env (one seed, or --seeds A-B side by side)");
  c->add_option("--env", o->env, "env family: " + env_names());
  c->add_option("--method", o->method, "method: " + method_names());
  c->footer(envs_and_methods_footer());
  c->add_option("--seed", o->seed, "seed (default 0, or the preset's train.seed)")->check(seed_number())->each([o](const std::string&) { o->seed_given = true; });
  c->add_option("--seeds", o->seeds, "seed range A-B: one child run per seed, on the available cores");
  c->add_option("--env-steps", o->env_steps, "total env steps over all tasks (default: the preset's)")
      ->check(CLI::PositiveNumber);
  c->add_option("--threads", o->threads, "threads (with --seeds: runs at a time)")->check(CLI::NonNegativeNumber);
  c->add_option("--set", o->sets, "override a config field, KEY=VALUE (e.g. sac.batch_size=64); repeatable");
  c->add_option("--preset", o->preset, "preset name (e.g. authors -> presets/<env>-authors.toml in share/qmp) or a TOML path");
  c->add_option("--out", o->out, "run directory")->required()->check(non_empty());
  c->add_flag("--resume", o->resume, "continue the run in --out from its last checkpoint");
  c->add_flag("--allow-backend-change", o->allow_backend_change,
              "with --resume: continue on this machine's GEMM backend even if the run was trained on another");
  c->add_flag("--quiet", o->quiet, "no progress output");
  c->add_flag("--plain", o->plain, "plain log lines even on a terminal");
  c->callback([o, c] {
    // The children of --seeds get this command line minus --seeds/--seed/--out/--threads.
    std::vector<std::string> base = {"qmp", "train"};
    if (!o->env.empty()) base.insert(base.end(), {"--env", o->env});
    if (!o->method.empty()) base.insert(base.end(), {"--method", o->method});
    if (!o->preset.empty()) base.insert(base.end(), {"--preset", o->preset});
    if (o->env_steps > 0) base.insert(base.end(), {"--env-steps", std::to_string(o->env_steps)});
    for (const auto& s : o->sets) base.insert(base.end(), {"--set", s});
    if (o->resume) base.push_back("--resume");
    if (o->allow_backend_change) base.push_back("--allow-backend-change");
    if (o->quiet) base.push_back("--quiet");
    (void)c;
    run(*o, base);
  });
}

}  // namespace qmp::cli
