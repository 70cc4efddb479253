// The manipulation scene on qmp's articulated engine with contacts.
//   BM_ManipulationEnvStep/N/threads   one env step (mocap target, frame skip 5 with one
//                                      collision pass, rewards, obs, auto-reset) under random
//                                      actions. items = env steps. The door's and the drawer's
//                                      limits are MuJoCo's soft limit (the default);
//   BM_ManipulationEnvStepStop/N/threads  the same on the inelastic stop (env.joint_limits = stop),
//                                      for the soft limits' cost side by side.
// MuJoCo on the same file is in manipulation_mujoco.cpp (same binary).
#include <benchmark/benchmark.h>

#include <vector>

#include "common/peak.hpp"
#include "kernels/rng.hpp"
#include "sim/manipulation/manipulation_env.hpp"

namespace {

using namespace qmp;

void run_env_steps(benchmark::State& state, bool soft_limits) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  bench::ThreadScope scope(threads);
  sim::manipulation::ManipulationConfig cfg;
  cfg.soft_limits = soft_limits;
  sim::manipulation::ManipulationEnv env(cfg, sim::round_robin_tasks(n, sim::manipulation::kTasks), 7);
  env.set_threads(threads);
  env.reset_all();
  constexpr int kBlocks = 16;  // a pool of random action blocks, cycled
  const size_t block = size_t(env.act_dim()) * n;
  std::vector<float> pool(block * kBlocks);
  kernels::fill_uniform(pool.data(), pool.size(), -1.0f, 1.0f, 3, 95, 0);
  int64_t k = 0;
  for (int w = 0; w < 20; ++w) env.step(pool.data() + block * (k++ % kBlocks));
  for (auto _ : state) {
    env.step(pool.data() + block * (k++ % kBlocks));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.counters["physics_steps_per_env_step"] = env.config().frame_skip;
}
void BM_ManipulationEnvStep(benchmark::State& state) { run_env_steps(state, true); }
void BM_ManipulationEnvStepStop(benchmark::State& state) { run_env_steps(state, false); }
BENCHMARK(BM_ManipulationEnvStep)
    ->ArgsProduct({{64, 1024, 4096}, {1, 2}})
    ->ArgNames({"N", "threads"})
    ->UseRealTime();
BENCHMARK(BM_ManipulationEnvStepStop)
    ->ArgsProduct({{64, 1024, 4096}, {1, 2}})
    ->ArgNames({"N", "threads"})
    ->UseRealTime();

}  // namespace
