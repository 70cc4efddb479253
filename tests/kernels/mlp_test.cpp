#include "kernels/mlp.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "common/gradcheck.hpp"
#include "common/random.hpp"
#include "kernels/dense.hpp"
#include "kernels/rng.hpp"

namespace qmp::kernels {
namespace {

template <class T>
std::vector<T> random_vec(size_t n, uint64_t stream, float scale = 1.0f) {
  return qmp::testing::uniform_values<T>(n, 77, stream, scale);
}

// A network and its block, built in float and copied to double for gradient checks.
struct Net {
  ParamLayout layout;
  Mlp mlp;
  explicit Net(const MlpShape& shape) { mlp = add_mlp(layout, shape, "net/"); }
};

class MlpGradCheck : public ::testing::TestWithParam<Activation> {};

// Whole-network backward (params and input) against central differences in double.
TEST_P(MlpGradCheck, MatchesFiniteDifferencesInDouble) {
  Net net(MlpShape{{5, 8, 7, 3}, GetParam()});
  ParamBlock<float> pf(net.layout);
  mlp_init_uniform(net.mlp, pf.params(), 1, 1);
  ParamBlock<double> p(net.layout);
  std::copy(pf.params(), pf.params() + pf.size(), p.params());
  const int B = 6;
  auto X = random_vec<double>(5 * B, 2);
  auto G = random_vec<double>(3 * B, 3);
  MlpWorkspace<double> ws(net.mlp.shape, B);
  auto loss = [&] {
    mlp_forward(net.mlp, p.params(), ws, X.data(), 5, B);
    double s = 0;
    for (int j = 0; j < B; ++j)
      for (int i = 0; i < 3; ++i) s += G[i + 3 * j] * ws.output()[i + ws.output_ld() * j];
    return s;
  };
  loss();
  std::vector<double> dX(5 * B);
  mlp_backward(net.mlp, p.params(), p.grads(), ws, X.data(), 5, G.data(), 3, B, dX.data(), 5);
  auto r = qmp::testing::grad_check(loss, p.params(), p.size(), p.grads());
  EXPECT_LT(r.max_rel_err, 1e-4) << "params, worst " << net.layout.names()[0] << " index " << r.worst_index;
  auto rx = qmp::testing::grad_check(loss, X.data(), X.size(), dX.data());
  EXPECT_LT(rx.max_rel_err, 1e-4) << "input";
}

INSTANTIATE_TEST_SUITE_P(Activations, MlpGradCheck, ::testing::Values(Activation::kTanh, Activation::kRelu));

// The fast network equals its reference twin on random data at a paper shape.
TEST(Mlp, FastMatchesReference) {
  Net net(MlpShape{{25, 256, 256, 8}, Activation::kTanh});
  ParamBlock<float> p(net.layout), p_ref(net.layout);
  mlp_init_uniform(net.mlp, p.params(), 4, 4);
  std::copy(p.params(), p.params() + p.size(), p_ref.params());
  const int B = 64;
  auto X = random_vec<float>(25 * B, 5);
  auto dY = random_vec<float>(8 * B, 6);
  MlpWorkspace<float> ws(net.mlp.shape, B), ws_ref(net.mlp.shape, B);
  mlp_forward(net.mlp, p.params(), ws, X.data(), 25, B);
  mlp_forward_ref(net.mlp, p_ref.params(), ws_ref, X.data(), 25, B);
  float max_diff = 0;
  for (int j = 0; j < B; ++j)
    for (int i = 0; i < 8; ++i)
      max_diff = std::max(max_diff, std::abs(ws.output()[i + j * ws.output_ld()] - ws_ref.output()[i + j * ws_ref.output_ld()]));
  EXPECT_LT(max_diff, 1e-4f);
  std::vector<float> dX(25 * B), dX_ref(25 * B);
  mlp_backward(net.mlp, p.params(), p.grads(), ws, X.data(), 25, dY.data(), 8, B, dX.data(), 25);
  mlp_backward_ref(net.mlp, p_ref.params(), p_ref.grads(), ws_ref, X.data(), 25, dY.data(), 8, B, dX_ref.data(), 25);
  float gmax = 0, gdiff = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    gmax = std::max(gmax, std::abs(p_ref.grads()[i]));
    gdiff = std::max(gdiff, std::abs(p.grads()[i] - p_ref.grads()[i]));
  }
  EXPECT_LT(gdiff, 1e-4f * std::max(gmax, 1.0f));
  for (size_t i = 0; i < dX.size(); ++i) EXPECT_NEAR(dX[i], dX_ref[i], 1e-4f);
}

// The input-gradient-only path (actor loss through a critic) equals the full backward's dX and
// leaves the gradient section untouched.
TEST(Mlp, InputGradientOnlyPath) {
  Net net(MlpShape{{6, 16, 16, 1}, Activation::kTanh});
  ParamBlock<float> p(net.layout);
  mlp_init_uniform(net.mlp, p.params(), 8, 8);
  const int B = 5;
  auto X = random_vec<float>(6 * B, 9);
  std::vector<float> dY(B, 1.0f), dX_full(6 * B), dX_only(6 * B);
  MlpWorkspace<float> ws(net.mlp.shape, B);
  mlp_forward(net.mlp, p.params(), ws, X.data(), 6, B);
  mlp_backward(net.mlp, p.params(), p.grads(), ws, X.data(), 6, dY.data(), 1, B, dX_full.data(), 6);
  p.zero_grads();
  mlp_backward(net.mlp, p.params(), p.grads(), ws, X.data(), 6, dY.data(), 1, B, dX_only.data(), 6, 0.0f, false);
  for (size_t i = 0; i < p.size(); ++i) ASSERT_EQ(p.grads()[i], 0.0f);
  for (size_t i = 0; i < dX_full.size(); ++i) EXPECT_FLOAT_EQ(dX_full[i], dX_only[i]);
}

// T networks across threads: bit-identical for 1 and 2 threads, and equal to one-at-a-time.
TEST(Mlp, ManyNetworksBitIdenticalForAnyThreadCount) {
  const int T = 5, B = 32;
  MlpShape shape{{15, 64, 64, 12}, Activation::kTanh};
  ParamLayout layout;
  std::vector<Mlp> nets;
  for (int t = 0; t < T; ++t) nets.push_back(add_mlp(layout, shape, "task" + std::to_string(t) + "/"));
  ParamBlock<float> block(layout);
  for (int t = 0; t < T; ++t) mlp_init_uniform(nets[t], block.params(), 3, t);
  auto X = random_vec<float>(15 * B * T, 10);
  auto dY = random_vec<float>(12 * B * T, 11);
  std::vector<const float*> params(T, block.params()), xs(T), dys(T);
  std::vector<float*> grads(T, block.grads());
  for (int t = 0; t < T; ++t) {
    xs[t] = X.data() + 15 * B * t;
    dys[t] = dY.data() + 12 * B * t;
  }
  auto run = [&](int threads) {
    omp_set_num_threads(threads);
    std::vector<MlpWorkspace<float>> ws(T, MlpWorkspace<float>(shape, B));
    block.zero_grads();
    mlp_forward_many<float>(nets, params, ws, xs, 15, B);
    mlp_backward_many<float>(nets, params, grads, ws, xs, 15, dys, 12, B);
    uint64_t h = hash_bytes(block.grads(), block.size() * sizeof(float));
    for (auto& w : ws) h = hash_bytes(w.output(), sizeof(float) * w.output_ld() * B, h);
    return h;
  };
  const uint64_t h1 = run(1), h2 = run(2), h3 = run(3);
  omp_set_num_threads(omp_get_num_procs());
  EXPECT_EQ(h1, h2);
  EXPECT_EQ(h1, h3);
}

// One network whose products are split across threads gives the same bits as one thread.
TEST(Mlp, SplitProductsBitIdenticalForAnyThreadCount) {
  Net net(MlpShape{{25, 256, 256, 8}, Activation::kTanh});
  const int B = 256;
  auto X = random_vec<float>(25 * B, 12);
  auto dY = random_vec<float>(8 * B, 13);
  auto run = [&](int threads) {
    ParamBlock<float> p(net.layout);
    mlp_init_uniform(net.mlp, p.params(), 5, 5);
    MlpWorkspace<float> ws(net.mlp.shape, B);
    ws.set_gemm_threads(threads);
    std::vector<float> dX(25 * B);
    mlp_forward(net.mlp, p.params(), ws, X.data(), 25, B);
    mlp_backward(net.mlp, p.params(), p.grads(), ws, X.data(), 25, dY.data(), 8, B, dX.data(), 25);
    uint64_t h = hash_bytes(p.grads(), p.size() * sizeof(float));
    h = hash_bytes(dX.data(), dX.size() * sizeof(float), h);
    return hash_bytes(ws.output(), sizeof(float) * ws.output_ld() * B, h);
  };
  EXPECT_EQ(run(1), run(2));
}

TEST(ParamBlock, SectionsAreAlignedAndZeroInitialised) {
  ParamLayout layout;
  TensorView a = layout.add("a", 5, 3), b = layout.add("b", 7, 1), c = layout.add("c", 256, 256);
  EXPECT_EQ(a.offset % 16, 0u);
  EXPECT_EQ(b.offset % 16, 0u);
  EXPECT_EQ(c.offset % 16, 0u);
  EXPECT_EQ(c.ld, 272);  // a 1 KiB column stride is padded off the power of two
  ParamBlock<float> block(layout);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(block.raw()) % 64, 0u);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(block.grads()) % 64, 0u);
  EXPECT_EQ(block.raw_size(), 4 * layout.size());
  for (size_t i = 0; i < block.raw_size(); ++i) ASSERT_EQ(block.raw()[i], 0.0f);
  EXPECT_THROW(layout.add("empty", 0, 3), std::invalid_argument);
}

}  // namespace
}  // namespace qmp::kernels
