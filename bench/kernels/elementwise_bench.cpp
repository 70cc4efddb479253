// The learner's elementwise kernels at the paper's shapes: Adam and Polyak over a whole
// parameter block, the tanh-Gaussian head, activations, and the Philox generator.
#include <benchmark/benchmark.h>

#include <vector>

#include "common/peak.hpp"
#include "kernels/linear.hpp"
#include "kernels/mlp.hpp"
#include "kernels/optim.hpp"
#include "kernels/rng.hpp"
#include "kernels/tanh_gaussian.hpp"

namespace {

using namespace qmp::kernels;

// Parameters of one 2 x 256 actor with observation `in` and action `act`.
size_t actor_params(int in, int act) {
  ParamLayout layout;
  add_mlp(layout, MlpShape{{in, 256, 256, 2 * act}, Activation::kTanh}, "a/");
  return layout.size();
}

void BM_AdamStep(benchmark::State& state) {
  const size_t n = actor_params(int(state.range(0)), int(state.range(1)));
  std::vector<float> p(n), m(n), v(n), g(n);
  fill_uniform(g.data(), n, -1, 1, 1, 1, 0);
  AdamConfig cfg;
  int64_t t = 0;
  for (auto _ : state) {
    adam_step(p.data(), m.data(), v.data(), g.data(), n, cfg, ++t);
    benchmark::ClobberMemory();
  }
  // 4 arrays read, 3 written.
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(n) * 7 * 4);
  state.counters["params"] = double(n);
}
BENCHMARK(BM_AdamStep)->ArgNames({"obs", "act"})->Args({4, 2})->Args({25, 4});

void BM_PolyakUpdate(benchmark::State& state) {
  const size_t n = actor_params(int(state.range(0)), 1);
  std::vector<float> target(n), online(n, 1.0f);
  for (auto _ : state) {
    polyak_update(target.data(), online.data(), n, 0.995f);
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(n) * 3 * 4);
}
BENCHMARK(BM_PolyakUpdate)->ArgName("obs")->Arg(29);

void BM_TanhGaussianSampleBackward(benchmark::State& state) {
  const int A = int(state.range(0)), B = int(state.range(1));
  std::vector<float> head(2 * A * B), eps(A * B), act(A * B), logp(B), dact(A * B, 0.1f), dlogp(B, 0.2f), dhead(2 * A * B);
  fill_uniform(head.data(), head.size(), -1, 1, 1, 1, 0);
  fill_normal(eps.data(), eps.size(), 1, 2, 0);
  for (auto _ : state) {
    tanh_gaussian_sample(act.data(), A, logp.data(), head.data(), 2 * A, eps.data(), A, A, B, TanhGaussianConfig{});
    tanh_gaussian_backward(dhead.data(), 2 * A, head.data(), 2 * A, eps.data(), A, dact.data(), A, dlogp.data(), A, B,
                           TanhGaussianConfig{});
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * A * B);
}
BENCHMARK(BM_TanhGaussianSampleBackward)->ArgNames({"act", "batch"})->Args({2, 256})->Args({6, 32})->Args({4, 256});

void BM_TanhForward(benchmark::State& state) {
  const int rows = 256, B = int(state.range(0));
  std::vector<float> a(rows * B), src(rows * B);
  fill_uniform(src.data(), src.size(), -3, 3, 1, 1, 0);
  for (auto _ : state) {
    a = src;
    activation_forward(a.data(), rows, rows, B, Activation::kTanh);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * rows * B);
}
BENCHMARK(BM_TanhForward)->ArgName("batch")->Arg(32)->Arg(256);

void BM_PhiloxFillNormal(benchmark::State& state) {
  std::vector<float> z(state.range(0));
  uint64_t c = 0;
  for (auto _ : state) {
    c = fill_normal(z.data(), z.size(), 1, 2, c);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * state.range(0));
}
BENCHMARK(BM_PhiloxFillNormal)->Arg(6 * 256);

}  // namespace
