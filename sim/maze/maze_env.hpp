// Maze Navigation on Box2D 2.4: n_env point masses, each in its own copy of one maze.
//
// Design (measured, see docs/PERFORMANCE.md "## Maze"): instances are split into shards of
// `shard_size` (default 64) per b2World. A shard's world holds the walls once (one static body)
// and one disc per instance; discs are filtered so that they only ever collide with walls.
// Shards are independent, so the step is an OpenMP loop over shards; the shard layout depends
// only on (n_env, shard_size), never on the thread count, so one seed gives one trajectory
// for any number of threads.
//
// Step, per shard, as a list of stages:
//   1. apply_controls : clip action to [-1, 1], clip velocity to [-vmax, vmax] per axis,
//                       force = gear * action;
//   2. world_step     : one b2World::Step of dt;
//   3. observe        : obs = [x, y, vx, vy], reward = exp(-d) - 1, terminated = success =
//                       (d <= goal_radius).
// Truncation, final_obs and auto-reset are the base class's (sim/batch.hpp).
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "sim/batch.hpp"
#include "sim/maze/maze_model.hpp"
#include "sim/registry.hpp"

class b2World;
class b2Body;
class b2ContactListener;

namespace qmp::sim {

constexpr int kMazeObsDim = 4;  // [x, y, vx, vy]
constexpr int kMazeActDim = 2;  // force command in [-1, 1]^2
constexpr int kMazeDefaultShardSize = 64;

// One Box2D world and the wall contact model it steps with (none for Box2D's own contact).
struct MazeWorld {
  std::unique_ptr<b2ContactListener> walls;  // declared first: outlives the world
  std::unique_ptr<b2World> world;
};

// One Box2D world holding instances [first, first + count).
struct MazeShard {
  MazeWorld world;
  int first = 0;
  int count = 0;
};

// Builds one world with the model's walls and `count` discs at the origin; appends the bodies
// to `bodies`. Shared by the env and the bare-Box2D benchmark, so both step the same bodies
// with the same contact model.
MazeWorld make_maze_world(const MazeModel& model, int count, std::vector<b2Body*>& bodies);
// Shard layout for n_env instances: ceil(n_env / shard_size) shards (shard_size <= 0: one
// world), but at least min(n_env, 4) so that small batches still use every core. Sizes differ
// by at most one. Depends only on its arguments.
std::vector<std::pair<int, int>> maze_shard_ranges(int n_env, int shard_size);

class MazeEnv final : public BatchEnv {
 public:
  MazeEnv(std::shared_ptr<const MazeModel> model, std::vector<int> task_of_instance, uint64_t seed,
          int shard_size = kMazeDefaultShardSize);
  ~MazeEnv() override;

  const MazeModel& model() const { return *model_; }
  const std::shared_ptr<const MazeModel>& model_ptr() const { return model_; }
  int n_shard() const { return static_cast<int>(shards_.size()); }

  // Overwrites instance i's state (agent frame) and its obs column. For tests and tools.
  void set_instance_state(int i, float x, float y, float vx, float vy);
  // FNV-1a over every instance's position and velocity bits: one number per batch state.
  uint64_t state_hash() const;
  // The goal point of each instance's task, (n_env).
  std::span<const float> goal_x() const { return goal_x_; }
  std::span<const float> goal_y() const { return goal_y_; }

 protected:
  void physics_step(const float* actions) override;
  void reset_instances(std::span<const uint8_t> mask) override;

 private:
  void step_shard(const MazeShard& shard, const float* actions);

  std::shared_ptr<const MazeModel> model_;
  std::vector<MazeShard> shards_;   // (n_shard)
  // ---- per-instance data (struct of arrays) ----
  std::vector<b2Body*> body_;       // (n_env) the instance's disc, owned by its shard's world
  std::vector<float> goal_x_;       // (n_env) goal point of the instance's task
  std::vector<float> goal_y_;       // (n_env)
  std::vector<float> start_x_;      // (n_env) start point of the instance's task
  std::vector<float> start_y_;      // (n_env)
};

// Scripted expert: BFS distance field to each task's goal over free cells; in cell k the agent
// steers to the centre of the next cell on a shortest path (the goal point in the goal cell)
// with a saturated PD law a = clip(kp (target - p) - kd v).
std::unique_ptr<BatchPolicy> make_maze_expert(const MazeEnv& env);

// Registry entry "maze". Options: "maze" = layout/task TOML path (default: built-in LARGE_MAZE),
// "frame" = d4rl | centred (overrides the file's frame_offset: 0.2 | 0; old runs used centred),
// "shard_size" = instances per Box2D world (default 64; 1 = one world per instance,
// 0 = one world for all).
EnvFamily maze_family();

}  // namespace qmp::sim
