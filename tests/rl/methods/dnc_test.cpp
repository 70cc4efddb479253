// DnC: the closed-form KL and its gradient against finite differences (double), the KL term's
// parameter gradient through the actor network, and distillation lowering the KL.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "kernels/rng.hpp"
#include "rl/methods/dnc.hpp"
#include "rl/methods/method.hpp"
#include "rl/sac.hpp"

namespace qmp::rl {
namespace {

TEST(DiagGaussKl, ZeroForEqualAndMatchesFiniteDifferences) {
  const int A = 3, n = 5;
  std::vector<double> p(2 * A * n), q(2 * A * n);
  kernels::RngStream rng(1, 2);
  for (auto& x : p) x = rng.uniform(-1, 1);
  for (auto& x : q) x = rng.uniform(-1, 1);
  EXPECT_NEAR(diag_gauss_kl<double>(p.data(), 2 * A, p.data(), 2 * A, A, n, 1.0, nullptr, 0, -20, 2), 0.0, 1e-15);
  std::vector<double> g(2 * A * n, 0.0);
  const double scale = 0.7;
  diag_gauss_kl<double>(p.data(), 2 * A, q.data(), 2 * A, A, n, scale, g.data(), 2 * A, -20, 2);
  double max_err = 0;
  for (size_t k = 0; k < q.size(); ++k) {
    const double h = 1e-6, x = q[k];
    q[k] = x + h;
    const double up = diag_gauss_kl<double>(p.data(), 2 * A, q.data(), 2 * A, A, n, scale, nullptr, 0, -20, 2);
    q[k] = x - h;
    const double dn = diag_gauss_kl<double>(p.data(), 2 * A, q.data(), 2 * A, A, n, scale, nullptr, 0, -20, 2);
    q[k] = x;
    max_err = std::max(max_err, std::abs((up - dn) / (2 * h) - g[k]));
  }
  EXPECT_LT(max_err, 1e-8) << "max |fd - analytic| = " << max_err;
}

// The term's gradient w.r.t. pi_i's parameters (through the network, double), checked by
// central differences of the loss it returns.
TEST(DncKlTerm, ParamGradientMatchesFiniteDifferences) {
  SacConfig c;
  c.obs_dim = 3;
  c.act_dim = 2;
  c.n_task = 3;
  c.hidden = {6, 5};
  c.batch_size = 4;
  c.seed = 5;
  std::vector<std::unique_ptr<SacUnit<double>>> units;
  std::vector<SacUnit<double>*> ptr;
  kernels::RngStream rng(3, 4);
  for (int u = 0; u < c.n_task; ++u) {
    units.push_back(std::make_unique<SacUnit<double>>(c, u));
    for (auto& x : units.back()->s.obs) x = rng.uniform(-1, 1);
    ptr.push_back(units.back().get());
  }
  for (KlStates st : {KlStates::kMixed, KlStates::kOwn}) {
    DncKlTerm<double> term(c, 0.3, st);
    SacUnit<double>& u = *units[1];
    term.before_update(ptr);
    u.actor_block.zero_grads();
    term.add_param_grad(u, 0);
    std::vector<double> g(u.actor_block.grads(), u.actor_block.grads() + u.actor_block.size());
    double max_err = 0, max_g = 0;
    double* p = u.actor_block.params();
    for (size_t k = 0; k < u.actor_block.size(); k += 3) {
      const double h = 1e-6, x = p[k];
      p[k] = x + h;
      u.actor_block.zero_grads();
      const double up = term.add_param_grad(u, 0);
      p[k] = x - h;
      u.actor_block.zero_grads();
      const double dn = term.add_param_grad(u, 0);
      p[k] = x;
      max_err = std::max(max_err, std::abs((up - dn) / (2 * h) - g[k]));
      max_g = std::max(max_g, std::abs(g[k]));
    }
    EXPECT_GT(max_g, 1e-6);
    EXPECT_LT(max_err, 1e-7) << "max |fd - analytic| = " << max_err;
  }
}

TEST(DncDistill, LowersTheKlAndResetsEveryPolicy) {
  SacConfig c;
  c.obs_dim = 4;
  c.act_dim = 2;
  c.n_task = 3;
  c.hidden = {16, 16};
  c.batch_size = 32;
  c.seed = 2;
  Sac sac(c);
  std::vector<ReplayBuffer> rb;
  kernels::RngStream rng(8, 1);
  std::vector<float> o(4), a(2);
  for (int t = 0; t < 3; ++t) {
    rb.emplace_back(4, 2, 1000);
    for (int k = 0; k < 200; ++k) {
      for (auto& x : o) x = rng.uniform(-1, 1);
      for (auto& x : a) x = rng.uniform(-1, 1);
      rb.back().add(o.data(), a.data(), 0.0f, o.data(), false);
    }
  }
  const DistillResult r = dnc_distill(sac, rb, 200, 3e-3f, 1, 0);
  EXPECT_LT(r.kl_after, 0.5 * r.kl_before) << "before " << r.kl_before << " after " << r.kl_after;
  for (int t = 1; t < 3; ++t)
    for (size_t k = 0; k < sac.unit(0).actor_block.size(); ++k)
      ASSERT_EQ(sac.unit(t).actor_block.params()[k], sac.unit(0).actor_block.params()[k]);
}

TEST(Methods, EveryNameMapsToVariantGateAndTerms) {
  EXPECT_EQ(methods().size(), 9u);
  EXPECT_EQ(find_method("qmp").gate, GateKind::kQSwitch);
  EXPECT_EQ(find_method("qmp-multihead").variant, NetVariant::kMultihead);
  EXPECT_TRUE(find_method("dnc").dnc_distill);
  EXPECT_FALSE(find_method("dnc-reg").dnc_distill);
  EXPECT_TRUE(find_method("dnc-reg").dnc_kl);
  EXPECT_EQ(find_method("shared").variant, NetVariant::kShared);
  try {
    find_method("qmpp");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("qmpp"), std::string::npos);
  }
}

}  // namespace
}  // namespace qmp::rl
