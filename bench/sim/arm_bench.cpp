// qmp's batched articulated engine on the 6-DoF reacher arm (sim/data/models/arm6.xml).
//
//   BM_ArmPhysicsStep/N/threads   one physics step (dt 0.01) of N arms with random controls:
//                                 actuation, ABA with implicit damping, semi-implicit Euler,
//                                 limits, blow-up check. items = arm physics steps.
//   BM_ArmPhysicsSteps/N/threads/steps  `steps` physics steps per call in one parallel region.
//   BM_ArmAba/N                   the lanes ABA alone, one thread. items = arm ABAs.
//   BM_ReacherEnvStep/N/threads   one Multistage Reacher env step (frame skip 4, rewards,
//                                 stage logic, obs, auto-reset). items = env steps.
// MuJoCo on the same file is in arm_mujoco.cpp (same binary).
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "common/peak.hpp"
#include "kernels/rng.hpp"
#include "sim/articulated/engine.hpp"
#include "sim/io/data_path.hpp"
#include "sim/mjcf/mjcf.hpp"
#include "sim/reacher/reacher.hpp"

namespace {

using namespace qmp;

// The data root's arm (sim/io/data_path.hpp), looked up when a benchmark runs, not at start-up.
std::string arm_path() { return sim::io::data_path("models/arm6.xml"); }

void BM_ArmPhysicsStep(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  bench::ThreadScope scope(threads);
  const sim::articulated::Engine engine(sim::mjcf::load_mjcf_file(arm_path()));
  sim::articulated::BatchData d(engine, n);
  constexpr int kBlocks = 16;  // a pool of random control blocks, cycled
  const size_t block = size_t(engine.model().nu) * d.n_pad;
  std::vector<float> pool(block * kBlocks);
  kernels::fill_uniform(pool.data(), pool.size(), -1.0f, 1.0f, 3, 91, 0);
  int64_t k = 0;
  for (int w = 0; w < 20; ++w) engine.step(d, true, threads);
  for (auto _ : state) {
    std::copy_n(pool.data() + block * (k++ % kBlocks), block, d.ctrl_.data());
    engine.step(d, true, threads);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_ArmPhysicsStep)
    ->ArgsProduct({{1, 64, 1024, 4096}, {1, 2}})
    ->ArgNames({"N", "threads"})
    ->UseRealTime();

// The same, `steps` physics steps per call in one parallel region (4 = the reacher's frame
// skip; 25 amortises the fork/join, which dominates on a loaded 2-core machine).
// items = arm physics steps (steps per arm per call).
void BM_ArmPhysicsSteps(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  const int steps = static_cast<int>(state.range(2));
  bench::ThreadScope scope(threads);
  const sim::articulated::Engine engine(sim::mjcf::load_mjcf_file(arm_path()));
  sim::articulated::BatchData d(engine, n);
  constexpr int kBlocks = 16;
  const size_t block = size_t(engine.model().nu) * d.n_pad;
  std::vector<float> pool(block * kBlocks);
  kernels::fill_uniform(pool.data(), pool.size(), -1.0f, 1.0f, 3, 91, 0);
  int64_t k = 0;
  for (int w = 0; w < 5; ++w) engine.step(d, true, threads, 4);
  for (auto _ : state) {
    std::copy_n(pool.data() + block * (k++ % kBlocks), block, d.ctrl_.data());
    engine.step(d, true, threads, steps);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n * steps);
}
BENCHMARK(BM_ArmPhysicsSteps)
    ->ArgsProduct({{1, 64, 1024, 4096}, {1, 2}, {4}})
    ->Args({4096, 1, 25})
    ->Args({4096, 2, 25})
    ->ArgNames({"N", "threads", "steps"})
    ->UseRealTime();

void BM_ArmAba(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const sim::articulated::Engine engine(sim::mjcf::load_mjcf_file(arm_path()));
  sim::articulated::BatchData d(engine, n);
  kernels::fill_uniform(d.qpos_.data(), d.qpos_.size(), -2.0f, 2.0f, 3, 92, 0);
  kernels::fill_uniform(d.qvel_.data(), d.qvel_.size(), -1.0f, 1.0f, 3, 93, 0);
  for (auto _ : state) {
    engine.forward(d, true, 1);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_ArmAba)->Arg(4096)->ArgName("N")->UseRealTime();

void BM_ReacherEnvStep(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  bench::ThreadScope scope(threads);
  sim::reacher::ReacherEnv env(sim::reacher::ReacherConfig{}, sim::round_robin_tasks(n, 5), 7);
  env.set_threads(threads);
  env.reset_all();
  constexpr int kBlocks = 16;
  const size_t block = size_t(env.act_dim()) * n;
  std::vector<float> pool(block * kBlocks);
  kernels::fill_uniform(pool.data(), pool.size(), -1.0f, 1.0f, 3, 94, 0);
  int64_t k = 0;
  for (auto _ : state) {
    env.step(pool.data() + block * (k++ % kBlocks));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.counters["physics_steps_per_env_step"] = 4;
}
BENCHMARK(BM_ReacherEnvStep)
    ->ArgsProduct({{1, 64, 1024, 4096}, {1, 2}})
    ->ArgNames({"N", "threads"})
    ->UseRealTime();

}  // namespace
