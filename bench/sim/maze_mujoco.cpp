// The physics peer: MuJoCo stepping the D4RL maze2d point mass (sphere, two slide joints,
// damping 1, gear 100, Euler, dt 0.01, one box geom per wall cell of the same layout), as the
// reference implementation did. Built only when libmujoco-dev is found (Debian's 2.2.2, SSE2).
//
//   BM_MujocoMazeStep/N/threads   N point masses, one mjData per thread; each instance's
//                                 (qpos, qvel) is swapped in, its velocity clipped to [-5, 5],
//                                 ctrl set, mj_step, state swapped out. items = env steps.
#include <benchmark/benchmark.h>
#include <mujoco/mujoco.h>
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/peak.hpp"
#include "kernels/rng.hpp"
#include "sim/maze/maze_d4rl.hpp"
#include "sim/maze/maze_model.hpp"

namespace {

using namespace qmp;

mjModel* load_maze_model() {
  const std::string xml = sim::d4rl::maze_xml(*sim::builtin_maze_model());
  auto vfs = std::make_unique<mjVFS>();  // large (file table): keep it off the stack
  mj_defaultVFS(vfs.get());
  if (mj_makeEmptyFileVFS(vfs.get(), "maze.xml", static_cast<int>(xml.size())) != 0) throw std::runtime_error("VFS full");
  const int idx = mj_findFileVFS(vfs.get(), "maze.xml");
  std::memcpy(vfs->filedata[idx], xml.data(), xml.size());
  char err[1000] = "";
  mjModel* m = mj_loadXML("maze.xml", vfs.get(), err, sizeof err);
  mj_deleteVFS(vfs.get());
  if (!m) throw std::runtime_error(std::string("mj_loadXML: ") + err);
  return m;
}

void BM_MujocoMazeStep(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  bench::ThreadScope scope(threads);
  mjModel* m = load_maze_model();
  std::vector<mjData*> data(threads);
  for (mjData*& d : data) d = mj_makeData(m);
  // Per-instance state (qpos 2, qvel 2): starts of the 10 tasks in D4RL's qpos frame.
  const sim::MazeModel& maze = *sim::builtin_maze_model();
  std::vector<double> qpos(2 * static_cast<size_t>(n)), qvel(2 * static_cast<size_t>(n), 0.0);
  // Back to the starts every 600 steps, as the env (and the bare Box2D bench) under random actions.
  auto to_starts = [&] {
    for (int i = 0; i < n; ++i) {
      const sim::MazeTask& t = maze.tasks[i % maze.n_task()];
      qpos[2 * i] = t.start.row;
      qpos[2 * i + 1] = t.start.col;
      qvel[2 * i] = qvel[2 * i + 1] = 0.0;
    }
  };
  constexpr int kBlocks = 600;  // one per episode step, as in maze_bench.cpp (no net drift)
  std::vector<float> pool(2 * static_cast<size_t>(n) * kBlocks);
  kernels::fill_uniform(pool.data(), pool.size(), -1.0f, 1.0f, 2, 77, 0);
  auto step_all = [&](int64_t k) {
    if (k % 600 == 0) to_starts();
    const float* a = pool.data() + 2 * static_cast<size_t>(n) * (k % kBlocks);
    auto step_one = [&](mjData* d, int i) {
      d->qpos[0] = qpos[2 * i];
      d->qpos[1] = qpos[2 * i + 1];
      d->qvel[0] = std::clamp(qvel[2 * i], -sim::d4rl::kMaxVelocity, sim::d4rl::kMaxVelocity);
      d->qvel[1] = std::clamp(qvel[2 * i + 1], -sim::d4rl::kMaxVelocity, sim::d4rl::kMaxVelocity);
      d->ctrl[0] = a[2 * i];
      d->ctrl[1] = a[2 * i + 1];
      mj_step(m, d);
      qpos[2 * i] = d->qpos[0];
      qpos[2 * i + 1] = d->qpos[1];
      qvel[2 * i] = d->qvel[0];
      qvel[2 * i + 1] = d->qvel[1];
    };
    if (threads <= 1 || n == 1) {
      for (int i = 0; i < n; ++i) step_one(data[0], i);
      return;
    }
#pragma omp parallel num_threads(threads)
    {
      mjData* d = data[omp_get_thread_num()];
#pragma omp for schedule(static)
      for (int i = 0; i < n; ++i) step_one(d, i);
    }
  };
  for (int k = 0; k < 50; ++k) step_all(k);
  int64_t k = 50;
  for (auto _ : state) {
    step_all(k++);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.counters["walls"] = static_cast<double>(m->ngeom - 2);
  for (mjData* d : data) mj_deleteData(d);
  mj_deleteModel(m);
}

BENCHMARK(BM_MujocoMazeStep)
    ->ArgsProduct({{1, 64, 1024, 4096}, {1, 2}})
    ->UseRealTime()
    ->ArgNames({"N", "threads"});

}  // namespace
