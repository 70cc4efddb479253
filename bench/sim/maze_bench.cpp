// Maze Navigation: env steps per second of the full batched env, next to the bare Box2D step of
// the same bodies (so the cost of our batching reads as a ratio), and the world-layout designs.
//
//   BM_MazeEnvStep/N/threads        full env step (controls, Box2D, obs/reward, auto-reset)
//   BM_Box2dBareStep/N/threads      the same worlds and discs: velocity clip, force, Step only
//   BM_MazeDesign/N/threads/shard   full env step per world layout: shard = 1 (one world per
//                                   instance), 16..256 (shards), 0 (one world per thread)
//   BM_MazeWalls/N/threads/walls    full env step per wall model (issue 16): 0 = the built-in soft
//   BM_Box2dBareWalls/N/threads/walls  contact fitted to D4RL, 1 = Box2D rigid (before), 2 = one
//                                   constant restitution (0.13) on the inset box; and its bare step
//
// items_processed = env steps (instances x iterations); real time, since we use OpenMP.
#include <benchmark/benchmark.h>
#include <box2d/box2d.h>
#include <omp.h>

#include <algorithm>
#include <memory>
#include <vector>

#include "common/peak.hpp"
#include "kernels/rng.hpp"
#include "sim/maze/maze_env.hpp"
#include "sim/registry.hpp"

namespace {

using namespace qmp;

// A pool of random full-range action blocks, cycled, so the timed loop draws no numbers. One
// block per step of an episode (600): a short cycle would push every disc the same way each
// cycle (a net drift that pins it to a wall), which the env's fresh random actions never do.
struct ActionPool {
  static constexpr int kBlocks = 600;
  ActionPool(int n_env, uint64_t seed) : stride(static_cast<size_t>(sim::kMazeActDim) * n_env) {
    data.resize(stride * kBlocks);
    kernels::fill_uniform(data.data(), data.size(), -1.0f, 1.0f, seed, 77, 0);
  }
  const float* block(int64_t k) const { return data.data() + stride * static_cast<size_t>(k % kBlocks); }
  size_t stride;
  std::vector<float> data;
};

// The wall models measured by BM_MazeWalls: the built-in file's (0), Box2D's rigid contact,
// the code's defaults (1), one constant restitution at D4RL's mean on the inset box (2).
std::shared_ptr<const sim::MazeModel> wall_model(int k) {
  auto soft = sim::builtin_maze_model();
  if (k == 0) return soft;
  sim::MazeModel m = *soft;
  const sim::MazePhysics box2d;
  m.physics.wall_restitution = k == 2 ? 0.13f : box2d.wall_restitution;
  m.physics.restitution_threshold = k == 2 ? 0.0f : box2d.restitution_threshold;
  m.physics.wall_inset = k == 2 ? soft->physics.wall_inset : box2d.wall_inset;
  m.physics.wall_margin = box2d.wall_margin;
  m.physics.wall_depth_rebound = box2d.wall_depth_rebound;
  return std::make_shared<const sim::MazeModel>(std::move(m));
}

void run_env(benchmark::State& state, int n_env, int threads, int shard_size,
             std::shared_ptr<const sim::MazeModel> model = sim::builtin_maze_model()) {
  bench::ThreadScope scope(threads);
  auto env = std::make_unique<sim::MazeEnv>(model, sim::round_robin_tasks(n_env, model->n_task()), 1, shard_size);
  env->set_threads(threads);
  env->reset_all();
  ActionPool pool(n_env, 2);
  for (int k = 0; k < 50; ++k) env->step(pool.block(k));  // warm: contacts exist, pages touched
  int64_t k = 0;
  for (auto _ : state) {
    env->step(pool.block(k++));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n_env);
  state.counters["shards"] = static_cast<double>(static_cast<sim::MazeEnv&>(*env).n_shard());
}

void BM_MazeEnvStep(benchmark::State& state) {
  run_env(state, static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), sim::kMazeDefaultShardSize);
}

void BM_MazeWalls(benchmark::State& state) {
  run_env(state, static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), sim::kMazeDefaultShardSize,
          wall_model(static_cast<int>(state.range(2))));
}

void BM_MazeDesign(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  int shard = static_cast<int>(state.range(2));
  if (shard == 0) shard = (n + threads - 1) / threads;  // one shared world per thread
  run_env(state, n, threads, shard);
}

// The floor: the same worlds, the same discs from the same starts, the velocity clip, random
// forces, Step: what it takes to make Box2D run these trajectories. Nothing else of ours (no
// action clipping, obs, reward, flags, final_obs or auto-reset bookkeeping).
void run_bare(benchmark::State& state, std::shared_ptr<const sim::MazeModel> model) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  bench::ThreadScope scope(threads);
  const sim::MazePhysics& p = model->physics;
  std::vector<b2Body*> bodies;
  std::vector<sim::MazeWorld> worlds;
  std::vector<std::pair<int, int>> ranges = sim::maze_shard_ranges(n, sim::kMazeDefaultShardSize);
  for (const auto& [first, count] : ranges) worlds.push_back(sim::make_maze_world(*model, count, bodies));
  // Like the env under random actions (which never reach a goal), every disc goes back to its
  // task's start every 600 steps, so both step discs spread over the same part of the maze.
  auto to_starts = [&] {
    for (int i = 0; i < n; ++i) {
      const sim::MazeTask& t = model->tasks[i % model->n_task()];
      bodies[i]->SetTransform(b2Vec2(static_cast<float>(t.start.row), static_cast<float>(t.start.col)), 0.0f);
      bodies[i]->SetLinearVelocity(b2Vec2(0.0f, 0.0f));
    }
  };
  ActionPool pool(n, 2);
  const int n_world = static_cast<int>(worlds.size());
  const int team = std::min(threads, n_world);  // as the env: never more threads than worlds
  const float vmax = p.max_velocity;
  int64_t steps = 0;
  auto step_all = [&](const float* a) {
    if (steps++ % p.max_episode_steps == 0) to_starts();
    auto step_world = [&](int s) {
      const auto [first, count] = ranges[s];
      for (int i = first; i < first + count; ++i) {
        // The spec's velocity clip is part of the dynamics: without it the discs would move
        // faster, hit walls more often and make a different (dearer) floor.
        const b2Vec2 v = bodies[i]->GetLinearVelocity();
        bodies[i]->SetLinearVelocity(b2Vec2(b2Clamp(v.x, -vmax, vmax), b2Clamp(v.y, -vmax, vmax)));
        bodies[i]->ApplyForceToCenter(b2Vec2(p.gear * a[2 * i], p.gear * a[2 * i + 1]), true);
      }
      worlds[s].world->Step(p.dt, p.velocity_iterations, p.position_iterations);
    };
    // As in the env: no OpenMP region at all on one thread (even an if(false) region costs
    // about a microsecond in libgomp).
    if (team <= 1) {
      for (int s = 0; s < n_world; ++s) step_world(s);
      return;
    }
#pragma omp parallel for schedule(static) num_threads(team)
    for (int s = 0; s < n_world; ++s) step_world(s);
  };
  for (int k = 0; k < 50; ++k) step_all(pool.block(k));
  int64_t k = 0;
  for (auto _ : state) {
    step_all(pool.block(k++));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}

void BM_Box2dBareStep(benchmark::State& state) { run_bare(state, sim::builtin_maze_model()); }
void BM_Box2dBareWalls(benchmark::State& state) { run_bare(state, wall_model(static_cast<int>(state.range(2)))); }

void sizes(benchmark::internal::Benchmark* b) {
  for (int t : {1, 2})
    for (int n : {1, 64, 1024, 4096}) b->Args({n, t});
}

void designs(benchmark::internal::Benchmark* b) {
  for (int t : {1, 2})
    for (int shard : {1, 10, 16, 32, 64, 128, 256, 0}) b->Args({4096, t, shard});
}

BENCHMARK(BM_MazeEnvStep)->Apply(sizes)->UseRealTime()->ArgNames({"N", "threads"});
BENCHMARK(BM_Box2dBareStep)->Apply(sizes)->UseRealTime()->ArgNames({"N", "threads"});
void walls(benchmark::internal::Benchmark* b) {
  for (int t : {1, 2})
    for (int w : {0, 1, 2}) b->Args({4096, t, w});
}

BENCHMARK(BM_MazeWalls)->Apply(walls)->UseRealTime()->ArgNames({"N", "threads", "walls"});
BENCHMARK(BM_Box2dBareWalls)->Apply(walls)->UseRealTime()->ArgNames({"N", "threads", "walls"});
BENCHMARK(BM_MazeDesign)->Apply(designs)->UseRealTime()->ArgNames({"N", "threads", "shard"});

}  // namespace
