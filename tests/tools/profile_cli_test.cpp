// `qmp profile` and `qmp bench` as a user runs them: the profile's stage totals agree with the
// run's wall time within 5%, its JSON has every field, and bad flags are one line naming the
// flag. (The `qmp bench --quick` smoke run is tests/tools/bench_smoke.cpp, labelled bench.)
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "common/qmp_cli.hpp"

namespace {

using qmp::test::count_lines;
using qmp::test::run_qmp;
using qmp::test::slurp;

std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "/qmp-profile-test-" + std::to_string(::getpid()) + "-" + name;
}

void expect_profile_json(const nlohmann::json& j, int threads) {
  for (const char* k : {"env", "method", "env_steps", "threads", "cpu", "wall_s", "stages", "stages_total_s",
                        "stages_over_wall", "update", "per_thread", "regions", "backend", "window_s"})
    EXPECT_TRUE(j.contains(k)) << k;
  for (const char* k : {"sim_s", "policy_s", "qswitch_s", "replay_s", "update_s", "eval_s", "untimed_s"})
    EXPECT_TRUE(j["stages"].contains(k)) << k;
  for (const char* k : {"calls", "wall_s", "thread_s", "products_s", "optimiser_s", "sampling_s", "elementwise_s",
                        "not_busy_s"})
    EXPECT_TRUE(j["update"].contains(k)) << k;
  // The stages' sum against the wall time in summary.json.
  EXPECT_NEAR(j["stages_over_wall"].get<double>(), 1.0, 0.05) << j.dump(2);
  EXPECT_GT(j["update"]["calls"].get<int>(), 0);
  EXPECT_GT(j["update"]["products_s"].get<double>(), 0);
  EXPECT_GT(j["update"]["optimiser_s"].get<double>(), 0);
  // Products, optimiser, sampling and the rest are parts of the threads' time in the update.
  const auto& u = j["update"];
  EXPECT_LE(u["products_s"].get<double>() + u["optimiser_s"].get<double>() + u["sampling_s"].get<double>(),
            u["thread_s"].get<double>() * 1.01);
  ASSERT_EQ(int(j["per_thread"].size()), threads) << j.dump(2);
  for (const auto& t : j["per_thread"]) {
    const double sum = t["work_s"].get<double>() + t["barrier_s"].get<double>() + t["serial_s"].get<double>() +
                       t["idle_s"].get<double>();
    EXPECT_NEAR(sum, j["window_s"].get<double>(), 1e-6);
  }
}

TEST(ProfileCli, PointRunsStagesAgreeWithWallAndJsonHasTheFields) {
  const std::string json_path = temp_path("point.json");
  const auto r = run_qmp("profile --env point --method qmp --threads 2 --env-steps 2560 --json " + json_path);
  ASSERT_EQ(r.code, 0) << r.text;
  for (const char* s : {"Trainer stages", "Inside the update", "products", "optimiser", "Per thread", "thread 1",
                        "Parallel regions", "sac.update", "within 5%"})
    EXPECT_NE(r.text.find(s), std::string::npos) << s << "\n" << r.text;
  const auto j = nlohmann::json::parse(slurp(json_path));
  expect_profile_json(j, 2);
  std::remove(json_path.c_str());
}

// The case: the maze, QMP, two threads (a short budget: three update rounds after a
// smaller warm-up).
TEST(ProfileCli, MazeShowsTheStageAndUpdateBreakdownWithinFivePercent) {
  const std::string json_path = temp_path("maze.json");
  const auto r = run_qmp("profile --env maze --method qmp --threads 2 --env-steps 18000 --set train.min_buffer=600 "
                         "--set eval.episodes=1 --json " + json_path);
  ASSERT_EQ(r.code, 0) << r.text;
  const auto j = nlohmann::json::parse(slurp(json_path));
  expect_profile_json(j, 2);
  EXPECT_EQ(j["update"]["calls"].get<int>(), 3 * 100);  // 3 rounds of 100 gradient steps
  std::remove(json_path.c_str());
}

TEST(ProfileCli, OutKeepsTheRunDirectory) {
  const std::string out = temp_path("out");
  const auto r = run_qmp("profile --env point --method separated --threads 1 --out " + out);
  ASSERT_EQ(r.code, 0) << r.text;
  EXPECT_FALSE(slurp(out + "/progress.csv").empty());
  EXPECT_FALSE(slurp(out + "/summary.json").empty());
  std::system(("rm -rf '" + out + "'").c_str());
}

struct BadFlag {
  const char* args;
  const char* named;
};

TEST(ProfileCli, BadFlagsAreOneLineNamingThem) {
  for (const BadFlag& b : {BadFlag{"profile --method qmp", "--env"}, BadFlag{"profile --env maze", "--method"},
                           BadFlag{"profile --env nowhere --method qmp", "nowhere"},
                           BadFlag{"profile --env point --method nomethod", "nomethod"},
                           BadFlag{"profile --env point --method qmp --env-steps -5", "--env-steps"},
                           BadFlag{"profile --env point --method qmp --threads 0", "--threads"},
                           BadFlag{"profile --env point --method qmp --set sac.batch_size=-1", "sac.batch_size"},
                           BadFlag{"profile --env point --method qmp --json ''", "--json"},
                           BadFlag{"bench --threads 0", "--threads"}, BadFlag{"bench --threads 1,x", "--threads"},
                           BadFlag{"bench --families maze,nowhere", "nowhere"}, BadFlag{"bench --families ''", "--families"},
                           BadFlag{"bench --quick --full", "--full"}, BadFlag{"bench --json ''", "--json"},
                           BadFlag{"bench --bench-dir /nonexistent --no-peers", "qmp_bench_sim"},
                           BadFlag{"bench --no-such-flag", "--no-such-flag"}}) {
    const auto r = run_qmp(b.args);
    EXPECT_NE(r.code, 0) << b.args << "\n" << r.text;
    EXPECT_EQ(count_lines(r.text), 1) << b.args << "\n" << r.text;
    EXPECT_NE(r.text.find(b.named), std::string::npos) << b.args << "\n" << r.text;
  }
}

TEST(ProfileCli, BothCommandsHaveHelp) {
  for (const char* c : {"bench --help", "profile --help"}) {
    const auto r = run_qmp(c);
    EXPECT_EQ(r.code, 0) << r.text;
    EXPECT_NE(r.text.find("--json"), std::string::npos) << r.text;
  }
}

}  // namespace
