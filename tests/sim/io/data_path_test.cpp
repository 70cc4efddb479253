// The data resolver's order (explicit path, override variable, QMP_DATA_DIR, share/qmp beside
// or above the binary) and its errors, which name what was set or every place it looked.
#include "sim/io/data_path.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>

namespace {

namespace fs = std::filesystem;
using qmp::sim::io::data_path;
using qmp::sim::io::DataNotFound;

// Sets (or unsets) a variable for one test and restores it after.
class EnvVar {
 public:
  EnvVar(const char* name, const char* value) : name_(name) {
    if (const char* v = std::getenv(name)) old_ = v;
    if (value) ::setenv(name, value, 1);
    else ::unsetenv(name);
  }
  ~EnvVar() {
    if (old_) ::setenv(name_, old_->c_str(), 1);
    else ::unsetenv(name_);
  }

 private:
  const char* name_;
  std::optional<std::string> old_;
};

std::string error_of(const std::string& rel, const std::string& explicit_path = "", const char* env = nullptr) {
  try {
    data_path(rel, explicit_path, env);
  } catch (const DataNotFound& e) {
    return e.what();
  }
  return "";
}

class DataPath : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("qmp_data_path_test_" + std::to_string(::getpid()));
    fs::create_directories(root_ / "maze");
    std::ofstream(root_ / "maze" / "layout.toml") << "x = 1\n";
  }
  void TearDown() override { fs::remove_all(root_); }
  fs::path root_;
  EnvVar no_data_{"QMP_DATA_DIR", nullptr}, no_override_{"QMP_TEST_OVERRIDE", nullptr};
};

TEST_F(DataPath, TheBuildTreeHasTheShareQmpLayout) {
  // This test binary lives in the build tree, whose share/qmp links to the sources' data.
  for (const char* rel : {"presets", "presets/maze.toml", "maze/large_maze.toml", "models/arm6.xml"}) {
    const std::string p = data_path(rel);
    EXPECT_TRUE(fs::exists(p)) << p;
    EXPECT_NE(p.find("share/qmp/"), std::string::npos) << p;
  }
}

TEST_F(DataPath, AnExplicitPathWinsAndMustExist) {
  const std::string mine = (root_ / "maze" / "layout.toml").string();
  EnvVar data("QMP_DATA_DIR", root_.c_str());
  EXPECT_EQ(data_path("maze/large_maze.toml", mine), mine);
  const std::string e = error_of("maze/large_maze.toml", mine + ".missing");
  EXPECT_NE(e.find(mine + ".missing"), std::string::npos) << e;
}

TEST_F(DataPath, TheOverrideVariableComesBeforeTheDataRoot) {
  EnvVar data("QMP_DATA_DIR", "/nonexistent");
  EnvVar over("QMP_TEST_OVERRIDE", (root_ / "maze").c_str());
  EXPECT_EQ(data_path("maze", "", "QMP_TEST_OVERRIDE"), (root_ / "maze").string());
  EnvVar bad("QMP_TEST_OVERRIDE", "/nonexistent/presets");
  const std::string e = error_of("presets", "", "QMP_TEST_OVERRIDE");
  EXPECT_NE(e.find("QMP_TEST_OVERRIDE=/nonexistent/presets"), std::string::npos) << e;
}

TEST_F(DataPath, TheDataRootVariableIsAuthoritative) {
  EnvVar data("QMP_DATA_DIR", root_.c_str());
  EXPECT_EQ(data_path("maze/layout.toml"), (root_ / "maze" / "layout.toml").string());
  // Set but without the file: that is the error, not a silent fall back to the build tree.
  const std::string e = error_of("maze/large_maze.toml");
  EXPECT_NE(e.find("QMP_DATA_DIR=" + root_.string()), std::string::npos) << e;
  EXPECT_NE(e.find("maze/large_maze.toml"), std::string::npos) << e;
}

TEST_F(DataPath, NotFoundListsWhereItLooked) {
  const std::string e = error_of("maze/no_such_layout.toml", "", "QMP_TEST_OVERRIDE");
  EXPECT_NE(e.find("looked in: "), std::string::npos) << e;
  EXPECT_NE(e.find("share/qmp/maze/no_such_layout.toml"), std::string::npos) << e;
  EXPECT_NE(e.find("QMP_TEST_OVERRIDE is unset"), std::string::npos) << e;
  EXPECT_NE(e.find("set QMP_DATA_DIR"), std::string::npos) << e;
}

}  // namespace
