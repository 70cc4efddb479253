// Maze Navigation: dynamics identities, reward/termination/truncation on hand-built states,
// auto-reset, wall integrity under full force, the expert on every task, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "kernels/rng.hpp"
#include "sim/maze/maze_env.hpp"
#include "sim/registry.hpp"

namespace qmp::sim {
namespace {

// The built-in file's text with one substring replaced (a variant of the built-in model).
std::shared_ptr<const MazeModel> builtin_variant(const std::string& from, const std::string& to) {
  std::string text;
  std::FILE* f = std::fopen(builtin_maze_path().c_str(), "rb");
  EXPECT_NE(f, nullptr);
  if (!f) return nullptr;
  char buf[4096];
  size_t k;
  while ((k = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, k);
  std::fclose(f);
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at == std::string::npos) return nullptr;
  text.replace(at, from.size(), to);
  return std::make_shared<const MazeModel>(parse_maze_model(text, "variant.toml"));
}

// Every test that depends on where the walls are runs in both frames: D4RL's (the built-in
// file's, frame_offset 0.2) and the centred one (0, the runs before issue 16).
class MazeFrame : public ::testing::TestWithParam<float> {
 protected:
  float offset() const { return GetParam(); }
  // The built-in model in this test's frame.
  std::shared_ptr<const MazeModel> model() const {
    return std::make_shared<const MazeModel>(maze_model_in_frame(*builtin_maze_model(), offset()));
  }
  EnvOptions options() const { return {{"frame", offset() == kD4rlFrameOffset ? "d4rl" : "centred"}}; }
  // The built-in file's text with one substring replaced, in this test's frame.
  std::shared_ptr<const MazeModel> variant(const std::string& from, const std::string& to) const;
};
std::string frame_name(const ::testing::TestParamInfo<float>& info) { return info.param == kD4rlFrameOffset ? "D4rl" : "Centred"; }
#define MAZE_FRAME_SUITE(Suite)              \
  class Suite : public MazeFrame {};         \
  INSTANTIATE_TEST_SUITE_P(Frames, Suite, ::testing::Values(kD4rlFrameOffset, kCentredFrameOffset), frame_name)
MAZE_FRAME_SUITE(MazeModelFrame);
MAZE_FRAME_SUITE(MazeDynamics);
MAZE_FRAME_SUITE(MazeSpec);
MAZE_FRAME_SUITE(MazeWalls);
MAZE_FRAME_SUITE(MazeExpert);
MAZE_FRAME_SUITE(MazeRandom);
MAZE_FRAME_SUITE(MazeDeterminism);

std::shared_ptr<const MazeModel> MazeFrame::variant(const std::string& from, const std::string& to) const {
  auto m = builtin_variant(from, to);
  return m ? std::make_shared<const MazeModel>(maze_model_in_frame(*m, offset())) : nullptr;
}

std::unique_ptr<MazeEnv> make_env(int n_env, uint64_t seed, std::shared_ptr<const MazeModel> model) {
  auto tasks = round_robin_tasks(n_env, model->n_task());
  auto env = std::make_unique<MazeEnv>(std::move(model), std::move(tasks), seed);
  env->reset_all();
  return env;
}

TEST(MazeModel, BuiltinIsInTheD4rlFrame) {
  const MazeModel& m = *builtin_maze_model();
  EXPECT_FLOAT_EQ(m.frame_offset, kD4rlFrameOffset);
  // Wall cell (0, 0) is the corner of the first merged box (the top border row), centred at
  // (-0.2, 5.5 - 0.2): D4RL's (r + 1, c + 1) minus its particle body's (1.2, 1.2).
  EXPECT_FLOAT_EQ(m.boxes[0].cx, -0.2f);
  EXPECT_FLOAT_EQ(m.boxes[0].cy, 5.3f);
  // The centred frame is the same walls moved by 0.2 on both axes.
  const MazeModel c = maze_model_in_frame(m, kCentredFrameOffset);
  ASSERT_EQ(c.boxes.size(), m.boxes.size());
  for (size_t k = 0; k < m.boxes.size(); ++k) {
    EXPECT_NEAR(c.boxes[k].cx - m.boxes[k].cx, 0.2f, 1e-5f);
    EXPECT_NEAR(c.boxes[k].cy - m.boxes[k].cy, 0.2f, 1e-5f);
  }
}

TEST(MazeModel, BuiltinIsLargeMazeWithTenTasks) {
  const MazeModel& m = *builtin_maze_model();
  EXPECT_EQ(m.rows, 9);
  EXPECT_EQ(m.cols, 12);
  int walls = 0;
  for (uint8_t w : m.wall) walls += w;
  EXPECT_EQ(walls, 62);  // D4RL maze2d-large has 62 wall geoms
  ASSERT_EQ(m.n_task(), 10);
  EXPECT_EQ(m.tasks[0].start, (MazeCell{1, 3}));
  EXPECT_EQ(m.tasks[0].goal, (MazeCell{5, 8}));
  EXPECT_EQ(m.tasks[9].start, (MazeCell{7, 2}));
  EXPECT_EQ(m.tasks[9].goal, (MazeCell{6, 8}));
  // Merged boxes cover the same cells with far fewer shapes (plus the 4-box frame).
  EXPECT_LT(m.boxes.size(), 40u);
  float area = 0.0f;
  for (const MazeWallBox& b : m.boxes) area += 4.0f * b.hx * b.hy;
  const float frame = 2.0f * (m.cols + 2) + 2.0f * m.rows;
  EXPECT_FLOAT_EQ(area, walls + frame);
  // The spec's grouping: 0-3 short, 4-7 medium, 8-9 long optimal paths.
  int short_max = 0, long_min = 1 << 30;
  for (int t = 0; t < 4; ++t) short_max = std::max(short_max, m.tasks[t].path_cells);
  for (int t = 8; t < 10; ++t) long_min = std::min(long_min, m.tasks[t].path_cells);
  for (int t = 4; t < 8; ++t) {
    EXPECT_GE(m.tasks[t].path_cells, short_max) << "task " << t;
    EXPECT_LE(m.tasks[t].path_cells, long_min) << "task " << t;
  }
}

TEST_P(MazeModelFrame, CellOfRoundsToTheCellSquare) {
  // Cell (r, c) is the square of side 1 centred on (r - offset, c - offset).
  const MazeModel m = *model();
  const float o = offset();
  EXPECT_EQ(m.cell_of(1.0f - o, 3.0f - o), (MazeCell{1, 3}));
  EXPECT_EQ(m.cell_of(1.49f - o, 2.51f - o), (MazeCell{1, 3}));
  EXPECT_EQ(m.cell_of(1.51f - o, 2.49f - o), (MazeCell{2, 2}));
}

// ---- dynamics: the integrator Box2D runs, written out ----

TEST_P(MazeDynamics, ForceAndDampingFollowSemiImplicitEuler) {
  auto env = make_env(1, 1, model());
  const MazePhysics& p = env->model().physics;
  env->set_instance_state(0, 3.0f, 3.0f, 0.0f, 0.0f);  // open cell (3, 3)
  const float a[2] = {1.0f, -0.5f};
  env->step(a);
  const float c = p.joint_damping / p.mass;
  const float vx = (p.dt * p.gear * 1.0f / p.mass) / (1.0f + p.dt * c);
  const float vy = (p.dt * p.gear * -0.5f / p.mass) / (1.0f + p.dt * c);
  const float* o = env->obs();
  EXPECT_NEAR(o[2], vx, 1e-6f);
  EXPECT_NEAR(o[3], vy, 1e-6f);
  EXPECT_NEAR(o[0], 3.0f + p.dt * vx, 1e-6f);
  EXPECT_NEAR(o[1], 3.0f + p.dt * vy, 1e-6f);
}

TEST_P(MazeDynamics, ActionsAndVelocityAreClipped) {
  auto env = make_env(1, 1, model());
  const MazePhysics& p = env->model().physics;
  const float c = p.joint_damping / p.mass;
  // Velocity is clipped to [-5, 5] per axis before the step; actions to [-1, 1].
  env->set_instance_state(0, 3.0f, 3.0f, 10.0f, -10.0f);
  const float a[2] = {0.0f, 0.0f};
  env->step(a);
  EXPECT_NEAR(env->obs()[2], 5.0f / (1.0f + p.dt * c), 1e-5f);
  EXPECT_NEAR(env->obs()[3], -5.0f / (1.0f + p.dt * c), 1e-5f);
  env->set_instance_state(0, 3.0f, 3.0f, 0.0f, 0.0f);
  const float big[2] = {7.0f, -3.0f};
  env->step(big);
  const float v1 = (p.dt * p.gear / p.mass) / (1.0f + p.dt * c);
  EXPECT_NEAR(env->obs()[2], v1, 1e-6f);
  EXPECT_NEAR(env->obs()[3], -v1, 1e-6f);
  // A NaN action is treated as zero and never reaches the physics.
  env->set_instance_state(0, 3.0f, 3.0f, 0.0f, 0.0f);
  const float bad[2] = {std::nanf(""), 1.0f};
  env->step(bad);
  EXPECT_EQ(env->obs()[2], 0.0f);
  EXPECT_NEAR(env->obs()[3], v1, 1e-6f);
  EXPECT_EQ(env->blowup_count(), 0);
}

// ---- reward, termination, truncation on hand-built states ----

TEST_P(MazeSpec, RewardIsExpMinusDistanceMinusOne) {
  auto env = make_env(1, 1, model());  // task 0: goal (5, 8)
  env->set_instance_state(0, 5.0f, 6.0f, 0.0f, 0.0f);  // cell (5, 6), distance 2
  const float a[2] = {0.0f, 0.0f};
  env->step(a);
  EXPECT_NEAR(env->reward()[0], std::exp(-2.0f) - 1.0f, 1e-6f);
  EXPECT_FALSE(env->terminated()[0]);
  EXPECT_FALSE(env->success()[0]);
  EXPECT_FALSE(env->truncated()[0]);
  EXPECT_EQ(env->elapsed()[0], 1);
}

TEST_P(MazeSpec, TerminatesWithSuccessWithinHalfAUnitAndResets) {
  auto env = make_env(2, 1, model());  // instance 0: task 0, goal (5, 8); instance 1: task 1
  const float a[4] = {0.0f, 0.0f, 0.0f, 0.0f};
  env->set_instance_state(0, 5.0f, 8.55f, 0.0f, 0.0f);  // d = 0.55: not yet
  env->set_instance_state(1, 1.0f, 10.0f, 0.0f, 0.0f);
  env->step(a);
  EXPECT_FALSE(env->terminated()[0]);
  EXPECT_NEAR(env->reward()[0], std::exp(-0.55f) - 1.0f, 1e-6f);
  env->set_instance_state(0, 5.0f, 8.45f, 0.0f, 0.0f);  // d = 0.45: terminal, success
  env->step(a);
  EXPECT_TRUE(env->terminated()[0]);
  EXPECT_TRUE(env->success()[0]);
  EXPECT_FALSE(env->truncated()[0]);
  EXPECT_NEAR(env->reward()[0], std::exp(-0.45f) - 1.0f, 1e-6f);
  // final_obs keeps the terminal state; obs is already the next episode's first state.
  EXPECT_NEAR(env->final_obs()[0], 5.0f, 1e-6f);
  EXPECT_NEAR(env->final_obs()[1], 8.45f, 1e-6f);
  EXPECT_NEAR(env->obs()[0], 1.0f, 0.1f + 1e-6f);  // task 0 start (1, 3) + U(-0.1, 0.1)
  EXPECT_NEAR(env->obs()[1], 3.0f, 0.1f + 1e-6f);
  EXPECT_EQ(env->elapsed()[0], 0);
  // The other instance was not done: its obs and final_obs are the same state.
  EXPECT_FALSE(env->terminated()[1]);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(env->obs()[4 + k], env->final_obs()[4 + k]);
  EXPECT_EQ(env->elapsed()[1], 2);
}

TEST_P(MazeSpec, TruncatesAt600StepsWithoutTermination) {
  auto env = make_env(1, 3, model());
  const float a[2] = {0.0f, 0.0f};
  env->set_instance_state(0, 1.0f, 3.0f, 0.0f, 0.0f);  // at rest at the start, far from the goal
  for (int t = 1; t < 600; ++t) {
    env->step(a);
    ASSERT_FALSE(env->truncated()[0]) << "step " << t;
    ASSERT_FALSE(env->terminated()[0]) << "step " << t;
    ASSERT_EQ(env->elapsed()[0], t);
  }
  env->step(a);
  EXPECT_TRUE(env->truncated()[0]);
  EXPECT_FALSE(env->terminated()[0]);  // a time-out is not terminal: bootstrapping continues
  EXPECT_FALSE(env->success()[0]);
  EXPECT_EQ(env->elapsed()[0], 0);
  EXPECT_EQ(env->final_obs()[0], 1.0f);  // at rest: the terminal state is exactly the start point
  EXPECT_EQ(env->final_obs()[1], 3.0f);
  EXPECT_NE(env->obs()[2], 0.0f);  // the new episode has velocity noise
}

TEST_P(MazeSpec, ResetNoiseIsWithinSpec) {
  auto env = make_env(1000, 9, model());
  const MazeModel& m = env->model();
  double sum2 = 0.0;
  for (int i = 0; i < env->n_env(); ++i) {
    const MazeTask& t = m.tasks[env->task_ids()[i]];
    const float* o = env->obs() + 4 * i;
    EXPECT_LE(std::abs(o[0] - t.start.row), 0.1f + 1e-6f);
    EXPECT_LE(std::abs(o[1] - t.start.col), 0.1f + 1e-6f);
    sum2 += o[2] * o[2] + o[3] * o[3];
  }
  const double sd = std::sqrt(sum2 / (2.0 * env->n_env()));
  EXPECT_NEAR(sd, 0.1, 0.01);
}

// ---- the agent never passes through a wall ----

// Without continuous collision a disc can sink at most one step's travel (5.24 sqrt 2 * 0.01
// = 0.075) into a wall; with it, Box2D keeps it within about one linear slop (0.005).
float max_penetration(const MazeModel& m) { return m.physics.continuous_collision ? 0.02f : 0.08f; }

// Largest penetration of the disc into any wall cell near it; > 0 means overlap.
float penetration(const MazeModel& m, float x, float y) {
  const MazeCell c = m.cell_of(x, y);
  float worst = m.is_wall(c.row, c.col) ? 1.0f : -1.0f;  // centre inside a wall: a crossing
  for (int dr = -1; dr <= 1; ++dr)
    for (int dc = -1; dc <= 1; ++dc) {
      const int r = c.row + dr, cc = c.col + dc;
      if (!m.is_wall(r, cc)) continue;
      const float bx = r - m.frame_offset, by = cc - m.frame_offset;
      const float qx = std::max(std::abs(x - bx) - 0.5f, 0.0f), qy = std::max(std::abs(y - by) - 0.5f, 0.0f);
      worst = std::max(worst, m.physics.radius - std::sqrt(qx * qx + qy * qy));
    }
  return worst;
}

// A crossing: the disc's centre inside a wall cell, or a jump to a cell that is not the same
// or a 4/8-neighbour (passing through a wall between two steps). Penetration is reported and
// bounded separately: Box2D resolves contacts softly, to within a few linear slops.
TEST_P(MazeWalls, NoCrossingInAMillionFullForceSteps) {
  const int n = 1000, steps = 1000;
  auto env = make_env(n, 11, model());
  const MazeModel& m = env->model();
  std::vector<float> a(2 * n);
  std::vector<MazeCell> prev(n);
  for (int i = 0; i < n; ++i) prev[i] = m.cell_of(env->obs()[4 * i], env->obs()[4 * i + 1]);
  kernels::RngStream rng(5, 1);
  float worst = -1.0f;
  int64_t crossings = 0, jumps = 0;
  for (int t = 0; t < steps; ++t) {
    for (float& v : a) v = rng.uniform() < 0.5f ? -1.0f : 1.0f;  // full force, random direction
    env->step(a.data());
    for (int i = 0; i < n; ++i) {
      const float* o = env->final_obs() + 4 * i;
      const MazeCell c = m.cell_of(o[0], o[1]);
      crossings += m.is_wall(c.row, c.col);
      jumps += std::abs(c.row - prev[i].row) > 1 || std::abs(c.col - prev[i].col) > 1;
      worst = std::max(worst, penetration(m, o[0], o[1]));
      prev[i] = m.cell_of(env->obs()[4 * i], env->obs()[4 * i + 1]);  // after a reset: the new start
    }
  }
  std::printf("[maze] max penetration into a wall over %lld full-force instance-steps: %.4f (radius %.2f)\n",
              static_cast<long long>(n) * steps, worst, m.physics.radius);
  EXPECT_EQ(crossings, 0);
  EXPECT_EQ(jumps, 0);
  EXPECT_LT(worst, max_penetration(m));
  EXPECT_EQ(env->blowup_count(), 0);
}

// Continuous collision works on Box2D's rigid walls. D4RL's soft walls (the built-in file) act
// only inside their margin, so Box2D's time of impact, which stops the disc at its skin, does
// not apply: there the disc sinks up to one step's travel, as D4RL's does in MuJoCo.
TEST_P(MazeWalls, ContinuousCollisionKeepsDiscsOutOfRigidWalls) {
  auto soft = variant("continuous_collision = false", "continuous_collision = true");
  ASSERT_TRUE(soft);
  MazeModel rigid = *soft;
  rigid.physics.wall_depth_rebound = 0.0f;
  auto model = std::make_shared<const MazeModel>(rigid);
  const int n = 200, steps = 500;
  auto env = make_env(n, 12, model);
  std::vector<float> a(2 * n);
  kernels::RngStream rng(6, 1);
  float worst = -1.0f;
  for (int t = 0; t < steps; ++t) {
    for (float& v : a) v = rng.uniform() < 0.5f ? -1.0f : 1.0f;
    env->step(a.data());
    for (int i = 0; i < n; ++i) worst = std::max(worst, penetration(*model, env->final_obs()[4 * i], env->final_obs()[4 * i + 1]));
  }
  std::printf("[maze] continuous collision: max penetration over %d full-force instance-steps: %.4f\n", n * steps, worst);
  EXPECT_LT(worst, max_penetration(*model));
}

TEST_P(MazeWalls, OpenBorderLayoutIsStillEnclosed) {
  auto model = std::make_shared<const MazeModel>(maze_model_in_frame(
      parse_maze_model("layout = \"\"\"\nOOO\nO#O\n\"\"\"\n[[tasks]]\nstart = [0, 0]\ngoal = [1, 2]\n", "open.toml"), offset()));
  const float off = offset();
  auto env = make_env(64, 2, model);
  std::vector<float> a(2 * 64);
  kernels::RngStream rng(3, 1);
  for (int t = 0; t < 2000; ++t) {
    for (float& v : a) v = rng.uniform() < 0.5f ? -1.0f : 1.0f;
    env->step(a.data());
    for (int i = 0; i < 64; ++i) {
      const float* o = env->final_obs() + 4 * i;
      ASSERT_GE(o[0], -0.5f - off);
      ASSERT_LE(o[0], 1.5f - off);
      ASSERT_GE(o[1], -0.5f - off);
      ASSERT_LE(o[1], 2.5f - off);
      ASSERT_LT(penetration(*model, o[0], o[1]), max_penetration(*model));
    }
  }
}

// ---- the expert solves every task ----

// Runs one episode per instance; returns, per instance, 1 when it ended in success.
std::vector<int> first_episode_success(BatchEnv& env, BatchPolicy& policy, std::vector<int>* length = nullptr) {
  const int n = env.n_env();
  std::vector<int> ok(n, -1), len(n, 0);
  std::vector<float> a(static_cast<size_t>(env.act_dim()) * n);
  int open = n;
  for (int t = 0; t < env.spec().max_episode_steps && open > 0; ++t) {
    policy.act(env, a.data());
    env.step(a.data());
    policy.observe_step(env);
    for (int i = 0; i < n; ++i) {
      if (ok[i] >= 0) continue;
      if (env.terminated()[i] || env.truncated()[i] || env.invalid()[i]) {
        ok[i] = env.success()[i] ? 1 : 0;
        len[i] = t + 1;
        --open;
      }
    }
  }
  if (length) *length = len;
  return ok;
}

TEST_P(MazeExpert, SolvesAllTenTasksFromManySeeds) {
  const EnvFamily& fam = find_env_family("maze");
  std::vector<int> solved(10, 0), episodes(10, 0), worst_len(10, 0);
  for (uint64_t seed : {1, 2, 3, 4, 5, 6, 7, 8}) {
    auto env = fam.make(200, seed, options());  // 20 instances per task per seed
    env->reset_all();
    auto expert = fam.make_expert(*env);
    std::vector<int> len;
    const std::vector<int> ok = first_episode_success(*env, *expert, &len);
    for (int i = 0; i < env->n_env(); ++i) {
      const int t = env->task_ids()[i];
      ++episodes[t];
      solved[t] += ok[i] == 1;
      worst_len[t] = std::max(worst_len[t], len[i]);
    }
  }
  for (int t = 0; t < 10; ++t) {
    std::printf("[maze] expert task %d: %d/%d solved, longest episode %d steps\n", t, solved[t], episodes[t], worst_len[t]);
    EXPECT_EQ(solved[t], episodes[t]) << "task " << t;
  }
}

// The floor: uniform random actions. Reported, and it must stay far below the expert.
TEST_P(MazeRandom, FloorIsMeasured) {
  const EnvFamily& fam = find_env_family("maze");
  auto env = fam.make(1000, 21, options());  // 100 episodes per task
  env->reset_all();
  auto policy = make_random_policy(22);
  const std::vector<int> ok = first_episode_success(*env, *policy);
  std::vector<int> solved(10, 0);
  int total = 0;
  for (int i = 0; i < env->n_env(); ++i) {
    solved[env->task_ids()[i]] += ok[i] == 1;
    total += ok[i] == 1;
  }
  std::printf("[maze] random floor: %d/1000 episodes succeed; per task:", total);
  for (int t = 0; t < 10; ++t) std::printf(" %d", solved[t]);
  std::printf(" (of 100)\n");
  EXPECT_LT(total, 200);
}

// ---- determinism: one seed, one state hash, any thread count ----

uint64_t run_hash(const EnvOptions& options, int threads, uint64_t seed, int n_env, int steps) {
  const EnvFamily& fam = find_env_family("maze");
  auto env = fam.make(n_env, seed, options);
  env->set_threads(threads);
  env->reset_all();
  auto policy = make_random_policy(seed + 1000);
  std::vector<float> a(2 * static_cast<size_t>(n_env));
  for (int t = 0; t < steps; ++t) {
    policy->act(*env, a.data());
    env->step(a.data());
  }
  return static_cast<MazeEnv&>(*env).state_hash();
}

TEST_P(MazeDeterminism, SameHashOnOneAndTwoThreadsAfter10000Steps) {
  const uint64_t h1 = run_hash(options(), 1, 42, 128, 10000);
  const uint64_t h2 = run_hash(options(), 2, 42, 128, 10000);
  std::printf("[maze] state hash after 10000 steps: %016llx (1 thread) %016llx (2 threads)\n",
              static_cast<unsigned long long>(h1), static_cast<unsigned long long>(h2));
  EXPECT_EQ(h1, h2);
  EXPECT_NE(h1, run_hash(options(), 1, 43, 128, 100));  // the hash does see the state
}

TEST(MazeShards, ShardLayoutDependsOnlyOnSize) {
  for (int n : {1, 3, 64, 65, 1000, 4096}) {
    const auto r = maze_shard_ranges(n, 64);
    int total = 0, lo = 1 << 30, hi = 0;
    for (const auto& [first, count] : r) {
      EXPECT_EQ(first, total);
      total += count;
      lo = std::min(lo, count);
      hi = std::max(hi, count);
    }
    EXPECT_EQ(total, n);
    EXPECT_LE(hi - lo, 1);
    EXPECT_LE(hi, 64);
  }
  EXPECT_EQ(maze_shard_ranges(4096, 0).size(), 1u);
  EXPECT_EQ(maze_shard_ranges(4096, 1).size(), 4096u);
}

}  // namespace
}  // namespace qmp::sim
