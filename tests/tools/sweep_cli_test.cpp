// `qmp sweep` from the outside: a spec runs to completion, `kill -9` of the sweep part-way
// followed by the same command finishes every cell exactly as standalone runs, a larger budget
// extends finished cells, and a cell that fails is retried once and recorded.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>

#include "common/qmp_cli.hpp"
#include "common/scratch_dir.hpp"
#include "rl/sweep/sweep.hpp"

namespace {

namespace fs = std::filesystem;

using qmp::test::deterministic_columns;
using qmp::test::qmp_binary;
using qmp::test::slurp;
using Out = qmp::test::QmpOut;

std::string qmp() { return qmp_binary(); }
Out run(const std::string& args) { return qmp::test::run_qmp(args); }

const char* kCellSets =
    " --set sac.hidden=[32,32] --set sac.batch_size=32 --set train.min_buffer=64 --set eval.interval=1000"
    " --set eval.episodes=2";

std::string spec_text(int64_t env_steps, const std::string& methods = "\"qmp\", \"separated\"") {
  return "envs = [\"point\"]\nmethods = [" + methods + "]\nseeds = \"0-1\"\nenv_steps = " + std::to_string(env_steps) +
         "\n[set]\n\"sac.hidden\" = [32, 32]\n\"sac.batch_size\" = 32\n\"train.min_buffer\" = 64\n"
         "\"eval.interval\" = 1000\n\"eval.episodes\" = 2\n";
}

class SweepCli : public qmp::test::ScratchDirTest {
 protected:
  void write_spec(const std::string& text) const { std::ofstream(path("spec.toml")) << text; }
  nlohmann::json status() const { return nlohmann::json::parse(slurp(path("out/sweep.json"))); }
};

TEST_F(SweepCli, SurvivesKillNineAndFinishesAsStandaloneRuns) {
  write_spec(spec_text(8000));
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::execl(qmp().c_str(), "qmp", "sweep", path("spec.toml").c_str(), "--out", path("out").c_str(), "--jobs", "2",
            nullptr);
    ::_exit(127);
  }
  // Kill it once a cell has a checkpoint and is not finished: in the middle of its run.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  bool mid_run = false;
  while (!mid_run && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    for (const char* cell : {"out/point/qmp/seed0", "out/point/qmp/seed1"})
      mid_run |= fs::exists(path(cell) + "/checkpoint.bin") && !fs::exists(path(cell) + "/summary.json");
  }
  ASSERT_TRUE(mid_run) << "no cell was seen between checkpoints";
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  // Its trainers die with it (PDEATHSIG): every lock is free within a moment.
  for (int tries = 0; tries < 200; ++tries) {
    bool any_running = false;
    for (const char* cell : {"out/point/qmp/seed0", "out/point/qmp/seed1"})
      any_running |= qmp::rl::sweep::cell_status(path(cell), 8000).state == qmp::rl::sweep::CellState::kRunning;
    if (!any_running) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_NO_THROW(status()) << "sweep.json is whole after the kill";

  const Out again = run("sweep " + path("spec.toml") + " --out " + path("out") + " --jobs 2");
  ASSERT_EQ(again.code, 0) << again.text;
  const nlohmann::json st = status();
  ASSERT_EQ(st["cells"].size(), 4u);
  for (const auto& c : st["cells"]) {
    EXPECT_EQ(c["status"], "done") << c.dump();
    EXPECT_EQ(c["env_steps"], 8000) << c.dump();
  }
  int resumed = 0;
  for (const char* cell : {"out/point/qmp/seed0", "out/point/qmp/seed1"})
    resumed += slurp(path(cell) + "/train.log").find(": resuming,") != std::string::npos;
  EXPECT_GE(resumed, 1) << "the cell killed between checkpoints continued from its checkpoint";
  // Every cell as its own standalone run: resumed ones bit for bit too.
  for (const auto& [method, seed] : {std::pair{"qmp", 0}, std::pair{"qmp", 1}, std::pair{"separated", 0}}) {
    const std::string ref = path(std::string("ref-") + method + std::to_string(seed));
    const Out o = run(std::string("train --env point --method ") + method + " --seed " + std::to_string(seed) +
                      " --env-steps 8000 --threads 1 --quiet --out " + ref + kCellSets);
    ASSERT_EQ(o.code, 0) << o.text;
    const std::string cell = path("out/point/") + method + "/seed" + std::to_string(seed);
    EXPECT_EQ(deterministic_columns(slurp(cell + "/progress.csv")), deterministic_columns(slurp(ref + "/progress.csv")))
        << cell;
  }
  // A larger budget extends the finished cells.
  write_spec(spec_text(9600));  // a multiple of the 16 instances' step: the budget lands exactly
  const Out longer = run("sweep " + path("spec.toml") + " --out " + path("out") + " --quiet");
  ASSERT_EQ(longer.code, 0) << longer.text;
  const nlohmann::json extended = status();  // named: a range-for over a temporary's member dangles
  for (const auto& c : extended["cells"]) EXPECT_EQ(c["env_steps"], 9600) << c.dump();
}

int count_of(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// Two copies of one sweep, as `mpirun -np 2` starts them (it sets OMPI_COMM_WORLD_RANK/SIZE):
// they share the cells through the run directories' locks, and each cell runs exactly once.
pid_t start_rank(const std::string& spec, const std::string& out, int rank, int ranks) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setenv("OMPI_COMM_WORLD_RANK", std::to_string(rank).c_str(), 1);
    ::setenv("OMPI_COMM_WORLD_SIZE", std::to_string(ranks).c_str(), 1);
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::execl(qmp().c_str(), "qmp", "sweep", spec.c_str(), "--out", out.c_str(), "--jobs", "1", nullptr);
    ::_exit(127);
  }
  return pid;
}

TEST_F(SweepCli, TwoRanksRunEveryCellExactlyOnce) {
  write_spec(spec_text(3000, "\"qmp\", \"separated\", \"dnc\""));
  const pid_t pids[2] = {start_rank(path("spec.toml"), path("out"), 0, 2), start_rank(path("spec.toml"), path("out"), 1, 2)};
  for (pid_t pid : pids) {
    int status = 0;
    ::waitpid(pid, &status, 0);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  }
  const nlohmann::json st = status();
  ASSERT_EQ(st["cells"].size(), 6u);
  EXPECT_EQ(st["rank"], "0/2");
  EXPECT_TRUE(fs::exists(path("out/sweep.rank1.json")));
  for (const auto& c : st["cells"]) {
    EXPECT_EQ(c["status"], "done") << c.dump();
    const std::string log = slurp(path("out/") + c["dir"].get<std::string>() + "/train.log");
    EXPECT_EQ(count_of(log, ": starting,"), 1) << c["dir"] << "\n" << log;
    EXPECT_EQ(count_of(log, ": resuming,"), 0) << c["dir"] << "\n" << log;
  }
}

// A rank that dies loses only its running cell: the other rank takes it over from its checkpoint.
TEST_F(SweepCli, ACellOfADeadRankIsTakenOver) {
  write_spec(spec_text(8000));
  const pid_t rank0 = start_rank(path("spec.toml"), path("out"), 0, 2);
  const pid_t rank1 = start_rank(path("spec.toml"), path("out"), 1, 2);
  // Rank 1 starts half-way down the start order, which goes seed by seed: qmp/seed0,
  // separated/seed0, qmp/seed1, separated/seed1.
  const std::string its_cell = path("out/point/qmp/seed1");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < deadline &&
         !(fs::exists(its_cell + "/checkpoint.bin") && !fs::exists(its_cell + "/summary.json")))
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ::kill(rank1, SIGKILL);
  ::waitpid(rank1, nullptr, 0);
  int exit_status = 0;
  ::waitpid(rank0, &exit_status, 0);
  EXPECT_TRUE(WIFEXITED(exit_status) && WEXITSTATUS(exit_status) == 0) << exit_status;
  const nlohmann::json st = status();  // named: a range-for over a temporary's member dangles
  for (const auto& c : st["cells"]) EXPECT_EQ(c["status"], "done") << c.dump();
  EXPECT_EQ(count_of(slurp(its_cell + "/train.log"), ": resuming,"), 1) << slurp(its_cell + "/train.log");
}

TEST_F(SweepCli, AFailingCellIsRetriedOnceAndRecorded) {
  // qmp-domain with a 1 x 1 domain matrix for the point's 4 tasks: valid as a config, refused by
  // the trainer, so the cell fails at run time, every time.
  write_spec(spec_text(400, "\"qmp-domain\"") + "\"qswitch.domain\" = [[1.0]]\n");
  const Out o = run("sweep " + path("spec.toml") + " --out " + path("out"));
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("retrying once"), std::string::npos) << o.text;
  const nlohmann::json st = status();
  for (const auto& c : st["cells"]) {
    EXPECT_EQ(c["status"], "failed") << c.dump();
    EXPECT_EQ(c["attempts"], 2) << c.dump();
    EXPECT_NE(c["error"].get<std::string>().find("qswitch.domain"), std::string::npos) << c.dump();
  }
  EXPECT_FALSE(st["commit"].get<std::string>().empty());
  EXPECT_FALSE(st["host"].get<std::string>().empty());
}

// An edited spec does not silently continue the runs started under the old one: the sweep
// refuses before anything runs, naming the cell's config.toml, the field and both values. What a
// sweep may change (the budget here) still goes through.
TEST_F(SweepCli, CellsStartedWithAnotherConfigAreRefusedNamingTheField) {
  write_spec(spec_text(2000, "\"qmp\""));
  const std::string sweep = "sweep " + path("spec.toml") + " --out " + path("out") + " --quiet";
  ASSERT_EQ(run(sweep).code, 0);
  const std::string csv = slurp(path("out/point/qmp/seed0/progress.csv"));
  write_spec(spec_text(4000, "\"qmp\"") + "\"sac.lr\" = 0.002\n");
  const Out o = run(sweep);
  EXPECT_NE(o.code, 0);
  EXPECT_EQ(std::count(o.text.begin(), o.text.end(), '\n'), 1) << o.text;
  EXPECT_NE(o.text.find("2 of 2 cells in " + path("out") + " were started with another config"), std::string::npos)
      << o.text;
  EXPECT_NE(o.text.find(path("out/point/qmp/seed0") + "/config.toml has sac.lr = 0.001, the spec gives 0.002; 1 more"),
            std::string::npos)
      << o.text;
  EXPECT_EQ(slurp(path("out/point/qmp/seed0/progress.csv")), csv) << "nothing ran";
  write_spec(spec_text(4000, "\"qmp\""));
  EXPECT_EQ(run(sweep).code, 0) << "a larger budget alone is a sweep's to change";
}

// --plan reads the cells' states off their directories and changes nothing.
TEST_F(SweepCli, APlanSaysWhatTheSweepWouldDoAndRunsNothing) {
  write_spec(spec_text(4000, "\"qmp\""));
  const Out fresh = run("sweep " + path("spec.toml") + " --out " + path("out") + " --plan");
  ASSERT_EQ(fresh.code, 0) << fresh.text;
  EXPECT_NE(fresh.text.find("2 cells to 4000 env steps: 0 done, 0 to continue, 2 new, 0 running elsewhere; about 8000 "
                            "env steps left"),
            std::string::npos)
      << fresh.text;
  EXPECT_FALSE(fs::exists(path("out"))) << "a plan creates nothing";
  write_spec(spec_text(2000, "\"qmp\""));
  ASSERT_EQ(run("sweep " + path("spec.toml") + " --out " + path("out") + " --quiet").code, 0);
  const std::string status_before = slurp(path("out/sweep.json")), csv = slurp(path("out/point/qmp/seed0/progress.csv"));
  write_spec(spec_text(4000, "\"qmp\""));
  const Out o = run("sweep " + path("spec.toml") + " --out " + path("out") + " --plan");
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("point/qmp/seed0"), std::string::npos) << o.text;
  EXPECT_EQ(count_of(o.text, "extend from 2000"), 2) << o.text;
  EXPECT_NE(o.text.find("0 done, 2 to continue, 0 new, 0 running elsewhere; about 4000 env steps left"), std::string::npos)
      << o.text;
  EXPECT_EQ(slurp(path("out/sweep.json")), status_before);
  EXPECT_EQ(slurp(path("out/point/qmp/seed0/progress.csv")), csv);
  write_spec(spec_text(4000, "\"qmp\"") + "\"sac.lr\" = 0.002\n");
  EXPECT_NE(run("sweep " + path("spec.toml") + " --out " + path("out") + " --plan").code, 0) << "the plan checks the cells too";
}

TEST_F(SweepCli, BadSpecIsAOneLineError) {
  write_spec("envs = [\"point\"]\nmethods = [\"qmp\"]\nseeds = \"0-1\"\nenv_steps = 100\n[set]\n\"sac.lrr\" = 1\n");
  const Out o = run("sweep " + path("spec.toml") + " --out " + path("out"));
  EXPECT_NE(o.code, 0);
  EXPECT_EQ(std::count(o.text.begin(), o.text.end(), '\n'), 1) << o.text;
  EXPECT_NE(o.text.find("sac.lrr"), std::string::npos) << o.text;
  EXPECT_FALSE(fs::exists(path("out"))) << "nothing is created before the spec is known to be good";
}

}  // namespace
