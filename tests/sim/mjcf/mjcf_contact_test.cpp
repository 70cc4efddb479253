// The loader's contact side and placements (sim/mjcf): geoms of every body in the frames sites
// use, the contact pair list (explicit pairs, contype/conaffinity filtering with MuJoCo 2.2's
// welded and parent-child rules, excludes), position actuators, top-level bodies, and the
// door_drawer scene's numbers. MuJoCo's own pair selection is checked against ours in
// tests/sim/articulated/articulated_mujoco_test.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <string>

#include "kernels/articulated/reference.hpp"
#include "sim/articulated/test_models.hpp"
#include "sim/mjcf/mjcf.hpp"

namespace qmp::sim::mjcf {
namespace {

using kernels::ArticulatedModel;
using kernels::GeomType;
using kernels::spatial::Vec3;

std::string error_of(const std::string& xml) {
  try {
    load_mjcf_string(xml, "t.xml");
  } catch (const MjcfError& e) {
    return e.what();
  }
  return "";
}

void expect_error(const std::string& xml, const std::vector<std::string>& parts) {
  const std::string e = error_of(xml);
  ASSERT_FALSE(e.empty()) << "no error for: " << xml;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  for (const std::string& p : parts) EXPECT_NE(e.find(p), std::string::npos) << "'" << p << "' not in: " << e;
}

std::set<std::pair<std::string, std::string>> pair_names(const ArticulatedModel& m) {
  std::set<std::pair<std::string, std::string>> out;
  for (int p = 0; p < m.npair; ++p) {
    std::string a = m.geom_name[m.pair_geom1[p]], b = m.geom_name[m.pair_geom2[p]];
    if (b < a) std::swap(a, b);
    out.insert({a, b});
  }
  return out;
}

Vec3 geom_world(const ArticulatedModel& m, kernels::RefData& d, int g) {
  const int l = m.geom_link[g];
  if (l < 0) return m.geom_pos[g];
  return d.X_LW[l].r + d.X_LW[l].E.transpose() * m.geom_pos[g];
}

TEST(MjcfGeoms, EveryGeomInTheLinkFrameSitesUse) {
  const ArticulatedModel m = load_mjcf_string(R"(
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 2 0.1" friction="0.7 0.01 0.001"/>
    <geom name="wall" type="box" pos="0 1 0.1" size="1 0.01 0.1" contype="2" conaffinity="4"/>
    <body name="base" pos="0.5 0 0">
      <geom name="post" type="box" size="0.01 0.01 0.2" margin="0.002"/>
      <body name="cart" pos="0 0.1 0.2" euler="0 0 30">
        <joint name="slide" type="slide" axis="1 0 0"/>
        <geom name="block" type="box" pos="0.1 0.2 0.3" euler="10 20 30" size="0.1 0.05 0.02"/>
        <site name="block_site" pos="0.1 0.2 0.3" euler="10 20 30"/>
        <geom name="rod" type="capsule" fromto="0 0 0 0 0.3 0" size="0.02"/>
        <geom name="ball" size="0.03" pos="0 0 0.1"/>
        <geom name="drum" type="cylinder" size="0.04 0.05" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>)");
  ASSERT_EQ(m.ngeom, 7);
  EXPECT_EQ(m.geom_id("floor"), 0);
  EXPECT_EQ(m.geom_type[0], GeomType::kPlane);
  EXPECT_EQ(m.geom_type[m.geom_id("block")], GeomType::kBox);
  EXPECT_EQ(m.geom_type[m.geom_id("rod")], GeomType::kCapsule);
  EXPECT_EQ(m.geom_type[m.geom_id("ball")], GeomType::kSphere);
  EXPECT_EQ(m.geom_type[m.geom_id("drum")], GeomType::kCylinder);
  EXPECT_EQ(m.geom_link[m.geom_id("floor")], -1);
  EXPECT_EQ(m.geom_link[m.geom_id("post")], -1);  // welded to the world
  EXPECT_EQ(m.geom_link[m.geom_id("block")], 0);
  EXPECT_DOUBLE_EQ(m.geom_friction[0], 0.7);
  EXPECT_DOUBLE_EQ(m.geom_friction[1], 1.0);  // MuJoCo's default
  EXPECT_DOUBLE_EQ(m.geom_margin[m.geom_id("post")], 0.002);
  EXPECT_EQ(m.geom_contype[1], 2u);
  EXPECT_EQ(m.geom_conaffinity[1], 4u);
  EXPECT_EQ(m.geom_contype[0], 1u);
  EXPECT_TRUE(m.geom_size[0].isApprox(Vec3(1, 2, 0.1)));
  EXPECT_TRUE(m.geom_size[m.geom_id("rod")].isApprox(Vec3(0.02, 0.15, 0)));
  EXPECT_TRUE(m.geom_size[m.geom_id("ball")].isApprox(Vec3(0.03, 0, 0)));
  // The post is a world geom given in world coordinates.
  EXPECT_TRUE(m.geom_pos[m.geom_id("post")].isApprox(Vec3(0.5, 0, 0)));
  // A geom and a site with the same pose get the same link-frame pose (the link frame is
  // rotated so the slide is along z).
  const int g = m.geom_id("block"), s = m.site_id("block_site");
  EXPECT_LT((m.geom_pos[g] - m.site_pos[s]).norm(), 1e-14);
  EXPECT_LT((m.geom_R[g] - m.site_R[s]).norm(), 1e-14);
  // And they move together with the joint.
  kernels::RefData d(m);
  const std::vector<double> q{0.3};
  kernels::forward_kinematics(m, d, q);
  EXPECT_LT((geom_world(m, d, g) - kernels::site_position(m, d, s)).norm(), 1e-14);
  // The rod's centre: body origin (0.5, 0.1, 0.2) + q along the body's x (30 deg) + R (0, 0.15, 0).
  const double c = std::cos(M_PI / 6), sn = std::sin(M_PI / 6);
  const Vec3 rod = Vec3(0.5, 0.1, 0.2) + 0.3 * Vec3(c, sn, 0) + 0.15 * Vec3(-sn, c, 0);
  EXPECT_LT((geom_world(m, d, m.geom_id("rod")) - rod).norm(), 1e-12);
  // Its axis (geom z) along the body's y.
  const kernels::spatial::Mat3 R_WG = d.X_LW[0].E.transpose() * m.geom_R[m.geom_id("rod")];
  EXPECT_LT((R_WG.col(2) - Vec3(-sn, c, 0)).norm(), 1e-12);
}

TEST(MjcfGeoms, Errors) {
  expect_error("<mujoco><worldbody><body><joint/><geom type='plane' size='1 1 1'/></body></worldbody></mujoco>",
               {"t.xml:1", "<geom>", "plane"});
  expect_error("<mujoco>\n<worldbody>\n<geom size='0.1' friction='-1'/></worldbody></mujoco>", {"t.xml:3", "friction"});
  expect_error("<mujoco><worldbody><geom size='0.1' friction=''/></worldbody></mujoco>", {"friction"});
  expect_error("<mujoco><worldbody><geom size='0.1' condim='2'/></worldbody></mujoco>", {"condim"});
  expect_error("<mujoco><worldbody><geom size='0.1' contype='1.5'/></worldbody></mujoco>", {"contype", "integer"});
  expect_error("<mujoco><worldbody><geom size='0.1' margin='-0.1'/></worldbody></mujoco>", {"margin"});
  expect_error("<mujoco><worldbody><geom name='a' size='0.1'/><geom name='a' size='0.1'/></worldbody></mujoco>",
               {"repeated geom name 'a'"});
  expect_error("<mujoco><worldbody><geom type='mesh' size='0.1'/></worldbody></mujoco>", {"type", "mesh"});
}

TEST(MjcfPairs, FilteringAsMuJoCo) {
  const ArticulatedModel m = load_mjcf_string(test::kContactFilter);
  const std::set<std::pair<std::string, std::string>> want = {
      // explicit, first, in file order
      {"off", "w1"}, {"ga", "gc"},
      // a (child of the world) against the world's geoms and the static body (welded to the world)
      {"ga", "w1"}, {"ga", "w2"}, {"ga", "st"}, {"ga2", "w1"}, {"ga2", "w2"}, {"ga2", "st"},
      {"gw", "w1"}, {"gw", "w2"}, {"gw", "st"},
      // b against world (b's parent link is a, not the world: the world pair stays)
      {"gb", "w1"}, {"gb", "w2"}, {"gb", "st"},
      // c against the world and against a (grandparent), not b (parent); a-c also explicit
      {"gc", "w1"}, {"gc", "w2"}, {"gc", "st"}, {"ga2", "gc"}, {"gc", "gw"},
      // e (another child of the world) against everything but c (excluded)
      {"ge", "w1"}, {"ge", "w2"}, {"ge", "st"}, {"ga", "ge"}, {"ga2", "ge"}, {"ge", "gw"}, {"gb", "ge"},
      // t2 has contype 2 and no conaffinity: nobody's conaffinity has bit 2
  };
  EXPECT_EQ(pair_names(m), want);
  EXPECT_EQ(m.npair, static_cast<int>(want.size()));  // no duplicates (ga-gc is explicit only)
  EXPECT_EQ(m.geom_name[m.pair_geom1[0]], "off");
  EXPECT_DOUBLE_EQ(m.pair_friction[0], 0.3);
  EXPECT_DOUBLE_EQ(m.pair_margin[0], 0.01);
  EXPECT_EQ(m.pair_condim[0], 1);
  EXPECT_EQ(m.geom_name[m.pair_geom1[1]], "gc");
  EXPECT_DOUBLE_EQ(m.pair_friction[1], 1.0);
  EXPECT_EQ(m.pair_condim[1], 3);
}

// Filtered pairs take the max of the geoms' friction, margin and condim; explicit pairs have
// their own values, MuJoCo 2.2's pair defaults (1, 0, 3) when not given (checked against
// mj_loadXML in tests/sim/articulated/articulated_mujoco_test.cpp).
TEST(MjcfPairs, FrictionMarginCondim) {
  const ArticulatedModel m = load_mjcf_string(R"(
<mujoco>
  <worldbody>
    <geom name="a" size="0.1" friction="0.5" margin="0.001" condim="1" contype="0" conaffinity="0"/>
    <body><joint/><geom name="b" size="0.1" friction="1.5 0.1" margin="0.003" condim="4"/></body>
    <body><joint/><geom name="c" size="0.1" friction="0.2" condim="6"/></body>
  </worldbody>
  <contact><pair geom1="a" geom2="b"/><pair geom1="a" geom2="c" friction="0.9 0.9 0.01 0.001 0.001" margin="0.02" condim="1"/></contact>
</mujoco>)");
  ASSERT_EQ(m.npair, 3);  // the two explicit ones, then b-c (a has contype/conaffinity 0)
  EXPECT_DOUBLE_EQ(m.pair_friction[0], 1.0);
  EXPECT_DOUBLE_EQ(m.pair_margin[0], 0.0);
  EXPECT_EQ(m.pair_condim[0], 3);
  EXPECT_DOUBLE_EQ(m.pair_friction[1], 0.9);
  EXPECT_DOUBLE_EQ(m.pair_margin[1], 0.02);
  EXPECT_EQ(m.pair_condim[1], 1);
  EXPECT_EQ(m.geom_name[m.pair_geom1[2]], "b");
  EXPECT_DOUBLE_EQ(m.pair_friction[2], 1.5);
  EXPECT_DOUBLE_EQ(m.pair_margin[2], 0.003);
  EXPECT_EQ(m.pair_condim[2], 6);
}

TEST(MjcfPairs, Errors) {
  const std::string head = "<mujoco><worldbody><geom name='a' size='0.1'/><body name='b'><joint/><geom name='g' size='0.1'/></body></worldbody>\n";
  expect_error(head + "<contact>\n<pair geom1='a' geom2='nope'/></contact></mujoco>", {"t.xml:3", "<pair>", "geom2", "'nope'"});
  expect_error(head + "<contact><pair geom1='a'/></contact></mujoco>", {"<pair>", "geom2"});
  expect_error(head + "<contact><pair geom1='a' geom2='a'/></contact></mujoco>", {"same geom"});
  expect_error(head + "<contact><pair geom1='a' geom2='g' friction='-1'/></contact></mujoco>", {"friction"});
  expect_error(head + "<contact><pair geom1='a' geom2='g' condim='5'/></contact></mujoco>", {"condim"});
  expect_error(head + "<contact><pair geom1='a' geom2='g' solref='0.02 1'/></contact></mujoco>", {"unsupported attribute", "solref"});
  expect_error(head + "<contact>\n<exclude body1='b' body2='x'/></contact></mujoco>", {"t.xml:3", "<exclude>", "body2", "'x'"});
  expect_error(head + "<contact><other/></contact></mujoco>", {"<other>"});
  // The world is a body <exclude> may name.
  EXPECT_EQ(error_of(head + "<contact><exclude body1='world' body2='b'/></contact></mujoco>"), "");
  EXPECT_EQ(load_mjcf_string(head + "<contact><exclude body1='world' body2='b'/></contact></mujoco>").npair, 0);
  EXPECT_EQ(load_mjcf_string(head + "</mujoco>").npair, 1);
}

TEST(MjcfActuators, PositionServos) {
  const ArticulatedModel m = load_mjcf_string(R"(
<mujoco>
  <default>
    <position kp="30"/>
    <default class="stiff"><position kp="500" forcerange="-10 10"/></default>
  </default>
  <worldbody>
    <body><joint name="j0" type="slide"/><geom size="0.1"/>
      <body><joint name="j1"/><geom size="0.1"/></body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m" joint="j0" gear="2"/>
    <position name="p" joint="j0" kp="40" gear="3" ctrlrange="-1 1"/>
    <position name="d" joint="j1"/>
    <position name="s" joint="j1" class="stiff"/>
  </actuator>
</mujoco>)");
  ASSERT_EQ(m.nu, 4);
  EXPECT_EQ(m.actuator_type[0], kernels::ActuatorType::kMotor);
  EXPECT_DOUBLE_EQ(m.actuator_gain[0], 1.0);
  EXPECT_DOUBLE_EQ(m.actuator_bias_q[0], 0.0);
  EXPECT_EQ(m.actuator_type[1], kernels::ActuatorType::kPosition);
  EXPECT_DOUBLE_EQ(m.actuator_gain[1], 40.0);
  EXPECT_DOUBLE_EQ(m.actuator_bias_q[1], -40.0);
  EXPECT_DOUBLE_EQ(m.gear[1], 3.0);
  EXPECT_TRUE(m.ctrllimited[1]);
  EXPECT_DOUBLE_EQ(m.actuator_gain[2], 30.0);  // the main class's default
  EXPECT_FALSE(m.forcelimited[2]);
  EXPECT_DOUBLE_EQ(m.actuator_gain[3], 500.0);
  EXPECT_TRUE(m.forcelimited[3]);
  EXPECT_DOUBLE_EQ(m.force_lo[3], -10.0);
  EXPECT_EQ(m.actuator_id("s"), 3);
  EXPECT_EQ(m.actuator_link[m.actuator_id("d")], 1);
  // force: motor 2 u0; servo 3 * 40 * (u1 - 3 q0) on j0; 30 (u2 - q1) and clamp(500 (u3 - q1)) on j1.
  const std::vector<double> q{0.1, -0.2}, u{0.5, 2.0, 0.3, 1.0};
  std::vector<double> tau(2);
  kernels::actuator_force(m, q, u, tau);
  EXPECT_NEAR(tau[0], 2 * 0.5 + 3 * 40 * (1.0 - 3 * 0.1), 1e-12);  // ctrl 2 clamped to 1
  EXPECT_NEAR(tau[1], 30 * (0.3 + 0.2) + 10.0, 1e-12);              // 500 * 1.2 clamped to 10
}

TEST(MjcfActuators, Errors) {
  const std::string head = "<mujoco><worldbody><body><joint name='j'/><geom size='0.1'/></body></worldbody>\n<actuator>\n";
  expect_error(head + "<position joint='j' kp='-1'/></actuator></mujoco>", {"t.xml:3", "<position>", "kp"});
  expect_error(head + "<position joint='nope'/></actuator></mujoco>", {"<position>", "unknown joint", "'nope'"});
  expect_error(head + "<position joint='j' forcerange='1 -1'/></actuator></mujoco>", {"forcerange"});
  expect_error(head + "<position joint='j' forcelimited='true'/></actuator></mujoco>", {"forcelimited", "forcerange"});
  expect_error(head + "<velocity joint='j'/></actuator></mujoco>", {"<velocity>", "only <motor>, <position>"});
  expect_error(head + "<motor joint='j' kp='3'/></actuator></mujoco>", {"<motor>", "'kp'"});
  expect_error(head + "<motor name='a' joint='j'/><position name='a' joint='j'/></actuator></mujoco>", {"repeated actuator name 'a'"});
}

TEST(MjcfOption, ContactSolverSettingsAreAccepted) {
  const ArticulatedModel m = load_mjcf_string(
      "<mujoco><option timestep='0.0025' cone='elliptic' solver='Newton' iterations='50' tolerance='1e-10' "
      "noslip_iterations='3'/></mujoco>");
  EXPECT_DOUBLE_EQ(m.timestep, 0.0025);
  expect_error("<mujoco>\n<option cone='round'/></mujoco>", {"t.xml:2", "cone", "'round'"});
  expect_error("<mujoco><option solver='magic'/></mujoco>", {"solver"});
  expect_error("<mujoco><option iterations='-1'/></mujoco>", {"iterations"});
  expect_error("<mujoco><option tolerance='2'/></mujoco>", {"tolerance"});
}

TEST(MjcfTop, TopLevelBodiesAndWhatTheyHold) {
  const ArticulatedModel m = load_mjcf_string(R"(
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <site name="origin"/>
    <body name="shelf" pos="1 2 3">
      <geom name="board" type="box" size="0.1 0.1 0.01"/>
      <site name="mark"/>
      <body name="lid" pos="0 0 0.1"><joint name="hinge"/><geom name="lid_g" size="0.05"/><site name="lid_s"/></body>
    </body>
    <body name="arm" pos="-1 0 0.5">
      <joint name="a1"/><geom size="0.05"/>
      <body><joint name="a2"/><geom name="tip" size="0.05"/></body>
    </body>
  </worldbody>
</mujoco>)");
  ASSERT_EQ(m.ntop, 2);
  EXPECT_EQ(m.top_name[0], "shelf");
  EXPECT_EQ(m.top_id("arm"), 1);
  EXPECT_TRUE(m.top_pos[0].isApprox(Vec3(1, 2, 3)));
  EXPECT_TRUE(m.top_pos[1].isApprox(Vec3(-1, 0, 0.5)));
  EXPECT_EQ(m.link_top, (std::vector<int>{0, 1, 1}));
  EXPECT_EQ(m.geom_top[m.geom_id("floor")], -1);
  EXPECT_EQ(m.geom_top[m.geom_id("board")], 0);
  EXPECT_EQ(m.geom_link[m.geom_id("board")], -1);
  EXPECT_EQ(m.geom_top[m.geom_id("lid_g")], 0);
  EXPECT_EQ(m.geom_top[m.geom_id("tip")], 1);
  EXPECT_EQ(m.site_top[m.site_id("origin")], -1);
  EXPECT_EQ(m.site_top[m.site_id("mark")], 0);
  EXPECT_EQ(m.site_top[m.site_id("lid_s")], 0);
  EXPECT_TRUE(m.geom_size[m.geom_id("floor")].isApprox(Vec3(0, 0, 1)));  // 0: an infinite plane
}

// ---- the Manipulation scene --------------------------------------------------------------
std::string scene_path() { return std::string(QMP_SOURCE_DIR) + "/sim/data/models/door_drawer.xml"; }

TEST(DoorDrawer, NamesAndStructure) {
  const ArticulatedModel m = load_mjcf_file(scene_path());
  EXPECT_DOUBLE_EQ(m.timestep, 0.0025);
  EXPECT_EQ(m.nlink, 7);
  for (const char* j : {"hand_x", "hand_y", "hand_z", "finger_r", "finger_l", "door_hinge", "drawer_slide"})
    EXPECT_NE(std::find(m.joint_name.begin(), m.joint_name.end(), j), m.joint_name.end()) << j;
  for (const char* s : {"hand", "tcp_base", "pad_r_site", "pad_l_site", "door_handle", "drawer_handle"}) EXPECT_NO_THROW(m.site_id(s)) << s;
  for (const char* a : {"hand_x", "hand_y", "hand_z", "finger_r", "finger_l"}) {
    const int k = m.actuator_id(a);
    EXPECT_EQ(m.actuator_type[k], kernels::ActuatorType::kPosition) << a;
    EXPECT_EQ(m.joint_name[m.actuator_link[k]], a);
  }
  EXPECT_DOUBLE_EQ(m.actuator_gain[m.actuator_id("finger_r")], 400.0);
  EXPECT_TRUE(m.ctrllimited[m.actuator_id("finger_l")]);
  EXPECT_FALSE(m.ctrllimited[m.actuator_id("hand_x")]);
  ASSERT_EQ(m.ntop, 3);
  EXPECT_EQ(m.top_name, (std::vector<std::string>{"hand_carriage_x", "door", "drawer"}));
  EXPECT_TRUE(m.top_pos[1].isApprox(Vec3(-0.1, 0.9, 0.15)));
  EXPECT_TRUE(m.top_pos[2].isApprox(Vec3(0.4, 0.9, 0)));
  EXPECT_EQ(m.link_top[m.link_id("door_link")], 1);
  EXPECT_EQ(m.link_top[m.link_id("drawer_link")], 2);
  EXPECT_EQ(m.geom_top[m.geom_id("cabinet_left")], 2);
  EXPECT_EQ(m.geom_top[m.geom_id("table")], -1);
  // The explicit list only: 5 hand geoms x 10 object geoms, every geom contype = conaffinity = 0.
  EXPECT_EQ(m.npair, 50);
  for (int g = 0; g < m.ngeom; ++g) EXPECT_EQ(m.geom_contype[g] | m.geom_conaffinity[g], 0u) << m.geom_name[g];
  EXPECT_EQ(m.geom_type[m.geom_id("table")], GeomType::kPlane);
  EXPECT_DOUBLE_EQ(m.geom_friction[m.geom_id("pad_l")], 2.0);
  for (int p = 0; p < m.npair; ++p)
    EXPECT_DOUBLE_EQ(m.pair_friction[p], m.geom_name[m.pair_geom1[p]].rfind("pad", 0) == 0 ? 2.0 : 1.0);
  EXPECT_TRUE(m.geom_size[m.geom_id("claw_r")].isApprox(Vec3(0.015, 0.003, 0.045)));
  EXPECT_TRUE(m.geom_size[m.geom_id("door_panel")].isApprox(Vec3(0.18, 0.01, 0.123)));
  EXPECT_TRUE(m.geom_size[m.geom_id("door_handle_bar1")].isApprox(Vec3(0.019, 0.056, 0)));
  EXPECT_TRUE(m.geom_size[m.geom_id("door_handle_bar2")].isApprox(Vec3(0.023, 0.031, 0)));
  EXPECT_TRUE(m.geom_size[m.geom_id("door_handle_stem")].isApprox(Vec3(0.013, 0.047, 0)));
  EXPECT_TRUE(m.geom_size[m.geom_id("door_handle_base")].isApprox(Vec3(0.028, 0.012, 0)));
}

TEST(DoorDrawer, GeometryInTheWorld) {
  const ArticulatedModel m = load_mjcf_file(scene_path());
  kernels::RefData d(m);
  std::vector<double> q(m.nq(), 0.0);
  const auto qi = [&](const char* j) { return int(std::find(m.joint_name.begin(), m.joint_name.end(), j) - m.joint_name.begin()); };
  const Vec3 hand(0.1, 0.6, 0.2);
  q[qi("hand_x")] = hand[0];
  q[qi("hand_y")] = hand[1];
  q[qi("hand_z")] = hand[2];
  const double qr = 0.01, ql = -0.02, qd = -0.05;
  q[qi("finger_r")] = qr;
  q[qi("finger_l")] = ql;
  q[qi("drawer_slide")] = qd;
  kernels::forward_kinematics(m, d, q);
  const auto site = [&](const char* s) { return kernels::site_position(m, d, m.site_id(s)); };
  EXPECT_LT((site("hand") - hand).norm(), 1e-12);
  // tcp = hand + (0, (q_r + q_l) / 2, -0.045) = the pad mid-point = tcp_base shifted by the fingers.
  const Vec3 tcp = hand + Vec3(0, (qr + ql) / 2, -0.045);
  EXPECT_LT((0.5 * (site("pad_r_site") + site("pad_l_site")) - tcp).norm(), 1e-12);
  EXPECT_LT((site("tcp_base") + Vec3(0, (qr + ql) / 2, 0) - tcp).norm(), 1e-12);
  // Pad inner faces: hand y - 0.044 + q_r and hand y + 0.044 + q_l (88 mm open, 18 mm closed).
  const int pr = m.geom_id("pad_r"), pl = m.geom_id("pad_l");
  const double face_r = geom_world(m, d, pr)[1] + m.geom_size[pr][1], face_l = geom_world(m, d, pl)[1] - m.geom_size[pl][1];
  EXPECT_NEAR(face_r, hand[1] - 0.044 + qr, 1e-12);
  EXPECT_NEAR(face_l, hand[1] + 0.044 + ql, 1e-12);
  EXPECT_NEAR(0.088 + m.range_lo[qi("finger_l")] - m.range_hi[qi("finger_r")], 0.018, 1e-12);
  // The claws sit outside the pads.
  EXPECT_LT(geom_world(m, d, m.geom_id("claw_r"))[1], geom_world(m, d, pr)[1]);
  EXPECT_GT(geom_world(m, d, m.geom_id("claw_l"))[1], geom_world(m, d, pl)[1]);
  // Drawer: front face at y = 0.80 + q, handle bar at (x_dr, 0.74 + q, 0.09).
  const int df = m.geom_id("drawer_front");
  EXPECT_NEAR(geom_world(m, d, df)[1] - m.geom_size[df][1], 0.80 + qd, 1e-12);
  EXPECT_LT((site("drawer_handle") - Vec3(0.4, 0.74 + qd, 0.09)).norm(), 1e-12);
  EXPECT_LT((geom_world(m, d, m.geom_id("drawer_handle_bar")) - Vec3(0.4, 0.74 + qd, 0.09)).norm(), 1e-12);
  EXPECT_LT((kernels::link_position(d, m.link_id("drawer_link")) - Vec3(0.4, 0.89 + qd, 0.09)).norm(), 1e-12);
  // Door at angle 0: panel centre 0.185 along x from the hinge at door + (-0.185, -0.1, 0).
  EXPECT_LT((geom_world(m, d, m.geom_id("door_panel")) - Vec3(-0.1, 0.8, 0.15)).norm(), 1e-12);
  EXPECT_LT((site("door_handle") - Vec3(-0.1 - 0.185 + 0.380, 0.8 - 0.112, 0.15)).norm(), 1e-12);
  // Hinge at -pi/2: the free edge swings toward the robot (-y).
  q[qi("door_hinge")] = -M_PI / 2;
  kernels::forward_kinematics(m, d, q);
  EXPECT_LT((geom_world(m, d, m.geom_id("door_panel")) - Vec3(-0.285, 0.8 - 0.185, 0.15)).norm(), 1e-12);
}

TEST(DoorDrawer, MassesAsTheSpecDerives) {
  const ArticulatedModel m = load_mjcf_file(scene_path());
  const auto I = [&](const char* body) { return m.inertia[m.link_id(body)]; };
  // Door: 2.23 kg and 0.150 kg m^2 about the hinge (the link frame's z is the hinge axis).
  const kernels::spatial::RigidInertia door = I("door_link");
  const double I_hinge = door.Ic(2, 2) + door.m * (door.c[0] * door.c[0] + door.c[1] * door.c[1]);
  std::printf("door_link: mass %.4f kg, inertia about the hinge %.4f kg m^2\n", door.m, I_hinge);
  EXPECT_NEAR(door.m, 2.23, 0.005);
  EXPECT_NEAR(I_hinge, 0.150, 0.002);
  EXPECT_NEAR(I("drawer_link").m, 0.38, 1e-12);
  EXPECT_NEAR(I("hand").m + I("finger_r").m + I("finger_l").m, 1.0, 1e-12);
  // Hand servos: kp = m / tau^2 and damping = 2 m / tau with tau = 0.02 s and m the moved mass.
  const double tau = 0.02;
  double moved = 0;
  for (const char* axis : {"hand_z", "hand_y", "hand_x"}) {
    const int j = int(std::find(m.joint_name.begin(), m.joint_name.end(), axis) - m.joint_name.begin());
    double mass = 0;
    for (int i = 0; i < m.nlink; ++i)
      for (int a = i; a >= 0; a = m.parent[a])
        if (a == j) mass += m.inertia[i].m;
    EXPECT_GT(mass, moved);
    moved = mass;
    EXPECT_NEAR(m.actuator_gain[m.actuator_id(axis)], mass / (tau * tau), 1e-9) << axis;
    EXPECT_NEAR(m.damping[j], 2 * mass / tau, 1e-9) << axis;
  }
}

TEST(MjcfGeoms, CylinderContactsAreRefusedWithTheirLine) {
  // Our contact engine has no cylinder narrow phase: a pair that would need one is an error
  // naming its line, for an explicit <pair> and for a contype/conaffinity pair alike.
  const char* explicit_pair = R"(<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" contype="0" conaffinity="0"/>
    <body><joint type="slide" axis="0 0 1"/><geom name="drum" type="cylinder" size="0.04 0.05" contype="0" conaffinity="0"/></body>
  </worldbody>
  <contact><pair geom1="floor" geom2="drum"/></contact>
</mujoco>)";
  try {
    load_mjcf_string(explicit_pair, "pairs.xml");
    FAIL() << "expected an error";
  } catch (const MjcfError& e) {
    EXPECT_NE(std::string(e.what()).find("pairs.xml:6:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'drum' is a cylinder"), std::string::npos) << e.what();
  }
  const char* filtered = R"(<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body><joint type="slide" axis="0 0 1"/>
      <geom name="drum" type="cylinder" size="0.04 0.05"/>
    </body>
  </worldbody>
</mujoco>)";
  try {
    load_mjcf_string(filtered, "filtered.xml");
    FAIL() << "expected an error";
  } catch (const MjcfError& e) {
    EXPECT_NE(std::string(e.what()).find("filtered.xml:5:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("cylinder geom 'drum' would collide"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace qmp::sim::mjcf
