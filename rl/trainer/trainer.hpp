// The one training loop every method runs (METHODS.md; ARCHITECTURE.md "One training
// iteration"). A method only picks the network variant, the behaviour gate and the extra
// actor-loss terms; the loop is the same list of timed stages for all of them:
//
//   per batched env step (n_env = n_task x n_per_task instances):
//     policy inference + Q-switch   gate.act(obs) -> actions, choice per instance
//     simulation                    env.step(actions)
//     replay                        valid transitions -> their task's buffer (blow-ups dropped)
//   every K env steps per task, once every buffer holds min_buffer:
//     updates                       G gradient steps for every task (shared: G x n_task)
//     (dnc) distillation            every distill_every of training
//   every eval.interval env steps (total over tasks):
//     evaluation                    deterministic pi_i, eval.episodes per task -> progress.csv
//     checkpoint                    every train.checkpoint_every evaluations
//
// Resume is exact: at each checkpoint the env is rebuilt from (seed, segment) and reset, in the
// uninterrupted run too, so the env state after a checkpoint is a function of the counters
// that the checkpoint holds (the batch interface has no state save). Episodes running at a
// checkpoint are cut there (their transitions are stored as non-terminal, so they bootstrap).
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "kernels/gemm_backend.hpp"
#include "rl/config/train_config.hpp"
#include "rl/eval.hpp"
#include "sim/registry.hpp"

namespace qmp::rl {

struct TrainResult {
  double final_success_mean = 0;
  std::vector<double> final_success;  // (n_task)
  int64_t env_steps = 0;
  double wall_s = 0;
  int evaluations = 0;
  bool finished = false;  // false when stopped by a hook
  bool stopped = false;   // stopped by a hook (qmp train: a signal), not at its budget
  int64_t checkpoint_env_steps = -1;  // the last checkpoint, what --resume continues from (-1: none)
};

// Where a stopped run stands, in the words every front end uses: "at its checkpoint at N env
// steps: <resume> continues it", "at N env steps, before its first checkpoint: <resume> starts it
// again", or "at N env steps: <resume> continues from its checkpoint at M env steps".
std::string where_stopped(const TrainResult& r, std::string_view resume);

// What a run reports as it goes. The trainer prints nothing itself: the caller's sink decides
// where reports go (a terminal, a log file, a sweep's status line, nowhere).
struct TrainProgress {
  enum class Kind {
    kStart,       // text: what starts (env, method, seed, instances, threads, backend)
    kStep,        // between evaluations, at most every half second per run
    kEvaluation,  // after each evaluation
    kFinished,    // the run reached its budget (also when it was there already: text says so)
    kNote,        // text: something the user should know (a lock taken over, a backend change)
  };
  Kind kind = Kind::kStep;
  std::string dir, text, env, method;
  uint64_t seed = 0;
  int64_t env_steps = 0, env_steps_total = 0;
  double success = 0;          // the last evaluation's mean success
  double env_steps_per_s = 0;  // over the last 10 minutes of this session
  double eta_s = 0;            // NaN when unknown
};
using ProgressSink = std::function<void(const TrainProgress&)>;

struct TrainHooks {
  ProgressSink progress;  // null: silent
  // Called after each checkpoint with the env steps so far; returning true stops the run there
  // (tests use it to simulate an interrupt).
  std::function<bool(int64_t env_steps)> stop_after_checkpoint;
  // Polled after every batched env step (qmp train: SIGINT/SIGTERM). kAtCheckpoint stops the
  // run at its next checkpoint, so nothing is lost; kNow stops it at once, and --resume then
  // continues from its last checkpoint. Without checkpoints, both stop at once.
  enum class Stop { kNo, kAtCheckpoint, kNow };
  std::function<Stop()> stop_request;
  // The rule of qmp train and qmp.train: the first request stops at the checkpoint, the next at once.
  static Stop stop_after(int requests) {
    return requests <= 0 ? Stop::kNo : requests == 1 ? Stop::kAtCheckpoint : Stop::kNow;
  }
  int64_t resume_env_steps = 0;  // with resume: a new total (0: keep the run's own)
  // With resume: continue on this machine's backend when the run's own (sac.backend in its
  // config.toml and checkpoint) cannot run here or QMP_GEMM_BACKEND asks for another. The rest
  // of the run then differs from an uninterrupted one; without this, such a resume is refused.
  bool allow_backend_change = false;
};

// The GEMM backend a run uses (kernels/gemm_backend.hpp) from sac.precision and sac.backend;
// on resume, `recorded` is the run's own backend name ("" for a fresh run) and a different
// choice is refused unless `allow_change`. Errors name both backends.
const kernels::GemmBackend& choose_run_backend(const SacSection& sac, const std::string& recorded, bool allow_change,
                                               const std::string& run_dir);

// Trains with cfg into out_dir (created), on cfg.train.threads threads (0: the OpenMP default;
// no process-wide setting is changed). resume: continue from out_dir/checkpoint.bin, with
// out_dir/config.toml as the config (cfg is then only used for train.threads; 0 keeps the run's
// own).
TrainResult train(const TrainConfig& cfg, const std::string& out_dir, bool resume, const TrainHooks& hooks = {});

// A trained run's deterministic policies, as its checkpoint holds them, evaluated read-only
// (`qmp eval --run`): `episodes` per task on the run's env with env_overrides over its
// env.<option>s (another success rule or arm, say), the env's reset noise from `seed`, on the
// run's own GEMM backend and `threads` threads (0: the OpenMP default). Nothing in run_dir is
// written. Throws naming the file when config.toml or checkpoint.bin is missing or unreadable.
struct TrainedRunEval {
  EvalResult result;
  int64_t env_steps = 0;     // of the checkpoint
  std::string backend;       // the GEMM backend it ran on
  TrainConfig config;        // the run's config.toml, env_overrides applied (train.threads: this evaluation's)
};
TrainedRunEval evaluate_run(const std::string& run_dir, const sim::EnvOptions& env_overrides, int episodes,
                            uint64_t seed, int threads = 0, const EvalStepObserver& observe = {});

// One run of a batch: its config and directory.
struct RunRequest {
  TrainConfig cfg;
  std::string dir;
  bool resume = false;
};

// Several seeds of one config in one process (`qmp train --batch-seeds`): the runs step in
// lockstep on one thread pool, their collection steps run side by side, and the gradient steps
// of the seeds' learners run as parallel batches (Sac::update_together), a few seeds at a time so
// that their units fill whole rounds of one unit per thread. Each run's random
// streams are its own, so each run directory ends exactly as train() alone would leave it
// (tests/rl/trainer/batch_seeds_test.cpp). The configs must be the same but for train.seed
// (resumed runs: their config.toml), and the batch runs on the first request's
// train.threads. Results are in request order.
std::vector<TrainResult> train_batch(std::span<const RunRequest> runs, const TrainHooks& hooks = {});

// The resolved config: defaults < preset for env (variant "authors" etc. via preset name) <
// its [method.<method>] table < sets. preset: "" for <env>.toml, else a preset name or path.
TrainConfig resolve_config(const std::string& env, const std::string& method, const std::string& preset,
                           const std::vector<std::string>& sets);

}  // namespace qmp::rl
