// The batched float engine: matches the double reference step per instance, keeps joint limits
// under full torque, flags blow-ups per instance, and gives the same result for any thread count.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "kernels/articulated/reference.hpp"
#include "sim/articulated/engine.hpp"
#include "sim/mjcf/mjcf.hpp"
#include "test_models.hpp"

namespace qmp::sim::articulated {
namespace {

TEST(Engine, StepMatchesReferencePerInstanceWithLimits) {
  const Engine engine(mjcf::load_mjcf_file(test::arm6_path()));
  const kernels::ArticulatedModel& m = engine.model();
  constexpr int kN = 21;
  BatchData bd(engine, kN);
  kernels::RefData rd(m);
  std::mt19937 g(3);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<std::vector<double>> Q(kN, std::vector<double>(6)), V = Q, U = Q;
  for (int i = 0; i < kN; ++i) {
    for (int j = 0; j < 6; ++j) {
      Q[i][j] = static_cast<float>(2.5 * u(g));
      V[i][j] = static_cast<float>(u(g));
    }
    bd.set_state(i, Q[i], V[i]);
  }
  double worst = 0;
  for (int step = 0; step < 50; ++step) {
    for (int i = 0; i < kN; ++i) {
      for (int k = 0; k < 6; ++k) U[i][k] = static_cast<float>(1.5 * u(g));  // past ctrlrange: clamped
      bd.set_ctrl(i, U[i]);
      kernels::step_reference(m, rd, Q[i], V[i], U[i], true);
    }
    engine.step(bd, true);
    for (int i = 0; i < kN; ++i)
      for (int j = 0; j < 6; ++j) {
        worst = std::max(worst, std::abs(bd.qpos(j, i) - Q[i][j]));
        ASSERT_NEAR(bd.qpos(j, i), Q[i][j], 1e-3) << "step " << step << " instance " << i << " joint " << j;
      }
  }
  std::printf("float engine vs double reference, 50 steps with limits: max |dq| %.3g\n", worst);
}

// Position servos (gear 2, one with a force range) on slides and a hinge: the float engine
// against the double reference, step by step, with the force taken at the step's start.
TEST(Engine, PositionServosMatchReference) {
  const Engine engine(mjcf::load_mjcf_string(R"(
<mujoco>
  <option timestep="0.0025"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <body><joint name="x" type="slide" axis="1 0 0" damping="100"/><geom type="box" size="0.1 0.1 0.1" mass="1"/>
      <body><joint name="z" type="slide" axis="0 0 1" damping="10"/><geom size="0.05" mass="0.5"/>
        <body pos="0 0 -0.1"><joint name="h" axis="0 1 0" damping="0.1"/><geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02"/></body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position joint="x" kp="400" gear="2"/>
    <position joint="z" kp="200" forcerange="-30 30"/>
    <position joint="h" kp="5" ctrlrange="-1 1"/>
    <motor joint="h" gear="0.5"/>
  </actuator>
</mujoco>)"));
  const kernels::ArticulatedModel& m = engine.model();
  constexpr int kN = 19;
  BatchData bd(engine, kN);
  kernels::RefData rd(m);
  std::mt19937 g(5);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<std::vector<double>> Q(kN, std::vector<double>(3)), V = Q, U(kN, std::vector<double>(4));
  for (int i = 0; i < kN; ++i) {
    for (int j = 0; j < 3; ++j) {
      Q[i][j] = static_cast<float>(0.3 * u(g));
      V[i][j] = static_cast<float>(u(g));
    }
    for (int k = 0; k < 4; ++k) U[i][k] = static_cast<float>(1.5 * u(g));
    bd.set_state(i, Q[i], V[i]);
    bd.set_ctrl(i, U[i]);
  }
  double worst = 0;
  for (int step = 0; step < 200; ++step) {
    for (int i = 0; i < kN; ++i) kernels::step_reference(m, rd, Q[i], V[i], U[i], true);
    engine.step(bd, true);
    for (int i = 0; i < kN; ++i)
      for (int j = 0; j < 3; ++j) {
        worst = std::max(worst, double(std::abs(bd.qpos(j, i) - Q[i][j])));
        ASSERT_NEAR(bd.qpos(j, i), Q[i][j], 1e-4) << "step " << step << " instance " << i << " joint " << j;
      }
  }
  // The servos pull to their targets: x to ctrl / gear (0.5 s = many time constants).
  for (int i = 0; i < kN; ++i) EXPECT_NEAR(Q[i][0], U[i][0] / 2.0, 0.02) << i;
  std::printf("position servos, float engine vs double reference, 200 steps: max |dq| %.3g\n", worst);
}

// The door_drawer hand (no contacts): the servos bring the hand to its target within a few
// time constants (tau = 0.02 s), z sagging by m g / kp = 3.9 mm, and ctrl (+1, -1) closes the
// fingers onto their limits (0.04, -0.03) within 0.5 s.
TEST(Engine, DoorDrawerHandTracksItsTarget) {
  const Engine engine(mjcf::load_mjcf_file(std::string(QMP_SOURCE_DIR) + "/sim/data/models/door_drawer.xml"));
  const kernels::ArticulatedModel& m = engine.model();
  BatchData bd(engine, 1);
  const std::vector<double> target{0.1, 0.6, 0.2};
  const std::vector<double> ctrl{target[0], target[1], target[2], 1.0, -1.0};
  bd.set_ctrl(0, ctrl);
  engine.step(bd, true, 1, 60);  // 0.15 s = 7.5 tau: critically damped, a 0.6 m step is then 3 mm off
  for (int j = 0; j < 3; ++j) EXPECT_NEAR(bd.qpos(j, 0), target[j], 0.01) << m.joint_name[j];
  engine.step(bd, true, 1, 140);  // 0.5 s in all
  EXPECT_NEAR(bd.qpos(0, 0), target[0], 1e-4);
  EXPECT_NEAR(bd.qpos(1, 0), target[1], 1e-4);
  EXPECT_NEAR(bd.qpos(2, 0), target[2] - 1.0 * 9.81 / 2500.0, 1e-4);  // the sag
  EXPECT_NEAR(bd.qpos(3, 0), 0.04, 1e-3);
  EXPECT_NEAR(bd.qpos(4, 0), -0.03, 1e-3);
  std::printf("door_drawer hand after 0.5 s: (%.5f, %.5f, %.5f), fingers (%.4f, %.4f)\n", bd.qpos(0, 0), bd.qpos(1, 0),
              bd.qpos(2, 0), bd.qpos(3, 0), bd.qpos(4, 0));
}

TEST(Engine, LimitsHoldUnderFullTorque) {
  const Engine engine(mjcf::load_mjcf_file(test::arm6_path()));
  const kernels::ArticulatedModel& m = engine.model();
  BatchData bd(engine, 2);
  for (int k = 0; k < m.nu; ++k) {
    bd.ctrl(k, 0) = 1.0f;
    bd.ctrl(k, 1) = -1.0f;
  }
  for (int step = 0; step < 2000; ++step) {
    engine.step(bd, true);
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < m.nq(); ++j) {
        ASSERT_GE(bd.qpos(j, i), m.range_lo[j] - 1e-6);
        ASSERT_LE(bd.qpos(j, i), m.range_hi[j] + 1e-6);
        ASSERT_TRUE(std::isfinite(bd.qvel(j, i)));
      }
  }
  // Pressed against the stops, the arm comes to rest there.
  for (int i = 0; i < 2; ++i)
    for (int j = 1; j < m.nq(); ++j) EXPECT_LT(std::abs(bd.qvel(j, i)), 1.0) << "joint " << j;
  EXPECT_EQ(bd.blown[0] + bd.blown[1], 0);
}

TEST(Engine, BlowUpFlagsOnlyThatInstance) {
  Engine engine(mjcf::load_mjcf_file(test::arm6_path()));
  BatchData bd(engine, 20);
  bd.qvel(2, 5) = 1e30f;     // finite, but absurd energy
  bd.qvel(1, 17) = NAN;      // non-finite
  engine.step(bd, true);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(bd.blown[i], i == 5 || i == 17) << "instance " << i;
}

TEST(Engine, SameResultForAnyThreadCount) {
  const Engine engine(mjcf::load_mjcf_file(test::arm6_path()));
  auto run = [&](int threads) {
    BatchData bd(engine, 100);
    std::mt19937 g(9);
    std::uniform_real_distribution<float> u(-1, 1);
    for (int step = 0; step < 30; ++step) {
      for (int i = 0; i < 100; ++i)
        for (int k = 0; k < 6; ++k) bd.ctrl(k, i) = u(g);
      engine.step(bd, true, threads);
    }
    return std::vector<float>(bd.qpos_.data(), bd.qpos_.data() + bd.qpos_.size());
  };
  EXPECT_EQ(run(1), run(2));
}

// InstanceHooks, on 2 threads, with contacts (units) and without (blocks), at an n off the lane
// multiple: each instance gets one `before` and one `after` and no padding lane gets either; the
// controls `before` writes drive that step (the same state as when they are set ahead of the
// call); `after` sees the instance's stepped state and sites.
TEST(Engine, HooksRunOnceOnEveryInstanceAroundItsPhysics) {
  for (const std::string& path : {test::arm6_path(), std::string(QMP_SOURCE_DIR) + "/sim/data/models/door_drawer.xml"}) {
    SCOPED_TRACE(path);
    const Engine engine(mjcf::load_mjcf_file(path));
    const int n = 300, nu = engine.model().nu;
    // Computed once: two inlined copies of the expression may round differently (FMA contraction).
    std::vector<float> ctrl(size_t(nu) * n);
    for (size_t k = 0; k < ctrl.size(); ++k) ctrl[k] = 0.5f * std::sin(0.37f * float(k));
    auto ctrl_of = [&](int k, int i) { return ctrl[size_t(k) * n + i]; };
    BatchData ahead(engine, n), hooked(engine, n);
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < nu; ++k) ahead.ctrl(k, i) = ctrl_of(k, i);
    engine.step(ahead, true, 2, 5, /*update_sites=*/true);

    std::vector<int> before(n + kernels::kLanes, 0), after(n + kernels::kLanes, 0);
    std::vector<float> seen_q(n), seen_site(n);
    InstanceHooks hooks;
    hooks.before = [&](int first, int end) {
      for (int i = first; i < end; ++i) {
        ++before[i];
        for (int k = 0; k < nu; ++k) hooked.ctrl(k, i) = ctrl_of(k, i);
      }
    };
    hooks.after = [&](int first, int end) {
      for (int i = first; i < end; ++i) {
        ++after[i];
        seen_q[i] = hooked.qpos(0, i);
        seen_site[i] = hooked.site_pos(0, 2, i);
      }
    };
    engine.step(hooked, true, 2, 5, /*update_sites=*/true, &hooks);
    for (int i = 0; i < n + kernels::kLanes; ++i) {
      ASSERT_EQ(before[i], i < n ? 1 : 0) << "instance " << i;
      ASSERT_EQ(after[i], i < n ? 1 : 0) << "instance " << i;
    }
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < hooked.nq; ++j) ASSERT_EQ(hooked.qpos(j, i), ahead.qpos(j, i)) << "instance " << i;
      ASSERT_EQ(seen_q[i], ahead.qpos(0, i));
      ASSERT_EQ(seen_site[i], ahead.site_pos(0, 2, i));
    }
  }
}

// The manipulation scene's trees are slides and one vertical hinge: A and the bias are constant,
// and the engine's constants must equal bias_lanes and ABA's energy at any state.
TEST(Engine, ConstantBiasOfTheDoorDrawerSceneEqualsBiasLanes) {
  const Engine engine(mjcf::load_mjcf_file(std::string(QMP_SOURCE_DIR) + "/sim/data/models/door_drawer.xml"));
  const kernels::ArticulatedModel& m = engine.model();
  ASSERT_TRUE(engine.constant_inverse_mass());
  ASSERT_EQ(int(engine.constant_bias().size()), m.nv());
  std::mt19937 g(5);
  std::uniform_real_distribution<double> u(-1, 1);
  const int nv = m.nv();
  std::vector<float> q(size_t(nv) * kernels::kLanes), v(q.size()), b(q.size()), ke(kernels::kLanes);
  for (int j = 0; j < nv; ++j)
    for (int l = 0; l < kernels::kLanes; ++l) {
      q[j * kernels::kLanes + l] = static_cast<float>(m.qpos0[j] + 0.3 * u(g));
      v[j * kernels::kLanes + l] = static_cast<float>(2.0 * u(g));
    }
  kernels::bias_lanes(engine.lanes_model(), q.data(), v.data(), b.data(), kernels::kLanes, ke.data());
  for (int l = 0; l < kernels::kLanes; ++l) {
    double ke_const = 0;
    for (const auto& e : engine.mass_entries())
      ke_const += 0.5 * e.a * v[e.i * kernels::kLanes + l] * v[e.j * kernels::kLanes + l];
    EXPECT_NEAR(ke_const, ke[l], 1e-5 * (1 + ke[l])) << "lane " << l;
    for (int j = 0; j < nv; ++j)
      EXPECT_NEAR(engine.constant_bias()[j], b[j * kernels::kLanes + l], 1e-5 * (1 + std::abs(b[j * kernels::kLanes + l])))
          << "lane " << l << " dof " << j;
  }
}

}  // namespace
}  // namespace qmp::sim::articulated
