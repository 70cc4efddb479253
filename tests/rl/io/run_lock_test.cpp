// One process per run directory: a second holder is refused with the first one named, a lock left
// by a dead process is taken over, and write_atomic's orphaned temporaries are cleaned up.
#include "rl/io/run_lock.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "common/scratch_dir.hpp"

namespace qmp::rl::io {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using RunLockTest = qmp::test::ScratchDirTest;

TEST_F(RunLockTest, ASecondHolderIsRefusedNamingTheFirst) {
  const RunLock first(dir());
  EXPECT_EQ(first.taken_over_from(), "");
  try {
    const RunLock second(dir());  // flock is per open file, so this conflicts within one process too
    FAIL() << "second lock taken";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr(dir() + ": in use by another process"));
    EXPECT_THAT(e.what(), HasSubstr("pid " + std::to_string(::getpid())));
  }
}

TEST_F(RunLockTest, IsFreeAgainOnceReleased) {
  { const RunLock first(dir()); }
  const RunLock again(dir());
  EXPECT_EQ(again.taken_over_from(), "") << "a normal release leaves nothing to take over";
}

TEST_F(RunLockTest, ALockLeftByADeadProcessIsTakenOverAndReported) {
  std::ofstream(dir() + "/train.lock") << "qmp train, pid 4194999 on elsewhere, since 2026-12-17T00:00:00Z\n";
  const RunLock lock(dir());
  EXPECT_THAT(lock.taken_over_from(), HasSubstr("pid 4194999"));
}

TEST_F(RunLockTest, RemovesOnlyTheTemporariesOfAtomicWrites) {
  for (const char* f : {"checkpoint.bin.tmp.1234", "progress.csv.tmp.7", "checkpoint.bin", "notes.tmp.txt", "x.tmp."})
    std::ofstream(dir() + "/" + f) << "x";
  EXPECT_EQ(remove_stale_temporaries(dir()), 2);
  EXPECT_FALSE(fs::exists(dir() + "/checkpoint.bin.tmp.1234"));
  EXPECT_FALSE(fs::exists(dir() + "/progress.csv.tmp.7"));
  for (const char* kept : {"checkpoint.bin", "notes.tmp.txt", "x.tmp."}) EXPECT_TRUE(fs::exists(dir() + "/" + kept)) << kept;
}

}  // namespace
}  // namespace qmp::rl::io
