// Many seeds in one process (train_batch, `qmp train --batch-seeds`): each seed's run directory
// must end exactly as its standalone run leaves it: the same config.toml (but its thread count), the
// same progress.csv and summary.json but for the timings, and so the same state_hash (every
// network block, every replay buffer, the gate's stream). Standalone runs use 1 thread, the
// batches 2, so the thread count is varied too. Interrupted batches, with their seeds stopped at
// different points, resume to the same end.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include "common/run_files.hpp"
#include "rl/io/run_dir.hpp"
#include "rl/trainer/trainer.hpp"

namespace qmp::rl {
namespace {

namespace fs = std::filesystem;
using test::summary_without_timing;
using test::without_timing;

std::string dir_of(const std::string& name) {
  return (fs::temp_directory_path() / ("qmp_batch_seeds_test_" + std::to_string(::getpid())) / name).string();
}
std::string tmp_dir(const std::string& name) {
  fs::remove_all(dir_of(name));
  return dir_of(name);
}

// Tiny nets and budgets; every stage runs (updates, evaluations, checkpoints, distillation).
TrainConfig tiny(const std::string& env, const std::string& method, uint64_t seed, int threads) {
  std::vector<std::string> sets = {"sac.hidden=[16, 16]", "sac.batch_size=16", "train.grad_steps=2",
                                   "train.checkpoint_every=1", "dnc.distill_steps=5", "eval.episodes=2",
                                   "train.seed=" + std::to_string(seed), "train.threads=" + std::to_string(threads)};
  if (env == "point") {
    sets.insert(sets.end(), {"train.env_steps=1600", "train.min_buffer=32", "train.steps_per_update=8",
                             "eval.interval=400"});
  } else {  // reacher, maze: 2 instances per task
    sets.insert(sets.end(), {"env.n_per_task=2", "train.env_steps=2000", "train.min_buffer=40",
                             "train.steps_per_update=20", "eval.interval=1000", "eval.episodes=1"});
  }
  return resolve_config(env, method, "", sets);
}

void expect_same_run(const std::string& alone, const std::string& batched, const std::string& what) {
  EXPECT_EQ(test::config_without_threads(io::read_file(alone + "/config.toml")),
            test::config_without_threads(io::read_file(batched + "/config.toml")))
      << what;
  EXPECT_EQ(without_timing(io::read_file(alone + "/progress.csv")),
            without_timing(io::read_file(batched + "/progress.csv")))
      << what;
  EXPECT_EQ(summary_without_timing(io::read_file(alone + "/summary.json")),
            summary_without_timing(io::read_file(batched + "/summary.json")))
      << what;
}

// Each seed alone, on 1 thread, into <tag>_alone<s>; returns the directories.
std::vector<std::string> standalone_runs(const std::string& tag, const std::string& env, const std::string& method,
                                         const std::vector<uint64_t>& seeds) {
  std::vector<std::string> dirs;
  for (uint64_t s : seeds) {
    dirs.push_back(tmp_dir(tag + "_alone" + std::to_string(s)));
    EXPECT_TRUE(train(tiny(env, method, s, 1), dirs.back(), false).finished);
  }
  return dirs;
}

std::vector<RunRequest> batch_requests(const std::string& tag, const std::string& env, const std::string& method,
                                       const std::vector<uint64_t>& seeds, bool resume = false) {
  std::vector<RunRequest> runs;
  for (uint64_t s : seeds) {
    const std::string name = tag + "_batch" + std::to_string(s);
    runs.push_back({tiny(env, method, s, 2), resume ? dir_of(name) : tmp_dir(name), false});
  }
  if (resume)
    for (RunRequest& r : runs) {
      r.resume = true;
      r.cfg = TrainConfig{};
      r.cfg.train.threads = 2;
    }
  return runs;
}

TEST(BatchSeeds, EachSeedOfABatchIsItsStandaloneRun) {
  const std::vector<uint64_t> seeds = {3, 4, 5};
  for (const std::string method : {"qmp", "separated", "shared", "dnc", "qmp-multihead"}) {
    const auto alone = standalone_runs("point_" + method, "point", method, seeds);
    const auto runs = batch_requests("point_" + method, "point", method, seeds);
    const auto results = train_batch(runs);
    ASSERT_EQ(results.size(), seeds.size());
    for (size_t k = 0; k < seeds.size(); ++k) {
      EXPECT_TRUE(results[k].finished) << method;
      expect_same_run(alone[k], runs[k].dir, method + " seed " + std::to_string(seeds[k]));
    }
    // The seeds did differ from each other (the identity above is not a constant).
    EXPECT_NE(without_timing(io::read_file(runs[0].dir + "/progress.csv")),
              without_timing(io::read_file(runs[1].dir + "/progress.csv")))
        << method;
  }
}

// The real envs: the articulated reacher and the Box2D maze.
TEST(BatchSeeds, ReacherAndMazeBatchesAreTheirStandaloneRuns) {
  const std::vector<uint64_t> seeds = {0, 1};
  for (const std::string env : {"reacher", "maze"}) {
    const auto alone = standalone_runs(env, env, "qmp", seeds);
    const auto runs = batch_requests(env, env, "qmp", seeds);
    train_batch(runs);
    for (size_t k = 0; k < seeds.size(); ++k) expect_same_run(alone[k], runs[k].dir, env + " seed " + std::to_string(k));
  }
}

// kill -9 of a batch leaves its seeds at different checkpoints (each writes its own); the
// resumed batch runs each from where it is, and each ends as its standalone run.
TEST(BatchSeeds, ABatchInterruptedAtDifferentPointsPerSeedResumesExactly) {
  const std::vector<uint64_t> seeds = {7, 8, 9};
  for (const std::string method : {"qmp", "dnc"}) {
    const auto alone = standalone_runs("cut_" + method, "point", method, seeds);
    // The hook runs after each checkpoint of each seed in turn (seed 7, 8, 9 at 400, then at
    // 800, ...): stop seed 7 at its first checkpoint and seed 8 at its second; 9 finishes.
    int calls = 0;
    TrainHooks stop;
    stop.stop_after_checkpoint = [&calls](int64_t) {
      ++calls;
      return calls == 1 || calls == 4;  // 7 at 400; then 8 and 9 at 800: 8 stops
    };
    const auto runs = batch_requests("cut_" + method, "point", method, seeds);
    const auto part = train_batch(runs, stop);
    EXPECT_FALSE(part[0].finished);
    EXPECT_FALSE(part[1].finished);
    EXPECT_TRUE(part[2].finished);
    EXPECT_EQ(part[0].env_steps, 400);
    EXPECT_EQ(part[1].env_steps, 800);
    const auto rest = train_batch(batch_requests("cut_" + method, "point", method, seeds, true));
    for (size_t k = 0; k < seeds.size(); ++k) {
      EXPECT_TRUE(rest[k].finished) << method;
      expect_same_run(alone[k], runs[k].dir, method + " seed " + std::to_string(seeds[k]));
    }
  }
}

TEST(BatchSeeds, RunsThatDifferInMoreThanTheSeedAreRefused) {
  std::vector<RunRequest> runs = {{tiny("point", "qmp", 0, 2), tmp_dir("differ0"), false},
                                  {tiny("point", "qmp", 1, 2), tmp_dir("differ1"), false}};
  runs[1].cfg.sac.lr = 0.007;
  try {
    train_batch(runs);
    ADD_FAILURE() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sac.lr"), std::string::npos) << e.what();
  }
  runs[1] = {tiny("point", "qmp", 1, 2), runs[0].dir, false};
  try {
    train_batch(runs);
    ADD_FAILURE() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("given twice"), std::string::npos) << e.what();
  }
  // Nothing was trained by either refused batch.
  EXPECT_EQ(io::run_state(runs[0].dir), io::RunState::kEmpty);
}

}  // namespace
}  // namespace qmp::rl
