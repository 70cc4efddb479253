// `qmp model check` (built with MuJoCo): passes on the repository's models, fails with a
// message and a non-zero exit where ours and MuJoCo's dynamics differ beyond the stated
// tolerances (MuJoCo's fullinertia rounding, held to the diaginertia bounds by --tol-double).
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "common/qmp_cli.hpp"
#include "sim/articulated/test_models.hpp"

namespace qmp {
namespace {

using test::temp_file;

namespace fs = std::filesystem;

TEST(ModelCheckCli, PassesOnTheRepositoryModels) {
  int n = 0;
  for (const fs::directory_entry& e : fs::directory_iterator(std::string(QMP_SOURCE_DIR) + "/sim/data/models")) {
    if (e.path().extension() != ".xml") continue;
    ++n;
    const test::QmpOut o = test::run_qmp("model check " + e.path().string());
    EXPECT_EQ(o.code, 0) << o.text;
    EXPECT_NE(o.text.find("ok: every measure within its tolerance"), std::string::npos) << o.text;
    EXPECT_NE(o.text.find("100-step trajectory"), std::string::npos) << o.text;
    EXPECT_NE(o.text.find("float engine"), std::string::npos) << o.text;
  }
  EXPECT_GE(n, 1);
}

TEST(ModelCheckCli, PassesOnTheTestModels) {
  for (const test::NamedModel& nm : {test::NamedModel{"tree", test::kTree}, test::NamedModel{"arm7", test::kArm7}}) {
    const std::string p = temp_file("model_check_" + nm.name + ".xml");
    test::spit(p, nm.xml);
    const test::QmpOut o = test::run_qmp("model check " + p);
    EXPECT_EQ(o.code, 0) << o.text;
  }
}

TEST(ModelCheckCli, FailsWhereTheEnginesDiffer) {
  // arm7's fullinertia is diagonalised by MuJoCo to ~1e-8: held to 1e-11 the double measures
  // fail, and the check says which and where.
  const std::string p = temp_file("model_check_arm7_strict.xml");
  test::spit(p, test::kArm7);
  const test::QmpOut o = test::run_qmp("model check " + p + " --tol-double 1e-11");
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("FAIL"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("ours and MuJoCo's dynamics differ"), std::string::npos) << o.text;
}

TEST(ModelCheckCli, RefusesAModelOurLoaderCannotRepresent) {
  // arm6 with a second joint in a body: MuJoCo takes it (a ball-like chain), our loader does
  // not (one joint per body) and says so with the line, before any comparison.
  std::string xml = test::slurp(std::string(QMP_SOURCE_DIR) + "/sim/data/models/arm6.xml");
  const size_t j = xml.find("<joint");
  ASSERT_NE(j, std::string::npos);
  xml.insert(j, "<joint name=\"extra\" axis=\"1 0 0\"/>");
  const std::string p = temp_file("model_check_two_joints.xml");
  test::spit(p, xml);
  const test::QmpOut o = test::run_qmp("model check " + p);
  EXPECT_NE(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("joint"), std::string::npos) << o.text;
}

}  // namespace
}  // namespace qmp
