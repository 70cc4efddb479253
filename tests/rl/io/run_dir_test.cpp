// Files that appear whole or not at all: AtomicFile (and write_atomic on top of it) leaves the old
// file in place until commit(), and no temporary behind when it is abandoned or cannot write.
#include "rl/io/run_dir.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "common/scratch_dir.hpp"

namespace qmp::rl::io {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class AtomicFileTest : public qmp::test::ScratchDirTest {
 protected:
  int files() const { return int(std::distance(fs::directory_iterator(root_), fs::directory_iterator{})); }
};

TEST_F(AtomicFileTest, TheOldFileStaysUntilCommitThenTheNewOneIsWhole) {
  const std::string file = path("steps.csv");
  write_atomic(file, "old\n");
  {
    AtomicFile f(file);
    for (int k = 0; k < 1000; ++k) f.out() << "row " << k << "\n";
    EXPECT_EQ(read_file(file), "old\n") << "visible before commit";
    EXPECT_EQ(files(), 2) << "the file and its temporary";
    f.commit();
  }
  std::ostringstream want;
  for (int k = 0; k < 1000; ++k) want << "row " << k << "\n";
  EXPECT_EQ(read_file(file), want.str());
  EXPECT_EQ(files(), 1) << "no temporary left";
}

TEST_F(AtomicFileTest, AnAbandonedFileLeavesNothingBehind) {
  const std::string file = path("steps.csv");
  try {
    AtomicFile f(file);
    f.out() << "half a row";
    throw std::runtime_error("the evaluation failed");
  } catch (const std::runtime_error&) {
  }
  EXPECT_EQ(files(), 0);
  write_atomic(file, "old\n");
  {
    AtomicFile f(file);
    f.out() << "new";
  }  // never committed
  EXPECT_EQ(read_file(file), "old\n");
  EXPECT_EQ(files(), 1);
}

TEST_F(AtomicFileTest, FailuresNameThePath) {
  const std::string missing_dir = path("no-such-dir/steps.csv");
  try {
    AtomicFile f(missing_dir);
    FAIL() << "opened a file in a missing directory";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr(missing_dir));
  }
  if (fs::exists("/dev/full")) {  // a device: refused before anything is written
    EXPECT_THROW(AtomicFile("/dev/full"), std::runtime_error);
  }
  // The rename fails: the target became a directory after the temporary was opened.
  const std::string file = path("target");
  AtomicFile f(file);
  f.out() << "bytes";
  fs::create_directories(fs::path(file) / "inside");
  try {
    f.commit();
    FAIL() << "renamed over a non-empty directory";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr(file + ": cannot rename into place"));
  }
}

}  // namespace
}  // namespace qmp::rl::io
