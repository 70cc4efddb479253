// Issue 15's reproducers, from the outside: each bad input is a one-line error that names what
// was wrong, and damaged or contested run directories are refused rather than trained on.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "common/qmp_cli.hpp"
#include "common/scratch_dir.hpp"
#include "rl/io/run_lock.hpp"

namespace {

namespace fs = std::filesystem;

using qmp::test::slurp;
using qmp::test::spit;
using Out = qmp::test::QmpOut;

Out run(const std::string& args) { return qmp::test::run_qmp(args); }
int lines(const std::string& s) { return qmp::test::count_lines(s); }

class HostileInput : public qmp::test::ScratchDirTest {
 protected:
  // A tiny point run: 3 evaluations, a checkpoint after each.
  static std::string tiny(const std::string& seed = "0") {
    return " --env point --method qmp --seed " + seed + " --env-steps 1200 --set sac.hidden=[16,16]" +
           " --set sac.batch_size=16 --set train.min_buffer=32 --set train.steps_per_update=8" +
           " --set train.grad_steps=1 --set eval.interval=400 --set eval.episodes=2 --quiet";
  }
  // Trains `name` to the end; returns its directory.
  std::string trained(const std::string& name, const std::string& seed = "0") {
    const std::string d = path(name);
    const Out o = run("train --out " + d + tiny(seed));
    EXPECT_EQ(o.code, 0) << o.text;
    return d;
  }
  static std::string deterministic_columns(const std::string& csv) { return qmp::test::deterministic_columns(csv); }
};

void expect_one_line_error(const std::string& args, const std::string& must_contain) {
  const Out o = run(args);
  EXPECT_NE(o.code, 0) << args;
  EXPECT_EQ(lines(o.text), 1) << args << "\n" << o.text;
  EXPECT_NE(o.text.find(must_contain), std::string::npos) << args << "\n" << o.text;
}

TEST_F(HostileInput, BadValuesAreOneLineErrors) {
  const std::string out = " --out " + path("never");
  const std::string point = "train --env point --method qmp" + out;
  fs::create_directories(path("a-dir"));
  struct Case {
    std::string args, must_contain;
  } cases[] = {
      {"info --seconds nan", "--seconds"},
      {"info --seconds inf", "--seconds"},
      {point + " --seed -1", "--seed"},
      {point + " --seed ''", "--seed"},
      {point + " --seed 18446744073709551616", "--seed"},
      {point + " --seed 9223372036854775808", "--seed"},
      {"train --env point --method qmp --seeds 9223372036854775807-9223372036854775808" + out, "--seeds"},
      {"train --env point --method qmp --seeds 1-2-3" + out, "--seeds '1-2-3'"},
      {"train --env point --method qmp --seeds 3-1" + out, "--seeds '3-1'"},
      {"train --env point --method qmp --seeds -" + out, "--seeds '-'"},
      {"train --env point --method qmp --seeds 0-9223372036854775807" + out, "at most 100000 seeds"},
      {point + " --preset " + path("a-dir") + "/", "is a directory"},
      {point + " --preset /dev/zero", "/dev/zero: not a regular file"},
      {"train --env maze --method qmp --set env.maze=/dev/zero" + out, "/dev/zero: not a regular file"},
      {point + " --set env.name=maze", "contradicts --env point"},
      {point + " --set sac.lr=1e-50", "sac.lr: expected 0 or a value a float holds"},
      {point + " --set train.method=separated", "contradicts --method qmp"},
      {point + " --seed 3 --set train.seed=5", "--seed and --set train.seed"},
      {point + " --set \"$(printf 'sac.precision=a\\nb')\"", "sac.precision"},  // a newline echoed back
      {"train --env point --method qmp --out ''", "--out"},
      {"eval --env point --episodes 1 --json ''", "--json"},
      {"eval --env point --episodes 1 --record ''", "--record"},
      {"eval --env point --episodes 1 --record " + path("no-such-dir") + "/steps.csv", "--record"},
      {"eval --env point --episodes 1 --seed -3", "--seed"},
      {"report " + path("a-dir") + " --confidence nan", "--confidence"},
      {"report " + path("a-dir") + " --threshold nan", "--threshold"},
      {"report " + path("a-dir") + " --window nan", "--window"},
      {"report " + path("a-dir") + " --change-level 2", "--change-level"},
      {point + " --set train.replay_capacity=1000000000 --env-steps 10000000000", "train.replay_capacity / train.env_steps: this run needs at least"},
      {point + " --set sac.hidden=[65536,65536,65536]", "sac.hidden: this run needs at least"},
      {"train --resume --out " + path("a-dir") + " --set sac.lr=1", "--resume continues the run"},
      {"train --resume --out " + path("a-dir") + " --env point --seed 2", "--env, --seed cannot change it"},
  };
  for (const Case& c : cases) expect_one_line_error(c.args, c.must_contain);
}

TEST_F(HostileInput, OutputsNeverReplaceANonRegularFile) {
  const std::string fifo = path("fifo"), link = path("link");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  fs::create_symlink(path("target.json"), link);
  expect_one_line_error("eval --env point --episodes 1 --json " + fifo, "not a regular file (a device, FIFO or socket)");
  expect_one_line_error("eval --env point --episodes 1 --json " + link, "not a regular file (a symlink)");
  expect_one_line_error("eval --env point --episodes 1 --json /dev/null", "/dev/null: exists and is not a regular file");
  expect_one_line_error("eval --env point --episodes 1 --record " + fifo, "--record " + fifo + ": exists and is not a regular file");
  expect_one_line_error("eval --env point --episodes 1 --record " + link, "not a regular file (a symlink)");
  EXPECT_TRUE(fs::is_fifo(fifo));
  EXPECT_TRUE(fs::is_symlink(link));
  EXPECT_FALSE(fs::exists(path("target.json")));
  EXPECT_TRUE(fs::is_character_file("/dev/null"));
}

TEST_F(HostileInput, DamagedCheckpointsAreRefused) {
  const std::string d = trained("run");
  const std::string ck = d + "/checkpoint.bin", good = slurp(ck);
  std::string flipped = good;
  flipped[flipped.size() / 2] = char(flipped[flipped.size() / 2] ^ 0x10);
  spit(ck, flipped);
  expect_one_line_error("train --resume --quiet --out " + d + " --env-steps 1600", "checksum mismatch");
  spit(ck, good.substr(0, good.size() - 100));
  expect_one_line_error("train --resume --quiet --out " + d + " --env-steps 1600", "cut or extended");
  // A checkpoint copied in from another seed's run: config.toml says seed 0.
  const std::string other = trained("other", "7");
  fs::copy_file(other + "/checkpoint.bin", ck, fs::copy_options::overwrite_existing);
  expect_one_line_error("train --resume --quiet --out " + d + " --env-steps 1600", "train.seed is 0 but");
  spit(ck, good);
  EXPECT_EQ(run("train --resume --quiet --out " + d + " --env-steps 1600").code, 0);
}

// A checkpoint from before the D4RL maze (format 2: "QMPCKPT2" and the same payload without the
// training sessions, no envelope) of a maze run that names no maze file was trained on another
// geometry.
TEST_F(HostileInput, AMazeCheckpointFromBeforeTheD4rlMazeIsRefused) {
  const std::string maze = " --env maze --method separated --env-steps 400 --set sac.hidden=[8,8] --set sac.batch_size=8"
                           " --set train.min_buffer=32 --set eval.interval=200 --set eval.episodes=1 --quiet";
  auto as_legacy = [](const std::string& dir) {
    const std::string v4 = slurp(dir + "/checkpoint.bin");
    // The payload ends with the sessions: a count, then per session its first env step, four
    // length-prefixed strings (as summary.json lists them) and the thread count.
    size_t sessions_bytes = 8;
    const nlohmann::json summary = nlohmann::json::parse(slurp(dir + "/summary.json"));
    for (const auto& t : summary["sessions"]) {
      sessions_bytes += 8 + 4;
      for (const char* k : {"build_commit", "backend", "host", "started"})
        sessions_bytes += 8 + t[k].get<std::string>().size();
    }
    spit(dir + "/checkpoint.bin", "QMPCKPT2" + v4.substr(24, v4.size() - 24 - sessions_bytes));  // envelope off
  };
  const std::string d = path("maze");
  ASSERT_EQ(run("train --out " + d + maze).code, 0);
  as_legacy(d);
  expect_one_line_error("train --resume --quiet --out " + d + " --env-steps 600",
                        "a maze run from before the maze took D4RL's geometry");
  // With its maze file named, the same legacy checkpoint resumes.
  const std::string named = path("maze-named");
  ASSERT_EQ(run("train --out " + named + maze + " --set env.maze=" + std::string(QMP_SOURCE_DIR) +
                "/sim/data/maze/large_maze_centred_rigid.toml")
                .code,
            0);
  as_legacy(named);
  const Out o = run("train --resume --quiet --out " + named + " --env-steps 600");
  EXPECT_EQ(o.code, 0) << o.text;
}

TEST_F(HostileInput, AnEditedOrCutConfigIsRefusedNamingTheField) {
  const std::string d = trained("run");
  const std::string cfg = d + "/config.toml", good = slurp(cfg);
  std::string edited = good;
  const size_t at = edited.find("\nlr = ");
  ASSERT_NE(at, std::string::npos) << good;
  edited.insert(at + 6, "0.5");  // lr = 0.0003 -> lr = 0.50.0003 -> lr = 0.5 with the rest cut below
  spit(cfg, edited.substr(0, at + 9) + edited.substr(edited.find('\n', at + 1)));
  expect_one_line_error("train --resume --quiet --out " + d + " --env-steps 1600", "sac.lr is 0.5 but");
  // Cut just after "lr = 0": a valid TOML file whose later fields are the defaults.
  spit(cfg, good.substr(0, at + 7) + "\n");
  const Out o = run("train --resume --quiet --out " + d + " --env-steps 1600");
  EXPECT_NE(o.code, 0);
  EXPECT_EQ(lines(o.text), 1) << o.text;
  EXPECT_NE(o.text.find("cannot change on resume"), std::string::npos) << o.text;
}

TEST_F(HostileInput, ARunKilledBeforeItsFirstCheckpointRestartsAsTheSameRun) {
  const std::string d = trained("run");
  const std::string reference = deterministic_columns(slurp(d + "/progress.csv"));
  // What a kill before the first checkpoint leaves: config.toml and a header-only progress.csv,
  // plus a temporary from a write in flight.
  fs::remove(d + "/checkpoint.bin");
  fs::remove(d + "/summary.json");
  const std::string csv = slurp(d + "/progress.csv");
  spit(d + "/progress.csv", csv.substr(0, csv.find('\n') + 1));
  expect_one_line_error("train --out " + d + tiny(), "already holds a run (use --resume");
  spit(d + "/checkpoint.bin.tmp.4194999", "half a checkpoint");
  const Out o = run("train --resume --out " + d + " --plain");
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("no checkpoint yet"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("removed 1 temporary file"), std::string::npos) << o.text;
  EXPECT_FALSE(fs::exists(d + "/checkpoint.bin.tmp.4194999"));
  EXPECT_EQ(deterministic_columns(slurp(d + "/progress.csv")), reference);
}

TEST_F(HostileInput, ARunDirectoryHasOneTrainerAtATime) {
  const std::string d = trained("run");
  {
    const qmp::rl::io::RunLock held(d);  // as a trainer in another process would hold it
    expect_one_line_error("train --resume --quiet --out " + d + " --env-steps 1600",
                          "in use by another process (qmp train, pid " + std::to_string(::getpid()));
  }
  spit(d + "/train.lock", "qmp train, pid 4194999 on elsewhere, since 2026-12-17T00:00:00Z\n");
  const Out o = run("train --resume --plain --out " + d + " --env-steps 1600");
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("took over the lock left by a process that is gone (qmp train, pid 4194999"), std::string::npos)
      << o.text;
  EXPECT_EQ(slurp(d + "/train.lock"), "") << "released on exit";
}

TEST_F(HostileInput, ReportRefusesBadRowsAndCountsARunOnce) {
  const std::string d = trained("run");
  Out o = run("report --reps 200 " + d + " " + d + " " + root_.string());
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("named more than once; counted once"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("| 1 "), std::string::npos) << "one run\n" << o.text;

  const std::string csv = slurp(d + "/progress.csv");
  const std::string header = csv.substr(0, csv.find('\n') + 1), row = csv.substr(header.size());
  const size_t c0 = row.find(',', row.find(',', row.find(',', row.find(',') + 1) + 1) + 1);  // success_task0
  auto with_task0 = [&](const std::string& v) {
    std::string r = row;
    r.replace(c0 + 1, r.find(',', c0 + 1) - c0 - 1, v);
    return header + r;
  };
  for (const char* v : {"1.5", "nan", "-0.1", "abc", ""}) {
    spit(d + "/progress.csv", with_task0(v));
    expect_one_line_error("report --reps 200 " + d, "progress.csv: line 2, column success_task0");
  }
  spit(d + "/progress.csv", header);
  expect_one_line_error("report --reps 200 " + d, "no run with an evaluation found");
  spit(d + "/progress.csv", "");
  expect_one_line_error("report --reps 200 " + d, "empty (expected a header line)");
}

}  // namespace
