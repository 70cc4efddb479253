// The MJCF loader: what it reads, and that everything it does not support is an error that
// names the element or attribute and its line.
#include <gtest/gtest.h>

#include <numbers>

#include "sim/mjcf/mjcf.hpp"
#include "test_models.hpp"

namespace qmp::sim::mjcf {
namespace {

std::string error_of(const std::string& xml) {
  try {
    load_mjcf_string(xml, "inline.xml");
  } catch (const MjcfError& e) {
    return e.what();
  }
  return "";
}

TEST(Mjcf, LoadsTheArm) {
  const kernels::ArticulatedModel m = load_mjcf_file(test::arm6_path());
  EXPECT_EQ(m.nlink, 6);
  EXPECT_EQ(m.nu, 6);
  EXPECT_DOUBLE_EQ(m.timestep, 0.01);
  EXPECT_DOUBLE_EQ(m.gear[0], 5.0);
  for (int k = 1; k < 6; ++k) EXPECT_DOUBLE_EQ(m.gear[k], 10.0);
  for (int i = 0; i < 6; ++i) {
    EXPECT_DOUBLE_EQ(m.damping[i], 0.5);
    EXPECT_DOUBLE_EQ(m.armature[i], 0.01);
    EXPECT_TRUE(m.limited[i]);
    EXPECT_GT(m.inertia[i].m, 0.0);
  }
  EXPECT_NEAR(m.range_hi[1], 150.0 * std::numbers::pi / 180.0, 1e-12);  // degrees by default
  EXPECT_NO_THROW(m.site_id("hand"));
}

TEST(Mjcf, DefaultsClassesAndWeldedBodies) {
  const kernels::ArticulatedModel m = load_mjcf_string(test::kTree);
  EXPECT_EQ(m.nlink, 5);  // the head has no joint: welded into the torso
  EXPECT_DOUBLE_EQ(m.damping[m.link_id("la1")], 0.3);  // childclass "heavy"
  EXPECT_DOUBLE_EQ(m.damping[m.link_id("ra1")], 0.1);
  // Torso mass includes the head sphere (density 1000, r = 0.1).
  const double torso_capsule = 1000 * (std::numbers::pi * 0.08 * 0.08 * 0.4 + 4.0 / 3.0 * std::numbers::pi * std::pow(0.08, 3));
  const double head = 1000 * 4.0 / 3.0 * std::numbers::pi * 1e-3;
  EXPECT_NEAR(m.inertia[m.link_id("torso")].m, torso_capsule + head, 1e-9);
  EXPECT_EQ(m.site_link[m.site_id("eye")], m.link_id("torso"));
  EXPECT_EQ(m.site_link[m.site_id("origin")], -1);
}

TEST(Mjcf, UnsupportedElementNamesItAndItsLine) {
  const std::string e = error_of("<mujoco>\n  <worldbody>\n    <body>\n      <freejoint/>\n    </body>\n  </worldbody>\n</mujoco>");
  EXPECT_NE(e.find("inline.xml:4"), std::string::npos) << e;
  EXPECT_NE(e.find("freejoint"), std::string::npos) << e;
}

TEST(Mjcf, UnsupportedAttributeNamesItAndItsLine) {
  const std::string e = error_of("<mujoco>\n<worldbody>\n<body>\n<joint axis='0 0 1'\n stiffness='3'/>\n<geom size='0.1'/>\n</body>\n</worldbody>\n</mujoco>");
  EXPECT_NE(e.find("inline.xml:4"), std::string::npos) << e;
  EXPECT_NE(e.find("stiffness"), std::string::npos) << e;
}

TEST(Mjcf, OtherErrors) {
  EXPECT_NE(error_of("<mujoco><option integrator='RK4'/></mujoco>").find("integrator"), std::string::npos);
  EXPECT_NE(error_of("<mujoco><worldbody><body><joint type='ball'/></body></worldbody></mujoco>").find("ball"), std::string::npos);
  EXPECT_NE(error_of("<mujoco><worldbody><body><joint/><joint/></body></worldbody></mujoco>").find("more than one joint"),
            std::string::npos);
  EXPECT_NE(error_of("<mujoco><worldbody><body><geom type='mesh'/></body></worldbody></mujoco>").find("mesh"), std::string::npos);
  EXPECT_NE(error_of("<mujoco><worldbody><body><geom size='a b'/></body></worldbody></mujoco>").find("not a list of numbers"),
            std::string::npos);
  EXPECT_NE(error_of("<mujoco><actuator><motor joint='nope'/></actuator></mujoco>").find("nope"), std::string::npos);
  EXPECT_NE(error_of("<mujoco><worldbody><body class='x'/></worldbody></mujoco>").find("class"), std::string::npos);
  EXPECT_NE(error_of("<mujoco><worldbody>\n<body>").find("inline.xml:2"), std::string::npos) << error_of("<mujoco><worldbody>\n<body>");
  EXPECT_NE(error_of("<robot/>").find("<mujoco>"), std::string::npos);
  EXPECT_THROW(load_mjcf_file("/nonexistent/model.xml"), MjcfError);
}

TEST(Mjcf, AngleUnitsAndEuler) {
  const char* deg = "<mujoco><worldbody><body euler='0 0 90'><joint range='-90 90' limited='true'/><geom size='0.1'/>"
                    "<site name='s' pos='1 0 0'/></body></worldbody></mujoco>";
  const kernels::ArticulatedModel m = load_mjcf_string(deg);
  EXPECT_NEAR(m.range_lo[0], -std::numbers::pi / 2, 1e-12);
  const char* rad = "<mujoco><compiler angle='radian'/><worldbody><body euler='0 0 1.5707963267948966'><joint range='-1 1' limited='true'/>"
                    "<geom size='0.1'/><site name='s' pos='1 0 0'/></body></worldbody></mujoco>";
  const kernels::ArticulatedModel r = load_mjcf_string(rad);
  EXPECT_NEAR(r.range_lo[0], -1.0, 1e-12);
}

}  // namespace
}  // namespace qmp::sim::mjcf
