// Our articulated dynamics against MuJoCo 2.2 on the same MJCF (sim/articulated/compare_mujoco,
// which `qmp model check` runs too): accelerations at random states and controls (limits off),
// site world positions, and 100-step trajectories, with the double reference and the float SIMD
// engine, each within the tolerances stated in compare_mujoco.hpp. arm7 has a fullinertia,
// which MuJoCo diagonalises to about 1e-8, so its double bounds are relaxed to 1e-7.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "sim/articulated/compare_mujoco.hpp"
#include "test_models.hpp"

namespace qmp {
namespace {

namespace art = sim::articulated;

struct Case {
  std::string name;
  std::string path;  // an MJCF file both engines load
};

std::vector<Case> cases() {
  // One directory per process: ctest runs each test as its own process, in parallel.
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("qmp_articulated_mj_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::vector<Case> out{{"arm6", test::arm6_path()}};
  for (const test::NamedModel& nm : std::vector<test::NamedModel>{
           {"arm7", test::kArm7}, {"tree", test::kTree}, {"slides", test::kSlideChain}}) {
    const std::string p = (dir / (nm.name + ".xml")).string();
    std::ofstream(p) << nm.xml;
    out.push_back({nm.name, p});
  }
  return out;
}

class VsMujoco : public ::testing::TestWithParam<int> {};

TEST_P(VsMujoco, EveryMeasureWithinTolerance) {
  const Case c = cases()[GetParam()];
  const bool full = art::mjcf_uses_fullinertia(c.path);
  EXPECT_EQ(full, c.name == "arm7");
  const art::MujocoTolerances tol = full ? art::MujocoTolerances{}.with_fullinertia() : art::MujocoTolerances{};
  const art::MujocoComparison res = art::compare_with_mujoco(c.path, tol);
  ASSERT_EQ(res.measures.size(), 8u);
  for (const art::MujocoMeasure& m : res.measures) {
    EXPECT_TRUE(m.ok()) << c.name << ": " << m.what << ": " << m.error << " > " << m.tolerance << " at " << m.where;
    std::printf("[%s] %-52s %.3g (tolerance %.3g)\n", c.name.c_str(), m.what.c_str(), m.error, m.tolerance);
  }
  EXPECT_TRUE(res.ok());
}

// The fullinertia really is the reason for arm7's relaxed bound: at the diaginertia defaults
// the double measures fail, the float ones (bounded by float rounding) still pass.
TEST(VsMujocoTolerances, FullinertiaNeedsTheRelaxedDoubleBound) {
  const Case c = cases()[1];
  ASSERT_EQ(c.name, "arm7");
  const art::MujocoComparison res = art::compare_with_mujoco(c.path, art::MujocoTolerances{});
  EXPECT_FALSE(res.ok());
  EXPECT_FALSE(res.measures[0].ok()) << res.measures[0].what;
}

std::string case_name(const ::testing::TestParamInfo<int>& info) { return cases()[info.param].name; }
INSTANTIATE_TEST_SUITE_P(Models, VsMujoco, ::testing::Range(0, 4), case_name);

}  // namespace
}  // namespace qmp
