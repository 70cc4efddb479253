// MuJoCo 2.2 on the manipulation scene (sim/data/models/door_drawer.xml), with its contacts:
//   BM_MujocoManipulationStep/N/threads   N instances, one mjData per thread; each instance's
//                                         state (qpos, qvel, the solver's warm start) is swapped
//                                         in, the mocap-like target moved by a random action,
//                                         mj_step 5 times (the frame skip), state swapped out.
//                                         items = env steps (5 physics steps each). No rewards
//                                         or observations: MuJoCo's figure is physics only.
#include <benchmark/benchmark.h>
#include <mujoco/mujoco.h>
#include <omp.h>

#include <algorithm>
#include <vector>

#include "common/mujoco_peer.hpp"
#include "common/peak.hpp"
#include "kernels/rng.hpp"

namespace {

using namespace qmp;

void BM_MujocoManipulationStep(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  constexpr int kFrameSkip = 5;
  bench::ThreadScope scope(threads);
  const bench::MujocoPeer peer("models/door_drawer.xml", threads);
  const mjModel* m = peer.m;
  const int nq = m->nq, nv = m->nv;
  auto qadr = [&](const char* name) { return m->jnt_qposadr[mj_name2id(m, mjOBJ_JOINT, name)]; };
  const int hand[3] = {qadr("hand_x"), qadr("hand_y"), qadr("hand_z")};
  const int act[3] = {mj_name2id(m, mjOBJ_ACTUATOR, "hand_x"), mj_name2id(m, mjOBJ_ACTUATOR, "hand_y"),
                      mj_name2id(m, mjOBJ_ACTUATOR, "hand_z")};
  const int act_r = mj_name2id(m, mjOBJ_ACTUATOR, "finger_r"), act_l = mj_name2id(m, mjOBJ_ACTUATOR, "finger_l");
  // Every instance starts with the hand at the door tasks' start, (0, 0.6, 0.2).
  std::vector<double> qpos(size_t(nq) * n, 0.0), qvel(size_t(nv) * n, 0.0), warm(size_t(nv) * n, 0.0);
  std::vector<double> target(size_t(3) * n);
  const double start[3] = {0.0, 0.6, 0.2}, lo[3] = {-0.5, 0.4, 0.05}, hi[3] = {0.5, 1.0, 0.5};
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) qpos[size_t(i) * nq + hand[k]] = target[3 * i + k] = start[k];
  constexpr int kBlocks = 16;
  std::vector<float> pool(size_t(4) * n * kBlocks);
  kernels::fill_uniform(pool.data(), pool.size(), -1.0f, 1.0f, 3, 95, 0);
  auto step_all = [&](int64_t k) {
    const float* a = pool.data() + size_t(4) * n * (k % kBlocks);
#pragma omp parallel num_threads(threads) if (threads > 1)
    {
      mjData* d = peer.data[omp_get_thread_num()];
#pragma omp for schedule(static)
      for (int i = 0; i < n; ++i) {
        std::copy_n(&qpos[size_t(i) * nq], nq, d->qpos);
        std::copy_n(&qvel[size_t(i) * nv], nv, d->qvel);
        std::copy_n(&warm[size_t(i) * nv], nv, d->qacc_warmstart);
        for (int c = 0; c < 3; ++c) {
          double& t = target[3 * i + c];
          t = std::clamp(t + 0.01 * a[4 * i + c], lo[c], hi[c]);
          d->ctrl[act[c]] = t;
        }
        d->ctrl[act_r] = a[4 * i + 3];
        d->ctrl[act_l] = -a[4 * i + 3];
        for (int s = 0; s < kFrameSkip; ++s) mj_step(m, d);
        std::copy_n(d->qpos, nq, &qpos[size_t(i) * nq]);
        std::copy_n(d->qvel, nv, &qvel[size_t(i) * nv]);
        std::copy_n(d->qacc_warmstart, nv, &warm[size_t(i) * nv]);
      }
    }
  };
  for (int k = 0; k < 20; ++k) step_all(k);
  int64_t k = 0;
  for (auto _ : state) {
    step_all(k++);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.counters["physics_steps_per_env_step"] = kFrameSkip;
}
BENCHMARK(BM_MujocoManipulationStep)
    ->ArgsProduct({{64, 1024, 4096}, {1, 2}})
    ->ArgNames({"N", "threads"})
    ->UseRealTime();

}  // namespace
