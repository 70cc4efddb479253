// qmp report's reading and grouping of run directories: synthetic runs with known curves, the
// statistics taken at the right evaluation, the common-evaluation rule, the mixture average and
// the errors for bad input. (The statistics themselves: tests/rl/stats/rliable_test.cpp.)
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "rl/io/report.hpp"

namespace qmp::rl::io {
namespace {

namespace fs = std::filesystem;

class ReportRuns : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("qmp_report_test_" + std::to_string(::getpid()) + "_" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  // A run directory of env "toy" with its config.toml; the caller writes progress.csv.
  fs::path make_run_dir(const std::string& method, int seed) {
    const fs::path d = root_ / method / ("seed" + std::to_string(seed));
    fs::create_directories(d);
    std::ofstream(d / "config.toml") << "[env]\nname = \"toy\"\n\n[train]\nmethod = \"" << method << "\"\nseed = " << seed
                                     << "\n";
    return d;
  }

  // A run of 2 tasks evaluated at 10k, 20k, ...: task t's success at row k is rows[k][t].
  std::string write_run(const std::string& method, int seed, const std::vector<std::vector<double>>& rows,
                        bool mixture = false, bool finished = true, const std::string& summary = "{}\n") {
    const fs::path d = make_run_dir(method, seed);
    std::ofstream csv(d / "progress.csv");
    csv << "env_steps,success_mean,success_task0,success_task1" << (mixture ? ",mix_0_0,mix_0_1,mix_1_0,mix_1_1" : "")
        << ",wall_s\n";
    for (size_t k = 0; k < rows.size(); ++k) {
      csv << (k + 1) * 10000 << "," << (rows[k][0] + rows[k][1]) / 2 << "," << rows[k][0] << "," << rows[k][1];
      if (mixture) csv << "," << (k == 0 ? "0.5,0.5,0.5,0.5" : "1,0,0.2,0.8");
      csv << "," << 10.0 * (k + 1) << "\n";
    }
    if (finished) std::ofstream(d / "summary.json") << summary;
    return d.string();
  }

  ReportOptions quick() const {
    ReportOptions o;
    o.bootstrap.reps = 500;
    return o;
  }

  fs::path root_;
};

TEST_F(ReportRuns, StatisticsAtTheLastCommonEvaluation) {
  write_run("qmp", 0, {{0, 0}, {0.5, 0.2}, {1.0, 0.4}}, true);
  write_run("qmp", 1, {{0, 0}, {0.3, 0.0}, {0.9, 0.6}}, true);
  write_run("separated", 0, {{0, 0}, {0.1, 0.0}, {0.2, 0.1}});
  write_run("separated", 1, {{0, 0}, {0.0, 0.1}});  // shorter: the common evaluations end at 20k
  const std::vector<RunCurve> runs = find_runs({root_.string()});
  ASSERT_EQ(runs.size(), 4u);
  const std::vector<EnvReport> rep = build_report(runs, quick());
  ASSERT_EQ(rep.size(), 1u);
  const EnvReport& e = rep[0];
  EXPECT_EQ(e.env, "toy");
  EXPECT_EQ(e.n_task, 2);
  EXPECT_EQ(e.at_steps, 20000);
  EXPECT_EQ(e.steps, (std::vector<int64_t>{10000, 20000}));
  ASSERT_EQ(e.methods.size(), 2u);
  const MethodReport& q = e.methods[0];
  EXPECT_EQ(q.method, "qmp");
  // At 20k: qmp's scores {0.5, 0.2; 0.3, 0.0}: mean 0.25, IQM of {0, .2, .3, .5} = 0.25.
  EXPECT_DOUBLE_EQ(q.final_point.mean.estimate, 0.25);
  EXPECT_DOUBLE_EQ(q.final_point.iqm.estimate, 0.25);
  EXPECT_DOUBLE_EQ(q.per_task_final[0].estimate, 0.4);
  EXPECT_DOUBLE_EQ(q.per_task_final[1].estimate, 0.1);
  EXPECT_LE(q.final_point.mean.lo, 0.25);
  EXPECT_GE(q.final_point.mean.hi, 0.25);
  // AUC over 10k..20k: the mean of the two evaluations per run and task.
  EXPECT_DOUBLE_EQ(q.auc.mean.estimate, 0.125);
  // Mixture: rows 0 and 1 (up to 20k) of both runs.
  ASSERT_EQ(q.mixture.size(), 4u);
  EXPECT_DOUBLE_EQ(q.mixture[0], 0.75);
  EXPECT_DOUBLE_EQ(q.mixture[1], 0.25);
  EXPECT_DOUBLE_EQ(q.mixture[2], 0.35);
  EXPECT_TRUE(e.methods[1].mixture.empty());
  // qmp against separated by default. Task 0: {.5, .3} vs {.1, 0}: 1; task 1: {.2, 0} vs {0, .1}: 2.5/4.
  ASSERT_EQ(e.improvements.size(), 1u);
  EXPECT_EQ(e.improvements[0].x, "qmp");
  EXPECT_EQ(e.improvements[0].y, "separated");
  EXPECT_DOUBLE_EQ(e.improvements[0].p.estimate, (1.0 + 2.5 / 4) / 2);
  // AUC: qmp {.25, .1; .15, 0} against separated {.05, 0; 0, .05}: task 0: 1; task 1: (2 + .5) / 4.
  EXPECT_DOUBLE_EQ(e.improvements[0].p_auc.estimate, (1.0 + 2.5 / 4) / 2);
  auto has_note = [&](const std::string& text) {
    for (const std::string& n : e.notes)
      if (n.find(text) != std::string::npos) return true;
    return false;
  };
  EXPECT_TRUE(has_note("the statistics use 20k"));
  EXPECT_TRUE(has_note("qmp: 2 runs; bootstrap intervals over fewer than 5 runs are too narrow"));
  // The IQM first reaches 0.2 at 20k.
  ReportOptions o = quick();
  o.threshold = 0.2;
  EXPECT_EQ(build_report(runs, o)[0].methods[0].steps_to_threshold, std::optional<int64_t>(20000));

  const std::string md = format_markdown(rep, quick());
  EXPECT_NE(md.find("## toy: success at 20k env steps (2 tasks)"), std::string::npos) << md;
  EXPECT_NE(md.find("| qmp | 2 | 0.250 ["), std::string::npos) << md;
  EXPECT_NE(md.find("| qmp | separated | 0.81"), std::string::npos) << md;
  EXPECT_NE(md.find("| not judged: fewer than 5 runs |"), std::string::npos) << md;  // 2 runs per method here
  const std::string csv = format_csv(rep);
  EXPECT_NE(csv.find("toy,qmp,mean,20000,,0.25,"), std::string::npos) << csv;
  const std::string json = format_json(rep, quick());
  EXPECT_NE(json.find("\"at_steps\": 20000"), std::string::npos);
}

TEST_F(ReportRuns, VerdictOnTheProbabilityOfImprovementNeedsFiveRuns) {
  for (int seed = 0; seed < 5; ++seed) {
    write_run("qmp", seed, {{0.8 + 0.02 * seed, 0.9}});
    write_run("separated", seed, {{0.1 * seed, 0.2}});
  }
  const std::string md = format_markdown(build_report(find_runs({root_.string()}), quick()), quick());
  EXPECT_NE(md.find("| qmp | separated | 1.000 [1.000, 1.000] | qmp better (CI above 0.5) |"), std::string::npos) << md;
}

TEST_F(ReportRuns, AtStepsMustBeACommonEvaluation) {
  write_run("qmp", 0, {{0, 0}, {0.5, 0.5}, {1, 1}});
  write_run("separated", 0, {{0, 0}, {0.5, 0.5}, {1, 1}});
  const auto runs = find_runs({root_.string()});
  ReportOptions o = quick();
  o.at_steps = 10000;
  const auto rep = build_report(runs, o);
  EXPECT_EQ(rep[0].at_steps, 10000);
  EXPECT_EQ(rep[0].steps.size(), 1u);
  o.at_steps = 15000;
  try {
    build_report(runs, o);
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--at-steps 15000"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("10000, 20000, 30000"), std::string::npos) << e.what();
  }
}

TEST_F(ReportRuns, BadInputIsNamed) {
  EXPECT_THROW(find_runs({(root_ / "nowhere").string()}), std::invalid_argument);
  fs::create_directories(root_ / "empty");
  EXPECT_THROW(find_runs({(root_ / "empty").string()}), std::invalid_argument);
  const std::string d = write_run("qmp", 0, {{0, 0}});
  std::ofstream(d + "/progress.csv", std::ios::app) << "20000,0.5,zero,1,20\n";
  try {
    find_runs({d});
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("line 3, column success_task0: expected a number, got 'zero'"), std::string::npos)
        << e.what();
  }
  const std::string d2 = write_run("separated", 0, {{0, 0}});
  std::ofstream(d2 + "/progress.csv", std::ios::app) << "20000,0.5\n";
  EXPECT_THROW(find_runs({d2}), std::runtime_error);
  ReportOptions o = quick();
  fs::remove_all(root_);
  write_run("qmp", 0, {{0, 0}});
  o.compare = {{"qmp", "dnc"}};
  EXPECT_THROW(build_report(find_runs({root_.string()}), o), std::invalid_argument);
}

// The window (the last share of the budget): each task's success averaged over its evaluations,
// and the runs whose policy changed between them, tested from the run's eval.episodes: a task
// that flips all-or-nothing is flagged, a steady one is not, a run whose config lacks
// eval.episodes (or whose rates are not whole counts of it) is untested.
TEST_F(ReportRuns, TheWindowFlagsAPolicyThatChangesBetweenEvaluations) {
  const std::vector<double> flips = {0, 1, 0, 1, 0, 1, 0, 1, 0, 1}, steady = {0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.4, 0.6, 0.5, 0.5};
  auto rows_of = [](const std::vector<double>& t0, const std::vector<double>& t1) {
    std::vector<std::vector<double>> rows;
    for (size_t k = 0; k < t0.size(); ++k) rows.push_back({t0[k], t1[k]});
    return rows;
  };
  auto add_episodes = [](const std::string& dir, const std::string& value) {
    std::ofstream(fs::path(dir) / "config.toml", std::ios::app) << "\n[eval]\nepisodes = " << value << "\n";
  };
  add_episodes(write_run("qmp", 0, rows_of(flips, steady)), "10");
  add_episodes(write_run("qmp", 1, rows_of(std::vector<double>(10, 1.0), std::vector<double>(10, 0.5))), "10");
  write_run("separated", 0, rows_of(flips, steady));  // no eval.episodes recorded
  add_episodes(write_run("separated", 1, rows_of(std::vector<double>(10, 0.55), steady)), "10");  // 5.5 of 10: not counts
  const std::vector<RunCurve> runs = find_runs({root_.string()});
  EXPECT_EQ(runs[0].eval_episodes, 10);
  EXPECT_EQ(runs[2].eval_episodes, 0);

  ReportOptions o = quick();
  o.window = 0.5;  // 50k < steps <= 100k: the last 5 evaluations
  const std::vector<EnvReport> rep = build_report(runs, o);
  const EnvReport& e = rep[0];
  EXPECT_EQ(e.window_steps, (std::vector<int64_t>{60000, 70000, 80000, 90000, 100000}));
  const MethodReport& q = e.methods[0];
  // Task 0 over the window: seed 0 {1, 0, 1, 0, 1} (mean 0.6), seed 1 all 1.
  EXPECT_DOUBLE_EQ(q.per_task_window[0].estimate, 0.8);
  EXPECT_DOUBLE_EQ(q.per_task_window[1].estimate, 0.5);
  EXPECT_EQ(q.window_tested, (std::vector<int>{2, 2}));
  EXPECT_EQ(q.window_changed, (std::vector<int>{1, 0}));
  const MethodReport& sep = e.methods[1];
  EXPECT_EQ(sep.window_tested, (std::vector<int>{0, 1}));  // seed 1's task 1 (0.4-0.6 of 10) is counts
  EXPECT_EQ(sep.window_changed, (std::vector<int>{0, 0}));
  const std::string md = format_markdown(rep, o);
  EXPECT_NE(md.find("Over the last 50% of the budget (5 evaluations, 60k to 100k env steps)"), std::string::npos) << md;
  EXPECT_NE(md.find("| qmp | 0.800 [0.600, 1.000], 1/2 changed | 0.500 [0.500, 0.500], 0/2 changed |"), std::string::npos)
      << md;
  EXPECT_NE(md.find(", untested | "), std::string::npos) << md;
  EXPECT_NE(md.find("0/1 changed (1 untested)"), std::string::npos) << md;
  // Its aggregates and P(X > Y): qmp's window scores {0.6, 0.5; 1, 0.5}, separated's {0.6, 0.5; 0.55, 0.5}.
  EXPECT_DOUBLE_EQ(q.window.mean.estimate, (0.8 + 0.5) / 2);
  ASSERT_TRUE(e.improvements[0].p_window.has_value());
  // Task 0: qmp {0.6, 1} against {0.6, 0.55}: a tie and three wins; task 1: all ties.
  EXPECT_DOUBLE_EQ(e.improvements[0].p_window->estimate, ((0.5 + 1 + 1 + 1) / 4 + 0.5) / 2);
  EXPECT_NE(md.find("| last 50% (IQM) | last 50% (mean) |"), std::string::npos) << md;
  EXPECT_NE(md.find("| P(X > Y), last 50% | at this confidence |"), std::string::npos) << md;
  EXPECT_NE(format_csv(rep).find("toy,qmp,window_task0,100000,,0.8,"), std::string::npos);
  EXPECT_NE(format_csv(rep).find("toy,qmp>separated,window_probability_of_improvement,100000,,"), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(format_json(rep, o));
  EXPECT_EQ(j["envs"][0]["methods"][0]["window"]["changed"], nlohmann::json::array({1, 0}));

  // The default window, the last 20% of 100k, holds 2 evaluations: too few, and a note says so.
  const EnvReport short_window = build_report(runs, quick())[0];
  EXPECT_TRUE(short_window.window_steps.empty());
  EXPECT_TRUE(short_window.methods[0].per_task_window.empty());
  EXPECT_FALSE(short_window.improvements[0].p_window.has_value());
  EXPECT_TRUE(std::any_of(short_window.notes.begin(), short_window.notes.end(), [](const std::string& n) {
    return n.find("the last 20% of 100k holds 2 evaluations; the window statistics need 3") != std::string::npos;
  }));
  o.window = 0;
  EXPECT_EQ(format_markdown(build_report(runs, o), o).find("Over the last"), std::string::npos);
  o.window = 1.5;
  EXPECT_THROW(build_report(runs, o), std::invalid_argument);

  // A malformed eval.episodes names the file and the field.
  add_episodes((root_ / "separated" / "seed0").string(), "ten");
  try {
    find_runs({root_.string()});
    FAIL() << "expected an error";
  } catch (const std::runtime_error& err) {
    EXPECT_NE(std::string(err.what()).find("config.toml: [eval] episodes: expected a whole number >= 1, got 'ten'"),
              std::string::npos) << err.what();
  }
}

// --group-by: one method trained two ways becomes two groups named by the config value, and a
// run lacking the key is an error naming its config.toml.
TEST_F(ReportRuns, GroupByAConfigValueSplitsAMethod) {
  for (int seed = 0; seed < 2; ++seed)
    for (const char* precision : {"fp32", "bf16"}) {
      const std::string d = write_run(std::string("qmp_") + precision, seed, {{0.1, 0.2}, {0.5 + 0.1 * seed, 0.6}});
      std::ofstream(d + "/config.toml") << "[env]\nname = \"toy\"\n\n[train]\nmethod = \"qmp\"\nseed = " << seed
                                        << "\n\n[sac]\nprecision = \"" << precision << "\"\n";
    }
  std::vector<RunCurve> runs = find_runs({root_.string()});
  group_runs_by(runs, "sac.precision");
  ReportOptions o = quick();
  o.compare = {{"qmp/bf16", "qmp/fp32"}};
  const auto reports = build_report(runs, o);
  ASSERT_EQ(reports.size(), 1u);
  std::vector<std::string> names;
  for (const auto& m : reports[0].methods) names.push_back(m.method);
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"qmp/bf16", "qmp/fp32"}));
  for (const auto& m : reports[0].methods) EXPECT_EQ(m.runs.size(), 2u) << m.method;
  write_run("separated", 0, {{0, 0}, {0, 0}});  // its config.toml has no [sac] precision
  runs = find_runs({root_.string()});
  try {
    group_runs_by(runs, "sac.precision");
    FAIL() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("separated/seed0/config.toml: no sac.precision"), std::string::npos) << e.what();
  }
  EXPECT_THROW(group_runs_by(runs, "precision"), std::invalid_argument);
  EXPECT_THROW(group_runs_by(runs, "sac.precision,"), std::invalid_argument);
  EXPECT_THROW(group_runs_by(runs, "sac.precision,,env.name"), std::invalid_argument);
}

// --group-by on a key whose default changed: a run from before the key existed is grouped by the
// value it trained with (the hard clamp), not today's default, and not refused.
TEST_F(ReportRuns, GroupByReadsARunFromBeforeTheKeyWithItsRecordedDefault) {
  for (const char* clamp : {"", "pass-inward", "hard"}) {
    const std::string d = write_run(std::string("qmp_") + (*clamp ? clamp : "old"), 0, {{0.1, 0.2}});
    std::ofstream(d + "/config.toml") << "[env]\nname = \"toy\"\n\n[train]\nmethod = \"qmp\"\nseed = 0\n\n[sac]\nlr = 0.001\n"
                                      << (*clamp ? std::string("log_std_clamp = \"") + clamp + "\"\n" : "");
  }
  std::vector<RunCurve> runs = find_runs({root_.string()});
  group_runs_by(runs, "sac.log_std_clamp");
  std::map<std::string, int> count;
  for (const RunCurve& r : runs) ++count[r.method];
  EXPECT_EQ(count, (std::map<std::string, int>{{"qmp/hard", 2}, {"qmp/pass-inward", 1}}));
}

// The same for an env option: a manipulation run from before env.joint_limits trained on the
// inelastic stop; another family's run without it has no such value and is refused.
TEST_F(ReportRuns, GroupByReadsAnOldManipulationRunAsTrainedOnTheStop) {
  for (const char* limits : {"", "soft", "stop"}) {
    const std::string d = write_run(std::string("qmp_") + (*limits ? limits : "old"), 0, {{0.1, 0.2}});
    std::ofstream(d + "/config.toml") << "[env]\nname = \"manipulation\"\n"
                                      << (*limits ? std::string("joint_limits = \"") + limits + "\"\n" : "")
                                      << "\n[train]\nmethod = \"qmp\"\nseed = 0\n";
  }
  std::vector<RunCurve> runs = find_runs({root_.string()});
  group_runs_by(runs, "env.joint_limits");
  std::map<std::string, int> count;
  for (const RunCurve& r : runs) ++count[r.method];
  EXPECT_EQ(count, (std::map<std::string, int>{{"qmp/soft", 1}, {"qmp/stop", 2}}));
  const std::string d = write_run("maze_run", 0, {{0.1, 0.2}});
  std::ofstream(d + "/config.toml") << "[env]\nname = \"maze\"\n\n[train]\nmethod = \"qmp\"\nseed = 0\n";
  runs = find_runs({root_.string()});
  EXPECT_THROW(group_runs_by(runs, "env.joint_limits"), std::runtime_error);
}

// --group-by with several keys (a sweep's two-key grid): a value each, in the keys' order.
TEST_F(ReportRuns, GroupByTwoKeysSplitsByBoth) {
  for (int seed = 0; seed < 2; ++seed)
    for (const char* score : {"mean", "sampled"})
      for (int warmup : {0, 375}) {
        const std::string d = write_run(fmt::format("qmp_{}_{}", score, warmup), seed, {{0.1, 0.2}, {0.5, 0.6}});
        std::ofstream(d + "/config.toml") << "[env]\nname = \"toy\"\n\n[train]\nmethod = \"qmp\"\nseed = " << seed
                                          << "\n\n[qswitch]\nscore = \"" << score << "\"\nwarmup = " << warmup << "\n"
                                          << (warmup == 0 ? "\n[sac]\nlr = 0.001\n" : "");  // sac.lr in half the runs
      }
  std::vector<RunCurve> runs = find_runs({root_.string()});
  group_runs_by(runs, "qswitch.score,qswitch.warmup");
  std::map<std::string, int> count;
  for (const RunCurve& r : runs) ++count[r.method];
  EXPECT_EQ(count, (std::map<std::string, int>{{"qmp/mean/0", 2}, {"qmp/mean/375", 2}, {"qmp/sampled/0", 2},
                                               {"qmp/sampled/375", 2}}));
  runs = find_runs({root_.string()});
  try {
    group_runs_by(runs, "qswitch.score,sac.lr");
    FAIL() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("config.toml: no sac.lr"), std::string::npos) << e.what();
  }
  for (const RunCurve& r : runs) EXPECT_EQ(r.method, "qmp") << "a failed grouping renames no run, not even those with sac.lr";
}

// --tasks: the report over a subset equals, bit for bit, the report of runs that only ever had
// those tasks (the same bootstrap draws), with the env's task indices as labels.
TEST_F(ReportRuns, ATaskSubsetIsReportedAsIfTheRunsHadOnlyThoseTasks) {
  for (int seed = 0; seed < 5; ++seed) {
    write_run("qmp", seed, {{0.1 * seed, 0.5}, {0.2 * seed, 0.9 - 0.1 * seed}}, true);
    write_run("separated", seed, {{0.0, 0.1 * seed}, {0.05 * seed, 0.2 + 0.1 * seed}});
  }
  std::vector<RunCurve> runs = find_runs({root_.string()});
  select_tasks(runs, {1});
  // The same curves of task 1 alone, as a one-task env.
  std::vector<RunCurve> alone = find_runs({root_.string()});
  for (RunCurve& r : alone) {
    for (std::vector<double>& row : r.success) row = {row[1]};
    r.n_task = r.env_tasks = 1;
    r.task_ids = {0};
    r.mixture.clear();
  }
  const auto sub = build_report(runs, quick()), ref = build_report(alone, quick());
  ASSERT_EQ(sub[0].methods.size(), 2u);
  EXPECT_EQ(sub[0].n_task, 1);
  EXPECT_EQ(sub[0].env_tasks, 2);
  EXPECT_EQ(sub[0].task_ids, std::vector<int>{1});
  for (size_t m = 0; m < 2; ++m) {
    const MethodReport &a = sub[0].methods[m], &b = ref[0].methods[m];
    for (auto [x, y] : {std::pair{a.final_point.iqm, b.final_point.iqm}, {a.final_point.mean, b.final_point.mean},
                        {a.auc.mean, b.auc.mean}, {a.per_task_final[0], b.per_task_final[0]}}) {
      EXPECT_EQ(x.estimate, y.estimate);
      EXPECT_EQ(x.lo, y.lo);
      EXPECT_EQ(x.hi, y.hi);
    }
    EXPECT_TRUE(a.mixture.empty());  // a row subset of the mixture is not a mixture
  }
  // qmp's task-1 scores at 20k: 0.9, 0.8, 0.7, 0.6, 0.5 (mean 0.7); separated's 0.2-0.6 (0.4).
  EXPECT_NEAR(sub[0].methods[0].final_point.mean.estimate, 0.7, 1e-12);
  EXPECT_NEAR(sub[0].methods[1].final_point.mean.estimate, 0.4, 1e-12);
  EXPECT_EQ(sub[0].improvements[0].p.estimate, ref[0].improvements[0].p.estimate);
  const std::string md = format_markdown(sub, quick());
  EXPECT_NE(md.find("## toy: success at 20k env steps (tasks 1 of 2)"), std::string::npos) << md;
  EXPECT_NE(md.find("| method | task 1 |"), std::string::npos) << md;
  EXPECT_NE(md.find("tasks 1 of the env's 2 only (--tasks)"), std::string::npos) << md;
  EXPECT_NE(format_csv(sub).find("toy,qmp,task1,20000,"), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(format_json(sub, quick()));
  EXPECT_EQ(j["envs"][0]["task_ids"], nlohmann::json::array({1}));
  EXPECT_EQ(j["envs"][0]["title"], "toy (tasks 1 of 2)");  // the figures' title (tools/plot_report.py)
  ReportOptions subgoal = quick();
  subgoal.score = "subgoal";
  EXPECT_EQ(nlohmann::json::parse(format_json(sub, subgoal))["envs"][0]["title"], "toy (tasks 1 of 2), authors' success rule");
  EXPECT_EQ(j["envs"][0]["env_tasks"], 2);

  // Order as given; a task the env lacks is named with the run.
  std::vector<RunCurve> both = find_runs({root_.string()});
  select_tasks(both, {1, 0});
  EXPECT_EQ(build_report(both, quick())[0].task_ids, (std::vector<int>{1, 0}));
  std::vector<RunCurve> bad = find_runs({root_.string()});
  try {
    select_tasks(bad, {0, 2});
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("seed0: env toy has no task 2 (its tasks: 0-1)"), std::string::npos) << e.what();
  }
}

// summary.json's sessions name the builds; groups trained by different builds are noted.
// Runs that record stages completed (the Reacher's stages_task<t>) get a per-task stages table at
// the report point: each task's mean over runs; a method with a run lacking them gets none.
TEST_F(ReportRuns, StagesCompletedAreReportedPerTaskWhenEveryRunHasThem) {
  auto staged = [&](const std::string& method, int seed, double s0, double s1) {
    const fs::path d = make_run_dir(method, seed);
    std::ofstream(d / "progress.csv") << "env_steps,success_task0,success_task1,stages_task0,stages_task1\n"
                                      << "10000,0,0,0,0\n20000,0.5,0," << s0 << "," << s1 << "\n";
    std::ofstream(d / "summary.json") << "{}\n";
  };
  staged("qmp", 0, 3.0, 1.0);
  staged("qmp", 1, 2.0, 0.5);
  write_run("separated", 0, {{0, 0}, {0.1, 0.0}});  // no stages columns
  const auto runs = find_runs({root_.string()});
  ASSERT_EQ(runs[0].stages.size(), 2u);
  const std::vector<EnvReport> rep = build_report(runs, quick());
  const MethodReport& q = rep[0].methods[0];
  ASSERT_EQ(q.method, "qmp");
  ASSERT_EQ(q.per_task_stages.size(), 2u);
  EXPECT_DOUBLE_EQ(q.per_task_stages[0].estimate, 2.5);
  EXPECT_DOUBLE_EQ(q.per_task_stages[1].estimate, 0.75);
  EXPECT_TRUE(rep[0].methods[1].per_task_stages.empty());
  const std::string md = format_markdown(rep, quick());
  const size_t table = md.find("Stages completed per episode at 20k");
  ASSERT_NE(table, std::string::npos) << md;
  EXPECT_NE(md.find("| qmp | 2.500 [", table), std::string::npos) << md.substr(table);
  EXPECT_EQ(md.find("| separated |", table), md.find("| separated |", md.find("Sample efficiency")));
  EXPECT_NE(format_csv(rep).find("toy,qmp,stages_task1,20000,,0.75,"), std::string::npos);
  // A task subset keeps its stages.
  std::vector<RunCurve> sub = runs;
  select_tasks(sub, {1});
  EXPECT_EQ(sub[0].stages.back(), std::vector<double>{1.0});
}

// The learner's series (alpha, entropy, their product, mean Q1) are each run's progress.csv
// values averaged over the runs at each evaluation; an interval without a gradient step (its
// columns hold zeros) counts for no run, and a method with a run lacking the columns has none.
TEST_F(ReportRuns, LearnerSeriesAverageTheRunsThatMadeUpdates) {
  // (alpha, entropy, qf1) at 20k and 30k; seed 2 makes its first update only after 20k.
  auto learning = [&](int seed, int64_t grad_at_20k, std::vector<double> at20, std::vector<double> at30) {
    const fs::path d = make_run_dir("qmp", seed);
    std::ofstream(d / "progress.csv") << "env_steps,grad_steps,success_task0,success_task1,alpha,entropy,qf1_values\n"
                                      << "10000,0,0,0,0,0,0\n"
                                      << "20000," << grad_at_20k << ",0.5,0," << at20[0] << "," << at20[1] << ","
                                      << at20[2] << "\n"
                                      << "30000,200,1,0.5," << at30[0] << "," << at30[1] << "," << at30[2] << "\n";
    std::ofstream(d / "summary.json") << "{}\n";
  };
  learning(0, 100, {0.5, 1.0, 2.0}, {0.25, -1.0, 1.0});
  learning(1, 100, {0.3, 2.0, 4.0}, {0.15, 0.0, 3.0});
  learning(2, 0, {0.0, 0.0, 0.0}, {0.20, 2.0, -1.0});
  write_run("separated", 0, {{0, 0}, {0.1, 0.0}, {0.2, 0.1}});  // no learner columns
  const std::vector<RunCurve> runs = find_runs({root_.string()});
  ASSERT_EQ(runs[0].learner.size(), 3u);
  EXPECT_TRUE(std::isnan(runs[0].learner[0][0]));  // no update before the first evaluation
  EXPECT_TRUE(std::isnan(runs[2].learner[1][3]));
  EXPECT_DOUBLE_EQ(runs[0].learner[1][2], 0.5);    // alpha x entropy
  EXPECT_TRUE(runs[3].learner.empty());
  const std::vector<EnvReport> rep = build_report(runs, quick());
  const MethodReport& q = rep[0].methods[0];
  ASSERT_EQ(q.learner_curves.size(), kLearnerSeries.size());
  for (const auto& series : q.learner_curves) {
    ASSERT_EQ(series.size(), 3u);
    EXPECT_TRUE(std::isnan(series[0].estimate));
  }
  // 20k: seeds 0 and 1 only; 30k: all three.
  EXPECT_DOUBLE_EQ(q.learner_curves[0][1].estimate, 0.4);
  EXPECT_DOUBLE_EQ(q.learner_curves[1][1].estimate, 1.5);
  EXPECT_DOUBLE_EQ(q.learner_curves[2][1].estimate, (0.5 + 0.6) / 2);  // the mean of the products
  EXPECT_DOUBLE_EQ(q.learner_curves[3][1].estimate, 3.0);
  EXPECT_NEAR(q.learner_curves[0][2].estimate, 0.2, 1e-15);
  EXPECT_NEAR(q.learner_curves[2][2].estimate, (-0.25 + 0.0 + 0.4) / 3, 1e-15);
  for (const auto& series : q.learner_curves) {
    EXPECT_LE(series[2].lo, series[2].estimate);
    EXPECT_GE(series[2].hi, series[2].estimate);
    EXPECT_LT(series[2].lo, series[2].hi);  // three different runs: a CI of some width
  }
  EXPECT_TRUE(rep[0].methods[1].learner_curves.empty());
  const nlohmann::json j = nlohmann::json::parse(format_json(rep, quick()));
  const nlohmann::json& jq = j["envs"][0]["methods"][0];
  EXPECT_TRUE(jq["learner"]["alpha"][0]["estimate"].is_null());  // NaN is written as null
  EXPECT_DOUBLE_EQ(jq["learner"]["qf1_values"][1]["estimate"].get<double>(), 3.0);
  EXPECT_TRUE(j["envs"][0]["methods"][1]["learner"].is_null());
  EXPECT_NE(format_csv(rep).find("toy,qmp,learner_entropy,20000,,1.5,"), std::string::npos);
  // A task subset drops them: they are means over all tasks.
  std::vector<RunCurve> sub = runs;
  select_tasks(sub, {1});
  EXPECT_TRUE(sub[0].learner.empty());
  EXPECT_TRUE(build_report(sub, quick())[0].methods[0].learner_curves.empty());
}

// A run whose critic went over its soft-return bound (progress.csv critics_over_bound) is named
// in a note with the evaluations it was over at, up to the report's point; a malformed count is
// refused naming the line; runs without the column (older builds) have none.
TEST_F(ReportRuns, CriticsOverTheirBoundAreNamedInANote) {
  auto run = [&](const std::string& method, int seed, const std::vector<int>& over) {
    const fs::path d = make_run_dir(method, seed);
    std::ofstream csv(d / "progress.csv");
    csv << "env_steps,success_task0,success_task1,critics_over_bound\n";
    for (size_t k = 0; k < over.size(); ++k) csv << (k + 1) * 10000 << ",0.5,0.5," << over[k] << "\n";
    std::ofstream(d / "summary.json") << "{}\n";
  };
  run("shared", 0, {0, 0, 0, 0});
  run("shared", 3, {0, 1, 1, 0});
  run("shared", 4, {0, 0, 0, 2});
  write_run("separated", 0, {{0, 0}, {0.1, 0.0}, {0.2, 0.1}, {0.3, 0.2}});  // no such column
  const std::vector<RunCurve> runs = find_runs({root_.string()});
  ASSERT_EQ(runs.size(), 4u);  // by path: separated, then shared seeds 0, 3, 4
  EXPECT_TRUE(runs[0].critics_over_bound.empty());
  EXPECT_EQ(runs[2].critics_over_bound, (std::vector<int>{0, 1, 1, 0}));
  auto notes_of = [&](const ReportOptions& opt) {
    const std::vector<EnvReport> rep = build_report(runs, opt);
    std::string all;
    for (const std::string& n : rep[0].notes) all += n + "\n";
    return all;
  };
  const std::string at_end = notes_of(quick());
  EXPECT_NE(at_end.find("shared: a critic was above the largest soft return its rewards allow (overestimating or "
                        "diverging) at 3 evaluations of 2 runs (seed 3 at 20k-30k; seed 4 at 40k;"),
            std::string::npos)
      << at_end;
  EXPECT_EQ(at_end.find("separated: a critic"), std::string::npos) << at_end;
  ReportOptions at30 = quick();
  at30.at_steps = 30000;
  const std::string early = notes_of(at30);
  EXPECT_NE(early.find("at 2 evaluations of 1 run (seed 3 at 20k-30k;"), std::string::npos) << early;
  // A count that is not a whole number >= 0 is refused, naming the file, line and column.
  RunCurve r;
  try {
    parse_progress_csv("env_steps,success_task0,critics_over_bound\n10000,0.5,-1\n", "p.csv", r);
    ADD_FAILURE() << "expected a negative count to be refused";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("p.csv: line 2, column critics_over_bound"), std::string::npos) << e.what();
  }
}

TEST_F(ReportRuns, BuildsComeFromTheSummaryAndADifferenceIsNoted) {
  const std::string two_sessions =
      R"({"build_commit": "bbb", "sessions": [{"env_steps_from": 0, "env_steps_to": 10000, "build_commit": "aaa",
          "backend": "bf16-avx512"}, {"env_steps_from": 10000, "env_steps_to": 20000, "build_commit": "bbb",
          "backend": "bf16-avx512"}]})";
  write_run("qmp", 0, {{0, 0}, {1, 1}}, false, true, two_sessions);
  write_run("qmp", 1, {{0, 0}, {1, 1}}, false, true, R"({"build_commit": "aaa"})");  // before sessions were kept
  write_run("separated", 0, {{0, 0}, {1, 1}}, false, true, two_sessions);
  write_run("separated", 1, {{0, 0}, {1, 1}}, false, true, R"({"build_commit": "aaa", "blowups": 3})");
  const std::vector<RunCurve> runs = find_runs({root_.string()});
  EXPECT_EQ(runs[0].blowups, -1);  // not in that summary
  EXPECT_EQ(runs[3].blowups, 3);
  EXPECT_EQ(runs[0].builds, (std::vector<std::string>{"aaa (bf16-avx512)", "bbb (bf16-avx512)"}));
  const std::string aaa_alone = "aaa (the last build; sessions not recorded)";
  EXPECT_EQ(runs[1].builds, std::vector<std::string>{aaa_alone});
  auto rep = build_report(runs, quick());
  EXPECT_EQ(rep[0].methods[0].builds, (std::vector<std::string>{"aaa (bf16-avx512)", aaa_alone, "bbb (bf16-avx512)"}));
  const std::string md = format_markdown(rep, quick());
  EXPECT_NE(md.find("| aaa (bf16-avx512); " + aaa_alone + "; bbb (bf16-avx512) |"), std::string::npos) << md;
  EXPECT_EQ(md.find("different builds"), std::string::npos) << md;  // both methods had the same builds
  EXPECT_NE(md.find("separated: 3 env instance blow-ups in 1 run (each instance was reset"), std::string::npos) << md;
  EXPECT_NE(md.find("| - | aaa (bf16-avx512);"), std::string::npos) << md;  // a run's count unknown: the sum is too
  write_run("separated", 1, {{0, 0}, {1, 1}}, false, true, R"({"build_commit": "ccc"})");
  EXPECT_NE(format_markdown(build_report(find_runs({root_.string()}), quick()), quick()).find("different builds"),
            std::string::npos);
  write_run("separated", 2, {{0, 0}, {1, 1}}, false, true, "{}");
  EXPECT_EQ(find_runs({(root_ / "separated" / "seed2").string()})[0].builds, std::vector<std::string>{"unrecorded"});
}

TEST(RunSummary, MalformedFieldsAreNamed) {
  auto error_of = [](const std::string& json) {
    RunCurve r;
    try {
      parse_run_summary(json, "s.json", r);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(error_of("[1]"), "s.json: expected a JSON object");
  EXPECT_EQ(error_of(R"({"sessions": 3})"), "s.json: sessions: expected an array");
  EXPECT_EQ(error_of(R"({"sessions": [1]})"), "s.json: sessions[0]: expected an object");
  EXPECT_EQ(error_of(R"({"sessions": [{"build_commit": 7}]})"), "s.json: sessions[0].build_commit: expected a string");
  EXPECT_EQ(error_of(R"({"build_commit": null})"), "s.json: build_commit: expected a string");
  EXPECT_EQ(error_of(R"({"blowups": -2})"), "s.json: blowups: expected a whole number >= 0");
  EXPECT_EQ(error_of(R"({"blowups": 1.5})"), "s.json: blowups: expected a whole number >= 0");
  EXPECT_NE(error_of("{\"a\": ").find("s.json: not JSON: "), std::string::npos);
  EXPECT_EQ(error_of(R"({"sessions": []})"), "no error");  // then the top-level build_commit, or "unrecorded"
}

TEST(ReportAuc, TrapezoidNormalisedBySpan) {
  EXPECT_DOUBLE_EQ(normalised_auc({10, 20, 40}, {0, 1, 1}), (0.5 * 10 + 1 * 20) / 30.0);
  EXPECT_DOUBLE_EQ(normalised_auc({10}, {0.3}), 0.3);
  EXPECT_THROW(normalised_auc({10, 20}, {0.3}), std::invalid_argument);
}

// Found by the report fuzz target's review: mix_<i>_<j> columns with indices outside the task
// count once indexed past the mixture row. They are not a mixture.
TEST(ProgressCsv, MixColumnsOutsideTheTasksAreNotAMixture) {
  RunCurve r;
  parse_progress_csv("env_steps,success_task0,success_task1,mix_0_0,mix_0_1,mix_9_0,mix_1_-4\n100,0.5,1,1,0,0,1\n",
                     "p.csv", r);
  EXPECT_EQ(r.n_task, 2);
  EXPECT_TRUE(r.mixture.empty());
  EXPECT_EQ(r.steps, std::vector<int64_t>{100});
}

// --score subgoal reads the subgoal_task<t> columns (the Reacher under the authors' rule) in
// place of success_task<t>; a run without them is named.
TEST(ProgressCsv, TheSubgoalScoreReadsItsOwnColumns) {
  const std::string csv =
      "env_steps,success_mean,success_task0,success_task1,subgoal_mean,subgoal_task0,subgoal_task1,stages_task0,"
      "stages_task1\n100,0.25,0.5,0,0.75,1,0.5,2.5,1\n";
  RunCurve success, subgoal;
  parse_progress_csv(csv, "p.csv", success);
  parse_progress_csv(csv, "p.csv", subgoal, "subgoal");
  EXPECT_EQ(success.success, (std::vector<std::vector<double>>{{0.5, 0.0}}));
  EXPECT_EQ(subgoal.success, (std::vector<std::vector<double>>{{1.0, 0.5}}));
  EXPECT_EQ(subgoal.n_task, 2);
  RunCurve maze;
  try {
    parse_progress_csv("env_steps,success_task0\n100,0.5\n", "m.csv", maze, "subgoal");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("m.csv: header lacks env_steps or subgoal_task<t> columns"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(parse_progress_csv(csv, "p.csv", maze, "stages"), std::invalid_argument);
}

TEST(ProgressCsv, ParseErrorsNameFileLineAndColumn) {
  RunCurve r;
  try {
    parse_progress_csv("env_steps,success_task0\n100,0.5\n2e400,0.5\n", "p.csv", r);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "p.csv: line 3, column env_steps: expected a number, got '2e400'");
  }
  RunCurve c;
  EXPECT_THROW(parse_run_config("[env]\nname = \"point\"\n[train]\nmethod = \"qmp\"\nseed = -1\n", "c.toml", c),
               std::runtime_error);
}

// config.toml's whole numbers: the seed up to 2^64 - 1, eval.episodes from 1; anything else (a
// sign, a fraction, an exponent, too large) is an error naming the file and the field.
TEST(RunConfig, WholeNumbersAreCheckedNamingTheField) {
  auto parse = [](const std::string& seed, const std::string& episodes) {
    RunCurve c;
    parse_run_config("[env]\nname = \"point\"\n[train]\nmethod = \"qmp\"\nseed = " + seed + "\n[eval]\nepisodes = " +
                         episodes + "\n",
                     "c.toml", c);
    return c;
  };
  const RunCurve ok = parse("18446744073709551615", "10");
  EXPECT_EQ(ok.seed, UINT64_MAX);
  EXPECT_EQ(ok.eval_episodes, 10);
  struct Case {
    std::string seed, episodes, error;
  } cases[] = {
      {"-1", "10", "c.toml: [train] seed: expected a whole number below 2^64, got '-1'"},
      {"+3", "10", "c.toml: [train] seed: expected a whole number below 2^64, got '+3'"},
      {"18446744073709551616", "10", "c.toml: [train] seed: expected a whole number below 2^64, got '18446744073709551616'"},
      {"3", "0", "c.toml: [eval] episodes: expected a whole number >= 1, got '0'"},
      {"3", "1e3", "c.toml: [eval] episodes: expected a whole number >= 1, got '1e3'"},
      {"3", "2.5", "c.toml: [eval] episodes: expected a whole number >= 1, got '2.5'"},
      {"3", "2147483648", "c.toml: [eval] episodes: expected a whole number >= 1, got '2147483648'"},
  };
  for (const Case& k : cases) {
    try {
      parse(k.seed, k.episodes);
      ADD_FAILURE() << "accepted seed " << k.seed << ", episodes " << k.episodes;
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()), k.error);
    }
  }
}

}  // namespace
}  // namespace qmp::rl::io
