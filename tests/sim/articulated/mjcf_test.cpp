// The MJCF loader: what it reads, and that everything it does not support is an error that
// names the element or attribute and its line.
#include <gtest/gtest.h>

#include <numbers>
#include <string>
#include <vector>

#include "sim/articulated/engine.hpp"
#include "sim/articulated/model_check.hpp"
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

// ---- hostile input (issue 15): every case is a named, one-line error, never a crash ----------

// A one-link model whose pieces a test replaces: BODY, JOINT, GEOM, SITE, INERTIAL, MOTOR and
// OPTION are attribute strings spliced into those elements.
struct Parts {
  std::string option, body, joint, geom, site, motor;
  std::string inertial;  // empty: no <inertial>
};
Parts on(std::string Parts::*field, const std::string& value) {
  Parts p;
  p.*field = value;
  return p;
}
std::string model_of(const Parts& p) {
  return "<mujoco>\n<option " + p.option + "/>\n<worldbody>\n<body " + p.body + ">\n<joint name='j' " + p.joint +
         "/>\n<geom size='0.1' " + p.geom + "/>\n<site " + p.site + "/>\n" +
         (p.inertial.empty() ? "" : "<inertial " + p.inertial + "/>\n") + "</body>\n</worldbody>\n<actuator>\n<motor joint='j' " +
         p.motor + "/>\n</actuator>\n</mujoco>\n";
}

// Expects a one-line MjcfError that names the file, a line and every word in `names`.
void expect_named_error(const std::string& xml, const std::vector<std::string>& names) {
  const std::string e = error_of(xml);
  ASSERT_FALSE(e.empty()) << "accepted:\n" << xml;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  EXPECT_EQ(e.rfind("inline.xml:", 0), 0u) << e;
  for (const std::string& n : names) EXPECT_NE(e.find(n), std::string::npos) << "'" << n << "' not in: " << e;
}

TEST(MjcfHostile, TheBaseModelLoads) {
  EXPECT_NO_THROW(load_mjcf_string(model_of({}), "inline.xml"));
  EXPECT_NO_THROW(load_mjcf_string(model_of(on(&Parts::inertial, "mass='1' diaginertia='0.1 0.1 0.1'")), "inline.xml"));
}

// The 15 SIGSEGVs of the probe were empty orientations and fromto; short and overlong lists
// of every fixed-length attribute go the same way.
TEST(MjcfHostile, EmptyShortAndOverlongListsAreErrors) {
  const std::vector<std::string> bad_lists = {"''", "' '", "'1'", "'1 2 3 4 5 6 7'"};
  for (const std::string& v : bad_lists) {
    for (const char* attr : {"quat", "euler", "axisangle", "pos"}) {
      const std::string a = std::string(attr) + "=" + v;
      expect_named_error(model_of(on(&Parts::body, a)), {attr, "<body>"});
      expect_named_error(model_of(on(&Parts::geom, a)), {attr, "<geom>"});
      expect_named_error(model_of(on(&Parts::site, a)), {attr, "<site>"});
      expect_named_error(model_of(on(&Parts::inertial, "mass='1' diaginertia='1 1 1' " + a)), {attr, "<inertial>"});
    }
    expect_named_error(model_of(on(&Parts::geom, "type='capsule' fromto=" + v)), {"fromto", "<geom>"});
    expect_named_error(model_of(on(&Parts::joint, "axis=" + v)), {"axis", "<joint>"});
    expect_named_error(model_of(on(&Parts::joint, "pos=" + v)), {"pos", "<joint>"});
    expect_named_error(model_of(on(&Parts::joint, "range=" + v)), {"range", "<joint>"});
    expect_named_error(model_of(on(&Parts::motor, "ctrlrange=" + v)), {"ctrlrange", "<motor>"});
    expect_named_error(model_of(on(&Parts::option, "gravity=" + v)), {"gravity", "<option>"});
    expect_named_error(model_of(on(&Parts::inertial, "mass='1' diaginertia=" + v)), {"diaginertia"});
    expect_named_error(model_of(on(&Parts::inertial, "mass='1' fullinertia=" + v)), {"fullinertia"});
  }
  for (const std::string v : {"''", "' '", "'1 2'"}) {
    expect_named_error(model_of(on(&Parts::option, "timestep=" + v)), {"timestep", "<option>"});
    expect_named_error(model_of(on(&Parts::joint, "damping=" + v)), {"damping", "<joint>"});
    expect_named_error(model_of(on(&Parts::joint, "armature=" + v)), {"armature", "<joint>"});
    expect_named_error(model_of(on(&Parts::joint, "ref=" + v)), {"ref", "<joint>"});
    expect_named_error(model_of(on(&Parts::inertial, "diaginertia='1 1 1' mass=" + v)), {"mass", "<inertial>"});
  }
  expect_named_error("<mujoco><worldbody><body><joint/><geom size='0.1 0.1 0.1 0.1'/></body></worldbody></mujoco>",
                     {"size", "at most 3"});
  expect_named_error("<mujoco><worldbody><body><joint/><geom size=''/></body></worldbody></mujoco>", {"size"});
  expect_named_error(model_of(on(&Parts::motor, "gear='1 0 0 0 0 0 0'")), {"gear", "at most 6"});
  expect_named_error(model_of(on(&Parts::geom, "type='box' size='0.1 0.1'")), {"size"});
}

TEST(MjcfHostile, DeepNestingIsAnErrorNotAStackOverflow) {
  const int depth = 5000;  // the probe's SIGSEGV
  std::string xml = "<mujoco><worldbody>";
  for (int i = 0; i < depth; ++i) xml += "<body><geom size='0.1'/>";
  for (int i = 0; i < depth; ++i) xml += "</body>";
  expect_named_error(xml + "</worldbody></mujoco>", {"<body>", "nested deeper than"});
  std::string defaults = "<mujoco>";
  for (int i = 0; i < depth; ++i) defaults += "<default class='c" + std::to_string(i) + "'>";
  for (int i = 0; i < depth; ++i) defaults += "</default>";
  expect_named_error(defaults + "</mujoco>", {"<default>", "nested deeper than"});
}

TEST(MjcfHostile, CountsAreBounded) {
  // A chain one joint longer than the engine holds: an error at load time, naming the joint.
  std::string xml = "<mujoco><worldbody>";
  for (int i = 0; i <= articulated::kMaxLinks; ++i) xml += "<body><joint/><geom size='0.1'/>";
  for (int i = 0; i <= articulated::kMaxLinks; ++i) xml += "</body>";
  expect_named_error(xml + "</worldbody></mujoco>", {"<joint>", "the engine's limit"});
  std::string sites = "<mujoco><worldbody>";
  for (int i = 0; i <= articulated::kMaxSites; ++i) sites += "<site/>";
  expect_named_error(sites + "</worldbody></mujoco>", {"<site>", "sites"});
  std::string bodies = "<mujoco><worldbody>";
  for (int i = 0; i <= articulated::kMaxBodies; ++i) bodies += "<body/>";
  expect_named_error(bodies + "</worldbody></mujoco>", {"<body>", "bodies"});
  std::string geoms = "<mujoco><worldbody>";
  for (int i = 0; i <= articulated::kMaxGeoms; ++i) geoms += "<geom size='1'/>";
  expect_named_error(geoms + "</worldbody></mujoco>", {"<geom>", "geoms"});
}

TEST(MjcfHostile, NonFiniteNumbersAreErrors) {
  // 1e39 is finite as a double and infinite as a float; 1e400 is not a double.
  for (const char* v : {"nan", "NaN", "inf", "-inf", "infinity", "1e39", "-3.5e38", "1e308", "1e400"}) {
    const std::string x = v;
    expect_named_error(model_of(on(&Parts::joint, "armature='" + x + "'")), {"armature"});
    expect_named_error(model_of(on(&Parts::joint, "damping='" + x + "'")), {"damping"});
    expect_named_error(model_of(on(&Parts::joint, "ref='" + x + "'")), {"ref"});
    expect_named_error(model_of(on(&Parts::joint, "range='-1 " + x + "'")), {"range"});
    expect_named_error(model_of(on(&Parts::joint, "axis='0 " + x + " 1'")), {"axis"});
    expect_named_error(model_of(on(&Parts::motor, "gear='" + x + "'")), {"gear"});
    expect_named_error(model_of(on(&Parts::motor, "ctrlrange='-1 " + x + "'")), {"ctrlrange"});
    expect_named_error(model_of(on(&Parts::option, "timestep='" + x + "'")), {"timestep"});
    expect_named_error(model_of(on(&Parts::option, "gravity='0 0 " + x + "'")), {"gravity"});
    expect_named_error(model_of(on(&Parts::geom, "mass='" + x + "'")), {"mass"});
    expect_named_error(model_of(on(&Parts::geom, "density='" + x + "'")), {"density"});
    expect_named_error(model_of(on(&Parts::geom, "size='" + x + "'")), {"size"});
    expect_named_error(model_of(on(&Parts::body, "pos='0 0 " + x + "'")), {"pos"});
    expect_named_error(model_of(on(&Parts::body, "quat='1 0 0 " + x + "'")), {"quat"});
    expect_named_error(model_of(on(&Parts::body, "euler='0 0 " + x + "'")), {"euler"});
    expect_named_error(model_of(on(&Parts::site, "size='" + x + "'")), {"size"});
    expect_named_error(model_of(on(&Parts::inertial, "mass='" + x + "' diaginertia='1 1 1'")), {"mass"});
    expect_named_error(model_of(on(&Parts::inertial, "mass='1' diaginertia='1 1 " + x + "'")), {"diaginertia"});
  }
}

// The probe's silent acceptances: armature inf froze the arm, gear 1e12; and their kin.
TEST(MjcfHostile, AbsurdPhysicalValuesAreErrors) {
  const std::vector<std::pair<Parts, std::string>> cases = {
      {on(&Parts::joint, "armature='1e12'"), "armature"},
      {on(&Parts::joint, "armature='-0.1'"), "armature"},
      {on(&Parts::joint, "damping='-1'"), "damping"},
      {on(&Parts::joint, "damping='1e9'"), "damping"},
      {on(&Parts::motor, "gear='1e12'"), "gear"},
      {on(&Parts::motor, "gear='-1e12'"), "gear"},
      {on(&Parts::motor, "ctrlrange='-1e12 1e12'"), "ctrlrange"},
      {on(&Parts::motor, "ctrlrange='1 -1'"), "ctrlrange"},
      {on(&Parts::joint, "range='10 -10'"), "range"},
      {on(&Parts::joint, "range='-1e9 1e9'"), "range"},
      {on(&Parts::joint, "ref='1e9'"), "ref"},
      {on(&Parts::option, "timestep='0'"), "timestep"},
      {on(&Parts::option, "timestep='-0.01'"), "timestep"},
      {on(&Parts::option, "timestep='1e-46'"), "timestep"},  // positive as a double, 0 as a float
      {on(&Parts::option, "timestep='10'"), "timestep"},
      {on(&Parts::geom, "mass='-1'"), "mass"},
      {on(&Parts::geom, "mass='1e12'"), "mass"},
      {on(&Parts::geom, "density='-1'"), "density"},
      {on(&Parts::geom, "density='1e9'"), "density"},
      {on(&Parts::geom, "size='1e-46'"), "size"},
      {on(&Parts::geom, "size='-0'"), "size"},
      {on(&Parts::geom, "size='1e5'"), "size"},
      {on(&Parts::geom, "mass='1e-46'"), "no mass"},  // the only mass of a moving body, 0 in float
      {on(&Parts::geom, "mass='0'"), "no mass"},
      {on(&Parts::body, "pos='1e9 0 0'"), "pos"},
      {on(&Parts::body, "quat='0 0 0 0'"), "quat"},
      {on(&Parts::body, "quat='1e-300 0 0 0'"), "quat"},
      {on(&Parts::joint, "axis='0 0 0'"), "axis"},
      {on(&Parts::joint, "axis='1e-300 0 0'"), "axis"},
      {on(&Parts::geom, "type='capsule' fromto='0 0 0 0 0 0'"), "fromto"},
      {on(&Parts::geom, "type='capsule' fromto='0 0 0 0 0 1e9'"), "fromto"},
      {on(&Parts::inertial, "mass='-1' diaginertia='1 1 1'"), "mass"},
      {on(&Parts::inertial, "mass='1' diaginertia='-1 1 1'"), "diaginertia"},
      {on(&Parts::inertial, "mass='1' diaginertia='1 1 3'"), "A + B >= C"},
      {on(&Parts::inertial, "mass='1' fullinertia='1 1 1 5 0 0'"), "fullinertia"},  // not positive semi-definite
  };
  for (const auto& [parts, word] : cases) expect_named_error(model_of(parts), {word});
}

TEST(MjcfHostile, RepeatedNamesAndAttributesAreErrors) {
  expect_named_error("<mujoco><worldbody><body><joint name='a'/><geom size='1'/><body><joint name='a'/><geom size='1'/>"
                     "</body></body></worldbody></mujoco>",
                     {"repeated joint name 'a'"});
  expect_named_error("<mujoco><worldbody><site name='s'/><site name='s'/></worldbody></mujoco>", {"repeated site name"});
  expect_named_error("<mujoco><worldbody><body name='b'/><body name='b'/></worldbody></mujoco>", {"repeated body name"});
  EXPECT_EQ(error_of(model_of(on(&Parts::motor, "name='m'"))), "");
}

TEST(MjcfHostile, ErrorsStayOnOneLineAndShort) {
  // An attribute value holding newlines (&#10;), control characters and 10k characters.
  expect_named_error(model_of(on(&Parts::joint, "type='hinge&#10;second line'")), {"hinge\\nsecond line"});
  expect_named_error(model_of(on(&Parts::geom, "size='1&#10;x'")), {"size"});
  expect_named_error(model_of(on(&Parts::joint, "type='a&#13;&#9;&#1;b'")), {"a\\r\\t\\x01b"});
  const std::string e = error_of(model_of(on(&Parts::joint, "type='" + std::string(10000, 'x') + "'")));
  EXPECT_LT(e.size(), 400u) << e;
  EXPECT_NE(e.find("...'"), std::string::npos) << e;
  // A source name with a newline (a file name may hold one).
  try {
    load_mjcf_string("<robot/>", "a\nb.xml");
    FAIL();
  } catch (const MjcfError& err) {
    EXPECT_EQ(std::string(err.what()).find('\n'), std::string::npos) << err.what();
  }
  try {
    load_mjcf_file("/nonexistent/a\nb.xml");
    FAIL();
  } catch (const MjcfError& err) {
    EXPECT_EQ(std::string(err.what()).find('\n'), std::string::npos) << err.what();
  }
}

TEST(MjcfHostile, TheEngineChecksModelsBuiltByHand) {
  kernels::ArticulatedModel m = load_mjcf_file(test::arm6_path());
  EXPECT_NO_THROW(articulated::check_model(m));
  kernels::ArticulatedModel bad = m;
  bad.armature[2] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(articulated::Engine{bad}, articulated::ModelError);
  bad = m;
  bad.damping[0] = std::nan("");
  EXPECT_THROW(articulated::Engine{bad}, articulated::ModelError);
  bad = m;
  bad.parent[1] = 4;  // a child before its parent
  EXPECT_THROW(articulated::Engine{bad}, articulated::ModelError);
  bad = m;
  bad.gear.pop_back();
  EXPECT_THROW(articulated::Engine{bad}, articulated::ModelError);
  bad = m;
  bad.timestep = 1e-46;
  EXPECT_THROW(articulated::Engine{bad}, articulated::ModelError);
}

}  // namespace
}  // namespace qmp::sim::mjcf
