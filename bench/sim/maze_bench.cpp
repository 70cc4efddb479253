// Maze Navigation: env steps per second of the full batched env, next to the bare Box2D step of
// the same bodies (so the cost of our batching reads as a ratio), and the world-layout designs.
//
//   BM_MazeEnvStep/N/threads        full env step (controls, Box2D, obs/reward, auto-reset)
//   BM_Box2dBareStep/N/threads      the same worlds and discs: ApplyForceToCenter + Step only
//   BM_MazeDesign/N/threads/shard   full env step per world layout: shard = 1 (one world per
//                                   instance), 16..256 (shards), 0 (one world per thread)
//
// items_processed = env steps (instances x iterations); real time, since we use OpenMP.
#include <benchmark/benchmark.h>
#include <box2d/box2d.h>
#include <omp.h>

#include <memory>
#include <vector>

#include "common/peak.hpp"
#include "kernels/rng.hpp"
#include "sim/maze/maze_env.hpp"
#include "sim/registry.hpp"

namespace {

using namespace qmp;

// A pool of random full-range action blocks, cycled, so the timed loop draws no numbers.
struct ActionPool {
  static constexpr int kBlocks = 16;
  ActionPool(int n_env, uint64_t seed) : stride(static_cast<size_t>(sim::kMazeActDim) * n_env) {
    data.resize(stride * kBlocks);
    kernels::fill_uniform(data.data(), data.size(), -1.0f, 1.0f, seed, 77, 0);
  }
  const float* block(int64_t k) const { return data.data() + stride * static_cast<size_t>(k % kBlocks); }
  size_t stride;
  std::vector<float> data;
};

void run_env(benchmark::State& state, int n_env, int threads, int shard_size) {
  bench::ThreadScope scope(threads);
  sim::EnvOptions opt;
  opt["shard_size"] = std::to_string(shard_size);
  auto env = sim::find_env_family("maze").make(n_env, 1, opt);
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

void BM_MazeDesign(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  int shard = static_cast<int>(state.range(2));
  if (shard == 0) shard = (n + threads - 1) / threads;  // one shared world per thread
  run_env(state, n, threads, shard);
}

// The floor: the same worlds, the same discs at the same starts, random forces, Step. Nothing
// of ours (no clipping, no obs, no reward, no resets).
void BM_Box2dBareStep(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  bench::ThreadScope scope(threads);
  auto model = sim::builtin_maze_model();
  const sim::MazePhysics& p = model->physics;
  std::vector<b2Body*> bodies;
  std::vector<std::unique_ptr<b2World>> worlds;
  std::vector<std::pair<int, int>> ranges = sim::maze_shard_ranges(n, sim::kMazeDefaultShardSize);
  for (const auto& [first, count] : ranges) worlds.push_back(sim::make_maze_world(*model, count, bodies));
  for (int i = 0; i < n; ++i) {
    const sim::MazeTask& t = model->tasks[i % model->n_task()];
    bodies[i]->SetTransform(b2Vec2(static_cast<float>(t.start.row), static_cast<float>(t.start.col)), 0.0f);
  }
  ActionPool pool(n, 2);
  const int n_world = static_cast<int>(worlds.size());
  auto step_all = [&](const float* a) {
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1)
    for (int s = 0; s < n_world; ++s) {
      const auto [first, count] = ranges[s];
      for (int i = first; i < first + count; ++i)
        bodies[i]->ApplyForceToCenter(b2Vec2(p.gear * a[2 * i], p.gear * a[2 * i + 1]), true);
      worlds[s]->Step(p.dt, p.velocity_iterations, p.position_iterations);
    }
  };
  for (int k = 0; k < 50; ++k) step_all(pool.block(k));
  int64_t k = 0;
  for (auto _ : state) {
    step_all(pool.block(k++));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}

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
BENCHMARK(BM_MazeDesign)->Apply(designs)->UseRealTime()->ArgNames({"N", "threads", "shard"});

}  // namespace
