// Forward + backward (+ Adam) of the learner's networks: one network, and T networks of one
// shape across threads. Shapes: 2 hidden layers of 256 (tanh), input = observation size
// (4, 15, 25), output = 2 x action size (actor head: mean and log-std) or 1 (critic).
#include <benchmark/benchmark.h>
#include <omp.h>

#include <vector>

#include "common/peak.hpp"
#include "kernels/mlp.hpp"
#include "kernels/optim.hpp"
#include "kernels/rng.hpp"
#include "mlp_bench.h"

namespace {

using namespace qmp::kernels;
using qmp::bench::kHidden;

struct Nets {
  MlpShape shape;
  ParamLayout layout;
  std::vector<Mlp> nets;
  ParamBlock<float> block;
  std::vector<MlpWorkspace<float>> ws;
  std::vector<float> X, dY;
  std::vector<const float*> params, xs, dys;
  std::vector<float*> grads;
  int in, out, B, T;

  Nets(int in_, int out_, int B_, int T_) : in(in_), out(out_), B(B_), T(T_) {
    shape = MlpShape{{in, kHidden, kHidden, out}, Activation::kTanh};
    for (int t = 0; t < T; ++t) nets.push_back(add_mlp(layout, shape, "t" + std::to_string(t) + "/"));
    block = ParamBlock<float>(layout);
    for (int t = 0; t < T; ++t) mlp_init_uniform(nets[t], block.params(), 1, t);
    ws.assign(T, MlpWorkspace<float>(shape, B));
    // A single network uses the threads inside its products; several use one thread each.
    if (T == 1) ws[0].set_gemm_threads(omp_get_max_threads());
    X.resize(size_t(in) * B * T);
    dY.resize(size_t(out) * B * T);
    fill_uniform(X.data(), X.size(), -1, 1, 2, 0, 0);
    fill_uniform(dY.data(), dY.size(), -1e-2f, 1e-2f, 2, 1, 0);
    for (int t = 0; t < T; ++t) {
      params.push_back(block.params());
      grads.push_back(block.grads());
      xs.push_back(X.data() + size_t(in) * B * t);
      dys.push_back(dY.data() + size_t(out) * B * t);
    }
  }
  void fwd_bwd() {
    mlp_forward_many<float>(nets, params, ws, xs, in, B);
    mlp_backward_many<float>(nets, params, grads, ws, xs, in, dys, out, B);
  }
};

// args: obs/in, out, batch, T, threads
void BM_MlpForwardBackward(benchmark::State& state) {
  const int in = int(state.range(0)), out = int(state.range(1)), B = int(state.range(2)), T = int(state.range(3));
  const int threads = int(state.range(4));
  qmp::bench::ThreadScope scope(threads);
  Nets n(in, out, B, T);
  for (auto _ : state) {
    n.fwd_bwd();
    benchmark::ClobberMemory();
  }
  qmp::bench::report_flops(state, T * qmp::bench::mlp_fwd_bwd_flops(in, out, B), threads);
  state.counters["nets/s"] = benchmark::Counter(double(T) * state.iterations(), benchmark::Counter::kIsRate);
}

void MlpArgs(benchmark::internal::Benchmark* b) {
  b->ArgNames({"in", "out", "batch", "T", "threads"});
  // The paper's three shapes (actor heads: out = 2 x act), 1 and 10 networks, 1 and 2 threads.
  for (auto [in, out, batch] : {std::tuple{4, 4, 256}, std::tuple{15, 12, 32}, std::tuple{25, 8, 256}})
    for (int T : {1, 10})
      for (int threads : {1, 2}) b->Args({in, out, batch, T, threads});
  // Critic shape (input obs + act, output 1) at batch 256.
  b->Args({29, 1, 256, 10, 2});
  b->UseRealTime();
}
BENCHMARK(BM_MlpForwardBackward)->Apply(MlpArgs);

// A full training step of one network: forward, backward and Adam over its block. This is what
// the libtorch peer (mlp_torch.cpp) times with torch::nn + autograd + torch::optim::Adam.
void BM_MlpTrainStep(benchmark::State& state) {
  const int in = int(state.range(0)), out = int(state.range(1)), B = int(state.range(2)), T = int(state.range(3));
  const int threads = int(state.range(4));
  qmp::bench::ThreadScope scope(threads);
  Nets n(in, out, B, T);
  AdamConfig cfg;
  const size_t per_net = n.block.size() / T;  // nets are laid out one after another
  for (auto _ : state) {
    n.fwd_bwd();
    ++n.block.adam_steps;
#pragma omp parallel for schedule(static)
    for (int t = 0; t < T; ++t) {
      const size_t off = per_net * t;
      adam_step(n.block.params() + off, n.block.adam_m() + off, n.block.adam_v() + off, n.block.grads() + off,
                per_net, cfg, n.block.adam_steps);
    }
    benchmark::ClobberMemory();
  }
  qmp::bench::report_flops(state, T * qmp::bench::mlp_fwd_bwd_flops(in, out, B), threads);
  state.counters["steps/s"] = benchmark::Counter(double(T) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_MlpTrainStep)
    ->ArgNames({"in", "out", "batch", "T", "threads"})
    ->Args({25, 8, 256, 1, 1})
    ->Args({25, 8, 256, 2, 2})
    ->Args({15, 12, 32, 1, 1})
    ->Args({15, 12, 32, 2, 2})
    ->UseRealTime();

}  // namespace
