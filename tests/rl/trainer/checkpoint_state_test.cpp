// The trainer's checkpoint format: the training sessions (version 4) round-trip, a damaged
// session count is refused, and a version-3 file (the fuzz seed of 2026-12-21) still reads,
// with no sessions.
#include "rl/trainer/checkpoint_state.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "common/checkpoint_seed.hpp"
#include "rl/io/checkpoint.hpp"
#include "rl/io/run_dir.hpp"

namespace qmp::rl {
namespace {

using Learner = test::SeedRunLearner;  // the fuzz seed run's shapes

CheckpointState with_sessions() {
  CheckpointState s;
  s.config_toml = "[env]\nname = \"point\"\n";
  s.backend = "fp32";
  s.env_steps = 4000;
  s.csv = "env_steps\n";
  s.sessions = {{0, "3fc3cf221d5a", "bf16-avx512", "vm-1", "2026-12-21T19:28:00Z", 1},
                {2000, "014505f6d51b-dirty", "fp32", "", "", 2}};
  return s;
}

TEST(CheckpointState, SessionsRoundTrip) {
  Learner l;
  const CheckpointState s = with_sessions();
  const CheckpointState back = read_checkpoint(write_checkpoint(s, *l.sac, l.replay), "ck.bin", *l.sac, l.replay, {});
  EXPECT_EQ(back.version, io::kCheckpointVersion);
  ASSERT_EQ(back.sessions.size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(back.sessions[k].from_env_steps, s.sessions[k].from_env_steps);
    EXPECT_EQ(back.sessions[k].build_commit, s.sessions[k].build_commit);
    EXPECT_EQ(back.sessions[k].backend, s.sessions[k].backend);
    EXPECT_EQ(back.sessions[k].host, s.sessions[k].host);
    EXPECT_EQ(back.sessions[k].started_utc, s.sessions[k].started_utc);
    EXPECT_EQ(back.sessions[k].threads, s.sessions[k].threads);
  }
  EXPECT_EQ(back.env_steps, 4000);
  EXPECT_EQ(back.csv, s.csv);
}

TEST(CheckpointState, ADamagedSessionCountIsRefusedNotAllocated) {
  Learner l;
  CheckpointState s = with_sessions();
  s.sessions.clear();
  const std::string file = write_checkpoint(s, *l.sac, l.replay);
  // The payload ends with the session count (0 here): make it 2^62 and reseal.
  std::string payload = io::open_checkpoint(file, "ck.bin").payload;
  payload.replace(payload.size() - 8, 8, std::string("\0\0\0\0\0\0\0\x40", 8));
  try {
    read_checkpoint(io::seal_checkpoint(payload), "ck.bin", *l.sac, l.replay, {});
    ADD_FAILURE() << "a count of 2^62 sessions was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("ck.bin: corrupt training-session count"));
  }
}

TEST(CheckpointState, VersionThreeFilesStillReadWithoutSessions) {
  Learner l;
  const std::string path = std::string(QMP_SOURCE_DIR) + "/tests/fuzz/corpus/checkpoint/point-qmp-8x8-v3.ckpt";
  const CheckpointState s = read_checkpoint(io::read_file(path), path, *l.sac, l.replay, {});
  EXPECT_EQ(s.version, 3);
  EXPECT_TRUE(s.sessions.empty());
  EXPECT_EQ(s.env_steps, 400);
}

}  // namespace
}  // namespace qmp::rl
