// What `qmp train --batch-seeds` buys: S seeds trained in one process (their learners' gradient
// steps as one parallel batch on both cores) against the same S seeds as separate processes,
// one single-thread process per core (`qmp train --seeds`, what a sweep does by default).
// Both run the built qmp binary, so both pay the same process start and config resolution, and
// the two modes of one (shape, S) run back to back.
//
// The shapes are the presets' own networks and update schedules (reacher-authors: batch 32,
// T = 5, 2 x 256 relu, 200 gradient steps per task per 1,000 env steps; maze: batch 256,
// T = 10, 2 x 256 tanh, 100 per 6,000), on budgets of one or two update rounds after a small
// warm-up buffer; the learner dominates both. Method qmp (its gate runs in the collection).
// Counters: task-updates/s over all seeds (the work is the same in both modes), and seeds/s.
//
//   build/release/bench/qmp_bench_rl --benchmark_filter=BatchSeeds --benchmark_repetitions=3
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>

namespace {

namespace fs = std::filesystem;

struct Shape {
  const char* env;
  const char* preset;
  const char* sets;        // budget and warm-up
  int n_task;
  int updates_per_seed;    // update rounds in the budget
  int grad_steps;          // per task per round
};

// reacher-authors: 100 instances, an update round every 1,000 env steps (the first once 200
// per task are in): 2 rounds.
constexpr Shape kReacher = {"reacher", "authors",
                            "--env-steps 2000 --set train.min_buffer=200 --set eval.interval=2000 "
                            "--set eval.episodes=1 --set train.checkpoint_every=0",
                            5, 2, 200};
// maze: 200 instances, an update round every 6,000 env steps: 1 round.
constexpr Shape kMaze = {"maze", "",
                         "--env-steps 6000 --set train.min_buffer=300 --set eval.interval=6000 "
                         "--set eval.episodes=1 --set train.checkpoint_every=0",
                         10, 1, 100};

std::string qmp_binary() { return std::string(QMP_BINARY_DIR) + "/qmp"; }

void run_or_throw(const std::string& cmd) {
  if (std::system(cmd.c_str()) != 0) throw std::runtime_error("failed: " + cmd);
}

void bench_seeds(benchmark::State& state, const Shape& shape, bool batched) {
  const int S = static_cast<int>(state.range(0));
  const fs::path root = fs::temp_directory_path() / ("qmp_bench_batch_seeds_" + std::to_string(::getpid()));
  const std::string seeds = "0-" + std::to_string(S - 1);
  for (auto _ : state) {
    state.PauseTiming();
    fs::remove_all(root);
    state.ResumeTiming();
    std::string cmd = qmp_binary() + " train --env " + shape.env + " --method qmp --seeds " + seeds +
                      " --threads 2 --quiet --out " + root.string() + " " + shape.sets;
    if (*shape.preset) cmd += std::string(" --preset ") + shape.preset;
    if (batched) cmd += " --batch-seeds " + std::to_string(S);
    run_or_throw(cmd + " > /dev/null");
  }
  fs::remove_all(root);
  const double task_updates = double(S) * shape.n_task * shape.updates_per_seed * shape.grad_steps;
  state.counters["task_updates_per_s"] = benchmark::Counter(task_updates, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["seeds_per_s"] = benchmark::Counter(S, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_BatchSeeds_Reacher_Batched(benchmark::State& s) { bench_seeds(s, kReacher, true); }
void BM_BatchSeeds_Reacher_Processes(benchmark::State& s) { bench_seeds(s, kReacher, false); }
void BM_BatchSeeds_Maze_Batched(benchmark::State& s) { bench_seeds(s, kMaze, true); }
void BM_BatchSeeds_Maze_Processes(benchmark::State& s) { bench_seeds(s, kMaze, false); }

// Interleaved: for each S, the batch and then the processes.
#define QMP_BATCH_SEEDS(shape, S)                                                                              \
  BENCHMARK(BM_BatchSeeds_##shape##_Batched)->Arg(S)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond); \
  BENCHMARK(BM_BatchSeeds_##shape##_Processes)->Arg(S)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond)

QMP_BATCH_SEEDS(Reacher, 1);
QMP_BATCH_SEEDS(Reacher, 4);
QMP_BATCH_SEEDS(Reacher, 10);
QMP_BATCH_SEEDS(Reacher, 20);
QMP_BATCH_SEEDS(Maze, 1);
QMP_BATCH_SEEDS(Maze, 4);
QMP_BATCH_SEEDS(Maze, 10);
QMP_BATCH_SEEDS(Maze, 20);

}  // namespace
