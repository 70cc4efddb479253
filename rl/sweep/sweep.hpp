// `qmp sweep`: a grid of runs from one spec. The spec expands into cells (env x method x grid
// point x seed); each cell is an ordinary run directory that `qmp train` writes, so a cell's
// state is read off its directory, and the sweep itself holds no state that a kill can lose.
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "rl/config/train_config.hpp"

namespace qmp::rl::sweep {

struct SweepSpec {
  std::vector<std::string> envs, methods;
  std::vector<uint64_t> seeds;
  int64_t env_steps = 0;
  std::string preset;                                             // as --preset; "" for the default
  // [set] and [grid] in key order (TOML tables have no order), so a spec's cells do not depend on
  // how its lines are arranged.
  std::vector<std::string> sets;                                       // KEY=VALUE for every cell
  std::vector<std::pair<std::string, std::vector<std::string>>> grid;  // KEY -> values
};

// Seeds written as text, as `qmp train --seeds` and a spec's `seeds = "..."` take them: "A-B"
// (inclusive), "A", or a comma list of those ("0-4,7"). Each is a whole number in [0, 2^63)
// (a TOML integer); at most kMaxSeeds in all, none twice. Throws std::invalid_argument saying
// what was expected.
inline constexpr uint64_t kMaxSeeds = 100000;
std::vector<uint64_t> parse_seed_list(const std::string& text);

// Parses a sweep spec (TOML); `source` names it in errors, which name the key and what was
// expected. Keys: envs, methods, seeds ([0, 1] or "0-19"), env_steps, preset, [set], [grid].
SweepSpec parse_sweep_spec(const std::string& toml_text, const std::string& source);
SweepSpec load_sweep_spec(const std::string& path);

struct Cell {
  std::string env, method;
  uint64_t seed = 0;
  std::vector<std::string> point;  // this cell's grid point, KEY=VALUE
  std::vector<std::string> sets;   // its --set overrides: the spec's [set], then the point
  std::string dir;                 // relative to the sweep's --out: env/method[/point]/seed<s>
  std::string id;                  // 16 hex digits from the resolved config (less budget and threads)
  TrainConfig config;              // resolved: what `qmp train` starts the cell with
};

// Every cell of the spec, in a stable order (env, method, grid point, seed). Resolves each
// cell's config, so a bad key or value fails here, before anything runs.
std::vector<Cell> expand(const SweepSpec& spec);

// The order a sweep starts its cells in: seed by seed, every env, method and grid point's first
// seed before any one's second (expand's order within a seed), so a sweep stopped early holds
// about as many seeds of each method and the comparison stays balanced. Indices into `cells`.
std::vector<size_t> start_order(const std::vector<Cell>& cells);

enum class CellState { kPending, kInterrupted, kRunning, kDone };
const char* state_name(CellState s);
struct CellStatus {
  CellState state = CellState::kPending;
  int64_t env_steps = 0;  // summary.json's when finished, else the last evaluation's (progress.csv), also while running
  bool finished = false;  // summary.json exists (at env_steps)
};
// The state of a cell's run directory for a budget: done when finished at (or beyond) the
// budget; running while a trainer holds its lock; interrupted when a run is there to resume
// (including a finished one whose budget grew); else pending.
CellStatus cell_status(const std::string& run_dir, int64_t budget);

// Where a cell's run directory was started with another config than the spec now gives the cell
// (the spec was edited, or a run copied in from elsewhere): the first field of its config.toml
// that differs, outside what a sweep may change (the budget, the threads, and the backend and an
// "auto" precision, which the trainer's resume checks itself). An empty key when they agree or
// the directory holds no run yet. Throws if config.toml cannot be read.
ConfigDifference cell_config_difference(const Cell& cell, const std::string& run_dir);

// The env steps of a run's last evaluation (progress.csv's last row), 0 if there is none.
int64_t last_evaluation_steps(const std::string& run_dir);

// The env steps a sweep's cells have computed since it started, for its rate, from each cell's
// last evaluation as read now and then. A resumed cell starts again from its checkpoint, which
// can lie before its last evaluation: its count falls back, and the steps it computes again
// count again. So only each cell's advances add up; its progress alone made a resumed sweep's
// rate negative ("-9973 env steps/s").
class StepsComputed {
 public:
  explicit StepsComputed(std::vector<int64_t> steps_at_start) : last_(std::move(steps_at_start)) {}
  void observe(size_t cell, int64_t steps) {
    total_ += std::max<int64_t>(0, steps - last_.at(cell));
    last_[cell] = steps;
  }
  int64_t total() const { return total_; }

 private:
  std::vector<int64_t> last_;  // each cell's steps when last observed
  int64_t total_ = 0;
};

}  // namespace qmp::rl::sweep
