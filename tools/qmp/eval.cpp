// `qmp eval`: runs a scripted policy (the family's expert, or the random floor) for K episodes
// per task and reports success rate, return and length per task and in total. Works for every
// registered env family (sim::find_env_family). `qmp eval --run DIR` evaluates a trained run's
// deterministic policies from its checkpoint instead (rl::evaluate_run), read-only, with --set
// env.<option>s over the run's own (another success rule, another arm).
//
// The episodes go through rl::evaluate, the trainer's evaluator: K x n_task instances (tasks
// round-robin, so K per task), each running exactly one episode; an episode succeeds if any
// of its steps reports success; a numerical blow-up counts as a failure and is reported. Envs of
// several stages (the Reacher) also get the authors' rule (subgoal) and the stages completed.
// `--record FILE` keeps the rollouts themselves, step by step, to see what a policy does.
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "rl/eval.hpp"
#include "rl/io/run_dir.hpp"
#include "rl/trainer/trainer.hpp"
#include "sim/registry.hpp"
#include "tools/qmp/commands.hpp"
#include "tools/qmp/registry_help.hpp"

namespace qmp::cli {

namespace {

struct EvalOptions {
  std::string env;
  std::string run;  // a run directory: its trained policies instead of a scripted one
  std::string policy = "expert";
  std::vector<std::string> sets;
  int episodes = 10;
  uint64_t seed = 1;
  std::string json;
  std::string record;  // a CSV of every step of every counted episode
  int threads = 0;
};

// `--record FILE`: one row per step of every counted episode (the observation the policy acted
// on, its action, what the step gave), streamed to FILE's temporary and renamed into place once
// the evaluation is whole.
class RolloutRecorder {
 public:
  explicit RolloutRecorder(const std::string& path) : file_(path) {}
  void observe(const rl::EvalStep& s) {
    if (!header_written_) write_header(s.obs.size(), s.action.size());
    row_.clear();  // one buffer, reused: a row per step and instance
    auto out = std::back_inserter(row_);
    fmt::format_to(out, "{},{},{}", s.task, s.episode, s.step);
    for (const float v : s.obs) fmt::format_to(out, ",{:.9g}", v);
    for (const float v : s.action) fmt::format_to(out, ",{:.9g}", v);
    fmt::format_to(out, ",{:.9g},{:d},{:d},{:d},{:d}\n", s.reward, int(s.success), int(s.terminated), int(s.truncated),
                   int(s.blowup));
    file_.out() << row_;
  }
  void commit() { file_.commit(); }

 private:
  void write_header(size_t obs_dim, size_t act_dim) {
    file_.out() << "task,episode,step";
    for (size_t j = 0; j < obs_dim; ++j) file_.out() << ",obs_" << j;
    for (size_t j = 0; j < act_dim; ++j) file_.out() << ",action_" << j;
    file_.out() << ",reward,success,terminated,truncated,blowup\n";
    header_written_ = true;
  }
  rl::io::AtomicFile file_;
  bool header_written_ = false;
  std::string row_;
};

sim::EnvOptions parse_sets(const std::vector<std::string>& sets) {
  sim::EnvOptions out;
  for (const std::string& s : sets) {
    const size_t eq = s.find('=');
    if (eq == std::string::npos || eq == 0)
      throw std::invalid_argument("--set '" + s + "': expected KEY=VALUE, e.g. env.maze=PATH");
    const std::string key = s.substr(0, eq);
    if (key.rfind("env.", 0) != 0 || key.size() == 4)
      throw std::invalid_argument("--set '" + s + "': unknown key '" + key + "' (eval takes env.<option> keys only)");
    out[key.substr(4)] = s.substr(eq + 1);
  }
  return out;
}

// With several stages (the Reacher) also the authors' rule and the stages completed.
nlohmann::json stats_json(const rl::TaskEval& e, int n_stages) {
  nlohmann::json j = {{"episodes", e.episodes},     {"successes", e.successes},     {"success_rate", e.success_rate},
                      {"return_mean", e.mean_return}, {"return_std", e.return_std}, {"length_mean", e.mean_length},
                      {"blowups", e.blowups}};
  if (n_stages > 1)
    j.update({{"subgoal_successes", e.subgoal_successes}, {"subgoal_rate", e.subgoal_rate}, {"stages_mean", e.mean_stages}});
  return j;
}

// All tasks' episodes pooled into one row.
rl::TaskEval pooled(const std::vector<rl::TaskEval>& tasks) {
  rl::TaskEval p;
  double ret = 0, ret_sq = 0, len = 0;
  for (const rl::TaskEval& e : tasks) {
    p.episodes += e.episodes;
    p.successes += e.successes;
    p.subgoal_successes += e.subgoal_successes;
    p.mean_stages += e.mean_stages * e.episodes;
    p.blowups += e.blowups;
    ret += e.mean_return * e.episodes;
    ret_sq += (e.return_std * e.return_std + e.mean_return * e.mean_return) * e.episodes;
    len += e.mean_length * e.episodes;
  }
  const double n = std::max(p.episodes, 1);
  p.success_rate = p.successes / n;
  p.subgoal_rate = p.subgoal_successes / n;
  p.mean_stages /= n;
  p.mean_return = ret / n;
  p.return_std = std::sqrt(std::max(0.0, ret_sq / n - p.mean_return * p.mean_return));
  p.mean_length = len / n;
  return p;
}

void run_eval(const EvalOptions& o) {
  if (!o.json.empty()) {
    try {
      rl::io::check_output_path(o.json);  // before the episodes, not after
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("--json ") + e.what());
    }
  }
  std::unique_ptr<RolloutRecorder> recorder;
  if (!o.record.empty()) {
    try {
      recorder = std::make_unique<RolloutRecorder>(o.record);
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("--record ") + e.what());
    }
  }
  const sim::EnvOptions sets = parse_sets(o.sets);
  if (o.run.empty() && o.env.empty()) throw std::invalid_argument("--env or --run is required");
  rl::EvalResult res;
  sim::EnvOptions env_options = sets;
  std::string env_name = o.env, policy_name = o.policy;
  const auto t0 = std::chrono::steady_clock::now();
  rl::EvalStepObserver observe;
  if (recorder) observe = [&](const rl::EvalStep& s) { recorder->observe(s); };
  if (!o.run.empty()) {
    const rl::TrainedRunEval r = rl::evaluate_run(o.run, sets, o.episodes, o.seed, o.threads, observe);
    res = r.result;
    env_options = r.config.env.options;
    env_name = r.config.env.name;
    policy_name = fmt::format("trained ({} {} seed {}, checkpoint at {} env steps, backend {})", r.config.train.method,
                              o.run, r.config.train.seed, r.env_steps, r.backend);
  } else {
    const sim::EnvFamily& family = sim::find_env_family(o.env);
    int n_env = 0;
    try {
      n_env = rl::eval_instances(o.episodes, family.make(1, o.seed, env_options)->n_task());
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("--episodes: ") + e.what());
    }
    std::unique_ptr<sim::BatchEnv> env = family.make(n_env, o.seed, env_options);
    env->set_threads(o.threads);
    std::unique_ptr<sim::BatchPolicy> policy =
        o.policy == "expert" ? family.make_expert(*env)
                             : sim::make_random_policy(o.seed ^ 0xE7A1u);  // its own key, apart from the env's
    res = rl::evaluate(*env, *policy, observe);
  }
  if (recorder) {
    try {
      recorder->commit();
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(std::string("--record ") + e.what());
    }
  }
  const int n_task = static_cast<int>(res.tasks.size());
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const rl::TaskEval total = pooled(res.tasks);

  std::string options_text;
  for (const auto& [k, v] : env_options) options_text += fmt::format(" env.{}={}", k, v);
  std::printf("qmp eval: env %s%s, policy %s, %d episodes per task, seed %llu\n", env_name.c_str(), options_text.c_str(),
              policy_name.c_str(), o.episodes, static_cast<unsigned long long>(o.seed));
  const bool staged = res.n_stages > 1;
  std::printf("%-6s %9s %8s%s %12s %12s\n", "task", "episodes", "success", staged ? "  subgoal   stages" : "", "return",
              "length");
  auto row = [staged](const std::string& name, const rl::TaskEval& e) {
    const std::string stage_cells = staged ? fmt::format(" {:8.3f} {:8.3f}", e.subgoal_rate, e.mean_stages) : "";
    std::printf("%-6s %9d %8.3f%s %12.2f %12.1f\n", name.c_str(), e.episodes, e.success_rate, stage_cells.c_str(),
                e.mean_return, e.mean_length);
  };
  for (int k = 0; k < n_task; ++k) row(std::to_string(k), res.tasks[k]);
  row("total", total);
  if (staged)
    std::printf("subgoal: episodes in which some step reached its stage's goal (the authors' success rule); stages: "
                "completed per episode, of %d\n", res.n_stages);
  if (total.blowups > 0) std::printf("blow-ups (counted as failures): %d\n", total.blowups);

  if (!o.json.empty()) {
    nlohmann::json j;
    j["env"] = env_name;
    j["policy"] = o.run.empty() ? o.policy : "trained";
    if (!o.run.empty()) j["run"] = o.run;
    j["episodes_per_task"] = o.episodes;
    j["seed"] = o.seed;
    j["options"] = env_options;
    j["seconds"] = seconds;
    j["tasks"] = nlohmann::json::array();
    for (int k = 0; k < n_task; ++k) {
      nlohmann::json tj = stats_json(res.tasks[k], res.n_stages);
      tj["task"] = k;
      j["tasks"].push_back(tj);
    }
    j["total"] = stats_json(total, res.n_stages);
    j["n_stages"] = res.n_stages;
    try {
      rl::io::write_atomic(o.json, j.dump(2) + "\n");
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(std::string("--json ") + e.what());  // it names the path; say which flag
    }
  }
}

}  // namespace

void add_eval_command(CLI::App& app) {
  auto opt = std::make_shared<EvalOptions>();
  CLI::App* cmd = app.add_subcommand(
      "eval", "Run a scripted policy (expert or random), or a trained run's policies (--run), for K episodes per task; "
              "print success, return, length");
  CLI::Option* env = cmd->add_option("--env", opt->env, "Env family: " + env_names());
  CLI::Option* run = cmd->add_option("--run", opt->run,
                                     "A run directory: evaluate its trained policies from its checkpoint (read-only), "
                                     "on its env with --set env.<option>s over its own")
                         ->check(CLI::ExistingDirectory);
  CLI::Option* policy = cmd->add_option("--policy", opt->policy, "expert (the family's scripted expert) or random (the floor)")
                            ->check(CLI::IsMember({"expert", "random"}));
  run->excludes(env)->excludes(policy);
  cmd->add_option("--set", opt->sets, "Env option KEY=VALUE, e.g. env.maze=PATH (repeatable)");
  cmd->add_option("--episodes", opt->episodes, "Episodes per task")->check(CLI::Range(1, 1000000));
  cmd->add_option("--seed", opt->seed, "Seed for the env's reset noise and the random policy")
      ->check(seed_number());
  cmd->add_option("--json", opt->json, "Also write the results as JSON to FILE (atomically)")
      ->check(non_empty());
  cmd->add_option("--record", opt->record,
                  "Also write every step of every episode to FILE (CSV: task, episode, step, the observation acted on, "
                  "the action, reward, success, terminated, truncated, blowup; atomically)")
      ->check(non_empty());
  cmd->add_option("--threads", opt->threads, "Threads for the env step (0: the OpenMP default)")->check(CLI::Range(0, 1024));
  cmd->callback([opt] { run_eval(*opt); });
}

}  // namespace qmp::cli
