#include "kernels/optim.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "kernels/rng.hpp"

namespace qmp::kernels {
namespace {

TEST(Adam, FirstStepIsLrTimesSignOfGradient) {
  // After one step m_hat = g and v_hat = g^2, so the step is lr * g / (|g| + eps).
  std::vector<float> p = {1.0f, -2.0f, 0.5f}, m(3), v(3), g = {0.3f, -4.0f, 0.0f};
  AdamConfig cfg{.lr = 0.01f};
  adam_step(p.data(), m.data(), v.data(), g.data(), 3, cfg, 1);
  EXPECT_NEAR(p[0], 1.0f - 0.01f, 1e-6f);
  EXPECT_NEAR(p[1], -2.0f + 0.01f, 1e-6f);
  EXPECT_EQ(p[2], 0.5f);  // zero gradient (e.g. padding) never moves
}

TEST(Adam, FastMatchesReferenceOverManySteps) {
  const size_t n = 1000 + 7;  // not a multiple of the vector width
  std::vector<float> p(n), g(n);
  fill_uniform(p.data(), n, -1, 1, 9, 1, 0);
  std::vector<float> p_ref = p, m(n), v(n), m_ref(n), v_ref(n);
  AdamConfig cfg{.lr = 1e-3f};
  for (int t = 1; t <= 50; ++t) {
    fill_uniform(g.data(), n, -1, 1, 9, 2, 1000 * t);
    adam_step(p.data(), m.data(), v.data(), g.data(), n, cfg, t);
    adam_step_ref(p_ref.data(), m_ref.data(), v_ref.data(), g.data(), n, cfg, t);
  }
  for (size_t i = 0; i < n; ++i) ASSERT_NEAR(p[i], p_ref[i], 2e-6f) << i;
}

TEST(Polyak, KeepsTheStatedShareOfTheTarget) {
  std::vector<float> target = {1.0f, 0.0f, -2.0f}, online = {0.0f, 1.0f, 2.0f};
  std::vector<float> ref = target;
  polyak_update(target.data(), online.data(), 3, 0.995f);
  polyak_update_ref(ref.data(), online.data(), 3, 0.995f);
  EXPECT_NEAR(target[0], 0.995f, 1e-6f);
  EXPECT_NEAR(target[1], 0.005f, 1e-6f);  // 1 - 0.995 is not exact in float
  EXPECT_NEAR(target[2], -2.0f * 0.995f + 2.0f * 0.005f, 1e-6f);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(target[i], ref[i], 1e-7f);
}

}  // namespace
}  // namespace qmp::kernels
