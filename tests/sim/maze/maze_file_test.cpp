// Maze layout/task files: every malformed file gets a one-line MazeFileError naming the file,
// the line and/or the cell.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "kernels/rng.hpp"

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
  EXPECT_HAS(error_of(replace(kGood, "[[tasks]]", "[physics]\ndt = -0.01\n[[tasks]]")),
             "physics.dt = -0.01 is out of range (expected a number in [0.0001, 0.1] (s))");
  EXPECT_HAS(error_of(replace(kGood, "[[tasks]]", "[physics]\nmax_episode_steps = 1.5\n[[tasks]]")),
             "physics.max_episode_steps must be an integer");
  EXPECT_HAS(error_of(replace(kGood, "[[tasks]]", "frame_offset = 0.7\n[[tasks]]")), "frame_offset must be a number in [0, 0.4]");
}

// ---- issue 15: values that passed the old double check and crashed or hung the physics ----

std::string with_physics(const std::string& line) { return replace(kGood, "[[tasks]]", "[physics]\n" + line + "\n[[tasks]]"); }

// The 7 float under/overflows that made Box2D assert (SIGABRT) in qmp eval / qmp train, and
// their neighbours: each is now a named error with the field, the line and the range.
TEST(MazeFile, PhysicsValuesAreCheckedAsFloatWithTheirRange) {
  const struct {
    const char* line;
    const char* expect;
  } cases[] = {
      {"mass = 1e-46", "bad.toml:8: physics.mass = 1e-46 is out of range (expected a number in [0.001, 1e+06] (kg))"},
      {"mass = 1e39", "physics.mass = 1e+39 is not finite as float, is out of range"},
      {"joint_damping = 1e39", "physics.joint_damping = 1e+39 is not finite as float, is out of range (expected a number in [0, 1e+06]"},
      {"gear = 1e39", "physics.gear = 1e+39 is not finite as float"},
      {"radius = 1e-46", "physics.radius = 1e-46 is out of range (expected a number in [0.01, 0.49] (m))"},
      {"dt = 1e-46", "physics.dt = 1e-46 is out of range"},
      {"dt = 1e39", "physics.dt = 1e+39 is not finite as float"},
      {"max_velocity = 1e39", "physics.max_velocity = 1e+39 is not finite as float"},
      {"max_velocity = 1e-46", "physics.max_velocity = 1e-46 is out of range"},
      {"goal_radius = 1e39", "physics.goal_radius = 1e+39 is not finite as float"},
      {"reset_velocity_noise = 1e39", "physics.reset_velocity_noise = 1e+39 is not finite as float"},
      {"mass = nan", "physics.mass = nan is not finite as float"},
      {"gear = inf", "physics.gear = inf is not finite as float"},
      {"mass = 0.0", "physics.mass = 0 is out of range"},
      {"radius = 0.5", "physics.radius = 0.5 is out of range"},
      {"wall_restitution = 1.5", "physics.wall_restitution = 1.5 is out of range (expected a number in [0, 1])"},
      {"wall_inset = 0.01", "physics.wall_inset = 0.01 is out of range (expected a number in [0, 0.009]"},
      {"wall_depth_rebound = -1", "physics.wall_depth_rebound = -1 is out of range"},
      {"wall_depth_rebound = 25.0\nwall_margin = 0.008\nwall_inset = 0.005",
       "bad.toml:7: physics.wall_margin + wall_inset must be at most 0.01 (Box2D's polygon skin"},
      {"mass = \"heavy\"", "physics.mass must be a number (expected a number in [0.001, 1e+06] (kg))"},
  };
  for (const auto& c : cases) EXPECT_HAS(error_of(with_physics(c.line)), c.expect);
}

// velocity_iterations = 10000000 was the allowed maximum and hung the first step.
TEST(MazeFile, SolverIterationsAndCountsAreBounded) {
  EXPECT_HAS(error_of(with_physics("velocity_iterations = 10000000")),
             "bad.toml:8: physics.velocity_iterations = 10000000 is out of range (expected an integer in [1, 100]");
  EXPECT_HAS(error_of(with_physics("position_iterations = 101")), "physics.position_iterations = 101 is out of range");
  EXPECT_HAS(error_of(with_physics("velocity_iterations = 0")), "physics.velocity_iterations = 0 is out of range");
  EXPECT_HAS(error_of(with_physics("max_episode_steps = 10000000")),
             "physics.max_episode_steps = 10000000 is out of range (expected an integer in [1, 1000000] (steps))");
  EXPECT_HAS(error_of(with_physics("velocity_iterations = 8.5")), "physics.velocity_iterations must be an integer");
}

// A 4096 x 4096 grid needed 9.4 GB and died under a memory limit: a side is now at most 256.
TEST(MazeFile, GridSizeIsLimited) {
  std::string wide = "layout = \"\"\"\n" + std::string(kMaxGridSide + 1, 'O') + "\n\"\"\"\n[[tasks]]\nstart = [0, 0]\ngoal = [0, 1]\n";
  EXPECT_HAS(error_of(wide), "bad.toml:1: layout is 1 rows x 257 cols (expected at most 256 per side)");
  std::string tall = "layout = \"\"\"\n";
  for (int r = 0; r <= kMaxGridSide; ++r) tall += "OO\n";
  tall += "\"\"\"\n[[tasks]]\nstart = [0, 0]\ngoal = [0, 1]\n";
  EXPECT_HAS(error_of(tall), "layout is 257 rows x 2 cols (expected at most 256 per side)");
  // The largest allowed grid parses (and is small: 65,536 cells).
  std::string max = "layout = \"\"\"\n";
  for (int r = 0; r < kMaxGridSide; ++r) max += std::string(kMaxGridSide, 'O') + "\n";
  max += "\"\"\"\n[[tasks]]\nstart = [0, 0]\ngoal = [255, 255]\n";
  EXPECT_EQ(parse_maze_model(max, "max.toml").tasks[0].path_cells, 2 * (kMaxGridSide - 1));
}

TEST(MazeFile, TaskCountAndLabelsAreLimited) {
  std::string many = kGood;
  for (int k = 0; k < kMaxTasks; ++k) many += "[[tasks]]\nstart = [1, 1]\ngoal = [1, 4]\n";
  EXPECT_HAS(error_of(many), "101 tasks (expected at most 100)");
  EXPECT_HAS(error_of("name = \"" + std::string(kMaxLabelChars + 1, 'n') + "\"\n" + kGood),
             "bad.toml:1: name must be a one-line string of at most 200 characters");
  EXPECT_HAS(error_of("description = 3\n" + std::string(kGood)), "description must be a one-line string");
  EXPECT_HAS(error_of(replace(kGood, "goal = [1, 4]", "goal = [1, 4]\nname = \"a\\nb\"")),
             "tasks[0].name must be a one-line string");
}

// The range ends that are accepted run without a Box2D assert or a non-finite state.
TEST(MazeFile, ExtremeAcceptedPhysicsSteps) {
  const char* extremes[] = {
      "mass = 0.001\ngear = 1e6\ndt = 0.1\nmax_velocity = 100.0\njoint_damping = 0.0",
      "mass = 1e6\ngear = 0.0\ndt = 0.0001\nmax_velocity = 0.001\njoint_damping = 1e6",
      "mass = 0.001\njoint_damping = 1e6\nradius = 0.01\nvelocity_iterations = 100\nposition_iterations = 100",
      "radius = 0.49\nreset_position_noise = 0.0\nreset_velocity_noise = 100.0\nwall_restitution = 1.0\nwall_inset = 0.009\nwall_margin = 0.001\nwall_depth_rebound = 1000.0",
      "reset_position_noise = 0.0\nreset_velocity_noise = 0.0\nrestitution_threshold = 0.0\nwall_margin = 0.0\nwall_depth_rebound = 1.0",
  };
  for (const char* e : extremes) {
    auto model = std::make_shared<const MazeModel>(parse_maze_model(with_physics(e), "extreme.toml"));
    MazeEnv env(model, round_robin_tasks(8, model->n_task()), 3);
    env.reset_all();
    std::vector<float> a(2 * 8);
    kernels::RngStream rng(1, 2);
    for (int t = 0; t < 200; ++t) {
      for (float& v : a) v = 2.0f * rng.uniform() - 1.0f;
      env.step(a.data());
    }
    for (int k = 0; k < 4 * 8; ++k) ASSERT_TRUE(std::isfinite(env.obs()[k])) << e;
    EXPECT_EQ(env.blowup_count(), 0) << e;
  }
}

TEST(MazeFile, ZeroResetNoiseMeansExactStarts) {
  auto model = std::make_shared<const MazeModel>(
      parse_maze_model(with_physics("reset_position_noise = 0.0\nreset_velocity_noise = 0.0"), "zero.toml"));
  MazeEnv env(model, {0, 0}, 5);
  env.reset_all();
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(env.obs()[4 * i + 0], 1.0f);
    EXPECT_EQ(env.obs()[4 * i + 1], 1.0f);
    EXPECT_EQ(env.obs()[4 * i + 2], 0.0f);
    EXPECT_EQ(env.obs()[4 * i + 3], 0.0f);
  }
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

// The maze of the runs before issue 16, kept for them: the centred frame and Box2D's rigid
// walls, which are the code's defaults (so its worlds are built as they were then).
TEST(MazeFile, CentredRigidFileIsThePreIssue16Maze) {
  const MazeModel old = load_maze_model(std::string(QMP_SOURCE_DIR) + "/sim/data/maze/large_maze_centred_rigid.toml");
  const MazeModel now = *builtin_maze_model();
  const MazePhysics box2d;
  EXPECT_EQ(old.frame_offset, kCentredFrameOffset);
  EXPECT_EQ(old.physics.wall_restitution, box2d.wall_restitution);
  EXPECT_EQ(old.physics.restitution_threshold, box2d.restitution_threshold);
  EXPECT_EQ(old.physics.wall_inset, box2d.wall_inset);
  EXPECT_EQ(old.physics.wall_depth_rebound, box2d.wall_depth_rebound);
  EXPECT_EQ(old.wall, now.wall);
  ASSERT_EQ(old.n_task(), now.n_task());
  for (int t = 0; t < now.n_task(); ++t) {
    EXPECT_EQ(old.tasks[t].start, now.tasks[t].start);
    EXPECT_EQ(old.tasks[t].goal, now.tasks[t].goal);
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
  try {
    fam.make(3, 1, {{"frame", "centered"}});
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_HAS(std::string(e.what()), "env.frame = 'centered': expected d4rl");
  }
}

// The built-in maze is in D4RL's frame; env.frame=centred gives the frame of the runs made
// before issue 16 (walls centred on the cells), env.frame=d4rl the default.
TEST(MazeOptions, FrameOptionMovesTheWalls) {
  const EnvFamily& fam = find_env_family("maze");
  for (const auto& [frame, offset] : {std::pair{"", kD4rlFrameOffset}, {"d4rl", kD4rlFrameOffset}, {"centred", kCentredFrameOffset}}) {
    EnvOptions opt;
    if (frame[0]) opt["frame"] = frame;
    auto env = fam.make(2, 1, opt);
    const MazeModel& m = static_cast<MazeEnv&>(*env).model();
    EXPECT_FLOAT_EQ(m.frame_offset, offset) << frame;
    // The first merged box is the top border row: centred on row 0, shifted by the offset.
    EXPECT_FLOAT_EQ(m.boxes[0].cx, 0.0f - offset) << frame;
  }
}

}  // namespace
}  // namespace qmp::sim
