// `qmp model info` prints the model our loader builds; `qmp model check` without MuJoCo says it
// needs it (the comparisons themselves: tests/tools/model_check_cli_mujoco_test.cpp).
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "common/qmp_cli.hpp"

namespace qmp {
namespace {

using test::temp_file;

const std::string kArm6 = std::string(QMP_SOURCE_DIR) + "/sim/data/models/arm6.xml";

TEST(ModelInfo, PrintsTreeJointsMassesActuators) {
  const test::QmpOut o = test::run_qmp("model info " + kArm6);
  ASSERT_EQ(o.code, 0) << o.text;
  for (const char* want : {"6 links", "tree", "joints:", "sites:", "actuators", "mass", "gear", "timestep"})
    EXPECT_NE(o.text.find(want), std::string::npos) << "missing '" << want << "' in\n" << o.text;
  // One line per joint and per actuator in their tables.
  EXPECT_GE(test::count_lines(o.text), 6 + 6 + 6);
}

TEST(ModelInfo, UnsupportedAttributeIsNamedWithItsLine) {
  const std::string p = temp_file("model_info_bad.xml");
  test::spit(p, "<mujoco>\n  <worldbody>\n    <body>\n      <joint stiffness=\"3\"/>\n"
                "      <geom type=\"sphere\" size=\"0.1\"/>\n    </body>\n  </worldbody>\n</mujoco>\n");
  for (const char* sub : {"info", "check"}) {
    const test::QmpOut o = test::run_qmp(std::string("model ") + sub + " " + p);
    EXPECT_NE(o.code, 0) << o.text;
    EXPECT_NE(o.text.find("stiffness"), std::string::npos) << o.text;
    EXPECT_NE(o.text.find(":4:"), std::string::npos) << "the line is not named: " << o.text;
    EXPECT_EQ(test::count_lines(o.text), 1) << o.text;
  }
}

TEST(ModelInfo, MissingFileAndSubcommand) {
  EXPECT_NE(test::run_qmp("model info /no/such/model.xml").code, 0);
  const test::QmpOut o = test::run_qmp("model");
  EXPECT_NE(o.code, 0);
}

#if !QMP_CLI_WITH_MUJOCO
TEST(ModelCheck, SaysItNeedsMujoco) {
  const test::QmpOut o = test::run_qmp("model check " + kArm6);
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("needs MuJoCo"), std::string::npos) << o.text;
}
#endif

}  // namespace
}  // namespace qmp
