// The engine with contacts, checked against physics: resting contact holds penetration under
// 2 mm with no drift and no energy gain, speculative contacts stop a fast body at a thin wall,
// Coulomb friction holds below mu m g and slides with (F - mu m g) / m above it, a hinged body
// comes to rest on the floor (the hinge's lever arm in the Jacobian), top-level bodies can be
// placed per instance, and the result is the same for 1 and 2 threads. An unactuated joint's
// limit is MuJoCo's soft limit: it rests past its stop by MuJoCo's penetration under a steady
// pull, and cannot pass the stop between two collisions.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "sim/articulated/engine.hpp"
#include "sim/articulated/model_check.hpp"
#include "sim/mjcf/mjcf.hpp"
#include "test_models.hpp"

namespace qmp::sim::articulated {
namespace {

constexpr int kSubsteps = 5;  // one env step of the manipulation scene: 5 x 2.5 ms

// A 10 cm cube (1 kg) on a vertical slide above a floor; qpos = the cube centre's height.
const char* kBoxOnPlane = R"(
<mujoco model="box_on_plane">
  <option timestep="0.0025" gravity="0 0 -9.81"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <body name="box">
      <joint name="z" type="slide" axis="0 0 1"/>
      <geom name="b" type="box" size="0.05 0.05 0.05" mass="1"/>
    </body>
  </worldbody>
  <contact><pair geom1="floor" geom2="b" friction="0.5"/></contact>
</mujoco>)";

// The cube on x and z slides, pushed along x by a motor (gear 1: ctrl is the force in N).
const char* kSlidingBox = R"(
<mujoco model="sliding_box">
  <option timestep="0.0025" gravity="0 0 -9.81"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <body name="carriage">
      <joint name="x" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="0.001" diaginertia="1e-6 1e-6 1e-6"/>
      <body name="box">
        <joint name="z" type="slide" axis="0 0 1"/>
        <geom name="b" type="box" size="0.05 0.05 0.05" mass="1"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor name="push" joint="x" gear="1"/></actuator>
  <contact><pair geom1="floor" geom2="b" friction="0.5"/></contact>
</mujoco>)";

// A 2 cm thick wall at x = 0.3 and a 4 cm cube flying at it along x (no gravity).
const char* kWall = R"(
<mujoco model="wall">
  <option timestep="0.0025" gravity="0 0 0"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom name="wall" type="box" size="0.01 0.2 0.2" pos="0.3 0 0"/>
    <body name="box">
      <joint name="x" type="slide" axis="1 0 0"/>
      <geom name="b" type="box" size="0.02 0.02 0.02" mass="0.5"/>
    </body>
  </worldbody>
  <contact><pair geom1="b" geom2="wall"/></contact>
</mujoco>)";

// A 30 cm bar hinged about y at 20 cm height, falling onto the floor.
const char* kHingedBar = R"(
<mujoco model="hinged_bar">
  <option timestep="0.0025" gravity="0 0 -9.81"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <body name="bar" pos="0 0 0.2">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.01"/>
      <geom name="g" type="box" size="0.15 0.02 0.02" pos="0.15 0 0" mass="0.5"/>
    </body>
  </worldbody>
  <contact><pair geom1="floor" geom2="g"/></contact>
</mujoco>)";

Engine load(const char* xml) { return Engine(mjcf::load_mjcf_string(xml, "inline")); }

// test::kSoftLimits (its slide is joint 0) at gravity g along -z.
Engine slide_on_stop(double g) {
  kernels::ArticulatedModel m = mjcf::load_mjcf_string(test::kSoftLimits, "inline");
  m.gravity = {0.0, 0.0, -g};
  return Engine(std::move(m));
}

TEST(Contact, RestingBoxHoldsPenetrationWithoutDriftOrEnergyGain) {
  const Engine engine = load(kBoxOnPlane);
  ASSERT_EQ(engine.model().npair, 1);
  BatchData d(engine, 1);
  d.qpos(0, 0) = 0.10f;  // 5 cm above rest
  float worst_pen = 0, max_up_speed = 0;
  for (int step = 0; step < 400; ++step) {  // 5 s
    engine.step(d, true, 1, kSubsteps);
    if (step > 40) {
      worst_pen = std::max(worst_pen, 0.05f - d.qpos(0, 0));
      max_up_speed = std::max(max_up_speed, d.qvel(0, 0));
    }
  }
  EXPECT_LE(worst_pen, 2e-3f) << "resting penetration";
  EXPECT_GE(d.qpos(0, 0), 0.048f);
  EXPECT_LE(d.qpos(0, 0), 0.0501f);
  EXPECT_LT(std::abs(d.qvel(0, 0)), 1e-3f);
  // At rest the kinetic energy must not grow: no upward creep.
  EXPECT_LT(max_up_speed, 2e-3f);
  EXPECT_EQ(d.blown[0], 0);
  // The normal impulse per substep balances gravity: lambda = m g h.
  EXPECT_NEAR(d.contact_impulse(0, 0, 0), 1.0f * 9.81f * 0.0025f, 0.05f * 9.81f * 0.0025f);
  EXPECT_NEAR(d.contact_dist(0, 0), d.qpos(0, 0) - 0.05f, 1e-4f);
  std::printf("resting cube: penetration %.3g mm, height %.5f m\n", 1e3 * worst_pen, d.qpos(0, 0));
}

TEST(Contact, CoulombFrictionHoldsBelowAndSlidesAbove) {
  const Engine engine = load(kSlidingBox);
  const float mu = 0.5f, g = 9.81f, m = 1.001f;
  BatchData d(engine, 2);
  for (int i = 0; i < 2; ++i) d.qpos(1, i) = 0.05f;  // resting on the floor
  for (int step = 0; step < 40; ++step) engine.step(d, true, 1, kSubsteps);  // settle
  const float x0 = d.qpos(0, 1);
  d.ctrl(0, 0) = 0.8f * mu * 1.0f * g;  // below the friction limit
  d.ctrl(0, 1) = 2.0f * mu * 1.0f * g;  // above it
  const int steps = 80;                 // 1 s
  for (int step = 0; step < steps; ++step) engine.step(d, true, 1, kSubsteps);
  const float t = steps * kSubsteps * 0.0025f;
  EXPECT_LT(std::abs(d.qvel(0, 0)), 1e-3f) << "static friction must hold";
  // Sliding: a = (F - mu m_box g) / m (the carriage carries no weight).
  const float a = (2.0f * mu * g - mu * 1.0f * g) / m;
  EXPECT_NEAR(d.qvel(0, 1), a * t, 0.03f * a * t);
  EXPECT_NEAR(d.qpos(0, 1) - x0, 0.5f * a * t * t, 0.05f * 0.5f * a * t * t);
}

TEST(Contact, FastBodyDoesNotTunnelThroughAThinWall) {
  const Engine engine = load(kWall);
  BatchData d(engine, 1);
  // 1.2 m/s: 1.5 cm per env step, more than the hand's top speed (1 cm per step) and close to the
  // 2 cm speculative distance; the wall is 2 cm thick.
  d.qvel(0, 0) = 1.2f;
  for (int step = 0; step < 60; ++step) {
    engine.step(d, true, 1, kSubsteps);
    ASSERT_LE(d.qpos(0, 0), 0.3f - 0.01f - 0.02f + 2e-3f) << "step " << step;
  }
  EXPECT_LE(d.qvel(0, 0), 1e-3f);
}

TEST(Contact, HingedBarComesToRestOnTheFloor) {
  const Engine engine = load(kHingedBar);
  BatchData d(engine, 1);
  d.qpos(0, 0) = -0.3f;  // tipped up; positive angle about +y lowers the free end
  for (int step = 0; step < 400; ++step) engine.step(d, true, 1, kSubsteps);
  // At rest the bar's lower far edge (x = 0.3 from the hinge, 2 cm below its axis) touches z = 0:
  // sin(theta) 0.3 + cos(theta) 0.02 = 0.2.
  const float th = d.qpos(0, 0);
  const float lowest = 0.2f - (0.3f * std::sin(th) + 0.02f * std::cos(th));
  EXPECT_GT(th, 0.5f);
  EXPECT_NEAR(lowest, 0.0f, 2e-3f) << "theta " << th;
  EXPECT_LT(std::abs(d.qvel(0, 0)), 1e-2f);
}

TEST(Contact, TopLevelOffsetsPlaceBodiesPerInstance) {
  const Engine engine = load(kWall);
  ASSERT_EQ(engine.model().ntop, 1);  // the box; the wall is a worldbody geom
  BatchData d(engine, 2);
  d.set_top_offset(1, 0, -0.1f, 0.0f, 0.0f);  // instance 1's box starts 10 cm further from the wall
  d.qvel(0, 0) = d.qvel(0, 1) = 1.0f;
  for (int step = 0; step < 60; ++step) engine.step(d, true, 1, kSubsteps);
  // Both stop at the wall, so instance 1's joint travelled 10 cm further.
  EXPECT_NEAR(d.qpos(0, 1) - d.qpos(0, 0), 0.1f, 3e-3f);
}

// MuJoCo's soft limit (contact.hpp, LimitLaw) under a steady pull: the body rests past its stop
// by r = (1 - d) F / (m0 d^2 K) with d = dmax (|r| beyond solimp's width) and m0 = 1 / (M^-1)_jj
// at qpos0 (MuJoCo's dof_invweight0: m_body + armature), and holds there without drift. With
// soft_limits off, the inelastic stop holds it exactly at the stop.
TEST(Contact, SoftLimitRestsPastItsStopByMujocosPenetration) {
  const double g = 100.0;  // 38 N on the stop: about the pull the drawer's 16 mm needs, scaled down
  Engine engine = slide_on_stop(g);
  ASSERT_EQ(engine.contact_model().nlimit(), 4);  // the slide's two sides, then the flap's
  BatchData d(engine, 1);
  d.qpos(0, 0) = -0.098f;  // 2 mm above the stop, at rest
  d.qpos(1, 0) = 0.5f;     // the flap on its stop
  float deepest = 0;
  for (int step = 0; step < 160; ++step) {  // 2 s
    engine.step(d, true, 1, kSubsteps);
    deepest = std::max(deepest, -0.1f - d.qpos(0, 0));
  }
  const ContactOptions& o = engine.contact;
  const double d_max = o.limit_dmax, tc = o.limit_timeconst;
  const double K = 1 / (d_max * d_max * tc * tc * o.limit_dampratio * o.limit_dampratio);
  const double m0 = 0.38 + 0.001;
  const double expected = (1 - d_max) * 0.38 * g / (m0 * d_max * d_max * K);
  const double r = -0.1 - double(d.qpos(0, 0));
  std::printf("soft limit under %.0f N: %.4f mm past the stop (law: %.4f mm), deepest %.4f mm, impulse %.5f N s\n",
              0.38 * g, 1e3 * r, 1e3 * expected, 1e3 * deepest, d.limit_impulse(0, 0));
  EXPECT_NEAR(r, expected, 0.002 * expected);
  EXPECT_LT(std::abs(d.qvel(0, 0)), 1e-5f);
  // The row carries the weight: impulse m g h per substep (the lower side is row 0).
  EXPECT_NEAR(d.limit_impulse(0, 0), 0.38 * g * 0.0025, 1e-3 * 0.38 * g * 0.0025);
  EXPECT_EQ(d.limit_impulse(1, 0), 0.0f);
  EXPECT_EQ(d.blown[0], 0);

  engine.contact.soft_limits = false;
  for (int step = 0; step < 40; ++step) engine.step(d, true, 1, kSubsteps);
  EXPECT_EQ(d.qpos(0, 0), -0.1f) << "the inelastic stop";
  EXPECT_EQ(d.limit_impulse(0, 0), 0.0f);
}

// MuJoCo's impedance (solimp's sigmoid, getimpedance in engine_core_constraint.c) at its defaults
// (0.9, 0.95, width 1 mm, midpoint 0.5, power 2): dmin at the stop, the midpoint value halfway,
// dmax from the width on, the same on either side; y = 2 x^2 below the midpoint.
TEST(Contact, LimitImpedanceIsMujocosSigmoid) {
  const ContactOptions o;
  EXPECT_FLOAT_EQ(limit_impedance(o, 0.0f), 0.9f);
  EXPECT_FLOAT_EQ(limit_impedance(o, -0.00025f), 0.9f + 2 * 0.25f * 0.25f * 0.05f);
  EXPECT_FLOAT_EQ(limit_impedance(o, -0.0005f), 0.925f);
  EXPECT_FLOAT_EQ(limit_impedance(o, -0.00075f), 0.9f + (1 - 2 * 0.25f * 0.25f) * 0.05f);
  EXPECT_FLOAT_EQ(limit_impedance(o, -0.001f), 0.95f);
  EXPECT_FLOAT_EQ(limit_impedance(o, -0.5f), 0.95f);
  EXPECT_FLOAT_EQ(limit_impedance(o, 0.0005f), 0.925f);
  // The law at rest past the stop: no damping term, the spring K d r; mass scale d with rho = 1.
  const LimitLaw law = limit_law(o, 0.0025f, -0.002f, 0.0f, 1.0f);
  const float K = 1 / (0.95f * 0.95f * 0.02f * 0.02f);
  EXPECT_FLOAT_EQ(law.mass_scale, 0.95f);
  EXPECT_FLOAT_EQ(law.impulse_scale, 0.05f);
  EXPECT_FLOAT_EQ(law.bias, -0.0025f * K * 0.95f * 0.002f);
}

// A joint that starts beyond the rows' reach and at rest, then accelerates across its stop within
// one control step (the collision, which decides the rows, runs once per control step), is held
// by the inelastic stop that stays behind the soft limit: it never passes the stop unseen.
TEST(Contact, JointAcceleratingAcrossItsStopBetweenCollisionsIsStopped) {
  const Engine engine = slide_on_stop(2000.0);  // 7.8 cm in 12.5 ms from rest
  BatchData d(engine, 1);
  d.qpos(0, 0) = -0.07f;  // 3 cm above the stop: beyond the 2 cm speculative reach at rest
  engine.step(d, true, 1, kSubsteps);
  EXPECT_EQ(d.qpos(0, 0), -0.1f) << "stopped at the stop by the backstop";
  EXPECT_GE(d.qvel(0, 0), 0.0f);
  // From the next control step on the soft row holds it, past the stop by the law's depth
  // ((1 - d) g / (d^2 K) ~ 4 cm at this 760 N), without blowing up.
  for (int step = 0; step < 80; ++step) engine.step(d, true, 1, kSubsteps);
  EXPECT_LT(d.qpos(0, 0), -0.1f);
  EXPECT_GT(d.qpos(0, 0), -0.2f);
  EXPECT_EQ(d.blown[0], 0);
}

TEST(Contact, SameResultForOneAndTwoThreads) {
  const Engine engine = load(kSlidingBox);
  constexpr int kN = 300;  // enough lane blocks for the parallel path
  BatchData d1(engine, kN), d2(engine, kN);
  std::mt19937 g(5);
  std::uniform_real_distribution<float> u(0, 1);
  for (int i = 0; i < kN; ++i) {
    const float z = 0.04f + 0.1f * u(g), f = 12.0f * u(g);
    d1.qpos(1, i) = d2.qpos(1, i) = z;
    d1.ctrl(0, i) = d2.ctrl(0, i) = f;
  }
  for (int step = 0; step < 50; ++step) {
    engine.step(d1, true, 1, kSubsteps);
    engine.step(d2, true, 2, kSubsteps);
  }
  EXPECT_EQ(std::memcmp(d1.qpos_.data(), d2.qpos_.data(), sizeof(float) * d1.qpos_.size()), 0);
  EXPECT_EQ(std::memcmp(d1.qvel_.data(), d2.qvel_.data(), sizeof(float) * d1.qvel_.size()), 0);
  EXPECT_EQ(std::memcmp(d1.lambda_.data(), d2.lambda_.data(), sizeof(float) * d1.lambda_.size()), 0);
}

// A pair the narrow phase cannot collide is refused by the model check (check_model), naming the
// pair and the geoms, for models built by hand (the MJCF loader refuses them with their line).
TEST(Contact, ModelCheckRefusesCylinderAndPlanePlanePairs) {
  const kernels::ArticulatedModel base = mjcf::load_mjcf_string(kBoxOnPlane, "inline");
  kernels::ArticulatedModel m = base;
  m.geom_type[m.geom_id("b")] = kernels::GeomType::kCylinder;
  try {
    Engine{m};
    FAIL() << "a cylinder pair was accepted";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("pair[0]: geom 'b' is a cylinder"), std::string::npos) << e.what();
  }
  m = base;
  m.geom_type[m.geom_id("b")] = kernels::GeomType::kPlane;
  try {
    Engine{m};
    FAIL() << "a plane-plane pair was accepted";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("pair[0]: two planes ('floor', 'b') cannot collide"), std::string::npos)
        << e.what();
  }
}

// The hinged bar's scene with a second tree whose inverse mass depends on q (a slide carrying two
// hinges); the bar's lone hinge is constant. The engine's inverse mass equals nv ABA solves at
// every lane's q.
std::string mixed_trees() {
  std::string xml = kHingedBar;
  const std::string cart = R"(
    <body name="cart" pos="1 0 0.3">
      <joint name="x" type="slide" axis="1 0 0" damping="3"/>
      <geom name="c" type="box" size="0.05 0.05 0.05" mass="1"/>
      <body name="arm">
        <joint name="h1" type="hinge" axis="0 1 0" damping="0.1" armature="0.01"/>
        <geom name="a" type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="0.3"/>
        <body name="forearm" pos="0.2 0 0">
          <joint name="h2" type="hinge" axis="0 0 1"/>
          <geom name="f" type="box" pos="0.1 0 0" size="0.1 0.02 0.02" mass="0.2"/>
        </body>
      </body>
    </body>
  )";
  xml.insert(xml.find("</worldbody>"), cart);
  xml.insert(xml.find("</contact>"), R"(<pair geom1="floor" geom2="f"/>)");
  return xml;
}

// The broad phase's bodies (ContactModel::bodies): every pair geom is in the body of its link
// (or placement), each body's sphere holds its geoms' bounding spheres, a body with a plane is
// unbounded, and each pair's body pair is the pair of its geoms' bodies. So a body pair apart
// never hides a candidate the pair's own bound would have kept.
TEST(Contact, BroadPhaseBodiesHoldTheirGeomsBounds) {
  for (const std::string& xml : {mixed_trees(), std::string(kBoxOnPlane)}) {
    const kernels::ArticulatedModel m = mjcf::load_mjcf_string(xml, "inline");
    const ContactModel cm(m);
    SCOPED_TRACE(xml.substr(0, 40));
    ASSERT_FALSE(cm.bodies.empty());
    for (int g : cm.pair_geoms) {
      const int b = cm.geom_body[g];
      ASSERT_GE(b, 0);
      const ContactModel::Body& body = cm.bodies[b];
      EXPECT_EQ(body.link, m.geom_link[g]);
      if (m.geom_link[g] < 0) {
        EXPECT_EQ(body.top, m.geom_top[g]);
      }
      if (m.geom_type[g] == kernels::GeomType::kPlane) {
        EXPECT_TRUE(std::isinf(body.radius));
        continue;
      }
      double d2 = 0;
      for (int k = 0; k < 3; ++k) d2 += (m.geom_pos[g][k] - body.center[k]) * (m.geom_pos[g][k] - body.center[k]);
      EXPECT_LE(std::sqrt(d2) + cm.bound_radius[g], double(body.radius)) << "geom " << m.geom_name[g];
    }
    for (int p = 0; p < m.npair; ++p) {
      const auto bp = cm.body_pairs[cm.pair_body_pair[p]];
      EXPECT_EQ(bp[0], cm.geom_body[m.pair_geom1[p]]);
      EXPECT_EQ(bp[1], cm.geom_body[m.pair_geom2[p]]);
      for (int g : {m.pair_geom1[p], m.pair_geom2[p]}) {
        const auto& slots = cm.body_pair_slots[cm.pair_body_pair[p]];
        EXPECT_NE(std::find(slots.begin(), slots.end(), cm.geom_slot[g]), slots.end());
      }
    }
  }
  // The manipulation scene: the hand's three links against the door, the drawer and the table.
  const ContactModel cm(mjcf::load_mjcf_file(std::string(QMP_SOURCE_DIR) + "/sim/data/models/door_drawer.xml"));
  std::printf("door_drawer: %zu bodies, %zu body pairs for %d pairs\n", cm.bodies.size(), cm.body_pairs.size(), cm.npair);
  EXPECT_LT(cm.body_pairs.size(), size_t(cm.npair) / 2);
}

TEST(Contact, InverseMassMatchesAbaSolvesPerLane) {
  const Engine engine(mjcf::load_mjcf_string(mixed_trees(), "inline"));
  const kernels::ArticulatedModel& m = engine.model();
  const int nv = m.nv();
  ASSERT_EQ(nv, 4);
  ASSERT_EQ(m.npair, 2);
  BatchData d(engine, kernels::kLanes);
  std::mt19937 g(3);
  std::uniform_real_distribution<float> u(-2, 2);
  for (int i = 0; i < kernels::kLanes; ++i)
    for (int j = 0; j < nv; ++j) d.qpos(j, i) = u(g);
  std::vector<kernels::Lanes> A(size_t(nv) * nv);
  const kernels::Lanes* got = engine.block_inverse_mass(d, 0, A.data());
  // The plain route: nv ABA solves (no gravity, no velocity) with h * damping on the diagonal.
  kernels::ArticulatedModel m0 = m;
  m0.gravity.setZero();
  const kernels::LanesModel lm(m0);
  std::vector<float> hd;
  for (int j = 0; j < nv; ++j) hd.push_back(float(m.timestep * m.damping[j]));
  std::vector<float> zero(size_t(nv) * kernels::kLanes, 0.0f), e(zero), col(zero);
  double worst = 0;
  for (int j = 0; j < nv; ++j) {
    std::fill_n(e.begin() + j * kernels::kLanes, kernels::kLanes, 1.0f);
    kernels::aba_lanes(lm, d.qpos_.data(), zero.data(), e.data(), col.data(), kernels::kLanes, hd.data(), nullptr);
    std::fill_n(e.begin() + j * kernels::kLanes, kernels::kLanes, 0.0f);
    for (int i = 0; i < nv; ++i)
      for (int l = 0; l < kernels::kLanes; ++l) {
        const double want = col[i * kernels::kLanes + l], have = got[i * nv + j][l];
        worst = std::max(worst, std::abs(have - want) / (1e-3 + std::abs(want)));
      }
  }
  EXPECT_LT(worst, 1e-5);
  // The lone hinge's entry is constant; the cart tree's change with q.
  const int bar = m.link_id("bar"), arm = m.link_id("arm");
  EXPECT_EQ(got[bar * nv + bar][0], got[bar * nv + bar][1]);
  EXPECT_NE(got[arm * nv + arm][0], got[arm * nv + arm][1]);
}

}  // namespace
}  // namespace qmp::sim::articulated
