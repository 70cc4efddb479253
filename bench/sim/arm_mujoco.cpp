// The physics peer for the arm: MuJoCo 2.2.2 (Debian, SSE2 build) mj_step on the same MJCF file
// as our engine (sim/data/models/arm6.xml: 6 hinges, dt 0.01, Euler, limits on, no contacts since
// every geom has contype = conaffinity = 0). Built only when libmujoco-dev is found.
//
//   BM_MujocoArmStep/N/threads/steps   N arms, one mjData per thread; each instance's (qpos, qvel)
//                                is swapped in, ctrl set, mj_step `steps` times (4 = the frame
//                                skip, one parallel region for all), state swapped out.
//                                items = arm physics steps.
#include <benchmark/benchmark.h>
#include <mujoco/mujoco.h>
#include <omp.h>

#include <vector>

#include "common/mujoco_peer.hpp"
#include "common/peak.hpp"
#include "kernels/rng.hpp"

namespace {

using namespace qmp;

void BM_MujocoArmStep(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  const int steps = static_cast<int>(state.range(2));  // mj_step calls per instance per swap-in
  bench::ThreadScope scope(threads);
  const bench::MujocoPeer peer("models/arm6.xml", threads);
  const mjModel* m = peer.m;
  const int nq = m->nq, nv = m->nv, nu = m->nu;
  std::vector<double> qpos(size_t(nq) * n, 0.0), qvel(size_t(nv) * n, 0.0);
  constexpr int kBlocks = 16;
  std::vector<float> pool(size_t(nu) * n * kBlocks);
  kernels::fill_uniform(pool.data(), pool.size(), -1.0f, 1.0f, 3, 91, 0);
  auto step_all = [&](int64_t k) {
    const float* a = pool.data() + size_t(nu) * n * (k % kBlocks);
#pragma omp parallel num_threads(threads) if (threads > 1)
    {
      mjData* d = peer.data[omp_get_thread_num()];
#pragma omp for schedule(static)
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < nq; ++j) d->qpos[j] = qpos[size_t(i) * nq + j];
        for (int j = 0; j < nv; ++j) d->qvel[j] = qvel[size_t(i) * nv + j];
        for (int j = 0; j < nu; ++j) d->ctrl[j] = a[size_t(i) * nu + j];
        for (int s = 0; s < steps; ++s) mj_step(m, d);
        for (int j = 0; j < nq; ++j) qpos[size_t(i) * nq + j] = d->qpos[j];
        for (int j = 0; j < nv; ++j) qvel[size_t(i) * nv + j] = d->qvel[j];
      }
    }
  };
  for (int k = 0; k < 20; ++k) step_all(k);
  int64_t k = 0;
  for (auto _ : state) {
    step_all(k++);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n * steps);
}
BENCHMARK(BM_MujocoArmStep)
    ->ArgsProduct({{1, 64, 1024, 4096}, {1, 2}, {1, 4}})
    ->Args({4096, 1, 25})
    ->Args({4096, 2, 25})
    ->ArgNames({"N", "threads", "steps"})
    ->UseRealTime();

}  // namespace
