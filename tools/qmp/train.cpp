// `qmp train`: one method on one env family, one seed (or a range of seeds run side by side as
// child processes, one directory per seed). The loop, config and outputs are rl::train's; this
// file is the command line around it.
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "rl/config/train_config.hpp"
#include "rl/io/run_dir.hpp"
#include "rl/trainer/trainer.hpp"
#include "rl/sweep/sweep.hpp"
#include "tools/qmp/commands.hpp"
#include "tools/qmp/interrupt.hpp"
#include "tools/qmp/progress.hpp"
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
  int batch_seeds = 0;
  std::vector<std::string> sets;
  bool resume = false, quiet = false, plain = false, allow_backend_change = false;
};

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

// The seeds of --seeds in groups: one group per process, `batch` seeds each (1 without
// --batch-seeds).
std::vector<std::vector<uint64_t>> seed_groups(const std::vector<uint64_t>& seeds, int batch) {
  std::vector<std::vector<uint64_t>> groups;
  for (size_t k = 0; k < seeds.size(); k += size_t(batch))
    groups.emplace_back(seeds.begin() + long(k), seeds.begin() + long(std::min(seeds.size(), k + size_t(batch))));
  return groups;
}

std::string seed_text(const std::vector<uint64_t>& group) {
  std::string t;
  for (uint64_t s : group) t += (t.empty() ? "" : ",") + std::to_string(s);
  return t;
}

// The command that continues a --seeds run (batched as it was, which its results do not depend on).
std::string seeds_resume_command(const TrainOptions& o) {
  return fmt::format("qmp train --resume --seeds {}{} --out {}", o.seeds,
                     o.batch_seeds > 0 ? " --batch-seeds " + std::to_string(o.batch_seeds) : "", o.out);
}

// Runs one child `qmp train ...` per group of seeds, at most `jobs` at a time; each child's
// output goes to its first directory's train.log. Returns the number of failed children.
int run_groups(const TrainOptions& o, const std::vector<std::string>& base_args,
               const std::vector<std::vector<uint64_t>>& groups) {
  const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
  // One seed per process: `--threads` of them at a time, one thread each. A batch: one
  // process at a time per `--threads` threads (default: every core).
  const int jobs = o.batch_seeds > 0 ? std::max(1, cores / std::max(1, o.threads > 0 ? o.threads : cores))
                                     : (o.threads > 0 ? o.threads : cores);
  const std::string child_threads = o.batch_seeds > 0 ? std::to_string(o.threads > 0 ? o.threads : cores) : "1";
  rl::io::make_dirs(o.out);
  std::map<pid_t, size_t> running;
  int failed = 0, stopped = 0;
  auto log_of = [&](size_t g) { return o.out + "/seed" + std::to_string(groups[g].front()) + "/train.log"; };
  auto wait_one = [&] {
    int status = 0;
    const pid_t pid = ::wait(&status);
    if (pid <= 0) return;
    stop_forwarding_to(pid);
    const size_t g = running[pid];
    running.erase(pid);
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    // On a request to stop, a child that did not finish stopped on it (at its checkpoint).
    const bool was_stopped = !ok && (interrupt_count() > 0 || (WIFEXITED(status) && is_interrupted_exit_code(WEXITSTATUS(status))));
    (was_stopped ? stopped : failed) += !ok;
    std::printf("qmp train: seed%s %s %s (%s)\n", groups[g].size() > 1 ? "s" : "", seed_text(groups[g]).c_str(),
                ok ? "done" : was_stopped ? "stopped" : "FAILED", log_of(g).c_str());
    std::fflush(stdout);
  };
  for (size_t g = 0; g < groups.size(); ++g) {
    while (static_cast<int>(running.size()) >= jobs) wait_one();
    if (interrupt_count() > 0) break;  // no new runs after a request to stop
    for (uint64_t s : groups[g]) rl::io::make_dirs(o.out + "/seed" + std::to_string(s));
    std::vector<std::string> args = base_args;
    if (groups[g].size() == 1) {
      const std::string dir = o.out + "/seed" + std::to_string(groups[g].front());
      if (!o.resume) args.insert(args.end(), {"--seed", std::to_string(groups[g].front())});  // resume: its own
      args.insert(args.end(), {"--out", dir});
    } else {
      args.insert(args.end(), {"--seeds", seed_text(groups[g]), "--batch-seeds", std::to_string(groups[g].size()),
                               "--out", o.out});
    }
    args.insert(args.end(), {"--threads", child_threads, "--plain"});
    const pid_t pid = spawn_self(args, log_of(g), o.resume);
    forward_interrupts_to(pid);
    running[pid] = g;
    std::printf("qmp train: seed%s %s started (pid %d) -> %s/seed%s\n", groups[g].size() > 1 ? "s" : "",
                seed_text(groups[g]).c_str(), int(pid), o.out.c_str(),
                groups[g].size() > 1 ? "<s>" : std::to_string(groups[g].front()).c_str());
  }
  while (!running.empty()) wait_one();
  if (interrupt_count() > 0 || stopped > 0)
    throw Interrupted(fmt::format("train: stopped by {}: {} seed run(s) stopped{}; `{}` continues them",
                                  interrupt_count() > 0 ? interrupt_name() : "a signal", stopped,
                                  failed ? fmt::format(", {} failed (see their train.log)", failed) : "",
                                  seeds_resume_command(o)));
  return failed;
}

rl::TrainHooks hooks_of(const TrainOptions& o) {
  rl::TrainHooks hooks;
  if (!o.quiet) hooks.progress = terminal_progress(o.plain);
  hooks.allow_backend_change = o.allow_backend_change;
  if (o.resume) hooks.resume_env_steps = o.env_steps;
  hooks.stop_request = stop_requested;
  return hooks;
}

// After runs that returned: a run stopped on a request (SIGINT/SIGTERM) ends the command with
// Interrupted, naming where each stopped run stands and the command that continues it.
void throw_if_stopped(const std::vector<rl::TrainResult>& results, const std::vector<std::string>& dirs,
                      const std::string& resume_command) {
  std::string where;
  for (size_t k = 0; k < results.size(); ++k)
    if (results[k].stopped)
      where += fmt::format("{}{} {}", where.empty() ? "" : "; ", dirs[k],
                           rl::where_stopped(results[k], "`" + resume_command + "`"));
  if (where.empty()) return;
  throw Interrupted(
      fmt::format("train: stopped by {}: {}", interrupt_name().empty() ? "a request" : interrupt_name(), where));
}

// The config of a new run with these options and seed (with --resume, only its threads).
rl::TrainConfig config_of(const TrainOptions& o, std::optional<uint64_t> seed) {
  rl::TrainConfig cfg;
  if (o.resume) {
    cfg.train.threads = o.threads;
    return cfg;
  }
  if (o.env.empty()) throw std::invalid_argument("--env is required (one of: " + env_names() + ")");
  if (o.method.empty()) throw std::invalid_argument("--method is required (one of: " + method_names() + ")");
  std::vector<std::string> sets = o.sets;
  if (seed) sets.push_back("train.seed=" + std::to_string(*seed));
  if (o.env_steps > 0) sets.push_back("train.env_steps=" + std::to_string(o.env_steps));
  if (o.threads > 0) sets.push_back("train.threads=" + std::to_string(o.threads));
  return rl::resolve_config(o.env, o.method, o.preset, sets);
}

void run(const TrainOptions& o, const std::vector<std::string>& base_args) {
  if (o.resume) check_resume_flags(o);
  if (o.seed_given && sets_key(o.sets, "train.seed"))
    throw std::invalid_argument("--seed and --set train.seed: give one of them");
  if (o.batch_seeds > 0 && o.seeds.empty()) throw std::invalid_argument("--batch-seeds needs --seeds (the seeds to batch)");
  if (!o.seeds.empty()) {
    if (o.seed_given) throw std::invalid_argument("--seed and --seeds: give one of them");
    if (sets_key(o.sets, "train.seed")) throw std::invalid_argument("--seeds and --set train.seed: give one of them");
    std::vector<uint64_t> seeds;
    try {
      seeds = rl::sweep::parse_seed_list(o.seeds);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("--seeds '" + o.seeds + "': " + e.what());
    }
    if (!o.resume) config_of(o, seeds.front());  // config errors before any run starts
    const auto groups = seed_groups(seeds, std::max(1, o.batch_seeds));
    if (o.batch_seeds > 0 && groups.size() == 1) {  // one batch: here, in this process
      std::vector<rl::RunRequest> runs;
      for (uint64_t s : seeds)
        runs.push_back({config_of(o, s), o.out + "/seed" + std::to_string(s), o.resume});
      std::vector<std::string> dirs;
      for (const rl::RunRequest& r : runs) dirs.push_back(r.dir);
      throw_if_stopped(rl::train_batch(runs, hooks_of(o)), dirs, seeds_resume_command(o));
      return;
    }
    const int failed = run_groups(o, base_args, groups);
    if (failed) throw std::runtime_error(std::to_string(failed) + " seed run(s) failed; see their train.log");
    return;
  }
  throw_if_stopped({rl::train(config_of(o, o.seed_given ? std::optional<uint64_t>(o.seed) : std::nullopt), o.out,
                              o.resume, hooks_of(o))},
                   {o.out}, "qmp train --resume --out " + o.out);
}

}  // namespace

void add_train_command(CLI::App& app) {
  auto o = std::make_shared<TrainOptions>();
  CLI::App* c = app.add_subcommand("train", "train one method on one env (one seed, or --seeds A-B side by side)");
  c->add_option("--env", o->env, "env family: " + env_names());
  c->add_option("--method", o->method, "method: " + method_names());
  c->footer(envs_and_methods_footer());
  c->add_option("--seed", o->seed, "seed (default 0, or the preset's train.seed)")->check(seed_number())->each([o](const std::string&) { o->seed_given = true; });
  c->add_option("--seeds", o->seeds,
                "seeds A-B, or a list such as 0-4,7: one run per seed, in --out/seed<s>, side by side on the cores");
  c->add_option("--batch-seeds", o->batch_seeds,
                "with --seeds: train S seeds in one process, their updates as one parallel batch (each seed's run "
                "is the same as alone; docs/PERFORMANCE.md says when it pays)")
      ->check(CLI::Range(1, 1000));
  c->add_option("--env-steps", o->env_steps, "total env steps over all tasks (default: the preset's)")
      ->check(CLI::PositiveNumber);
  c->add_option("--threads", o->threads, "threads (with --seeds: runs at a time; with --batch-seeds: threads per batch)")->check(CLI::NonNegativeNumber);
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
    install_interrupt_handlers();
    run(*o, base);
  });
}

}  // namespace qmp::cli
