// SIGINT and SIGTERM to the commands that train (tools/qmp/interrupt.hpp), from the outside: the
// first signal stops a run at its next checkpoint with exit status 128 + the signal, its lock
// free, and --resume ends it as the uninterrupted run; a second one a second later stops it at
// once; a Ctrl-C to a sweep's whole process group counts once in every cell (each cell gets it
// directly and through the sweep), and the same sweep command then finishes every cell; a
// signal to the parent of `train --seeds` alone reaches its children.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "common/qmp_cli.hpp"
#include "common/scratch_dir.hpp"
#include "rl/sweep/sweep.hpp"

namespace {

namespace fs = std::filesystem;

using qmp::test::deterministic_columns;
using qmp::test::slurp;

const std::vector<std::string> kSmallRun = {"--set", "sac.hidden=[32,32]", "--set", "sac.batch_size=32",
                                            "--set", "train.min_buffer=64", "--set", "eval.episodes=2"};

class InterruptCli : public qmp::test::ScratchDirTest {
 protected:
  // `qmp ARGS` in the background, its output in `log`; in a process group of its own (as a shell
  // starts a job) when `own_group`.
  pid_t start(std::vector<std::string> args, const std::string& log, bool own_group = false) const {
    args.insert(args.begin(), "qmp");
    const pid_t pid = ::fork();
    if (pid == 0) {
      if (own_group) ::setpgid(0, 0);
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(qmp::test::qmp_binary().c_str(), argv.data());
      ::_exit(127);
    }
    if (own_group) ::setpgid(pid, pid);  // either side may win the race; both set the same
    return pid;
  }

  static int exit_code(pid_t pid) {
    int status = 0;
    ::waitpid(pid, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  static bool wait_for(const std::function<bool()>& ready, int seconds = 300) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
    while (!ready()) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return true;
  }

  static int evaluations(const std::string& run_dir) {
    return std::max(0, qmp::test::count_lines(slurp(run_dir + "/progress.csv")) - 1);
  }

  static int64_t last_row_env_steps(const std::string& run_dir) {
    const std::string csv = slurp(run_dir + "/progress.csv");
    const size_t start = csv.rfind('\n', csv.size() - 2) + 1;
    return std::stoll(csv.substr(start, csv.find(',', start) - start));
  }

  static bool unlocked(const std::string& run_dir) {
    return qmp::rl::sweep::cell_status(run_dir, 1).state != qmp::rl::sweep::CellState::kRunning;  // its lock is free
  }
};

std::vector<std::string> train_args(const std::string& out, const std::string& env_steps, const std::string& interval,
                                    const std::string& checkpoint_every, const std::string& threads = "1") {
  std::vector<std::string> a = {"train", "--env", "point", "--method", "qmp", "--threads", threads,
                                "--env-steps", env_steps, "--plain", "--out", out,
                                "--set", "eval.interval=" + interval, "--set", "train.checkpoint_every=" + checkpoint_every};
  a.insert(a.end(), kSmallRun.begin(), kSmallRun.end());
  return a;
}

TEST_F(InterruptCli, ATermStopsTheRunAtItsNextCheckpointAndTheResumeEndsAsTheUninterruptedRun) {
  const std::string run = path("run"), ref = path("ref");
  const pid_t pid = start(train_args(run, "16000", "1000", "2"), path("run.log"));
  ASSERT_TRUE(wait_for([&] { return evaluations(run) >= 1; })) << slurp(path("run.log"));
  ::kill(pid, SIGTERM);
  const int code = exit_code(pid);
  const std::string log = slurp(path("run.log"));
  ASSERT_EQ(code, 128 + SIGTERM) << log;
  EXPECT_NE(log.find("stop requested at"), std::string::npos) << log;
  EXPECT_NE(log.find("qmp train: stopped by SIGTERM: " + run + " at "), std::string::npos) << log;
  EXPECT_NE(log.find(" at its checkpoint at "), std::string::npos) << log;
  EXPECT_NE(log.find("`qmp train --resume --out " + run + "` continues it"), std::string::npos) << log;
  EXPECT_TRUE(unlocked(run));
  EXPECT_FALSE(fs::exists(run + "/summary.json"));
  const int64_t stopped_at = last_row_env_steps(run);  // the checkpoint's evaluation is the last row
  EXPECT_EQ(stopped_at % 2000, 0) << stopped_at;
  EXPECT_LT(stopped_at, 16000) << "the signal came too late to test a stop: " << log;

  const qmp::test::QmpOut resumed = qmp::test::run_qmp("train --resume --quiet --out " + run);
  ASSERT_EQ(resumed.code, 0) << resumed.text;
  std::string ref_args;
  for (const std::string& a : train_args(ref, "16000", "1000", "2")) ref_args += " '" + a + "'";
  const qmp::test::QmpOut uninterrupted = qmp::test::run_qmp(ref_args + " --quiet");
  ASSERT_EQ(uninterrupted.code, 0) << uninterrupted.text;
  EXPECT_EQ(deterministic_columns(slurp(run + "/progress.csv")), deterministic_columns(slurp(ref + "/progress.csv")));
}

// Two SIGINTs a millisecond apart are one request (a Ctrl-C that also came through a parent);
// one more, over a second later, stops the run at once, before its first checkpoint here.
TEST_F(InterruptCli, ASecondSignalASecondLaterStopsAtOnce) {
  const std::string run = path("run");
  const pid_t pid = start(train_args(run, "2000000", "500000", "1"), path("run.log"));
  ASSERT_TRUE(wait_for([&] { return slurp(path("run.log")).find(": starting,") != std::string::npos; }));
  ::kill(pid, SIGINT);
  std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ::kill(pid, SIGINT);
  ASSERT_TRUE(wait_for([&] { return slurp(path("run.log")).find("stop requested at") != std::string::npos; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  ::kill(pid, SIGINT);
  const int code = exit_code(pid);
  const std::string log = slurp(path("run.log"));
  ASSERT_EQ(code, 128 + SIGINT) << log;
  EXPECT_NE(log.find("before its first checkpoint: --resume starts it again"), std::string::npos) << log;
  EXPECT_NE(log.find("qmp train: stopped by SIGINT: " + run + " at "), std::string::npos) << log;
  EXPECT_EQ(log.find("at its checkpoint"), std::string::npos) << log;
  EXPECT_TRUE(unlocked(run));
}

std::string sweep_spec(int64_t env_steps, const std::string& seeds = "0-1") {
  return "envs = [\"point\"]\nmethods = [\"qmp\"]\nseeds = \"" + seeds + "\"\nenv_steps = " + std::to_string(env_steps) +
         "\n[set]\n\"sac.hidden\" = [32, 32]\n\"sac.batch_size\" = 32\n\"train.min_buffer\" = 64\n"
         "\"eval.interval\" = 1000\n\"eval.episodes\" = 2\n\"train.checkpoint_every\" = 2\n";
}

TEST_F(InterruptCli, ACtrlCToASweepsGroupStopsEachCellOnceAtItsCheckpointAndTheSameCommandFinishes) {
  std::ofstream(path("spec.toml")) << sweep_spec(24000);
  const std::vector<std::string> sweep = {"sweep", path("spec.toml"), "--out", path("out"), "--jobs", "2"};
  const pid_t pid = start(sweep, path("sweep.log"), /*own_group=*/true);
  const std::vector<std::string> cells = {path("out/point/qmp/seed0"), path("out/point/qmp/seed1")};
  ASSERT_TRUE(wait_for([&] { return evaluations(cells[0]) >= 1 && evaluations(cells[1]) >= 1; }))
      << slurp(path("sweep.log"));
  ::kill(-pid, SIGINT);  // the terminal's Ctrl-C: every process of the job
  const int code = exit_code(pid);
  const std::string log = slurp(path("sweep.log"));
  ASSERT_EQ(code, 128 + SIGINT) << log;
  EXPECT_NE(log.find("qmp sweep: stopped by SIGINT: "), std::string::npos) << log;
  const nlohmann::json status = nlohmann::json::parse(slurp(path("out/sweep.json")));
  for (const auto& c : status["cells"]) {
    EXPECT_EQ(c["status"], "stopped") << c.dump();
    EXPECT_EQ(c["attempts"], 0) << "a stop is not an attempt: " << c.dump();
  }
  for (const std::string& cell : cells) {
    const std::string train_log = slurp(cell + "/train.log");
    EXPECT_TRUE(unlocked(cell)) << cell;
    EXPECT_NE(train_log.find("stopped at its checkpoint at"), std::string::npos) << train_log;
    EXPECT_EQ(train_log.find("--resume continues from"), std::string::npos) << "counted twice:\n" << train_log;
  }
  const qmp::test::QmpOut again = qmp::test::run_qmp("sweep " + path("spec.toml") + " --out " + path("out") + " --quiet");
  ASSERT_EQ(again.code, 0) << again.text;
  const nlohmann::json done = nlohmann::json::parse(slurp(path("out/sweep.json")));
  for (const auto& c : done["cells"]) EXPECT_EQ(c["status"], "done") << c.dump();
}

// Two sweeps on one directory: B stops while A's cell is free again but B has not looked at it
// since (its own queue was not empty). B's last word on that cell is what its directory says,
// not the "running" of when B started.
TEST_F(InterruptCli, ASweepStoppedAfterAnotherSweepsCellWasFreedDoesNotCallItRunning) {
  std::ofstream(path("spec.toml")) << sweep_spec(200000, "0-2");
  const std::vector<std::string> sweep = {"sweep", path("spec.toml"), "--out", path("out"), "--jobs", "1"};
  const std::string cell0 = path("out/point/qmp/seed0"), cell1 = path("out/point/qmp/seed1");
  const pid_t a = start(sweep, path("a.log"));
  ASSERT_TRUE(wait_for([&] { return evaluations(cell0) >= 1; })) << slurp(path("a.log"));
  const pid_t b = start(sweep, path("b.log"));
  ASSERT_TRUE(wait_for([&] { return evaluations(cell1) >= 1; })) << slurp(path("b.log"));
  ::kill(a, SIGTERM);
  ASSERT_EQ(exit_code(a), 128 + SIGTERM) << slurp(path("a.log"));
  ASSERT_TRUE(unlocked(cell0));
  ::kill(b, SIGTERM);
  const int code = exit_code(b);
  const std::string log = slurp(path("b.log"));
  ASSERT_EQ(code, 128 + SIGTERM) << log;
  EXPECT_NE(log.find(", 1 stopped, 2 not started;"), std::string::npos) << log;
  const nlohmann::json status = nlohmann::json::parse(slurp(path("out/sweep.json")));  // B wrote it last
  ASSERT_EQ(status["cells"].size(), 3u);
  for (const auto& c : status["cells"]) EXPECT_NE(c["status"], "running") << c.dump();
  EXPECT_EQ(status["cells"][0]["status"], "pending") << status.dump();
  EXPECT_EQ(status["cells"][1]["status"], "stopped") << status.dump();
}

// SIGTERM to `qmp train --seeds`'s parent alone (as `kill PID` sends it): the parent passes it
// on, and its children stop at their checkpoints.
TEST_F(InterruptCli, ATermToTheParentOfSeedsReachesEverySeedsRun) {
  std::vector<std::string> args = train_args(path("runs"), "200000", "1000", "2", /*threads (runs at a time)=*/"2");
  args.insert(args.end(), {"--seeds", "0-1"});
  const pid_t pid = start(args, path("seeds.log"));
  const std::vector<std::string> runs = {path("runs/seed0"), path("runs/seed1")};
  ASSERT_TRUE(wait_for([&] { return evaluations(runs[0]) >= 1 && evaluations(runs[1]) >= 1; }))
      << slurp(path("seeds.log"));
  ::kill(pid, SIGTERM);
  const int code = exit_code(pid);
  const std::string log = slurp(path("seeds.log"));
  ASSERT_EQ(code, 128 + SIGTERM) << log;
  EXPECT_NE(log.find("qmp train: stopped by SIGTERM: "), std::string::npos) << log;
  EXPECT_NE(log.find("`qmp train --resume --seeds 0-1 --out " + path("runs") + "` continues them"), std::string::npos)
      << log;
  EXPECT_EQ(log.find("FAILED"), std::string::npos) << log;
  for (const std::string& r : runs) {
    EXPECT_TRUE(unlocked(r)) << r;
    const std::string train_log = slurp(r + "/train.log");
    EXPECT_NE(train_log.find("stopped at its checkpoint at"), std::string::npos) << train_log;
  }
}

// A batch of seeds in one process, stopped: the command it prints continues it batched.
TEST_F(InterruptCli, AStoppedBatchOfSeedsNamesTheBatchedResume) {
  std::vector<std::string> args = train_args(path("runs"), "200000", "1000", "2");
  args.insert(args.end(), {"--seeds", "0-1", "--batch-seeds", "2"});
  const pid_t pid = start(args, path("batch.log"));
  ASSERT_TRUE(wait_for([&] { return evaluations(path("runs/seed0")) >= 1; })) << slurp(path("batch.log"));
  ::kill(pid, SIGTERM);
  const int code = exit_code(pid);
  const std::string log = slurp(path("batch.log"));
  ASSERT_EQ(code, 128 + SIGTERM) << log;
  EXPECT_NE(log.find(path("runs/seed1") + " at its checkpoint at "), std::string::npos) << log;
  EXPECT_NE(log.find("`qmp train --resume --seeds 0-1 --batch-seeds 2 --out " + path("runs") + "` continues it"),
            std::string::npos)
      << log;
}

}  // namespace
