// The built-in point task (sim/point): env steps per second of the batched env with random
// actions, the same grid as the maze and reacher env steps (`qmp bench` reads all three).
//
//   BM_PointEnvStep/N/threads   one env step of N instances (4 tasks). items = env steps.
#include <benchmark/benchmark.h>

#include <vector>

#include "common/peak.hpp"
#include "kernels/rng.hpp"
#include "sim/registry.hpp"

namespace {

using namespace qmp;

void BM_PointEnvStep(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  bench::ThreadScope scope(threads);
  auto env = sim::find_env_family("point").make(n, 7, {});
  env->set_threads(threads);
  env->reset_all();
  constexpr int kBlocks = 50;  // one per step of a 50-step episode, cycled
  const size_t block = size_t(env->act_dim()) * n;
  std::vector<float> pool(block * kBlocks);
  kernels::fill_uniform(pool.data(), pool.size(), -1.0f, 1.0f, 3, 95, 0);
  int64_t k = 0;
  for (auto _ : state) {
    env->step(pool.data() + block * (k++ % kBlocks));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_PointEnvStep)->ArgsProduct({{1, 64, 1024, 4096}, {1, 2}})->ArgNames({"N", "threads"})->UseRealTime();

}  // namespace
