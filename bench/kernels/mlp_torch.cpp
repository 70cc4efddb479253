// The libtorch peer for bench/kernels/mlp_bench.cpp: one training step (forward, backward
// through autograd, torch::optim::Adam) of the same 2 x 256 tanh MLP at the same shapes.
//
// Torch gets its best settings on this machine (docs/PERFORMANCE.md, PEERS.md): OpenBLAS is
// kept to one thread so it does not fight torch's own pool, and with several networks each
// runs on its own std::thread with one intra-op thread (mode "thread-per-net"), or all
// networks run one after another with `threads` intra-op threads (mode "intra-op").
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <thread>
#include <vector>

#include "mlp_bench.h"

extern "C" void openblas_set_num_threads(int) __attribute__((weak));

namespace {

struct TorchNet {
  torch::nn::Sequential net;
  std::unique_ptr<torch::optim::Adam> opt;
  torch::Tensor x, g;
  TorchNet(int in, int out, int batch) {
    using namespace torch::nn;
    const int h = qmp::bench::kHidden;
    net = Sequential(Linear(in, h), Tanh(), Linear(h, h), Tanh(), Linear(h, out));
    opt = std::make_unique<torch::optim::Adam>(net->parameters(), torch::optim::AdamOptions(3e-4));
    x = torch::rand({batch, in}) * 2 - 1;
    g = (torch::rand({batch, out}) * 2 - 1) * 1e-2;
  }
  void step() {
    opt->zero_grad();
    auto y = net->forward(x);
    auto loss = (y * g).sum();  // d loss / d y = g, the same upstream gradient as ours
    loss.backward();
    opt->step();
  }
};

// args: in, out, batch, T, threads, mode (0 intra-op, 1 thread-per-net)
void BM_TorchMlpTrainStep(benchmark::State& state) {
  const int in = int(state.range(0)), out = int(state.range(1)), B = int(state.range(2)), T = int(state.range(3));
  const int threads = int(state.range(4)), mode = int(state.range(5));
  if (openblas_set_num_threads) openblas_set_num_threads(1);
  at::set_num_threads(mode == 1 ? 1 : threads);
  std::vector<TorchNet> nets;
  for (int t = 0; t < T; ++t) nets.emplace_back(in, out, B);
  for (auto _ : state) {
    if (mode == 0 || T == 1) {
      for (auto& n : nets) n.step();
    } else {
      std::vector<std::thread> pool;
      const int per = (T + threads - 1) / threads;
      for (int w = 0; w < threads; ++w)
        pool.emplace_back([&, w] {
          at::set_num_threads(1);
          for (int t = w * per; t < std::min(T, (w + 1) * per); ++t) nets[t].step();
        });
      for (auto& th : pool) th.join();
    }
  }
  const double flops = T * qmp::bench::mlp_fwd_bwd_flops(in, out, B) * double(state.iterations());
  state.counters["GFLOP"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsRate);
  state.counters["steps/s"] = benchmark::Counter(double(T) * state.iterations(), benchmark::Counter::kIsRate);
  state.SetLabel(mode == 0 ? "libtorch intra-op" : "libtorch thread-per-net");
}
BENCHMARK(BM_TorchMlpTrainStep)
    ->ArgNames({"in", "out", "batch", "T", "threads", "mode"})
    ->Args({25, 8, 256, 1, 1, 0})
    ->Args({25, 8, 256, 2, 2, 0})
    ->Args({25, 8, 256, 2, 2, 1})
    ->Args({15, 12, 32, 1, 1, 0})
    ->Args({15, 12, 32, 2, 2, 0})
    ->Args({15, 12, 32, 2, 2, 1})
    ->UseRealTime();

}  // namespace
