// Maze layout/task files: every malformed file gets a one-line MazeFileError naming the file,
// the line and/or the cell.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "sim/maze/maze_env.hpp"
#include "sim/registry.hpp"

namespace qmp::sim {
namespace {

const char* kGood =
    "layout = \"\"\"\n"   // line 1
    "######\n"            // line 2: row 0
    "#OO#O#\n"            // line 3: row 1
    "#OOOO#\n"            // line 4: row 2
    "######\n"            // line 5: row 3
    "\"\"\"\n"
    "[[tasks]]\n"
    "start = [1, 1]\n"
    "goal = [1, 4]\n";

// Parses `text` and returns the error message; fails the test when nothing is thrown.
std::string error_of(const std::string& text) {
  try {
    parse_maze_model(text, "bad.toml");
  } catch (const MazeFileError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
    EXPECT_EQ(msg.rfind("bad.toml:", 0), 0u) << "names the file first: " << msg;
    return msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type: " << e.what();
    return "";
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return "";
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

#define EXPECT_HAS(msg, part) EXPECT_NE((msg).find(part), std::string::npos) << (msg)

TEST(MazeFile, GoodFileParses) {
  const MazeModel m = parse_maze_model(kGood, "good.toml");
  EXPECT_EQ(m.rows, 4);
  EXPECT_EQ(m.cols, 6);
  ASSERT_EQ(m.n_task(), 1);
  EXPECT_EQ(m.tasks[0].goal, (MazeCell{1, 4}));
  EXPECT_EQ(m.tasks[0].path_cells, 5);  // (1,1) (2,1) (2,2) (2,3) (2,4) (1,4)
}

TEST(MazeFile, RaggedGridNamesTheRowAndLine) {
  const std::string msg = error_of(replace(kGood, "#OOOO#\n", "#OOOOO#\n"));
  EXPECT_HAS(msg, "bad.toml:4:");
  EXPECT_HAS(msg, "layout row 2");
  EXPECT_HAS(msg, "has 7 cells, expected 6");
}

TEST(MazeFile, EmptyInteriorRowIsRagged) {
  const std::string msg = error_of(replace(kGood, "#OOOO#\n", "\n"));
  EXPECT_HAS(msg, "layout row 2");
  EXPECT_HAS(msg, "has 0 cells");
}

TEST(MazeFile, EmptyGrid) {
  EXPECT_HAS(error_of("layout = \"\"\"\n\n\"\"\"\n[[tasks]]\nstart = [0, 0]\ngoal = [0, 0]\n"), "'layout' is empty");
  EXPECT_HAS(error_of("[[tasks]]\nstart = [0, 0]\ngoal = [0, 0]\n"), "missing 'layout'");
  EXPECT_HAS(error_of("layout = 3\n"), "bad.toml:1: 'layout' must be a string");
}

TEST(MazeFile, UnknownCharacterNamesTheCell) {
  const std::string msg = error_of(replace(kGood, "#OO#O#\n", "#OO#X#\n"));
  EXPECT_HAS(msg, "bad.toml:3:");
  EXPECT_HAS(msg, "layout row 1, col 4");
  EXPECT_HAS(msg, "unknown character 'X'");
}

TEST(MazeFile, StartOrGoalOnAWall) {
  std::string msg = error_of(replace(kGood, "start = [1, 1]", "start = [1, 3]"));
  EXPECT_HAS(msg, "bad.toml:8:");
  EXPECT_HAS(msg, "tasks[0].start = (1, 3) is on a wall");
  msg = error_of(replace(kGood, "goal = [1, 4]", "goal = [0, 2]"));
  EXPECT_HAS(msg, "bad.toml:9:");
  EXPECT_HAS(msg, "tasks[0].goal = (0, 2) is on a wall");
}

TEST(MazeFile, StartOrGoalOutsideTheGrid) {
  std::string msg = error_of(replace(kGood, "start = [1, 1]", "start = [4, 1]"));
  EXPECT_HAS(msg, "tasks[0].start = (4, 1) is outside the 4x6 grid");
  msg = error_of(replace(kGood, "goal = [1, 4]", "goal = [1, -1]"));
  EXPECT_HAS(msg, "tasks[0].goal = (1, -1) is outside");
}

TEST(MazeFile, UnreachableGoal) {
  // Wall off (1, 4): its only free neighbour is (2, 4).
  const std::string msg = error_of(replace(kGood, "#OOOO#\n", "#OOO##\n"));
  EXPECT_HAS(msg, "bad.toml:7:");
  EXPECT_HAS(msg, "tasks[0]: goal (1, 4) cannot be reached from start (1, 1)");
}

TEST(MazeFile, MalformedTasks) {
  EXPECT_HAS(error_of(replace(kGood, "[[tasks]]\nstart = [1, 1]\ngoal = [1, 4]\n", "")), "no [[tasks]]");
  EXPECT_HAS(error_of(replace(kGood, "goal = [1, 4]\n", "")), "tasks[0].goal is missing");
  EXPECT_HAS(error_of(replace(kGood, "goal = [1, 4]", "goal = [1, 4, 2]")), "tasks[0].goal must be a pair of integers");
  EXPECT_HAS(error_of(replace(kGood, "goal = [1, 4]", "goal = [1.5, 4]")), "tasks[0].goal must be a pair of integers");
  EXPECT_HAS(error_of(replace(kGood, "goal = [1, 4]", "goal = [1, 4]\nspeed = 3")), "unknown key 'tasks[0].speed'");
}

TEST(MazeFile, UnknownKeysAndBadValues) {
  EXPECT_HAS(error_of("mazes = 1\n" + std::string(kGood)), "unknown key 'mazes'");
  EXPECT_HAS(error_of(replace(kGood, "[[tasks]]", "[physics]\nmas = 4.0\n[[tasks]]")), "unknown key 'physics.mas'");
  EXPECT_HAS(error_of(replace(kGood, "[[tasks]]", "[physics]\ndt = -0.01\n[[tasks]]")), "physics.dt must be a positive number");
  EXPECT_HAS(error_of(replace(kGood, "[[tasks]]", "[physics]\nmax_episode_steps = 1.5\n[[tasks]]")),
             "physics.max_episode_steps must be an integer");
  EXPECT_HAS(error_of(replace(kGood, "[[tasks]]", "frame_offset = 0.7\n[[tasks]]")), "frame_offset must be a number in [0, 0.4]");
}

TEST(MazeFile, TomlSyntaxErrorNamesLineAndColumn) {
  const std::string msg = error_of(replace(kGood, "start = [1, 1]", "start = = [1, 1]"));
  EXPECT_HAS(msg, "bad.toml:8:");
  EXPECT_HAS(msg, "TOML syntax error");
}

TEST(MazeFile, MissingFile) {
  try {
    load_maze_model("/nonexistent/maze.toml");
    FAIL() << "no error";
  } catch (const MazeFileError& e) {
    EXPECT_HAS(std::string(e.what()), "/nonexistent/maze.toml: cannot open");
  }
}

TEST(MazeFile, BuiltinFileLoadsFromDisk) {
  const MazeModel m = load_maze_model(builtin_maze_path());
  EXPECT_EQ(m.n_task(), 10);
}

TEST(MazeOptions, EnvMazeLoadsAFileAndUnknownKeysAreErrors) {
  const std::string path = std::string(QMP_BINARY_DIR) + "/maze_option_test.toml";
  {
    std::ofstream out(path);
    out << kGood;
  }
  const EnvFamily& fam = find_env_family("maze");
  auto env = fam.make(3, 1, {{"maze", path}});
  EXPECT_EQ(env->n_task(), 1);
  env->reset_all();
  EXPECT_NEAR(env->obs()[0], 1.0f, 0.11f);
  std::remove(path.c_str());
  try {
    fam.make(3, 1, {{"mazee", path}});
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_HAS(std::string(e.what()), "unknown env option 'env.mazee'");
  }
  try {
    fam.make(3, 1, {{"shard_size", "x12"}});
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_HAS(std::string(e.what()), "env.shard_size = 'x12'");
  }
  EXPECT_THROW(fam.make(3, 1, {{"maze", "/nonexistent.toml"}}), MazeFileError);
}

}  // namespace
}  // namespace qmp::sim
