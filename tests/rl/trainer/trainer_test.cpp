// The trainer end to end on the built-in point task: every method completes and writes its
// run directory; the mixture rows sum to 1; the same seed gives the same progress.csv on 1 and
// 2 threads; a run interrupted after a checkpoint and resumed reproduces the uninterrupted one
// bit for bit; config errors name the key.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/run_files.hpp"
#include "kernels/gemm_backend.hpp"
#include "kernels/rng_streams.hpp"
#include "rl/build_info.hpp"
#include "rl/config/train_config.hpp"
#include "rl/io/checkpoint.hpp"
#include "rl/io/run_dir.hpp"
#include "rl/methods/method.hpp"
#include "rl/trainer/trainer.hpp"

namespace qmp::rl {
namespace {

namespace fs = std::filesystem;

std::string tmp_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("qmp_trainer_test_" + std::to_string(::getpid())) / name;
  fs::remove_all(p);
  return p.string();
}

// A small, fast point config: 4 tasks x 4 instances, tiny nets.
TrainConfig small(const std::string& method, std::vector<std::string> extra = {}) {
  std::vector<std::string> sets = {"sac.hidden=[16, 16]", "sac.batch_size=16", "train.env_steps=1600",
                                   "train.min_buffer=32",  "train.steps_per_update=8", "train.grad_steps=2",
                                   "eval.interval=400",    "eval.episodes=2",          "train.checkpoint_every=1",
                                   "dnc.distill_steps=5"};
  sets.insert(sets.end(), extra.begin(), extra.end());
  return resolve_config("point", method, "", sets);
}

using test::without_timing;

std::vector<std::vector<std::string>> rows_of(const std::string& csv) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(csv);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::string c;
    for (std::istringstream ls(line); std::getline(ls, c, ',');) cells.push_back(c);
    rows.push_back(cells);
  }
  return rows;
}

// Every method runs `config(method)` to its end and writes a complete run directory with
// `n_evals` evaluations; the mixture rows sum to 1; config.toml reads back to the config.
template <class MakeConfig>
void expect_every_method_completes(const std::string& tag, MakeConfig config, int n_task, size_t n_evals) {
  for (const MethodSpec& m : methods()) {
    const std::string dir = tmp_dir(tag + "_" + m.name);
    TrainHooks quiet;
    const TrainConfig cfg = config(m.name);
    const TrainResult r = train(cfg, dir, false, quiet);
    EXPECT_TRUE(r.finished) << tag << " " << m.name;
    EXPECT_EQ(r.env_steps, cfg.train.env_steps) << tag << " " << m.name;
    for (const char* f : {"config.toml", "progress.csv", "summary.json", "checkpoint.bin"})
      EXPECT_TRUE(fs::exists(dir + "/" + f)) << tag << " " << m.name << " " << f;
    // The run names the code that made it.
    EXPECT_NE(io::read_file(dir + "/summary.json").find("\"build_commit\": \""), std::string::npos) << tag << " " << m.name;
    const auto rows = rows_of(io::read_file(dir + "/progress.csv"));
    ASSERT_EQ(rows.size(), n_evals + 1) << tag << " " << m.name;  // header + evaluations
    const auto& h = rows[0];
    const std::string last_task = "success_task" + std::to_string(n_task - 1);
    for (const std::string col :
         {"env_steps", "success_mean", "success_task0", last_task.c_str(), "critics_over_bound", "env_steps_per_s"})
      EXPECT_NE(std::find(h.begin(), h.end(), col), h.end()) << tag << " " << m.name << " " << col;
    // No critic of these short runs runs away (rl/critic_bound.hpp), and the summary says so.
    const size_t col_over = size_t(std::find(h.begin(), h.end(), "critics_over_bound") - h.begin());
    for (size_t r = 1; r < rows.size() && col_over < h.size(); ++r)
      EXPECT_EQ(rows[r][col_over], "0") << tag << " " << m.name << " row " << r;
    const auto summary = nlohmann::json::parse(io::read_file(dir + "/summary.json"));
    EXPECT_EQ(summary.value("evaluations_with_critics_over_bound", -1), 0) << tag << " " << m.name;
    // Mixture methods: mix_i_j columns, every row of the matrix sums to 1.
    const bool has_mix = std::find(h.begin(), h.end(), "mix_0_0") != h.end();
    EXPECT_EQ(has_mix, m.mixture()) << tag << " " << m.name;
    if (has_mix)
      for (size_t r = 1; r < rows.size(); ++r)
        for (int i = 0; i < n_task; ++i) {
          double s = 0;
          for (int j = 0; j < n_task; ++j) {
            const std::string col = "mix_" + std::to_string(i) + "_" + std::to_string(j);
            s += std::stod(rows[r][std::find(h.begin(), h.end(), col) - h.begin()]);
          }
          EXPECT_NEAR(s, 1.0, 1e-12) << tag << " " << m.name << " row " << r << " task " << i;
        }
    // The resolved config reads back to the same config, with sac.precision and sac.backend
    // resolved to what ran.
    TrainConfig back, expected = cfg;
    apply_toml_file(back, dir + "/config.toml");
    const kernels::GemmBackend& ran = choose_run_backend(cfg.sac, "", false, dir);
    expected.sac.precision = kernels::precision_name(ran.precision);
    expected.sac.backend = ran.name;
    EXPECT_EQ(back.to_toml(), expected.to_toml()) << tag << " " << m.name;
  }
}

TEST(Trainer, EveryMethodCompletesOnThePointTask) {
  expect_every_method_completes("point", [](const std::string& m) { return small(m); }, 4, 4);
}

// `qmp train --env reacher` with every method (issue: the reacher works with every method of
// the QMP issue): the real 6-DoF arm and its 5 tasks, tiny nets and budget.
TEST(Trainer, EveryMethodCompletesOnTheReacher) {
  auto reacher = [](const std::string& method) {
    return resolve_config("reacher", method, "",
                          {"env.n_per_task=2", "sac.hidden=[16, 16]", "sac.batch_size=16", "train.env_steps=2000",
                           "train.min_buffer=40", "train.steps_per_update=20", "train.grad_steps=2",
                           "eval.interval=1000", "eval.episodes=1", "train.checkpoint_every=1",
                           "dnc.distill_steps=5"});
  };
  expect_every_method_completes("reacher", reacher, 5, 2);
}

// A learner whose step size makes it blow up (Adam at lr 1: the policy's log-stds leave their
// clamp, so no gradient can raise the entropy, the temperature climbs past 1e7 and the networks
// turn non-finite within a few hundred updates) keeps training, as before, but every evaluation
// after it counts each task's critic in critics_over_bound, summary.json counts those
// evaluations, and a note names them.
TEST(Trainer, CriticsThatBlowUpAreCountedAndNamed) {
  const std::string dir = tmp_dir("critic_blowup");
  std::vector<std::string> notes;
  TrainHooks hooks;
  hooks.progress = [&](const TrainProgress& p) {
    if (p.kind == TrainProgress::Kind::kNote) notes.push_back(p.text);
  };
  const TrainResult r =
      train(small("separated", {"sac.lr=1", "sac.precision=fp32", "sac.log_std_clamp=hard", "train.env_steps=3200"}),
            dir, false, hooks);
  ASSERT_TRUE(r.finished);
  const auto rows = rows_of(io::read_file(dir + "/progress.csv"));
  const auto& h = rows[0];
  const size_t col = size_t(std::find(h.begin(), h.end(), "critics_over_bound") - h.begin());
  ASSERT_LT(col, h.size());
  EXPECT_EQ(rows.back()[col], "4");  // all four tasks' critics, at the last evaluation
  int64_t flagged = 0;
  for (size_t k = 1; k < rows.size(); ++k) flagged += rows[k][col] != "0";
  ASSERT_GT(flagged, 0);
  const auto summary = nlohmann::json::parse(io::read_file(dir + "/summary.json"));
  EXPECT_EQ(summary.value("evaluations_with_critics_over_bound", -1), flagged);
  ASSERT_EQ(int64_t(notes.size()), flagged);
  EXPECT_NE(notes.back().find("critics over their bound at 3200 env steps"), std::string::npos) << notes.back();
  EXPECT_NE(notes.back().find("task 3 (mean Q1 "), std::string::npos) << notes.back();
  // The stuck policy head shows in its own columns: nearly every log-std outside the clamp.
  const size_t col_clamped = size_t(std::find(h.begin(), h.end(), "log_std_clamped_task0") - h.begin());
  ASSERT_LT(col_clamped, h.size());
  EXPECT_GT(std::stod(rows[2][col_clamped]), 0.5);
}

// sac.log_std_clamp = pass-inward changes only the backward pass at raw log-stds outside the
// clamp: a run in which none leaves it is bit for bit the hard clamp's run.
TEST(Trainer, PassInwardIsTheHardClampWhileNoLogStdLeavesIt) {
  TrainHooks quiet;
  const std::string hard = tmp_dir("clamp_hard"), inward = tmp_dir("clamp_inward");
  train(small("separated", {"sac.precision=fp32", "sac.log_std_clamp=hard"}), hard, false, quiet);
  train(small("separated", {"sac.precision=fp32", "sac.log_std_clamp=pass-inward"}), inward, false, quiet);
  const std::string csv = io::read_file(hard + "/progress.csv");
  const auto rows = rows_of(csv);
  const size_t col = size_t(std::find(rows[0].begin(), rows[0].end(), "log_std_clamped") - rows[0].begin());
  ASSERT_LT(col, rows[0].size());
  for (size_t r = 1; r < rows.size(); ++r) ASSERT_EQ(rows[r][col], "0") << "row " << r;
  EXPECT_EQ(without_timing(io::read_file(inward + "/progress.csv")), without_timing(csv));
}

// A run's files, path -> contents (evaluate_run must leave them as they are).
std::map<std::string, std::string> files_of(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out[e.path().filename().string()] = io::read_file(e.path().string());
  return out;
}

// qmp eval --run: the checkpoint's policies, evaluated on the env seed of the run's last
// evaluation, give that evaluation's row of progress.csv exactly (so it evaluates what was
// trained, as the trainer did); the run directory is not touched; env options apply over the
// run's own (the authors' success rule counts at least every success of the spec's rule, and is
// what every evaluation reports as subgoal).
TEST(Trainer, EvaluateRunReproducesTheLastEvaluationAndWritesNothing) {
  const std::string dir = tmp_dir("evaluate_run");
  const TrainConfig cfg =
      resolve_config("reacher", "qmp", "",
                     {"env.n_per_task=2", "sac.hidden=[16, 16]", "sac.batch_size=16", "train.env_steps=2000",
                      "train.min_buffer=40", "train.steps_per_update=20", "train.grad_steps=2", "eval.interval=1000",
                      "eval.episodes=3", "train.checkpoint_every=1"});
  const TrainResult r = train(cfg, dir, false);
  const auto rows = rows_of(io::read_file(dir + "/progress.csv"));
  ASSERT_EQ(rows.size(), 3u);  // header + 2 evaluations
  const auto& header = rows[0];
  const auto& last = rows.back();
  auto column = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end()) {
      ADD_FAILURE() << "progress.csv has no column " << name;
      return std::nan("");
    }
    return std::stod(last[size_t(it - header.begin())]);
  };
  const auto before = files_of(dir);
  const TrainedRunEval ev = evaluate_run(dir, {}, 3, kernels::streams::eval_env_seed(cfg.train.seed, 1), 1);
  EXPECT_EQ(ev.env_steps, r.env_steps);
  TrainConfig recorded;
  apply_toml_file(recorded, dir + "/config.toml");
  EXPECT_EQ(ev.backend, recorded.sac.backend);
  ASSERT_EQ(ev.result.tasks.size(), 5u);
  EXPECT_EQ(ev.result.mean_success, column("success_mean"));
  for (int t = 0; t < 5; ++t) {
    EXPECT_EQ(ev.result.tasks[t].episodes, 3);
    EXPECT_EQ(ev.result.tasks[t].mean_return, column("return_task" + std::to_string(t))) << "task " << t;
    EXPECT_EQ(ev.result.tasks[t].subgoal_rate, column("subgoal_task" + std::to_string(t))) << "task " << t;
    EXPECT_EQ(ev.result.tasks[t].mean_stages, column("stages_task" + std::to_string(t))) << "task " << t;
  }
  EXPECT_EQ(ev.result.mean_subgoal, column("subgoal_mean"));
  EXPECT_EQ(files_of(dir), before);

  const TrainedRunEval episode = evaluate_run(dir, {{"success", "episode"}}, 4, 9, 1);
  const TrainedRunEval subgoal = evaluate_run(dir, {{"success", "subgoal"}}, 4, 9, 1);
  EXPECT_EQ(subgoal.config.env.options.at("success"), "subgoal");
  for (int t = 0; t < 5; ++t) {
    EXPECT_GE(subgoal.result.tasks[t].successes, episode.result.tasks[t].successes) << "task " << t;
    EXPECT_EQ(subgoal.result.tasks[t].mean_return, episode.result.tasks[t].mean_return) << "task " << t;
    // Every evaluation reports the authors' rule beside its own: the same counts either way.
    EXPECT_EQ(subgoal.result.tasks[t].successes, episode.result.tasks[t].subgoal_successes) << "task " << t;
    EXPECT_EQ(subgoal.result.tasks[t].subgoal_successes, episode.result.tasks[t].subgoal_successes) << "task " << t;
    EXPECT_EQ(subgoal.result.tasks[t].mean_stages, episode.result.tasks[t].mean_stages) << "task " << t;
    EXPECT_GE(episode.result.tasks[t].mean_stages, 3.0 * episode.result.tasks[t].success_rate) << "task " << t;
    EXPECT_LE(episode.result.tasks[t].mean_stages, 3.0) << "task " << t;
  }
  // T4 ("stay") starts at its target: this run's policy does not carry the hand 5 cm away in one
  // step, so its first step already succeeds under the authors' rule.
  EXPECT_EQ(subgoal.result.tasks[4].success_rate, 1.0);
  EXPECT_EQ(files_of(dir), before);

  fs::remove(fs::path(dir) / "checkpoint.bin");
  try {
    evaluate_run(dir, {}, 1, 1, 1);
    ADD_FAILURE() << "no checkpoint: expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("checkpoint.bin"), std::string::npos) << e.what();
  }
  EXPECT_THROW(evaluate_run(dir, {{"success", "sometimes"}}, 1, 1, 1), std::exception);
}

TEST(Trainer, SameSeedSameProgressOnOneAndTwoThreads) {
  for (const std::string method : {"qmp", "shared", "dnc"}) {
    TrainHooks quiet;
    const std::string a = tmp_dir("t1_" + method), b = tmp_dir("t2_" + method);
    train(small(method, {"train.threads=1"}), a, false, quiet);
    train(small(method, {"train.threads=2"}), b, false, quiet);
    EXPECT_EQ(without_timing(io::read_file(a + "/progress.csv")), without_timing(io::read_file(b + "/progress.csv")))
        << method;
  }
}

TEST(Trainer, ResumeAfterInterruptReproducesTheUninterruptedRun) {
  for (const std::string method : {"qmp", "dnc"}) {
    TrainHooks quiet;
    const std::string full = tmp_dir("full_" + method), cut = tmp_dir("cut_" + method);
    train(small(method), full, false, quiet);
    TrainHooks stop = quiet;
    stop.stop_after_checkpoint = [](int64_t steps) { return steps >= 800; };
    const TrainResult part = train(small(method), cut, false, stop);
    EXPECT_FALSE(part.finished);
    EXPECT_FALSE(fs::exists(cut + "/summary.json"));
    // A half-written temporary next to the files must not matter (an interrupt mid-write).
    io::write_atomic(cut + "/junk.txt", "x");
    const TrainResult rest = train(TrainConfig{}, cut, true, quiet);
    EXPECT_TRUE(rest.finished);
    EXPECT_EQ(without_timing(io::read_file(full + "/progress.csv")), without_timing(io::read_file(cut + "/progress.csv")))
        << method;
    // The summary lists both sessions, the one that was cut at its checkpoint and the one that
    // resumed from it; the uninterrupted run has one.
    const nlohmann::json sessions = nlohmann::json::parse(io::read_file(cut + "/summary.json"))["sessions"];
    ASSERT_EQ(sessions.size(), 2u) << method;
    EXPECT_EQ(sessions[0]["env_steps_from"], 0);
    EXPECT_EQ(sessions[0]["env_steps_to"], part.env_steps);
    EXPECT_EQ(sessions[1]["env_steps_from"], part.env_steps);
    EXPECT_EQ(sessions[1]["env_steps_to"], 1600);
    for (const nlohmann::json& t : sessions) {
      EXPECT_EQ(t["build_commit"], build_commit());
      EXPECT_EQ(t["backend"], choose_run_backend(small(method).sac, "", false, cut).name);
      EXPECT_GE(t["threads"].get<int>(), 1);
    }
    EXPECT_EQ(nlohmann::json::parse(io::read_file(full + "/summary.json"))["sessions"].size(), 1u);
    // Resuming the finished run again changes nothing: its summary keeps the last results.
    const std::string summary = io::read_file(cut + "/summary.json");
    EXPECT_TRUE(train(TrainConfig{}, cut, true, quiet).finished);
    EXPECT_EQ(io::read_file(cut + "/summary.json"), summary) << method;
    // (progress.csv holds every evaluation's success, returns, losses and alpha, each a function
    // of the networks' weights bit for bit.)
  }
}

// A request to stop (qmp train's SIGINT/SIGTERM, polled after every batched env step): the
// first kind runs on to the next checkpoint, the second stops at once, leaving the last
// checkpoint to continue from; either resumed run ends bit for bit as the uninterrupted one.
// Without checkpoints both stop at once.
// progress.csv without the columns whose names start with one of `prefixes`.
std::string without_columns(const std::string& csv, const std::vector<std::string>& prefixes) {
  std::string out;
  std::vector<bool> keep;
  for (const auto& row : rows_of(csv)) {
    if (keep.empty())
      for (const std::string& h : row)
        keep.push_back(std::none_of(prefixes.begin(), prefixes.end(), [&](const std::string& p) { return h.rfind(p, 0) == 0; }));
    std::string line;
    for (size_t k = 0; k < row.size(); ++k)
      if (keep[k]) line += (line.empty() ? "" : ",") + row[k];
    out += line + "\n";
  }
  return out;
}

// The run's checkpoint with its stored progress.csv replaced (as an older build would have
// written it); progress.csv on disk too.
void replace_stored_progress(const std::string& dir, const std::string& csv) {
  const std::string path = dir + "/checkpoint.bin", stored = io::read_file(dir + "/progress.csv");
  std::string payload = io::open_checkpoint(io::read_file(path), path).payload;
  auto encoded = [](const std::string& text) {
    std::ostringstream os(std::ios::binary);
    io::put_string(os, text);
    return os.str();
  };
  const size_t at = payload.find(encoded(stored));
  ASSERT_NE(at, std::string::npos) << "the checkpoint does not hold progress.csv as a string";
  payload.replace(at, encoded(stored).size(), encoded(csv));
  io::write_atomic(path, io::seal_checkpoint(payload));
  io::write_atomic(dir + "/progress.csv", csv);
}

// A Reacher run begun by a build before the subgoal and stages columns keeps its own columns
// when a later build resumes it (every row as long as its header), with the values the
// uninterrupted run has in them; a column the build does not know is refused by name.
TEST(Trainer, AResumedRunKeepsTheColumnsItsProgressBeganWith) {
  const auto reacher = resolve_config("reacher", "qmp", "",
                                      {"env.n_per_task=2", "sac.hidden=[16, 16]", "sac.batch_size=16",
                                       "train.env_steps=3000", "train.min_buffer=40", "train.steps_per_update=20",
                                       "train.grad_steps=2", "eval.interval=1000", "eval.episodes=2",
                                       "train.checkpoint_every=1"});
  TrainHooks quiet;
  const std::string full = tmp_dir("columns_full"), cut = tmp_dir("columns_cut");
  train(reacher, full, false, quiet);
  const std::string full_csv = io::read_file(full + "/progress.csv");
  ASSERT_NE(full_csv.find(",subgoal_task0,"), std::string::npos);
  ASSERT_NE(full_csv.find(",stages_task4,"), std::string::npos);
  TrainHooks stop = quiet;
  stop.stop_after_checkpoint = [](int64_t steps) { return steps >= 1000; };
  ASSERT_FALSE(train(reacher, cut, false, stop).finished);
  const std::vector<std::string> newer = {"subgoal_", "stages_"};
  replace_stored_progress(cut, without_columns(io::read_file(cut + "/progress.csv"), newer));
  ASSERT_TRUE(train(TrainConfig{}, cut, true, quiet).finished);
  const std::string resumed = io::read_file(cut + "/progress.csv");
  const auto rows = rows_of(resumed);
  ASSERT_EQ(rows.size(), 4u);  // header + 3 evaluations
  for (const auto& row : rows) EXPECT_EQ(row.size(), rows[0].size());
  EXPECT_EQ(resumed.find("subgoal_"), std::string::npos);
  EXPECT_EQ(without_timing(resumed), without_timing(without_columns(full_csv, newer)));

  // A column this build does not write (renamed here) is refused, naming it.
  const std::string again = tmp_dir("columns_unknown");
  ASSERT_FALSE(train(reacher, again, false, stop).finished);
  std::string odd = io::read_file(again + "/progress.csv");
  odd.replace(odd.find("replay_min"), 10, "replay_max");
  replace_stored_progress(again, odd);
  try {
    train(TrainConfig{}, again, true, quiet);
    ADD_FAILURE() << "expected the unknown column to be refused";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'replay_max'"), std::string::npos) << e.what();
  }
}

TEST(Trainer, AStopRequestStopsAtTheNextCheckpointOrAtOnceAndTheResumeIsExact) {
  using Stop = TrainHooks::Stop;
  TrainHooks quiet;
  const std::vector<std::string> every2 = {"train.checkpoint_every=2", "train.env_steps=2400"};
  const std::string full = tmp_dir("stop_full");
  train(small("qmp", every2), full, false, quiet);
  struct Case {
    Stop request;
    int from_call;               // the request starts at this after-step call (16 env steps each)
    int64_t stops_at, checkpoint;  // evaluations every 400 env steps, checkpoints every 800
  };
  for (const Case c : {Case{Stop::kAtCheckpoint, 1, 800, 800}, Case{Stop::kAtCheckpoint, 60, 1600, 1600},
                       Case{Stop::kNow, 60, 960, 800}, Case{Stop::kNow, 3, 48, -1}}) {
    const std::string dir = tmp_dir("stop_" + std::to_string(int(c.request)) + "_" + std::to_string(c.from_call));
    TrainHooks stop = quiet;
    int calls = 0;
    stop.stop_request = [&] { return ++calls >= c.from_call ? c.request : Stop::kNo; };
    const TrainResult part = train(small("qmp", every2), dir, false, stop);
    const std::string tag = "request " + std::to_string(int(c.request)) + " from call " + std::to_string(c.from_call);
    EXPECT_TRUE(part.stopped) << tag;
    EXPECT_FALSE(part.finished) << tag;
    EXPECT_EQ(part.env_steps, c.stops_at) << tag;
    EXPECT_EQ(part.checkpoint_env_steps, c.checkpoint) << tag;
    EXPECT_FALSE(fs::exists(dir + "/summary.json")) << tag;
    const TrainResult rest = train(TrainConfig{}, dir, true, quiet);
    EXPECT_TRUE(rest.finished && !rest.stopped) << tag;
    EXPECT_EQ(without_timing(io::read_file(full + "/progress.csv")), without_timing(io::read_file(dir + "/progress.csv")))
        << tag;
  }
  const std::string no_checkpoints = tmp_dir("stop_no_checkpoints");
  TrainHooks stop = quiet;
  stop.stop_request = [] { return Stop::kAtCheckpoint; };
  const TrainResult r = train(small("qmp", {"train.checkpoint_every=0"}), no_checkpoints, false, stop);
  EXPECT_TRUE(r.stopped);
  EXPECT_EQ(r.env_steps, 16);  // the first batched env step: there is no checkpoint to wait for
  EXPECT_EQ(r.checkpoint_env_steps, -1);
}

// `--resume` without `--threads` continues on the run's own train.threads, not on every core.
TEST(Trainer, AResumeKeepsTheRunsThreadsUnlessGiven) {
  TrainHooks stop;
  stop.stop_after_checkpoint = [](int64_t) { return true; };
  for (const int given : {0, 2}) {
    const std::string dir = tmp_dir("threads_" + std::to_string(given));
    train(small("separated", {"train.threads=1"}), dir, false, stop);
    TrainConfig this_session;
    this_session.train.threads = given;
    ASSERT_TRUE(train(this_session, dir, true, TrainHooks{}).finished);
    const nlohmann::json sessions = nlohmann::json::parse(io::read_file(dir + "/summary.json"))["sessions"];
    ASSERT_EQ(sessions.size(), 2u);
    EXPECT_EQ(sessions[1]["threads"], given == 0 ? 1 : given) << "given " << given;
  }
}

// A run trained before format 4 (the fuzz seed: point, qmp, 400 env steps, format 3) extends,
// and its summary says that its first steps were made by builds it cannot name.
TEST(Trainer, AFormatThreeRunExtendsWithItsEarlierTrainingUnrecorded) {
  const std::string bytes = io::read_file(std::string(QMP_SOURCE_DIR) + "/tests/fuzz/corpus/checkpoint/point-qmp-8x8-v3.ckpt");
  std::istringstream payload(io::open_checkpoint(bytes, "seed").payload, std::ios::binary);
  const std::string dir = tmp_dir("format3");
  fs::create_directories(dir);
  io::write_atomic(dir + "/config.toml", io::get_string(payload, "seed"));  // the config it was written with
  io::write_atomic(dir + "/checkpoint.bin", bytes);
  TrainHooks extend;
  extend.resume_env_steps = 600;
  extend.allow_backend_change = true;  // the seed is bf16-avx512; a CPU without it continues in FP32
  const TrainResult r = train(TrainConfig{}, dir, true, extend);
  ASSERT_TRUE(r.finished);
  const nlohmann::json sessions = nlohmann::json::parse(io::read_file(dir + "/summary.json"))["sessions"];
  ASSERT_EQ(sessions.size(), 2u);
  EXPECT_EQ(sessions[0]["env_steps_from"], 0);
  EXPECT_EQ(sessions[0]["env_steps_to"], 400);
  EXPECT_EQ(sessions[0]["build_commit"], "unrecorded (checkpoint format 3)");
  EXPECT_EQ(sessions[0]["backend"], "bf16-avx512");
  EXPECT_FALSE(sessions[0].contains("threads"));
  EXPECT_EQ(sessions[1]["env_steps_from"], 400);
  EXPECT_EQ(sessions[1]["env_steps_to"], r.env_steps);  // 600, rounded up to whole steps of all instances
  EXPECT_EQ(sessions[1]["build_commit"], build_commit());
}

// Every bf16 backend this CPU runs: bit-identical on 1 and 2 threads, and really in bf16 (its
// progress differs from FP32's). Backends the CPU lacks are skipped, and the skip says so.
TEST(Trainer, Bf16BackendsSameProgressOnOneAndTwoThreads) {
  int ran = 0;
  for (const kernels::BackendStatus& st : kernels::gemm_backends()) {
    if (st.backend->precision != kernels::Precision::kBf16) continue;
    if (!st.available) {
      std::printf("backend %s skipped: %s\n", st.backend->name, st.why_not.c_str());
      continue;
    }
    ++ran;
    TrainHooks quiet;
    const std::string name = st.backend->name;
    const std::vector<std::string> net = {"sac.hidden=[48, 48]", "sac.precision=bf16", "sac.backend=" + name};
    const std::string a = tmp_dir("bf1_" + name), b = tmp_dir("bf2_" + name), c = tmp_dir("fp_" + name);
    auto with = [&](std::vector<std::string> extra) {
      extra.insert(extra.end(), net.begin(), net.end());
      return small("qmp", extra);
    };
    train(with({"train.threads=1"}), a, false, quiet);
    EXPECT_STREQ(kernels::active_gemm_backend().name, "fp32") << "train() must restore the caller's backend";
    train(with({"train.threads=2"}), b, false, quiet);
    train(small("qmp", {"sac.hidden=[48, 48]", "sac.precision=fp32", "train.threads=2"}), c, false, quiet);
    const std::string pa = without_timing(io::read_file(a + "/progress.csv"));
    EXPECT_EQ(pa, without_timing(io::read_file(b + "/progress.csv"))) << name;
    EXPECT_NE(pa, without_timing(io::read_file(c + "/progress.csv"))) << name << " gave FP32's results";
    TrainConfig back;
    apply_toml_file(back, a + "/config.toml");
    EXPECT_EQ(back.sac.precision, "bf16");
    EXPECT_EQ(back.sac.backend, name);
  }
  if (ran == 0) GTEST_SKIP() << "no bf16 backend on this CPU";
}

// A run trained on one backend is not silently continued on another: the error names both,
// and --allow-backend-change (hooks.allow_backend_change) continues and records the change.
TEST(Trainer, ResumeOnAnotherBackendIsRefusedUnlessAllowed) {
  const kernels::GemmBackend* bf16 = nullptr;
  try {
    bf16 = &kernels::best_gemm_backend(kernels::Precision::kBf16);
  } catch (const std::invalid_argument& e) {
    GTEST_SKIP() << e.what();
  }
  TrainHooks stop;
  stop.stop_after_checkpoint = [](int64_t steps) { return steps >= 800; };
  const std::string dir = tmp_dir("backend_change");
  train(small("qmp", {"sac.hidden=[32, 32]", "sac.precision=bf16"}), dir, false, stop);
  TrainHooks quiet;
  ::setenv("QMP_GEMM_BACKEND", "fp32", 1);
  try {
    train(TrainConfig{}, dir, true, quiet);
    ADD_FAILURE() << "resumed on another backend without being asked to";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(std::string("trained on GEMM backend '") + bf16->name + "'"), std::string::npos) << what;
    EXPECT_NE(what.find("asks for 'fp32'"), std::string::npos) << what;
    EXPECT_NE(what.find("--allow-backend-change"), std::string::npos) << what;
  }
  // The refused resume left config.toml as it was.
  TrainConfig before;
  apply_toml_file(before, dir + "/config.toml");
  EXPECT_EQ(before.sac.backend, bf16->name);
  quiet.allow_backend_change = true;
  TrainConfig this_session;
  this_session.train.threads = 2;  // the session's threads are not the run's record
  const TrainResult rest = train(this_session, dir, true, quiet);
  ::unsetenv("QMP_GEMM_BACKEND");
  EXPECT_TRUE(rest.finished);
  TrainConfig back;
  apply_toml_file(back, dir + "/config.toml");
  EXPECT_EQ(back.sac.backend, "fp32");
  EXPECT_EQ(back.sac.precision, "fp32");
  EXPECT_EQ(back.train.threads, before.train.threads);
}

// config.toml must read back as the config, whatever characters an env option holds.
TEST(TrainConfig, TomlRoundTripKeepsEveryCharacterOfAStringOption) {
  TrainConfig c = resolve_config("point", "qmp", "", {});
  const std::string odd = "a \"quoted\" \\ back\tslash\nnew line\x01\x7f end";
  c.env.options["note"] = odd;
  TrainConfig back;
  apply_toml(back, c.to_toml(), "round trip");
  EXPECT_EQ(back.env.options.at("note"), odd);
  EXPECT_EQ(back.to_toml(), c.to_toml());
}

// A recorded config.toml that lacks a key whose default has changed since is read with the value
// the builds that wrote it used (runs from before sac.log_std_clamp existed trained with the hard
// clamp); one that has the key keeps it; a new config gets today's default.
TEST(TrainConfig, RecordedConfigsReadMissingKeysWithTheDefaultsTheyWereTrainedWith) {
  const TrainConfig fresh = resolve_config("point", "qmp", "", {});
  EXPECT_EQ(fresh.sac.log_std_clamp, "pass-inward");
  const std::string old = test::config_without_log_std_clamp(fresh.to_toml());
  ASSERT_NE(fresh.to_toml().find("log_std_clamp = "), std::string::npos);
  ASSERT_EQ(old.find("log_std_clamp"), std::string::npos);
  TrainConfig as_recorded, as_preset;
  apply_recorded_toml(as_recorded, old, "old config.toml");
  apply_toml(as_preset, old, "old config.toml");
  EXPECT_EQ(as_recorded.sac.log_std_clamp, "hard");
  EXPECT_EQ(as_preset.sac.log_std_clamp, "pass-inward");
  TrainConfig recent;
  apply_recorded_toml(recent, fresh.to_toml(), "recent config.toml");
  EXPECT_EQ(recent.to_toml(), fresh.to_toml());
}

// The same for an env option: a new manipulation config records env.joint_limits = "soft" (the
// family's default since 2026-12-25); one recorded without it was trained on the inelastic stop.
// Other families get no such option.
TEST(TrainConfig, ManipulationRunsRecordTheirJointLimitsAndOlderOnesReadAsTheStop) {
  const TrainConfig fresh = resolve_config("manipulation", "qmp", "", {});
  EXPECT_EQ(fresh.env.options.at("joint_limits"), "soft");
  ASSERT_NE(fresh.to_toml().find("joint_limits = \"soft\""), std::string::npos);
  const std::string old = test::config_without_key(fresh.to_toml(), "joint_limits = ");
  ASSERT_EQ(old.find("joint_limits"), std::string::npos);
  TrainConfig as_recorded;
  apply_recorded_toml(as_recorded, old, "old config.toml");
  EXPECT_EQ(as_recorded.env.options.at("joint_limits"), "stop");
  EXPECT_EQ(recorded_default("env.joint_limits", "manipulation"), "stop");
  EXPECT_EQ(recorded_default("env.joint_limits", "maze"), "");
  TrainConfig recent;
  apply_recorded_toml(recent, fresh.to_toml(), "recent config.toml");
  EXPECT_EQ(recent.env.options.at("joint_limits"), "soft");
  const TrainConfig point = resolve_config("point", "qmp", "", {});
  EXPECT_FALSE(point.env.options.contains("joint_limits"));
  TrainConfig point_recorded;
  apply_recorded_toml(point_recorded, point.to_toml(), "point config.toml");
  EXPECT_FALSE(point_recorded.env.options.contains("joint_limits"));
}

TEST(TrainConfig, ErrorsNameTheKeyAndTheExpectation) {
  auto message = [](const std::vector<std::string>& sets) {
    try {
      resolve_config("point", "qmp", "", sets);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message({"sac.batchsize=3"}).find("sac.batchsize"), std::string::npos);
  EXPECT_NE(message({"sac.batchsize=3"}).find("unknown key"), std::string::npos);
  EXPECT_NE(message({"sac.batch_size=0"}).find("sac.batch_size"), std::string::npos);
  EXPECT_NE(message({"sac.batch_size=0"}).find("expected"), std::string::npos);
  EXPECT_NE(message({"sac.lr=fast"}).find("sac.lr"), std::string::npos);
  EXPECT_NE(message({"qswitch.score=best"}).find("sampled, mean"), std::string::npos);
  EXPECT_NE(message({"eval.episodes=2.5"}).find("an integer"), std::string::npos);
  EXPECT_NE(message({"nosection.x=1"}).find("nosection"), std::string::npos);
  EXPECT_NE(message({"batch_size"}).find("KEY=VALUE"), std::string::npos);
  try {
    resolve_config("point", "qmpp", "", {});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("unknown method 'qmpp'"), std::string::npos);
  }
  // Overrides land; the method's preset table applies (shared widens its network).
  const TrainConfig c = resolve_config("point", "shared", "", {"sac.batch_size=64", "qswitch.hold=3"});
  EXPECT_EQ(c.sac.batch_size, 64);
  EXPECT_EQ(c.qswitch.hold, 3);
  EXPECT_EQ(c.sac.hidden, (std::vector<int>{64, 64}));
  // Every preset parses for every method.
  for (const char* env : {"maze", "reacher", "point"})
    for (const MethodSpec& m : methods()) EXPECT_NO_THROW(resolve_config(env, m.name, "", {})) << env << " " << m.name;
  for (const char* env : {"maze", "reacher"})
    for (const MethodSpec& m : methods()) EXPECT_NO_THROW(resolve_config(env, m.name, "authors", {})) << env << " " << m.name;
}

}  // namespace
}  // namespace qmp::rl
