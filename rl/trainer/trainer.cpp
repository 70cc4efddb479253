#include "rl/trainer/trainer.hpp"
#include "kernels/rng_streams.hpp"

#include <fmt/format.h>
#include <omp.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "kernels/param_block.hpp"
#include "rl/build_info.hpp"
#include "rl/critic_bound.hpp"
#include "rl/eval.hpp"
#include "rl/gate/gate.hpp"
#include "rl/io/run_dir.hpp"
#include "rl/io/run_lock.hpp"
#include "rl/methods/dnc.hpp"
#include "rl/methods/method.hpp"
#include "rl/replay.hpp"
#include "rl/sac.hpp"
#include "rl/timer.hpp"
#include "rl/trainer/checkpoint_state.hpp"
#include "sim/registry.hpp"

namespace qmp::rl {

TrainConfig resolve_config(const std::string& env, const std::string& method, const std::string& preset,
                           const std::vector<std::string>& sets) {
  find_method(method);  // an unknown method is an error naming it, before anything else
  sim::find_env_family(env);
  TrainConfig cfg;
  std::string path;
  if (preset.empty()) {
    path = preset_path(env);
  } else if (preset.find('/') != std::string::npos || preset.ends_with(".toml")) {
    path = preset;
  } else {
    path = preset_path(env, preset);
  }
  apply_toml_file(cfg, path, method);
  cfg.env.name = env;
  cfg.train.method = method;
  for (const std::string& s : sets) apply_set(cfg, s);
  // --env and --method name the run; a --set (or preset) saying otherwise is a mistake.
  if (cfg.env.name != env)
    throw std::invalid_argument("--set env.name=" + cfg.env.name + " contradicts --env " + env + " (use --env)");
  if (cfg.train.method != method)
    throw std::invalid_argument("--set train.method=" + cfg.train.method + " contradicts --method " + method +
                                " (use --method)");
  complete_env_options(cfg);
  cfg.validate();
  return cfg;
}

namespace {

// Fields a resume may change: the budget (--env-steps), the threads (results do not depend on
// them) and the backend (checked on its own, with --allow-backend-change).
const std::vector<std::string> kResumeMayChange = {"train.env_steps", "train.threads", "sac.backend", "sac.precision"};

std::string num(double v) { return fmt::format("{}", v); }

// Seconds per stage over one evaluation interval (timing columns of progress.csv).
struct StageTimes {
  double sim = 0, policy = 0, qswitch = 0, replay = 0, update = 0, eval = 0;
};

class Trainer {
 public:
  Trainer(const TrainConfig& cfg, std::string dir, const TrainHooks& hooks)
      : cfg_(cfg), dir_(std::move(dir)), hooks_(hooks), method_(find_method(cfg.train.method)),
        family_(sim::find_env_family(cfg.env.name)) {
    cfg_.validate();
    threads_ = cfg_.train.threads > 0 ? cfg_.train.threads : omp_get_max_threads();
    // Probe the env once for its spec (and to check env.<option> keys early).
    auto probe = family_.make(1, 0, cfg_.env.options);
    spec_ = probe->spec();
    T_ = spec_.n_task;
    n_env_ = T_ * cfg_.env.n_per_task;
    if (cfg_.train.steps_per_update % cfg_.env.n_per_task != 0)
      throw std::invalid_argument("train.steps_per_update: expected a multiple of env.n_per_task (" +
                                  std::to_string(cfg_.env.n_per_task) + "), got " +
                                  std::to_string(cfg_.train.steps_per_update));
    check_memory_need();
    SacConfig sc;
    sc.obs_dim = spec_.obs_dim;
    sc.act_dim = spec_.act_dim;
    sc.n_task = T_;
    sc.variant = method_.variant;
    sc.hidden = cfg_.sac.hidden;
    sc.activation = cfg_.sac.activation == "relu" ? kernels::Activation::kRelu : kernels::Activation::kTanh;
    sc.batch_size = cfg_.sac.batch_size;
    sc.gamma = float(cfg_.sac.gamma);
    sc.polyak_keep = float(cfg_.sac.polyak_keep);
    sc.lr_actor = sc.lr_critic = sc.lr_alpha = float(cfg_.sac.lr);
    sc.init_log_alpha = float(cfg_.sac.init_log_alpha);
    sc.log_std_pass_inward = cfg_.sac.log_std_clamp == "pass-inward";
    sc.seed = cfg_.train.seed;
    sc.threads = threads_;
    sac_ = std::make_unique<Sac>(sc);
    for (int t = 0; t < T_; ++t)
      replay_.emplace_back(spec_.obs_dim, spec_.act_dim, static_cast<size_t>(cfg_.train.replay_capacity));
    GateConfig gc;
    gc.kind = method_.gate;
    gc.score_mean = cfg_.qswitch.score == "mean";
    gc.score_min = cfg_.qswitch.critic == "min";
    gc.hold = cfg_.qswitch.hold;
    gc.threads = threads_;
    if (method_.gate == GateKind::kDomain && !cfg_.qswitch.domain.empty()) {
      if (static_cast<int>(cfg_.qswitch.domain.size()) != T_)
        throw std::invalid_argument("qswitch.domain: expected " + std::to_string(T_) + " x " + std::to_string(T_) +
                                    " weights for env " + cfg_.env.name + ", got " +
                                    std::to_string(cfg_.qswitch.domain.size()) + " rows");
      for (const auto& row : cfg_.qswitch.domain) gc.domain.insert(gc.domain.end(), row.begin(), row.end());
    }
    tasks_ = sim::round_robin_tasks(n_env_, T_);
    gate_ = std::make_unique<BehaviourGate>(*sac_, tasks_, gc, cfg_.train.seed);
    if (method_.dnc_kl)
      kl_ = std::make_unique<DncKlTerm<float>>(sc, cfg_.dnc.beta,
                                               cfg_.dnc.kl_states == "own" ? KlStates::kOwn : KlStates::kMixed);
    obs_.resize(size_t(spec_.obs_dim) * n_env_);
    act_.resize(size_t(spec_.act_dim) * n_env_);
    done_.resize(n_env_);
    mix_.assign(size_t(T_) * T_, 0);
    metric_sum_.assign(size_t(T_) * metric_names().size(), 0.0);
    alpha_max_.assign(size_t(T_), 0.0);
  }

  // The config.toml to write: on resume once the checkpoint has loaded, else at the start.
  void record_config(std::string toml) { config_record_ = std::move(toml); }

  // ---- the loop, in pieces a driver steps in lockstep with other runs (run_lockstep) -------

  // Before the first step. False when there is nothing to train: a finished run resumed
  // without a larger budget (its summary.json, the last evaluation's results, stays as it is).
  bool begin(bool resume) {
    io::make_dirs(dir_);
    if (resume) {
      load_checkpoint();
      const std::string config_path = dir_ + "/config.toml";
      if (!config_record_.empty() && io::read_file(config_path) != config_record_)
        io::write_atomic(config_path, config_record_);
      if (env_steps_ >= cfg_.train.env_steps && io::file_exists(dir_ + "/summary.json")) {
        result_.finished = true;
        result_.env_steps = env_steps_;
        result_.wall_s = wall_s();
        result_.evaluations = n_evals_;
        report(TrainProgress::Kind::kFinished,
               fmt::format("already at its budget of {} env steps", env_steps_));
        return false;
      }
    } else {
      io::write_atomic(dir_ + "/config.toml", config_record_.empty() ? cfg_.to_toml() : config_record_);
      csv_ = header() + "\n";
      io::write_atomic(dir_ + "/progress.csv", csv_);
    }
    report(TrainProgress::Kind::kStart,
           fmt::format("{} {} seed {}: {}, {} instances, {} thread{}, GEMM backend {} ({})", cfg_.env.name,
                       cfg_.train.method, cfg_.train.seed, resume ? "resuming" : "starting", n_env_, threads_,
                       threads_ == 1 ? "" : "s", kernels::active_gemm_backend().name,
                       kernels::precision_name(kernels::active_gemm_backend().precision)));
    session_clock_ = std::chrono::steady_clock::now();
    recent_rate_.add(0.0, double(env_steps_));
    active_ = env_steps_ < cfg_.train.env_steps;
    if (active_)
      sessions_.push_back({env_steps_, build_commit(), kernels::active_gemm_backend().name, io::host_name(),
                           io::utc_now(), threads_});
    else
      finish();
    return true;
  }

  bool active() const { return active_; }

  // One batched env step (policy, Q-switch, simulation, replay). True when this run's gradient
  // steps are due now (its buffers hold min_buffer): the driver then runs them, with other
  // runs' (update_stage).
  bool collect() {
    if (!env_) start_segment();
    collect_step();
    if (steps_since_update_ < cfg_.train.steps_per_update) return false;
    steps_since_update_ = 0;
    ++iteration_;
    for (const ReplayBuffer& rb : replay_)
      if (rb.size() < static_cast<size_t>(cfg_.train.min_buffer)) return false;
    return true;
  }

  // After the step and any update: evaluation, checkpoint, the stop hooks, the end.
  void after_step() {
    const int64_t total = cfg_.train.env_steps;
    const TrainHooks::Stop request = hooks_.stop_request ? hooks_.stop_request() : TrainHooks::Stop::kNo;
    if (env_steps_ >= next_eval_ || env_steps_ >= total) {
      evaluate_stage();
      if (env_steps_ < total && cfg_.train.checkpoint_every > 0 && n_evals_ % cfg_.train.checkpoint_every == 0) {
        save_checkpoint();
        env_.reset();  // the next segment starts from a fresh env (see trainer.hpp)
        if (request != TrainHooks::Stop::kNo || (hooks_.stop_after_checkpoint && hooks_.stop_after_checkpoint(env_steps_)))
          return stop();
      }
    } else {
      progress_step();
    }
    if (env_steps_ >= total) return finish();
    if (request == TrainHooks::Stop::kNow || (request != TrainHooks::Stop::kNo && cfg_.train.checkpoint_every == 0))
      return stop();
    if (request == TrainHooks::Stop::kAtCheckpoint && !stop_announced_) {
      stop_announced_ = true;
      const int64_t at = next_checkpoint_steps();
      const double rate = recent_rate_.per_second();
      report(TrainProgress::Kind::kNote,
             fmt::format("stop requested at {} env steps: stopping at the next checkpoint, at {} env steps{}", env_steps_,
                         at, rate > 0 ? fmt::format(" (in about {:.0f} s)", double(at - env_steps_) / rate) : ""));
    }
  }

  const TrainResult& result() const { return result_; }
  int threads() const { return threads_; }

  // The gradient steps of every run in `due` (same config but the seed): G joint steps of all
  // their learners, then each run's bookkeeping and (dnc) distillation.
  static void update_stage(std::span<Trainer* const> due) {
    if (due.empty()) return;
    Trainer& lead = *due[0];
    const int G = lead.cfg_.train.grad_steps * (lead.method_.variant == NetVariant::kShared ? lead.T_ : 1);
    // The runs go in chunks, each through all G steps before the next: a chunk's units fill
    // whole rounds of one unit per thread (T = 5 on 2 threads: 2 runs), and each thread's
    // networks stay as few as one run alone would keep in its caches. Every run's steps are its
    // own, so the order between runs changes nothing.
    const int units = lead.sac_->n_units(), threads = std::max(1, lead.threads_);
    const size_t chunk = size_t(threads / std::gcd(units, threads));
    for (size_t c0 = 0; c0 < due.size(); c0 += chunk) {
      const std::span<Trainer* const> part = due.subspan(c0, std::min(chunk, due.size() - c0));
      std::vector<Sac*> sacs;
      std::vector<std::span<const ReplayBuffer>> replay;
      std::vector<ActorLossTerm<float>*> extra;
      std::vector<double> sample0;
      for (Trainer* r : part) {
        sacs.push_back(r->sac_.get());
        replay.emplace_back(r->replay_);
        extra.push_back(r->kl_.get());
        sample0.push_back(r->sac_->stage_times().sample);
      }
      Stopwatch clock;
      for (int g = 0; g < G; ++g) {
        Sac::update_together(sacs, replay, extra);
        for (Trainer* r : part) r->record_metrics(r->sac_->last_metrics());
      }
      // Replay sampling runs inside the update, one unit per thread: its summed unit time over
      // the threads estimates its wall share. A joint update's wall time is shared evenly.
      const double wall = clock.lap() / double(part.size());
      for (size_t k = 0; k < part.size(); ++k) {
        Trainer& r = *part[k];
        const int n = units * int(part.size());
        const double sample = (r.sac_->stage_times().sample - sample0[k]) / std::max(1, std::min(threads, n));
        r.times_.replay += sample;
        r.times_.update += wall - sample;
      }
    }
    for (Trainer* r : due) r->distill_if_due();
  }

 private:
  void record_metrics(std::span<const SacMetrics> m) {
    const size_t M = metric_names().size();
    for (int t = 0; t < T_; ++t) {
      const auto v = metric_values(m[t]);
      for (size_t k = 0; k < M; ++k) metric_sum_[t * M + k] += v[k];
      alpha_max_[size_t(t)] = std::max(alpha_max_[size_t(t)], m[t].alpha);
    }
    ++metric_count_;
    ++grad_steps_;
  }

  // The env steps at which the next checkpoint falls (the evaluation schedule is fixed).
  int64_t next_checkpoint_steps() const {
    const int every = cfg_.train.checkpoint_every;
    const int64_t evals_left = every - 1 - n_evals_ % every;  // evaluations before the checkpoint's own
    return std::min(cfg_.train.env_steps, next_eval_ + evals_left * cfg_.eval.interval);
  }

  // A requested stop (hooks.stop_request, stop_after_checkpoint): at a checkpoint just written,
  // or at once, where the last checkpoint (if any) stays what --resume continues from.
  void stop() {
    result_.finished = false;
    result_.stopped = true;
    result_.env_steps = env_steps_;
    result_.wall_s = wall_s();
    result_.checkpoint_env_steps = checkpoint_steps_;
    active_ = false;
    report(TrainProgress::Kind::kNote, "stopped " + where_stopped(result_, "--resume"));
  }

  // A final checkpoint lets `--resume --env-steps M` extend a finished run (its env segment
  // is cut here, as at any checkpoint).
  void finish() {
    if (cfg_.train.checkpoint_every > 0) save_checkpoint();
    write_summary();
    result_.finished = true;
    result_.checkpoint_env_steps = checkpoint_steps_;
    active_ = false;
  }

 private:
  // ---- stages ----------------------------------------------------------------------------

  void start_segment() {
    env_ = family_.make(n_env_, kernels::streams::env_segment_seed(cfg_.train.seed, uint64_t(segment_)), cfg_.env.options);
    env_->set_threads(threads_);
    env_->reset_all();
    gate_->reset_holds();
    ++segment_;
  }

  void collect_step() {
    const int O = spec_.obs_dim, A = spec_.act_dim;
    // Policy inference + Q-switch (the gate times both).
    const GateTimes g0 = gate_->times();
    std::copy(env_->obs(), env_->obs() + obs_.size(), obs_.begin());
    gate_->act(obs_.data(), iteration_ >= cfg_.qswitch.warmup, act_.data());
    times_.policy += gate_->times().policy - g0.policy;
    times_.qswitch += gate_->times().qswitch - g0.qswitch;
    // Simulation.
    Stopwatch clock;
    env_->step(act_.data());
    times_.sim += clock.lap();
    // Replay: every valid transition to its task's buffer, whichever policy acted.
    const auto choice = gate_->choice();
    for (int k = 0; k < n_env_; ++k) {
      const int t = tasks_[k];
      done_[k] = env_->terminated()[k] || env_->truncated()[k] || env_->invalid()[k];
      if (env_->invalid()[k]) {  // a blow-up: its transition is dropped (the env reset it)
        ++blowups_;
        continue;
      }
      replay_[t].add(obs_.data() + size_t(k) * O, act_.data() + size_t(k) * A, env_->reward()[k],
                     env_->final_obs() + size_t(k) * O, env_->terminated()[k] != 0);
      ++mix_[size_t(t) * T_ + choice[k]];
    }
    gate_->end_episodes(done_);
    times_.replay += clock.lap();
    env_steps_ += n_env_;
    steps_since_update_ += cfg_.env.n_per_task;
  }

  // DnC: distil into a central policy and reset every task policy to it, every
  // distill_every of training.
  void distill_if_due() {
    if (!method_.dnc_distill) return;
    const double every = cfg_.dnc.distill_every * double(cfg_.train.env_steps);
    if (double(env_steps_) < every * double(n_distill_ + 1)) return;
    Stopwatch clock;
    const auto r = dnc_distill(*sac_, replay_, cfg_.dnc.distill_steps, float(cfg_.sac.lr), cfg_.train.seed,
                               uint64_t(n_distill_));
    ++n_distill_;
    last_distill_kl_ = r.kl_after;
    times_.update += clock.lap();
  }

  void evaluate_stage() {
    Stopwatch clock;
    const int E = cfg_.eval.episodes;
    auto env = family_.make(T_ * E, kernels::streams::eval_env_seed(cfg_.train.seed, uint64_t(n_evals_)), cfg_.env.options);
    env->set_threads(threads_);
    const EvalResult ev = evaluate(*env, *sac_);  // one episode per instance: E per task
    times_.eval += clock.lap();
    check_critics();
    ++n_evals_;
    next_eval_ += cfg_.eval.interval;
    while (next_eval_ <= env_steps_) next_eval_ += cfg_.eval.interval;
    append_row(ev);
    io::write_atomic(dir_ + "/progress.csv", csv_);
    last_success_ = ev.mean_success;
    result_.final_success_mean = ev.mean_success;
    result_.final_success.clear();
    for (const TaskEval& e : ev.tasks) result_.final_success.push_back(e.success_rate);
    result_.evaluations = n_evals_;
    result_.env_steps = env_steps_;
    result_.wall_s = wall_s();
    last_eval_ = ev;
    report(TrainProgress::Kind::kEvaluation);
  }

  // Each critic's mean Q1 over the interval against the largest soft return the rewards it
  // learns from allow (rl/critic_bound.hpp): one critic per task, Shared's one for all, whose
  // batch pools every task's buffer. A critic over its bound overestimates (or diverges): it is
  // counted in progress.csv (critics_over_bound) and summary.json, and named in a note.
  void check_critics() {
    critic_checks_.clear();
    if (metric_count_ == 0) return;  // no update in this interval
    const size_t M = metric_names().size();
    const size_t k_q1 = metric_index("losses/qf1_values");
    const bool shared = method_.variant == NetVariant::kShared;
    const SacConfig& sc = sac_->config();
    std::string over;  // one note per evaluation, naming every critic over its bound
    for (int t = 0; t < (shared ? 1 : T_); ++t) {
      RewardRange rewards;
      if (shared)
        for (const ReplayBuffer& rb : replay_) rewards |= rb.reward_range();
      else
        rewards = replay_[size_t(t)].reward_range();
      const double q1 = metric_sum_[size_t(t) * M + k_q1] / double(metric_count_);
      const CriticCheck c = check_critic(q1, alpha_max_[size_t(t)], rewards, sc.act_dim, sc.gamma);
      critic_checks_.push_back(c);
      if (!c.over) continue;
      over += fmt::format("{}{}", over.empty() ? "" : "; ", shared ? "the shared critic" : fmt::format("task {}", t));
      over += std::isfinite(c.mean_q1)
                  ? fmt::format(" (mean Q1 {:.4g} > {:.4g}: rewards <= {:.4g}, alpha <= {:.3g})", c.mean_q1, c.bound,
                                rewards.hi, alpha_max_[size_t(t)])
                  : fmt::format(" (mean Q1 {}: not finite)", c.mean_q1);
    }
    if (!over.empty())
      report(TrainProgress::Kind::kNote,
             fmt::format("critics over their bound at {} env steps (overestimating or diverging: a mean Q1 above the "
                         "largest soft return their rewards allow, with {:.0f}% slack, over the last {} updates): {} "
                         "(progress.csv critics_over_bound)",
                         env_steps_, 100 * kCriticBoundSlack, metric_count_, over));
  }
  int critics_over_bound() const {
    return int(std::count_if(critic_checks_.begin(), critic_checks_.end(), [](const CriticCheck& c) { return c.over; }));
  }
  static size_t metric_index(const char* name) {
    const std::vector<std::string> metrics = metric_names();
    const size_t k = size_t(std::find(metrics.begin(), metrics.end(), name) - metrics.begin());
    if (k == metrics.size()) throw std::logic_error(std::string("Trainer: SAC's metrics lack ") + name);
    return k;
  }

  // ---- progress.csv ----------------------------------------------------------------------

  // One progress.csv row as (column, value) cells, in the order this build writes them: the
  // header and every row come from here, so names and values cannot drift apart. The values
  // are the interval's since the last evaluation; `ev` is the evaluation just made.
  using Cells = std::vector<std::pair<std::string, std::string>>;
  Cells progress_cells(const EvalResult& ev) const {
    Cells c;
    auto add = [&c](std::string name, std::string value) { c.emplace_back(std::move(name), std::move(value)); };
    auto per_task = [&](const char* prefix, auto value_of) {
      for (int t = 0; t < T_; ++t) add(fmt::format("{}_task{}", prefix, t), num(value_of(ev.tasks[size_t(t)])));
    };
    add("env_steps", std::to_string(env_steps_));
    add("iteration", std::to_string(iteration_));
    add("grad_steps", std::to_string(grad_steps_));
    add("success_mean", num(ev.mean_success));
    per_task("success", [](const TaskEval& e) { return e.success_rate; });
    if (spec_.n_stages > 1) {  // the authors' success rule beside the spec's, and stages completed
      add("subgoal_mean", num(ev.mean_subgoal));
      per_task("subgoal", [](const TaskEval& e) { return e.subgoal_rate; });
      per_task("stages", [](const TaskEval& e) { return e.mean_stages; });
    }
    double mean_return = 0;
    for (const TaskEval& e : ev.tasks) mean_return += e.mean_return / T_;
    add("return_mean", num(mean_return));
    per_task("return", [](const TaskEval& e) { return e.mean_return; });
    // SAC's metrics, averaged over the interval's updates (and over tasks; per task too for the
    // temperature, the entropy and the clamped log-stds, where one task's learner going wrong shows).
    const std::vector<std::string> metrics = metric_names();
    const size_t M = metrics.size();
    const double updates = double(std::max<int64_t>(metric_count_, 1));
    for (size_t k = 0; k < M; ++k) {
      double sum = 0;
      for (int t = 0; t < T_; ++t) sum += metric_sum_[t * M + k];
      add(metrics[k].substr(metrics[k].find('/') + 1), num(sum / updates / T_));
    }
    for (const char* name : {"losses/alpha", "losses/entropy", "policy/log_std_clamped"}) {
      const size_t k = metric_index(name);
      const std::string column = std::string(name).substr(std::string(name).find('/') + 1);
      for (int t = 0; t < T_; ++t) add(fmt::format("{}_task{}", column, t), num(metric_sum_[t * M + k] / updates));
    }
    add("critics_over_bound", std::to_string(critics_over_bound()));
    if (method_.mixture())  // fraction of task i's collected data chosen from policy j
      for (int i = 0; i < T_; ++i) {
        double row = 0;
        for (int j = 0; j < T_; ++j) row += double(mix_[size_t(i) * T_ + j]);
        for (int j = 0; j < T_; ++j)
          add(fmt::format("mix_{}_{}", i, j), num(row > 0 ? double(mix_[size_t(i) * T_ + j]) / row : 0.0));
      }
    if (method_.dnc_distill) add("distill_kl", num(last_distill_kl_));
    size_t replay_min = replay_[0].size();
    for (const auto& rb : replay_) replay_min = std::min(replay_min, rb.size());
    add("replay_min", std::to_string(replay_min));
    // Timing columns last (they differ between runs; everything before them must not).
    const double interval_wall = times_.sim + times_.policy + times_.qswitch + times_.replay + times_.update + times_.eval;
    const double steps = double(env_steps_ - steps_at_last_eval_);
    add("env_steps_per_s", num(interval_wall > 0 ? steps / interval_wall : 0.0));
    add("wall_s", num(wall_s()));
    add("sim_s", num(times_.sim));
    add("policy_s", num(times_.policy));
    add("qswitch_s", num(times_.qswitch));
    add("replay_s", num(times_.replay));
    add("update_s", num(times_.update));
    add("eval_s", num(times_.eval));
    return c;
  }

  // The columns this build writes, in order.
  std::vector<std::string> columns() const {
    EvalResult blank;
    blank.tasks.resize(size_t(T_));
    std::vector<std::string> names;
    for (auto& [name, value] : progress_cells(blank)) names.push_back(std::move(name));
    return names;
  }
  std::string header() const { return join_csv(columns()); }
  static std::string join_csv(const std::vector<std::string>& cells) {
    std::string line;
    for (const auto& s : cells) line += (line.empty() ? "" : ",") + s;
    return line;
  }

  // A run resumed from an older build keeps the columns its progress.csv began with (a later
  // build may write more, e.g. the Reacher's subgoal and stages): which of columns() each of
  // its header's columns is. Empty when the header is this build's. Throws naming a column this
  // build does not write.
  void map_run_columns(const std::string& path) {
    run_columns_.clear();
    const std::string run_header = csv_.substr(0, csv_.find('\n'));
    const std::vector<std::string> mine = columns();
    if (run_header == join_csv(mine)) return;
    std::istringstream in(run_header);
    for (std::string name; std::getline(in, name, ',');) {
      const auto at = std::find(mine.begin(), mine.end(), name);
      if (at == mine.end())
        throw std::runtime_error(path + ": progress.csv has a column '" + name +
                                 "' that this build does not write; resume the run with the qmp it was trained with");
      run_columns_.push_back(int(at - mine.begin()));
    }
  }

  void append_row(const EvalResult& ev) {
    Cells cells = progress_cells(ev);
    std::vector<std::string> values;
    if (run_columns_.empty())
      for (auto& [name, value] : cells) values.push_back(std::move(value));
    else
      for (int k : run_columns_) values.push_back(std::move(cells[size_t(k)].second));
    csv_ += join_csv(values) + "\n";
    // The next interval starts empty.
    std::fill(mix_.begin(), mix_.end(), 0);
    std::fill(metric_sum_.begin(), metric_sum_.end(), 0.0);
    std::fill(alpha_max_.begin(), alpha_max_.end(), 0.0);
    metric_count_ = 0;
    times_ = StageTimes{};
    steps_at_last_eval_ = env_steps_;
  }

  void write_summary() {
    nlohmann::json j;
    j["method"] = cfg_.train.method;
    j["env"] = cfg_.env.name;
    j["seed"] = cfg_.train.seed;
    j["n_task"] = T_;
    j["env_steps"] = env_steps_;
    j["grad_steps"] = grad_steps_;
    j["evaluations"] = n_evals_;
    j["wall_s"] = wall_s();
    j["env_steps_per_s"] = wall_s() > 0 ? double(env_steps_) / wall_s() : 0.0;
    j["final_success_mean"] = last_eval_.mean_success;
    std::vector<double> per_task;
    for (const TaskEval& e : last_eval_.tasks) per_task.push_back(e.success_rate);
    j["final_success_task"] = per_task;
    if (spec_.n_stages > 1) {
      std::vector<double> subgoal, stages;
      for (const TaskEval& e : last_eval_.tasks) subgoal.push_back(e.subgoal_rate), stages.push_back(e.mean_stages);
      j["final_subgoal_mean"] = last_eval_.mean_subgoal;
      j["final_subgoal_task"] = subgoal;
      j["final_stages_task"] = stages;
    }
    j["threads"] = threads_;
    j["blowups"] = blowups_;
    if (const int64_t n = evaluations_with_critics_over_bound(); n >= 0) j["evaluations_with_critics_over_bound"] = n;
    j["state_hash"] = fmt::format("{:016x}", state_hash());
    j["build_commit"] = build_commit();
    // Which builds made which env steps, when a run was extended or resumed by other binaries.
    j["sessions"] = nlohmann::json::array();
    for (size_t k = 0; k < sessions_.size(); ++k) {
      const TrainingSession& t = sessions_[k];
      const int64_t to = k + 1 < sessions_.size() ? sessions_[k + 1].from_env_steps : env_steps_;
      nlohmann::json sj = {{"env_steps_from", t.from_env_steps}, {"env_steps_to", to},
                           {"build_commit", t.build_commit}, {"backend", t.backend}};
      if (t.threads > 0) sj.update({{"threads", t.threads}, {"host", t.host}, {"started", t.started_utc}});
      j["sessions"].push_back(sj);
    }
    io::write_atomic(dir_ + "/summary.json", j.dump(2) + "\n");
    result_.final_success_mean = last_eval_.mean_success;
    result_.env_steps = env_steps_;
    result_.wall_s = wall_s();
    report(TrainProgress::Kind::kFinished);
  }

  // The evaluations at which some critic was over its bound, as progress.csv has them (so a
  // resumed run counts its earlier ones); -1 when the run's progress.csv lacks the column (a run
  // begun by an older build).
  int64_t evaluations_with_critics_over_bound() const {
    std::istringstream in(csv_);
    std::string line;
    std::getline(in, line);
    const std::vector<std::string> header = io::split_csv_line(line);
    const auto at = std::find(header.begin(), header.end(), "critics_over_bound");
    if (at == header.end()) return -1;
    const size_t col = size_t(at - header.begin());
    int64_t n = 0;
    while (std::getline(in, line)) {
      const std::vector<std::string> cells = io::split_csv_line(line);
      if (col < cells.size() && cells[col] != "0") ++n;
    }
    return n;
  }

  // The learning state at the end: every network block (params, grads, Adam moments and step
  // counts), every replay buffer and the gate's stream. Two runs with the same hash learnt the
  // same thing bit for bit (however they were scheduled: threads, resumes, batched seeds).
  uint64_t state_hash() const {
    uint64_t h = sac_->hash();
    for (const ReplayBuffer& rb : replay_) {
      std::ostringstream os;
      rb.save(os);
      const std::string bytes = os.str();
      h = kernels::hash_bytes(bytes.data(), bytes.size(), h);
    }
    const uint64_t counter = gate_->rng().counter();
    return kernels::hash_bytes(&counter, sizeof(counter), h);
  }

  // A config whose buffers or networks cannot fit in this machine's memory is a named error up
  // front, not a bad_alloc (or the OOM killer) later. The estimate is a lower bound: the replay
  // rows the budget will fill (untouched capacity costs nothing) and the networks' parameters
  // with their gradients, Adam moments and target copies.
  void check_memory_need() const {
    const double rows_per_task =
        std::min(double(cfg_.train.replay_capacity), std::ceil(double(cfg_.train.env_steps) / T_));
    const double replay = double(T_) * rows_per_task * (4.0 * (2 * spec_.obs_dim + spec_.act_dim + 1) + 1);
    auto mlp_params = [&](int in, int out) {
      double p = 0;
      for (int h : cfg_.sac.hidden) {
        p += double(in + 1) * h;
        in = h;
      }
      return p + double(in + 1) * out;
    };
    const double actor = mlp_params(spec_.obs_dim, 2 * spec_.act_dim);
    const double critic = mlp_params(spec_.obs_dim + spec_.act_dim, 1);
    const double nets = 4.0 * T_ * (4 * actor + 6 * critic);  // params, grads, 2 moments; critics x2 + targets
    const double phys = double(::sysconf(_SC_PHYS_PAGES)) * double(::sysconf(_SC_PAGE_SIZE));
    if (!(phys > 0) || replay + nets <= phys) return;
    const std::string field = replay > nets ? "train.replay_capacity / train.env_steps" : "sac.hidden";
    throw std::invalid_argument(fmt::format(
        "{}: this run needs at least {:.1f} GiB ({:.1f} GiB of replay, {:.1f} GiB of networks), more than this machine's "
        "{:.1f} GiB",
        field, (replay + nets) / 1073741824.0, replay / 1073741824.0, nets / 1073741824.0, phys / 1073741824.0));
  }

  // ---- checkpoints -----------------------------------------------------------------------

  void save_checkpoint() {
    CheckpointState s;
    s.config_toml = cfg_.to_toml();
    s.backend = kernels::active_gemm_backend().name;
    s.env_steps = env_steps_;
    s.iteration = iteration_;
    s.grad_steps = grad_steps_;
    s.steps_since_update = steps_since_update_;
    s.next_eval = next_eval_;
    s.n_evals = n_evals_;
    s.segment = segment_;
    s.n_distill = n_distill_;
    s.steps_at_last_eval = steps_at_last_eval_;
    s.blowups = blowups_;
    s.wall_s = wall_s();
    s.last_distill_kl = last_distill_kl_;
    s.gate_counter = gate_->rng().counter();
    s.csv = csv_;
    s.sessions = sessions_;
    io::write_atomic(dir_ + "/checkpoint.bin", write_checkpoint(s, *sac_, replay_));
    checkpoint_steps_ = env_steps_;
  }

  // restore_progress: progress.csv is rewritten as the checkpoint has it (a resume continues
  // from there); false for a read-only evaluation of the run.
  void load_checkpoint(bool restore_progress = true) {
    const std::string path = dir_ + "/checkpoint.bin";
    if (!io::file_exists(path)) throw std::runtime_error(path + ": no checkpoint to resume from");
    const CheckpointState s = read_checkpoint(io::read_file(path), path, *sac_, replay_, [&](const CheckpointState& head) {
      check_stored_config(head.config_toml, path);
      // Before format 3 the built-in maze was another geometry (centred, rigid walls), and
      // config.toml did not name it: resuming would continue on a different maze.
      if (head.version < 3 && cfg_.env.name == "maze" && !cfg_.env.options.count("maze"))
        throw std::runtime_error(path + ": a maze run from before the maze took D4RL's geometry; it would resume on "
                                 "another maze. Its maze is sim/data/maze/large_maze_centred_rigid.toml: rerun it "
                                 "with --set env.maze=PATH_TO_THAT_FILE, or resume it with the qmp it was trained with");
      // train() chose the active backend from config.toml; the checkpoint must agree with it.
      if (head.backend != kernels::active_gemm_backend().name && !hooks_.allow_backend_change)
        throw std::runtime_error(path + ": written by GEMM backend '" + head.backend +
                                 "' but config.toml and this run use '" + kernels::active_gemm_backend().name +
                                 "'; pass --allow-backend-change to continue anyway (results then differ)");
    });
    env_steps_ = s.env_steps;
    checkpoint_steps_ = s.env_steps;
    iteration_ = s.iteration;
    grad_steps_ = s.grad_steps;
    steps_since_update_ = s.steps_since_update;
    next_eval_ = s.next_eval;
    n_evals_ = int(s.n_evals);
    segment_ = int(s.segment);
    n_distill_ = int(s.n_distill);
    steps_at_last_eval_ = s.steps_at_last_eval;
    blowups_ = s.blowups;
    wall_prev_ = s.wall_s;
    last_distill_kl_ = s.last_distill_kl;
    gate_->rng().set_counter(s.gate_counter);
    csv_ = s.csv;
    sessions_ = s.sessions;
    if (s.version < 4 && s.env_steps > 0)  // trained before sessions were recorded
      sessions_.push_back({0, fmt::format("unrecorded (checkpoint format {})", s.version), s.backend, "", "", 0});
    if (restore_progress) {  // rows follow: in the run's own columns
      map_run_columns(path);
      io::write_atomic(dir_ + "/progress.csv", csv_);
    }
  }

 public:
  // The policies as the run's checkpoint holds them, evaluated on a fresh env of `episodes`
  // instances per task: the run's env.<option>s with `env_overrides` over them. Writes nothing.
  TrainedRunEval evaluate_checkpoint(const sim::EnvOptions& env_overrides, int episodes, uint64_t seed,
                                     const EvalStepObserver& observe) {
    const int n_env = eval_instances(episodes, T_);
    load_checkpoint(/*restore_progress=*/false);
    TrainedRunEval out;
    out.config = cfg_;
    for (const auto& [k, v] : env_overrides) out.config.env.options[k] = v;
    auto env = family_.make(n_env, seed, out.config.env.options);
    env->set_threads(threads_);
    out.result = evaluate(*env, *sac_, observe);
    out.env_steps = env_steps_;
    return out;
  }

 private:
  // A checkpoint holds the config it was written with; config.toml must still say the same, so
  // an edited, cut or swapped file (or a checkpoint copied from another run) is refused.
  void check_stored_config(const std::string& stored_toml, const std::string& path) const {
    TrainConfig stored;
    apply_recorded_toml(stored, stored_toml, path + " (its stored config)");
    const ConfigDifference d = first_difference(cfg_, stored, kResumeMayChange);
    if (d.key.empty()) return;
    throw std::runtime_error(dir_ + "/config.toml: " + d.key + " is " + d.first + " but " + path + " was written with " +
                             d.second + "; a run's config cannot change on resume (restore config.toml, or start a " +
                             "new run; --env-steps extends the budget)");
  }

  // ---- output ----------------------------------------------------------------------------

  double session_s() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - session_clock_).count();
  }
  double wall_s() const { return wall_prev_ + session_s(); }

  void report(TrainProgress::Kind kind, std::string text = "") {
    if (!hooks_.progress) return;
    TrainProgress p;
    p.kind = kind;
    p.dir = dir_;
    p.text = std::move(text);
    p.env = cfg_.env.name;
    p.method = cfg_.train.method;
    p.seed = cfg_.train.seed;
    p.env_steps = env_steps_;
    p.env_steps_total = cfg_.train.env_steps;
    p.success = last_success_;
    if (kind != TrainProgress::Kind::kStart) recent_rate_.add(session_s(), double(env_steps_));
    p.env_steps_per_s = recent_rate_.per_second();
    p.eta_s = p.env_steps_per_s > 0 ? double(cfg_.train.env_steps - env_steps_) / p.env_steps_per_s : NAN;
    hooks_.progress(p);
  }

  void progress_step() {
    if (!hooks_.progress) return;
    const double s = session_s();
    if (s - last_print_ < 0.5) return;
    last_print_ = s;
    report(TrainProgress::Kind::kStep);
  }

  TrainConfig cfg_;
  std::string dir_;
  TrainHooks hooks_;
  const MethodSpec& method_;
  const sim::EnvFamily& family_;
  sim::BatchSpec spec_;
  int T_ = 0, n_env_ = 0, threads_ = 1;
  std::vector<int> tasks_;
  std::unique_ptr<Sac> sac_;
  std::vector<ReplayBuffer> replay_;
  std::unique_ptr<BehaviourGate> gate_;
  std::unique_ptr<DncKlTerm<float>> kl_;
  std::unique_ptr<sim::BatchEnv> env_;
  std::vector<float> obs_, act_;
  std::vector<uint8_t> done_;
  std::string config_record_;  // config.toml's text, when it differs from cfg_ (see record_config)
  // Counters (all in the checkpoint).
  int64_t env_steps_ = 0, iteration_ = 0, grad_steps_ = 0, steps_since_update_ = 0, next_eval_ = 0;
  int64_t steps_at_last_eval_ = 0, blowups_ = 0;
  int n_evals_ = 0, segment_ = 0, n_distill_ = 0;
  double wall_prev_ = 0, last_distill_kl_ = 0;
  // Interval accumulators (empty at every checkpoint, which follows an evaluation).
  std::vector<int64_t> mix_;
  std::vector<double> metric_sum_;
  std::vector<double> alpha_max_;  // (n_task) the largest temperature an update used
  int64_t metric_count_ = 0;
  std::vector<CriticCheck> critic_checks_;  // of the interval just evaluated (check_critics)
  StageTimes times_;
  std::string csv_;
  std::vector<int> run_columns_;  // see map_run_columns
  EvalResult last_eval_;
  double last_success_ = 0;
  TrainResult result_;
  bool active_ = false;
  std::chrono::steady_clock::time_point session_clock_;
  std::vector<TrainingSession> sessions_;  // in the checkpoint: every session that trained this run
  RecentRate recent_rate_{600.0};  // env steps/s over the last 10 minutes, for the ETA
  double last_print_ = -1;
  int64_t checkpoint_steps_ = -1;  // the env steps of the last checkpoint written or loaded
  bool stop_announced_ = false;

 public:
  void init_next_eval() { next_eval_ = cfg_.eval.interval; }
};

// The GEMM backend a run's config.toml says it was trained on. A config.toml from before backends
// existed (sac.backend never resolved) was trained in FP32.
std::string recorded_backend(const SacSection& sac) { return sac.backend == "auto" ? "fp32" : sac.backend; }

}  // namespace

const kernels::GemmBackend& choose_run_backend(const SacSection& sac, const std::string& recorded, bool allow_change,
                                               const std::string& run_dir) {
  using kernels::Precision;
  const auto precision_of = [](const std::string& p) { return p == "bf16" ? Precision::kBf16 : Precision::kFp32; };
  const bool env_set = kernels::env_backend_name() != nullptr;
  if (recorded.empty()) {
    if (sac.precision != "auto") return kernels::resolve_gemm_backend(precision_of(sac.precision), sac.backend);
    // precision auto: a named backend (QMP_GEMM_BACKEND first) brings its own precision;
    // otherwise kAutoPrecision where this CPU has it, else FP32.
    if (env_set) return kernels::env_gemm_backend();
    if (sac.backend != "auto") return kernels::gemm_backend(sac.backend);
    if (precision_of(kAutoPrecision) == Precision::kBf16) {
      try {
        return kernels::best_gemm_backend(Precision::kBf16);
      } catch (const std::invalid_argument&) {
      }
    }
    return kernels::best_gemm_backend(Precision::kFp32);
  }
  // Resuming: the run's own backend, unless QMP_GEMM_BACKEND names another.
  const Precision want = kernels::backend_precision(recorded);
  const kernels::GemmBackend* here = nullptr;
  std::string why;
  try {
    here = env_set ? &kernels::env_gemm_backend() : &kernels::gemm_backend(recorded);
  } catch (const std::invalid_argument& e) {
    why = e.what();
  }
  if (here && recorded == here->name) return *here;
  const std::string head = run_dir + ": this run was trained on GEMM backend '" + recorded + "'";
  if (!allow_change) {
    throw std::runtime_error(head + (here ? std::string(" but QMP_GEMM_BACKEND asks for '") + here->name + "'"
                                          : "; " + why) +
                             ". Resuming on another backend changes the results from here on; pass "
                             "--allow-backend-change to do it anyway");
  }
  if (here) return *here;
  // Allowed: the best backend of the run's precision here, else FP32.
  try {
    return kernels::best_gemm_backend(want);
  } catch (const std::invalid_argument&) {
    return kernels::gemm_backend("fp32");
  }
}

namespace {

// One run directory made ready to train: locked, tidied, its config resolved (on resume, from
// its config.toml) and its backend chosen.
struct PreparedRun {
  std::unique_ptr<io::RunLock> lock;  // held until the run returns or throws
  TrainConfig cfg;           // what trains
  TrainConfig recorded_cfg;  // with resume: what config.toml holds once the checkpoint has loaded
  const kernels::GemmBackend* backend = nullptr;
  bool resume = false, restart = false;
};

PreparedRun prepare_run(const TrainConfig& cfg_in, const std::string& out_dir, bool resume, const TrainHooks& hooks) {
  PreparedRun p;
  io::make_dirs(out_dir);
  p.lock = std::make_unique<io::RunLock>(out_dir);
  auto note = [&](const std::string& text) {
    if (!hooks.progress) return;
    TrainProgress n;
    n.kind = TrainProgress::Kind::kNote;
    n.dir = out_dir;
    n.text = text;
    hooks.progress(n);
  };
  if (!p.lock->taken_over_from().empty())
    note("took over the lock left by a process that is gone (" + p.lock->taken_over_from() + ")");
  if (const int n = io::remove_stale_temporaries(out_dir); n > 0)
    note("removed " + std::to_string(n) + " temporary file(s) left by an interrupted write");
  const io::RunState state = io::run_state(out_dir);
  if (!resume && state != io::RunState::kEmpty)
    throw std::invalid_argument("--out " + out_dir + ": already holds a run (use --resume to continue it, or another --out)");
  if (resume && state == io::RunState::kFinishedWithoutCheckpoint)
    throw std::runtime_error(out_dir + ": finished without a checkpoint (train.checkpoint_every = 0), so it cannot be "
                             "continued or extended");
  // Killed before its first checkpoint: there is nothing to continue, so the run starts over
  // from its config.toml, which gives the same run (the same seed gives the same results).
  if (resume && (state == io::RunState::kEmpty || state == io::RunState::kStarted) &&
      io::file_exists(out_dir + "/config.toml")) {
    p.restart = true;
    note("no checkpoint yet (stopped before its first one); starting the run again from its config.toml");
  }
  p.cfg = cfg_in;
  p.resume = resume;
  if (resume) {
    const std::string path = out_dir + "/config.toml";
    if (!io::file_exists(path)) throw std::runtime_error(path + ": no config.toml to resume from");
    TrainConfig saved;
    apply_recorded_toml_file(saved, path);
    if (hooks.resume_env_steps > 0) saved.train.env_steps = hooks.resume_env_steps;  // extending (or shortening)
    p.recorded_cfg = saved;  // keeps the run's own train.threads: this session's may differ
    // This session's threads when given, else the run's own (all cores would be a surprise
    // for a run trained on one, among others sharing the machine).
    if (cfg_in.train.threads > 0) saved.train.threads = cfg_in.train.threads;
    p.cfg = saved;
  }
  const std::string recorded = !resume ? "" : recorded_backend(p.cfg.sac);
  p.backend = &choose_run_backend(p.cfg.sac, recorded, hooks.allow_backend_change, out_dir);
  for (TrainConfig* c : {&p.cfg, &p.recorded_cfg}) {
    c->sac.precision = kernels::precision_name(p.backend->precision);
    c->sac.backend = p.backend->name;
  }
  if (resume && recorded != p.backend->name)
    note("continues on GEMM backend " + std::string(p.backend->name) + " (trained so far on " + recorded + ")");
  return p;
}

// Steps the runs in lockstep until each is done: their collection steps side by side (one run
// per thread: the env, gate and replay of a run are its own), then the gradient steps of every
// run that is due as one batch, then each run's evaluation and checkpoint in turn.
void run_lockstep(std::span<Trainer* const> runs, int threads) {
  std::vector<Trainer*> active, due;
  std::vector<uint8_t> is_due;
  for (;;) {
    active.clear();
    for (Trainer* r : runs)
      if (r->active()) active.push_back(r);
    if (active.empty()) return;
    const int n = static_cast<int>(active.size());
    is_due.assign(n, 0);
    if (n == 1) {
      is_due[0] = active[0]->collect();
    } else {
      // Nested OpenMP regions (a run's env step and gate) then run on the calling thread; the
      // results do not depend on that. An exception must not cross the parallel region.
      std::vector<std::exception_ptr> errors(n);
#pragma omp parallel for schedule(dynamic, 1) num_threads(std::min(threads, n))
      for (int k = 0; k < n; ++k) {
        try {
          is_due[k] = active[k]->collect();
        } catch (...) {
          errors[k] = std::current_exception();
        }
      }
      for (const auto& e : errors)
        if (e) std::rethrow_exception(e);
    }
    due.clear();
    for (int k = 0; k < n; ++k)
      if (is_due[k]) due.push_back(active[k]);
    Trainer::update_stage(due);
    for (Trainer* r : active) r->after_step();
  }
}

}  // namespace

std::string where_stopped(const TrainResult& r, std::string_view resume) {
  if (r.checkpoint_env_steps < 0)
    return fmt::format("at {} env steps, before its first checkpoint: {} starts it again", r.env_steps, resume);
  if (r.checkpoint_env_steps == r.env_steps)
    return fmt::format("at its checkpoint at {} env steps: {} continues it", r.env_steps, resume);
  return fmt::format("at {} env steps: {} continues from its checkpoint at {} env steps", r.env_steps, resume,
                     r.checkpoint_env_steps);
}

TrainedRunEval evaluate_run(const std::string& run_dir, const sim::EnvOptions& env_overrides, int episodes,
                            uint64_t seed, int threads, const EvalStepObserver& observe) {
  const std::string config_path = run_dir + "/config.toml";
  if (!io::file_exists(config_path)) throw std::runtime_error(config_path + ": no config.toml (not a run directory?)");
  if (!io::file_exists(run_dir + "/checkpoint.bin"))
    throw std::runtime_error(run_dir + "/checkpoint.bin: no checkpoint to evaluate (train.checkpoint_every = 0, or the "
                             "run has not reached its first one)");
  TrainConfig cfg;
  apply_recorded_toml_file(cfg, config_path);
  cfg.train.threads = threads;
  // The run's own backend; another one is refused.
  const kernels::GemmBackend& backend = choose_run_backend(cfg.sac, recorded_backend(cfg.sac), false, run_dir);
  const kernels::ScopedGemmBackend use_backend(backend);
  Trainer t(cfg, run_dir, TrainHooks{});
  TrainedRunEval out = t.evaluate_checkpoint(env_overrides, episodes, seed, observe);
  out.backend = backend.name;
  return out;
}

TrainResult train(const TrainConfig& cfg, const std::string& out_dir, bool resume, const TrainHooks& hooks) {
  const RunRequest one{cfg, out_dir, resume};
  return train_batch(std::span(&one, 1), hooks).front();
}

std::vector<TrainResult> train_batch(std::span<const RunRequest> requests, const TrainHooks& hooks) {
  if (requests.empty()) return {};
  for (size_t k = 0; k < requests.size(); ++k)
    for (size_t j = 0; j < k; ++j)
      if (std::filesystem::weakly_canonical(requests[j].dir) == std::filesystem::weakly_canonical(requests[k].dir))
        throw std::invalid_argument("batch: run directory " + requests[k].dir + " is given twice");
  std::vector<PreparedRun> prepared;
  for (const RunRequest& r : requests) prepared.push_back(prepare_run(r.cfg, r.dir, r.resume, hooks));
  // One config but the seed: the runs share the thread pool, the backend and the schedule.
  const std::vector<std::string> may_differ = {"train.seed", "train.threads"};
  for (size_t k = 1; k < prepared.size(); ++k) {
    const ConfigDifference d = first_difference(prepared[0].cfg, prepared[k].cfg, may_differ);
    if (!d.key.empty())
      throw std::invalid_argument("batch: the runs in " + requests[0].dir + " and " + requests[k].dir +
                                  " differ in " + d.key + " (" + d.first + " vs " + d.second +
                                  "); runs batched in one process must differ only in train.seed");
  }
  for (size_t k = 1; k < prepared.size(); ++k)
    if (prepared[k].backend != prepared[0].backend)
      throw std::invalid_argument("batch: " + requests[k].dir + " trains on GEMM backend " + prepared[k].backend->name +
                                  " but " + requests[0].dir + " on " + prepared[0].backend->name +
                                  "; runs batched in one process share one backend");
  const int threads = prepared[0].cfg.train.threads;  // on resume without threads given: the run's own
  for (PreparedRun& p : prepared) p.cfg.train.threads = threads;
  const kernels::ScopedGemmBackend use_backend(*prepared[0].backend);  // for these runs only
  std::vector<std::unique_ptr<Trainer>> trainers;
  std::vector<Trainer*> to_run;
  for (size_t k = 0; k < prepared.size(); ++k) {
    PreparedRun& p = prepared[k];
    trainers.push_back(std::make_unique<Trainer>(p.cfg, requests[k].dir, hooks));
    Trainer& t = *trainers.back();
    if (!p.resume || p.restart) t.init_next_eval();
    // On resume, config.toml is brought up to date (a new budget, the backend; a pre-backend
    // run's fp32 written in) only after the checkpoint has loaded.
    if (p.resume) t.record_config(p.recorded_cfg.to_toml());
    if (t.begin(p.resume && !p.restart)) to_run.push_back(&t);
  }
  run_lockstep(to_run, trainers.front()->threads());
  std::vector<TrainResult> results;
  for (const auto& t : trainers) results.push_back(t->result());
  return results;
}

}  // namespace qmp::rl
