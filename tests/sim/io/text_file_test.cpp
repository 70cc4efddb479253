#include "sim/io/text_file.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

namespace qmp::sim::io {
namespace {

using ::testing::HasSubstr;

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("qmp_text_file_" + std::to_string(getpid()) + "_" + name)).string();
}

std::string error_of(const std::string& path, std::size_t limit) {
  try {
    read_text_file(path, limit, "test file");
  } catch (const InputFileError& e) {
    return e.what();
  }
  return "";
}

TEST(ReadTextFile, ReadsAWholeFileAtTheLimit) {
  const std::string p = temp_path("ok");
  std::ofstream(p, std::ios::binary) << std::string(70000, 'x') << "end";
  EXPECT_EQ(read_text_file(p, 70003, "test file"), std::string(70000, 'x') + "end");
  std::filesystem::remove(p);
}

TEST(ReadTextFile, RefusesAFileOverTheLimitNamingPathAndLimit) {
  const std::string p = temp_path("big");
  std::ofstream(p, std::ios::binary) << std::string(101, 'x');
  const std::string e = error_of(p, 100);
  EXPECT_THAT(e, HasSubstr(p));
  EXPECT_THAT(e, HasSubstr("test file is 101 bytes, more than the limit of 100"));
  std::filesystem::remove(p);
}

TEST(ReadTextFile, RefusesDevicesFifosDirectoriesAndMissingFiles) {
  EXPECT_THAT(error_of("/dev/zero", 100), HasSubstr("/dev/zero: not a regular file, expected a test file"));
  const std::string fifo = temp_path("fifo");
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_THAT(error_of(fifo, 100), HasSubstr("not a regular file"));  // and does not block opening it
  std::filesystem::remove(fifo);
  EXPECT_THAT(error_of(std::filesystem::temp_directory_path().string(), 100), HasSubstr("is a directory"));
  EXPECT_THAT(error_of(temp_path("missing"), 100), HasSubstr("no such file"));
}

}  // namespace
}  // namespace qmp::sim::io
