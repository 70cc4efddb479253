// `qmp train` / `qmp report` from the outside: one-line errors that name the bad key, value or
// method; a tiny run and its report. Skipped when the qmp binary has not been built.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "common/qmp_cli.hpp"
#include "common/run_files.hpp"
#include "rl/io/run_dir.hpp"

namespace {

namespace fs = std::filesystem;

using Out = qmp::test::QmpOut;

Out run(const std::string& args) { return qmp::test::run_qmp(args); }

std::string tmp(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("qmp_cli_test_" + std::to_string(::getpid())) / name;
  fs::remove_all(p);
  return p.string();
}

int lines(const std::string& s) { return qmp::test::count_lines(s); }

TEST(TrainCli, ErrorsAreOneLineNamingTheProblem) {
  const std::string out = tmp("err");
  struct Case {
    std::string args, must_contain;
  } cases[] = {
      {"train --env point --method qmp --out " + out + " --set sac.batchsize=3", "sac.batchsize"},
      {"train --env point --method qmp --out " + out + " --set sac.batch_size=-1", "sac.batch_size"},
      {"train --env point --method qmp --out " + out + " --set qswitch.critic=q3", "qswitch.critic"},
      {"train --env point --method qmpx --out " + out, "unknown method 'qmpx'"},
      {"train --env mars --method qmp --out " + out, "mars"},
      {"train --env point --method qmp --out " + out + " --set env.colour=red", "colour"},
      {"train --env point --method qmp --out " + out + " --set sac.precision=fp16", "sac.precision"},
      {"train --env point --method qmp --out " + out + " --set sac.backend=bf17", "sac.backend"},
      {"train --env point --method qmp --out " + out + " --set sac.precision=bf16 --set sac.backend=fp32",
       "the precision asked for is bf16"},
  };
  for (const Case& c : cases) {
    const Out o = run(c.args);
    EXPECT_NE(o.code, 0) << c.args;
    EXPECT_EQ(lines(o.text), 1) << c.args << "\n" << o.text;
    EXPECT_NE(o.text.find(c.must_contain), std::string::npos) << c.args << "\n" << o.text;
  }
}

// A point run of 800 env steps with tiny networks: a second or so.
constexpr const char* kTinyPointRun =
    " --env point --env-steps 800 --set sac.hidden=[16,16] --set sac.batch_size=16 --set train.min_buffer=32"
    " --set train.steps_per_update=8 --set train.grad_steps=1 --set eval.interval=400 --set eval.episodes=2 --quiet";

// `qmp eval --record`: the CSV holds every step of every counted episode, and its rows add up to
// the evaluation's own episode lengths, returns and successes in the JSON written beside it.
void expect_recorded_rollouts_match_eval(const std::string& run_dir, const std::string& csv, const std::string& json) {
  const Out o = run("eval --run " + run_dir + " --episodes 3 --record " + csv + " --json " + json);
  ASSERT_EQ(o.code, 0) << o.text;
  std::istringstream in(qmp::test::slurp(csv));
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  const std::vector<std::string> header = qmp::rl::io::split_csv_line(line);
  ASSERT_GE(header.size(), 8u);
  EXPECT_EQ(header[0] + "," + header[1] + "," + header[2] + "," + header[3], "task,episode,step,obs_0");
  EXPECT_EQ(header.back(), "blowup");
  const size_t reward_col = header.size() - 5, success_col = header.size() - 4;
  std::map<std::pair<int, int>, std::array<double, 3>> episodes;  // (task, episode): steps, return, success
  while (std::getline(in, line)) {
    const std::vector<std::string> cells = qmp::rl::io::split_csv_line(line);
    ASSERT_EQ(cells.size(), header.size()) << line;
    std::array<double, 3>& e = episodes[{std::stoi(cells[0]), std::stoi(cells[1])}];
    EXPECT_EQ(std::stoi(cells[2]), int(e[0])) << "steps in order from 0: " << line;
    e[0] += 1;
    e[1] += std::stod(cells[reward_col]);
    e[2] = std::max(e[2], std::stod(cells[success_col]));
  }
  const nlohmann::json j = nlohmann::json::parse(qmp::test::slurp(json));
  ASSERT_EQ(episodes.size(), 3 * j["tasks"].size()) << "3 episodes of each task";
  for (const auto& task : j["tasks"]) {
    double steps = 0, ret = 0, successes = 0;
    for (const auto& [key, e] : episodes)
      if (key.first == task["task"].get<int>()) steps += e[0], ret += e[1], successes += e[2];
    EXPECT_DOUBLE_EQ(steps, task["length_mean"].get<double>() * 3) << task.dump();
    EXPECT_NEAR(ret, task["return_mean"].get<double>() * 3, 1e-4 * (1 + std::abs(ret))) << task.dump();
    EXPECT_EQ(successes, task["successes"].get<double>()) << task.dump();
  }
  for (const auto& f : fs::directory_iterator(fs::path(csv).parent_path()))
    EXPECT_EQ(f.path().string().find(".tmp."), std::string::npos) << "left behind: " << f.path();
}

TEST(TrainCli, TrainsSeedsAndReports) {
  const std::string out = tmp("runs");
  const std::string common = kTinyPointRun;
  Out o = run("train --method qmp --seeds 0-1 --threads 2 --out " + out + "/qmp" + common);
  ASSERT_EQ(o.code, 0) << o.text;
  o = run("train --method separated --seed 3 --out " + out + "/separated" + common);
  ASSERT_EQ(o.code, 0) << o.text;
  for (const char* d : {"/qmp/seed0", "/qmp/seed1", "/separated"})
    EXPECT_TRUE(fs::exists(out + d + "/summary.json")) << d;
  // qmp eval --run: the trained policies from the checkpoint; with --env too, a one-line error.
  o = run("eval --run " + out + "/separated --episodes 3 --json " + out + "/eval.json");
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("policy trained (separated"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("checkpoint at 800 env steps"), std::string::npos) << o.text;
  EXPECT_TRUE(fs::exists(out + "/eval.json"));
  expect_recorded_rollouts_match_eval(out + "/separated", out + "/steps.csv", out + "/steps.json");
  for (const std::string& args : {"eval --run " + out + "/separated --env point", std::string("eval"),
                                  "eval --run " + out + " --episodes 1"}) {
    o = run(args);
    EXPECT_NE(o.code, 0) << args;
    EXPECT_EQ(lines(o.text), 1) << args << "\n" << o.text;
  }
  // A second train into the same directory is refused unless --resume.
  o = run("train --method separated --seed 3 --out " + out + "/separated" + common);
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("--resume"), std::string::npos) << o.text;
  o = run("report " + out);
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("qmp"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("separated"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("95%"), std::string::npos) << o.text;
  o = run("report " + out + "/nothing-here");
  EXPECT_NE(o.code, 0);
  EXPECT_EQ(lines(o.text), 1) << o.text;
  o = run("report " + out + " --compare qmp:nope");
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("'nope'"), std::string::npos) << o.text;
  EXPECT_EQ(lines(o.text), 1) << o.text;
  o = run("report " + out + " --format csv --reps 200");
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_EQ(o.text.rfind("env,method,statistic,env_steps,tau,estimate,lo,hi\n", 0), 0u) << o.text;
  // --plots: the JSON, the CSV, the page and the figures it links.
  o = run("report " + out + " --reps 200 --plots " + out + "/plots");
  ASSERT_EQ(o.code, 0) << o.text;
  for (const char* f : {"README.md", "report.json", "report.csv", "curves_point.png", "curves_mean_point.png",
                        "tasks_point.png", "intervals_point.png", "profile_point.png", "improvement_point.png",
                        "mixture_point_qmp.png"})
    EXPECT_TRUE(fs::exists(out + "/plots/" + f)) << f << "\n" << o.text;
  // The page and its JSON say how they were made, quoted so a shell reads the line back.
  const std::string spaced = fs::path(out).parent_path().string() + "/my runs";
  fs::create_directory_symlink(out, spaced);
  o = run("report '" + spaced + "' --reps 200 --plots " + out + "/plots2");
  ASSERT_EQ(o.code, 0) << o.text;
  const std::string made_by = "qmp report '" + spaced + "' --reps 200 --plots " + out + "/plots2";
  EXPECT_NE(qmp::test::slurp(out + "/plots2/README.md").find("```sh\n" + made_by + "\n```"), std::string::npos);
  EXPECT_EQ(nlohmann::json::parse(qmp::test::slurp(out + "/plots2/report.json"))["command"], made_by);
  fs::remove(spaced);
}

// --batch-seeds: the seeds in one process (or, with more seeds than a batch, one process per
// batch) write the same run directories as one process per seed.
TEST(TrainCli, BatchedSeedsWriteTheSameRunsAsOneProcessPerSeed) {
  const std::string out = tmp("batched");
  const std::string common = std::string(" --method qmp") + kTinyPointRun;
  Out o = run("train --seeds 0-3 --threads 2 --out " + out + "/alone" + common);
  ASSERT_EQ(o.code, 0) << o.text;
  o = run("train --seeds 0-3 --batch-seeds 4 --threads 2 --out " + out + "/one" + common);
  ASSERT_EQ(o.code, 0) << o.text;
  o = run("train --seeds 0,1,2-3 --batch-seeds 2 --threads 1 --out " + out + "/two" + common);
  ASSERT_EQ(o.code, 0) << o.text;
  for (int s = 0; s < 4; ++s) {
    const std::string seed = "/seed" + std::to_string(s);
    const std::string alone = qmp::test::without_timing(qmp::test::slurp(out + "/alone" + seed + "/progress.csv"));
    ASSERT_FALSE(alone.empty()) << seed;
    EXPECT_EQ(alone, qmp::test::without_timing(qmp::test::slurp(out + "/one" + seed + "/progress.csv"))) << seed;
    EXPECT_EQ(alone, qmp::test::without_timing(qmp::test::slurp(out + "/two" + seed + "/progress.csv"))) << seed;
    const std::string summary = qmp::test::summary_without_timing(qmp::test::slurp(out + "/alone" + seed + "/summary.json"));
    EXPECT_EQ(summary, qmp::test::summary_without_timing(qmp::test::slurp(out + "/two" + seed + "/summary.json"))) << seed;
  }
  // Resuming a finished batch is a no-op, and the flags are checked.
  o = run("train --seeds 0-3 --batch-seeds 4 --resume --out " + out + "/one --quiet");
  EXPECT_EQ(o.code, 0) << o.text;
  o = run("train --batch-seeds 2" + common + " --out " + out + "/x");
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("--batch-seeds needs --seeds"), std::string::npos) << o.text;
  o = run("train --seeds 0,0 --batch-seeds 2" + common + " --out " + out + "/x");
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("given twice"), std::string::npos) << o.text;
}

}  // namespace
