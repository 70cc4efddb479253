// One SAC gradient step for T tasks (separate networks, one task per thread at a time), at the
// paper's three shapes: task-updates/s, GFLOP/s and % of the FMA peak measured in this run.
// The libtorch peer (sac_torch.cpp) registers the same grid in the same binary.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "common/peak.hpp"
#include "kernels/gemm_backend.hpp"
#include "kernels/rng.hpp"
#include "rl/replay.hpp"
#include "rl/sac.hpp"
#include "sac_shapes.hpp"

namespace {

using qmp::bench::SacShape;

std::vector<qmp::rl::ReplayBuffer> random_replay(const qmp::rl::SacConfig& c, int n) {
  std::vector<qmp::rl::ReplayBuffer> rb;
  qmp::kernels::RngStream rng(3, 9);
  std::vector<float> o(c.obs_dim), o2(c.obs_dim), a(c.act_dim);
  for (int t = 0; t < c.n_task; ++t) {
    rb.emplace_back(c.obs_dim, c.act_dim, n);
    for (int k = 0; k < n; ++k) {
      for (float& x : o) x = rng.uniform(-1, 1);
      for (float& x : o2) x = rng.uniform(-1, 1);
      for (float& x : a) x = rng.uniform(-1, 1);
      rb.back().add(o.data(), a.data(), rng.uniform(-1, 1), o2.data(), rng.uniform() < 0.05f);
    }
  }
  return rb;
}

void BM_SacUpdate(benchmark::State& state, SacShape shape, int n_task, int threads,
                  const qmp::kernels::GemmBackend* backend) {
  const qmp::kernels::ScopedGemmBackend use(*backend);
  qmp::rl::SacConfig c;
  c.obs_dim = shape.obs_dim;
  c.act_dim = shape.act_dim;
  c.n_task = n_task;
  c.hidden = {qmp::bench::kSacHidden, qmp::bench::kSacHidden};
  c.batch_size = shape.batch;
  c.threads = threads;
  qmp::rl::Sac sac(c);
  const auto replay = random_replay(c, 10000);
  qmp::bench::ThreadScope scope(threads);
  sac.update(replay);  // warm-up: first-touch of every workspace
  for (auto _ : state) benchmark::DoNotOptimize(sac.update(replay).data());
  state.counters["task_updates_per_s"] =
      benchmark::Counter(double(n_task) * double(state.iterations()), benchmark::Counter::kIsRate);
  qmp::bench::report_flops(state, sac.flops_per_update(), threads);
  const qmp::rl::SacStageTimes t = sac.stage_times();
  if (t.total() > 0) {
    state.counters["frac_sample"] = t.sample / t.total();
    state.counters["frac_target"] = t.target / t.total();
    state.counters["frac_critic"] = t.critic / t.total();
    state.counters["frac_actor"] = t.actor / t.total();
    state.counters["frac_alpha_polyak"] = (t.alpha + t.polyak) / t.total();
  }
}

// sac_update/qmp/... is the FP32 backend; sac_update/qmp-<backend>/... each other backend this
// CPU runs (the ones it cannot are not registered; `qmp info` says why).
const bool registered = [] {
  for (const qmp::kernels::BackendStatus& b : qmp::kernels::gemm_backends()) {
    if (!b.available) continue;
    const std::string impl = std::string(b.backend->name) == "fp32" ? "qmp" : "qmp-" + std::string(b.backend->name);
    for (const SacShape& s : qmp::bench::kSacShapes)
      for (int T : qmp::bench::kSacTasks)
        for (int th : qmp::bench::kSacThreads)
          benchmark::RegisterBenchmark(("sac_update/" + impl + "/" + std::string(s.name) + "/T:" + std::to_string(T) +
                                        "/threads:" + std::to_string(th))
                                           .c_str(),
                                       BM_SacUpdate, s, T, th, b.backend)
              ->UseRealTime()
              ->Unit(benchmark::kMillisecond);
  }
  return true;
}();

}  // namespace
