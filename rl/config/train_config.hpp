// The training configuration: one typed struct per section, filled from TOML (a preset per
// env in rl/presets/) and from `--set key=value`, every key validated, and written back out
// complete as a run's config.toml.
//
// Layers, later ones win: the built-in defaults below < preset tables < the preset's
// [method.<name>] table for the chosen method < --set overrides. An unknown key, a value of the
// wrong type or out of range throws std::invalid_argument naming the source, the key and what
// was expected.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace qmp::rl {

struct EnvSection {
  std::string name = "point";                  // env family (sim/registry.hpp)
  int n_per_task = 8;                          // env instances per task (n_env = n_task x this)
  std::map<std::string, std::string> options;  // family options, e.g. env.maze = PATH
};

struct TrainSection {
  std::string method = "qmp";  // see rl/methods/method.hpp
  uint64_t seed = 0;
  int64_t env_steps = 100000;    // total over all tasks
  int min_buffer = 3000;         // per task: updates start once every task's buffer holds this
  int steps_per_update = 600;    // K: env steps per task between updates
  int grad_steps = 100;          // G: gradient steps per task per update (shared: x n_task)
  int64_t replay_capacity = 1000000;  // per task
  int checkpoint_every = 1;      // evaluations between checkpoints (0: never)
  int threads = 0;               // 0: the OpenMP default
};

struct SacSection {
  std::vector<int> hidden = {256, 256};
  std::string activation = "tanh";  // tanh | relu
  int batch_size = 256;             // per task
  double lr = 3e-4;                 // actor, critics and temperature
  double gamma = 0.99;
  double polyak_keep = 0.995;
  double init_log_alpha = 0.0;
  // The policy's log-std clamp [-20, 2] in the backward pass: pass-inward (a raw log-std outside
  // it gets the gradient that points back inside; kernels/tanh_gaussian.hpp) | hard (none, so a
  // head can stick above the top: docs/RESULTS.md "Learner failures"; the default until 2026-12-25).
  std::string log_std_clamp = "pass-inward";
  // Precision of the network products (kernels/gemm_backend.hpp): fp32 | bf16 | auto (see
  // kAutoPrecision), and the backend that computes them: auto (the fastest of that precision on
  // this CPU) or a backend name. A run's config.toml records the resolved pair, e.g. bf16 /
  // bf16-avx512, and resuming on another backend is refused unless asked for.
  std::string precision = "auto";
  std::string backend = "auto";
};

// What sac.precision = "auto" means where the CPU has it (else fp32): bf16, whose learning
// matched FP32's on the point task and the Reacher, every interval overlapping (docs/RESULTS.md,
// "bf16 against FP32").
inline constexpr const char* kAutoPrecision = "bf16";

struct EvalSection {
  int64_t interval = 20000;  // env steps (total over tasks) between evaluations
  int episodes = 10;         // per task, deterministic own policy
};

struct QSwitchSection {
  std::string score = "sampled";  // sampled (the paper) | mean (the authors' code)
  std::string critic = "min";     // min: min(Q1, Q2) | q1: Q1 only (the authors' code)
  int warmup = 0;                 // updates (iterations) during which pi_i collects alone
  int hold = 1;                   // steps the chosen policy is kept
  std::vector<std::vector<double>> domain;  // (n_task x n_task) QMP-Domain weights; empty: uniform
};

struct DncSection {
  double beta = 1e-3;             // KL coefficient
  std::string kl_states = "mixed";  // mixed: batch columns drawn across all tasks' batches | own
  double distill_every = 0.1;     // fraction of training between distillations (dnc only)
  int distill_steps = 500;        // minibatch steps per distillation
};

struct TrainConfig {
  EnvSection env;
  TrainSection train;
  SacSection sac;
  EvalSection eval;
  QSwitchSection qswitch;
  DncSection dnc;

  // Throws naming the field and the accepted range.
  void validate() const;
  // The complete config as TOML text (config.toml).
  std::string to_toml() const;
  // Every key (dotted) that --set accepts, for help texts and errors.
  static std::vector<std::string> keys();
};

// Where two configs differ: the first field (dotted key) and its value in each, as TOML.
struct ConfigDifference {
  std::string key, first, second;
};
// The first difference outside the `ignored` keys, or an empty key when they agree.
ConfigDifference first_difference(const TrainConfig& a, const TrainConfig& b, const std::vector<std::string>& ignored);

// Applies a TOML document (a preset or a config.toml). `source` names it in errors. When
// `method` is non-empty, the document's [method.<method>] table is applied after the rest;
// other [method.*] tables are skipped.
void apply_toml(TrainConfig& cfg, const std::string& toml_text, const std::string& source,
                const std::string& method = "");
void apply_toml_file(TrainConfig& cfg, const std::string& path, const std::string& method = "");
// Applies a run's recorded config (its config.toml, or a checkpoint's copy). A key it lacks is
// read with the default of the builds that wrote it (kRecordedDefaults), not today's, so an
// older run resumes, evaluates and is checked against a sweep as it was trained.
void apply_recorded_toml(TrainConfig& cfg, const std::string& toml_text, const std::string& source);
void apply_recorded_toml_file(TrainConfig& cfg, const std::string& path);
// The value a recorded config lacking `dotted_key` (e.g. sac.log_std_clamp) was trained with, as
// config.toml spells it unquoted; "" for a key whose default has not changed. env_name: the
// recorded env family, for env options (env.joint_limits of a manipulation run: "stop").
std::string recorded_default(const std::string& dotted_key, const std::string& env_name = "");
// Writes out the env family options whose default matters to a run's results (a manipulation
// run's env.joint_limits = "soft"), so that config.toml records them and a recorded config
// lacking one can be read as the older build that wrote it (recorded_default).
void complete_env_options(TrainConfig& cfg);
// Applies one `key=value` override; value is TOML (1e-3, [256, 256], true) or a bare string.
void apply_set(TrainConfig& cfg, const std::string& key_eq_value);

// Where presets live: $QMP_PRESET_DIR, else the data root's presets/ (sim/io/data_path.hpp:
// $QMP_DATA_DIR, else share/qmp of the build tree or install prefix). Throws if none exists.
std::string preset_dir();
// Path of the preset for env (and variant, e.g. "authors": maze-authors.toml).
std::string preset_path(const std::string& env, const std::string& variant = "");

}  // namespace qmp::rl
