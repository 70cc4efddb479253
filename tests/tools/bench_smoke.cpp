// `qmp bench --quick`, as CI runs it: the structure of its output and JSON, not its speed.
// Not a *_test.cpp, so it is its own ctest (BenchQuickSmoke, label bench; tests/CMakeLists.txt).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "common/qmp_cli.hpp"

namespace {

TEST(BenchSmoke, QuickPrintsEveryTableAndWritesTheJson) {
  const std::string json_path = ::testing::TempDir() + "/qmp-bench-smoke-" + std::to_string(::getpid()) + ".json";
  // The maze and the point task: every section (the point task has no SAC shape and no peer).
  // One thread: on a loaded machine a 2-thread barrier waits for a descheduled thread, which
  // can make the run many times longer, and speed is not what this checks.
  const auto r = qmp::test::run_qmp("bench --quick --families maze,point --threads 1 --json " + json_path);
  ASSERT_EQ(r.code, 0) << r.text;
  for (const char* s : {"CPU:", "GEMM backends:", "Peak, ", "Medians of 3 repetitions", "Env steps/s per family",
                        "SAC task-updates/s", "% of peak", "libtorch best", "PyTorch best", "Q-switch share",
                        "Trainer end to end"})
    EXPECT_NE(r.text.find(s), std::string::npos) << s << "\n" << r.text;
  const auto j = nlohmann::json::parse(qmp::test::slurp(json_path));
  EXPECT_FALSE(j["machine"]["cpu"].get<std::string>().empty());
  EXPECT_FALSE(j["machine"]["peaks"].empty());
  ASSERT_EQ(j["env_steps"].size(), 2u * 3u);  // (maze, point) x N = 64, 1024, 4096 at 1 thread
  for (const auto& row : j["env_steps"]) {
    ASSERT_FALSE(row["qmp"].is_null()) << row.dump();
    EXPECT_EQ(row["qmp"]["n"].get<int>(), 3);  // medians of repetitions, never one sample
    EXPECT_GT(row["qmp"]["median"].get<double>(), 0);
  }
  ASSERT_EQ(j["sac"].size(), 3u);  // the maze shape at T = 1, 5, 10
  for (const auto& row : j["sac"]) {
    ASSERT_TRUE(row["qmp"].contains("fp32")) << row.dump();
    EXPECT_EQ(row["qmp"]["fp32"]["task_updates_per_s"]["n"].get<int>(), 3);
    EXPECT_GT(row["qmp"]["fp32"]["peak_pct"].get<double>(), 0);
  }
  ASSERT_EQ(j["qswitch"].size(), 2u);
  for (const auto& row : j["qswitch"]) EXPECT_FALSE(row["qswitch_share"].is_null()) << row.dump();
  ASSERT_EQ(j["trainer"].size(), 2u);
  for (const auto& row : j["trainer"]) EXPECT_EQ(row["env_steps_per_s"]["n"].get<int>(), 3) << row.dump();
  std::remove(json_path.c_str());
}

}  // namespace
