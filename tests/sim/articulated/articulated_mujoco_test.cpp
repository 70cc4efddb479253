// Our articulated dynamics against MuJoCo 2.2 on the same MJCF (sim/articulated/compare_mujoco,
// which `qmp model check` runs too): accelerations at random states and controls (limits off),
// site world positions, and 100-step trajectories, with the double reference and the float SIMD
// engine, each within the tolerances stated in compare_mujoco.hpp. arm7 has a fullinertia,
// which MuJoCo diagonalises to about 1e-8, so its double bounds are relaxed to 1e-7.
// door_drawer (the Manipulation scene, position servos) is compared too, contact-free; MuJoCo
// compiles it with the spec's masses; and our contact pair list equals the geom pairs MuJoCo
// generates contacts for on a model where every candidate pair overlaps.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <mujoco/mujoco.h>

#include <algorithm>
#include <map>
#include <memory>
#include <set>

#include "common/scratch_dir.hpp"
#include "kernels/articulated/reference.hpp"
#include "sim/articulated/compare_mujoco.hpp"
#include "sim/articulated/engine.hpp"
#include "sim/mjcf/mjcf.hpp"
#include "test_models.hpp"

namespace qmp {
namespace {

namespace art = sim::articulated;

std::string door_drawer_path() { return std::string(QMP_SOURCE_DIR) + "/sim/data/models/door_drawer.xml"; }

struct Case {
  std::string name;
  std::string path;  // an MJCF file both engines load
};

std::vector<Case> cases() {
  // One directory per process: ctest runs each test as its own process, in parallel.
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("qmp_articulated_mj_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::vector<Case> out{{"arm6", test::arm6_path()}, {"arm6_compact", test::arm6_compact_path()}};
  out.push_back({"door_drawer", door_drawer_path()});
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
  const std::vector<Case> all = cases();
  const auto it = std::find_if(all.begin(), all.end(), [](const Case& k) { return k.name == "arm7"; });
  ASSERT_NE(it, all.end());
  const Case c = *it;
  const art::MujocoComparison res = art::compare_with_mujoco(c.path, art::MujocoTolerances{});
  EXPECT_FALSE(res.ok());
  EXPECT_FALSE(res.measures[0].ok()) << res.measures[0].what;
}

struct MjModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
using MjModelPtr = std::unique_ptr<mjModel, MjModelDeleter>;

MjModelPtr mj_load(const std::string& path) {
  char err[1000] = "";
  MjModelPtr m(mj_loadXML(path.c_str(), nullptr, err, sizeof(err)));
  EXPECT_TRUE(m) << path << ": " << err;
  return m;
}

// Tests that give both engines a model written to a file of their own scratch directory.
class MjcfFileTest : public test::ScratchDirTest {
 protected:
  std::string write(const std::string& name, const std::string& xml) const {
    const std::string p = path(name);
    std::ofstream(p) << xml;
    return p;
  }
};
class ContactPairsVsMujoco : public MjcfFileTest {};
class SoftLimitsVsMujoco : public MjcfFileTest {};

// The scene as MuJoCo compiles it: the masses the spec derives (door 2.23 kg, 0.150 kg m^2
// about the hinge, as the joint-space inertia at q = 0 shows it), the servo gains, the 50
// explicit pairs; and our loader's numbers equal MuJoCo's.
TEST(DoorDrawerInMujoco, CompilesWithTheSpecsNumbers) {
  const MjModelPtr m = mj_load(door_drawer_path());
  ASSERT_TRUE(m);
  const kernels::ArticulatedModel ours = sim::mjcf::load_mjcf_file(door_drawer_path());
  EXPECT_EQ(m->nq, 7);
  EXPECT_EQ(m->npair, 50);
  EXPECT_EQ(m->npair, ours.npair);
  EXPECT_NEAR(m->opt.timestep, 0.0025, 1e-15);
  EXPECT_EQ(m->opt.cone, mjCONE_ELLIPTIC);
  EXPECT_EQ(m->opt.solver, mjSOL_NEWTON);
  EXPECT_EQ(m->opt.iterations, 50);
  const int door = mj_name2id(m.get(), mjOBJ_BODY, "door_link");
  const int drawer = mj_name2id(m.get(), mjOBJ_BODY, "drawer_link");
  ASSERT_GE(door, 0);
  ASSERT_GE(drawer, 0);
  std::printf("MuJoCo: door_link %.4f kg, drawer_link %.4f kg\n", m->body_mass[door], m->body_mass[drawer]);
  EXPECT_NEAR(m->body_mass[door], 2.23, 0.005);
  EXPECT_NEAR(m->body_mass[drawer], 0.38, 1e-12);
  mjData* d = mj_makeData(m.get());
  mj_forward(m.get(), d);
  std::vector<mjtNum> M(size_t(m->nv) * m->nv);
  mj_fullM(m.get(), M.data(), d->qM);
  const int hinge = m->jnt_dofadr[mj_name2id(m.get(), mjOBJ_JOINT, "door_hinge")];
  const double I_hinge = M[size_t(hinge) * m->nv + hinge] - m->dof_armature[hinge];
  std::printf("MuJoCo: door inertia about the hinge %.5f kg m^2\n", I_hinge);
  EXPECT_NEAR(I_hinge, 0.150, 0.002);
  // Our mass matrix agrees.
  kernels::RefData rd(ours);
  Eigen::MatrixXd Mo;
  kernels::crba(ours, rd, std::vector<double>(ours.nq(), 0.0), Mo);
  for (int i = 0; i < m->nv; ++i)
    for (int j = 0; j < m->nv; ++j) EXPECT_NEAR(Mo(i, j), M[size_t(i) * m->nv + j], 1e-12) << i << " " << j;
  // Geom, site and actuator ids are MuJoCo's too (each body lists its geoms before its children).
  ASSERT_EQ(m->ngeom, ours.ngeom);
  for (int g = 0; g < m->ngeom; ++g) EXPECT_EQ(mj_id2name(m.get(), mjOBJ_GEOM, g), ours.geom_name[g]) << g;
  ASSERT_EQ(m->nsite, ours.nsite);
  for (int s = 0; s < m->nsite; ++s) EXPECT_EQ(mj_id2name(m.get(), mjOBJ_SITE, s), ours.site_name[s]) << s;
  // The same pairs with the same friction and margin (MuJoCo sorts them by body pair; ours keep
  // the file's order).
  std::map<std::pair<int, int>, std::pair<double, double>> mj_pairs, our_pairs;
  for (int p = 0; p < m->npair; ++p)
    mj_pairs[{std::min(m->pair_geom1[p], m->pair_geom2[p]), std::max(m->pair_geom1[p], m->pair_geom2[p])}] = {
        m->pair_friction[5 * p], m->pair_margin[p]};
  for (int p = 0; p < ours.npair; ++p)
    our_pairs[{std::min(ours.pair_geom1[p], ours.pair_geom2[p]), std::max(ours.pair_geom1[p], ours.pair_geom2[p])}] = {
        ours.pair_friction[p], ours.pair_margin[p]};
  EXPECT_EQ(mj_pairs, our_pairs);
  for (int k = 0; k < m->nu; ++k) {
    EXPECT_EQ(mj_id2name(m.get(), mjOBJ_ACTUATOR, k), ours.actuator_name[k]) << k;
    EXPECT_EQ(m->actuator_biastype[k], mjBIAS_AFFINE) << k;
    EXPECT_DOUBLE_EQ(m->actuator_gainprm[k * mjNGAIN], ours.actuator_gain[k]) << k;
    EXPECT_DOUBLE_EQ(m->actuator_biasprm[k * mjNBIAS + 1], ours.actuator_bias_q[k]) << k;
  }
  mj_deleteData(d);
}

// Our pair list is the set of geom pairs MuJoCo 2.2 generates contacts for, on a model where
// every candidate pair overlaps: contype/conaffinity, welded bodies, parent-child, the world,
// <exclude> and explicit pairs.
TEST_F(ContactPairsVsMujoco, SameGeomPairsAsMujocoCollides) {
  const std::string path = write("filter.xml", test::kContactFilter);
  const MjModelPtr m = mj_load(path);
  ASSERT_TRUE(m);
  mjData* d = mj_makeData(m.get());
  mj_forward(m.get(), d);
  std::set<std::pair<std::string, std::string>> mj_pairs, our_pairs;
  for (int c = 0; c < d->ncon; ++c) {
    std::string a = mj_id2name(m.get(), mjOBJ_GEOM, d->contact[c].geom1), b = mj_id2name(m.get(), mjOBJ_GEOM, d->contact[c].geom2);
    if (b < a) std::swap(a, b);
    mj_pairs.insert({a, b});
  }
  mj_deleteData(d);
  const kernels::ArticulatedModel ours = sim::mjcf::load_mjcf_file(path);
  for (int p = 0; p < ours.npair; ++p) {
    std::string a = ours.geom_name[ours.pair_geom1[p]], b = ours.geom_name[ours.pair_geom2[p]];
    if (b < a) std::swap(a, b);
    our_pairs.insert({a, b});
  }
  std::printf("MuJoCo collides %zu geom pairs; our list has %d\n", mj_pairs.size(), ours.npair);
  EXPECT_EQ(our_pairs, mj_pairs);
}

// An explicit pair's friction, margin and condim: its own, or MuJoCo 2.2's pair defaults, never
// the geoms' values (which the filtered pairs take).
TEST_F(ContactPairsVsMujoco, ExplicitPairParametersAsMujoco) {
  const char* xml = R"(
<mujoco><worldbody>
  <geom name="a" size="0.1" friction="0.5" margin="0.001" condim="1" contype="0" conaffinity="0"/>
  <body><joint/><geom name="b" size="0.1" friction="1.5 0.1" margin="0.003" condim="4" contype="0" conaffinity="0"/></body>
  <body><joint/><geom name="c" size="0.1" friction="0.2" condim="6" contype="0" conaffinity="0"/></body>
</worldbody><contact>
  <pair geom1="a" geom2="b"/>
  <pair geom1="a" geom2="c" friction="0.9 0.9 0.01 0.001 0.001" margin="0.02" condim="1"/>
</contact></mujoco>)";
  const std::string path = write("pairs.xml", xml);
  const MjModelPtr m = mj_load(path);
  ASSERT_TRUE(m);
  const kernels::ArticulatedModel ours = sim::mjcf::load_mjcf_file(path);
  ASSERT_EQ(m->npair, 2);
  ASSERT_EQ(ours.npair, 2);
  for (int p = 0; p < 2; ++p) {
    // MuJoCo may reorder pairs; match by geom2 (b, c are distinct).
    const std::string g2 = mj_id2name(m.get(), mjOBJ_GEOM, m->pair_geom2[p]);
    const int q = ours.geom_name[ours.pair_geom2[0]] == g2 ? 0 : 1;
    EXPECT_DOUBLE_EQ(ours.pair_friction[q], m->pair_friction[5 * p]) << g2;
    EXPECT_DOUBLE_EQ(ours.pair_margin[q], m->pair_margin[p]) << g2;
    EXPECT_EQ(ours.pair_condim[q], m->pair_dim[p]) << g2;
  }
}

// Unactuated limits are MuJoCo's soft limit in our contact engine (contact.hpp, LimitLaw): on
// the same MJCF, a drawer-like slide pulled onto its stop by a steady force and a flap falling
// onto its hinge's stop go as far past their stops as in MuJoCo 2.2, and settle where MuJoCo
// does (test::kSoftLimits).
TEST_F(SoftLimitsVsMujoco, PastTheStopAsFarAsMujoco) {
  const std::string path = write("soft_limits.xml", test::kSoftLimits);
  const MjModelPtr m = mj_load(path);
  ASSERT_TRUE(m);
  const art::Engine engine(sim::mjcf::load_mjcf_file(path));
  ASSERT_EQ(engine.contact_model().nlimit(), 4);
  mjData* d = mj_makeData(m.get());
  art::BatchData ours(engine, 1);
  // 2 mm above the slide's lower stop, 0.05 rad short of the hinge's upper one, at rest.
  const double q0[2] = {-0.098, 0.45};
  for (int j = 0; j < 2; ++j) d->qpos[j] = q0[j], ours.qpos(j, 0) = static_cast<float>(q0[j]);
  const double stop[2] = {-0.1, 0.5}, side[2] = {-1, 1};  // past the stop: side * (q - stop) > 0
  double deepest_mj[2] = {0, 0}, deepest_ours[2] = {0, 0}, worst_gap[2] = {0, 0};
  constexpr int kSubsteps = 5;
  for (int step = 0; step < 80; ++step) {  // 1 s of control steps
    for (int k = 0; k < kSubsteps; ++k) mj_step(m.get(), d);
    engine.step(ours, true, 1, kSubsteps);
    for (int j = 0; j < 2; ++j) {
      const double past_mj = side[j] * (d->qpos[j] - stop[j]), past_ours = side[j] * (ours.qpos(j, 0) - stop[j]);
      deepest_mj[j] = std::max(deepest_mj[j], past_mj);
      deepest_ours[j] = std::max(deepest_ours[j], past_ours);
      worst_gap[j] = std::max(worst_gap[j], std::abs(past_ours - past_mj));
    }
  }
  const char* name[2] = {"slide (m)", "hinge (rad)"};
  for (int j = 0; j < 2; ++j) {
    const double final_mj = side[j] * (d->qpos[j] - stop[j]), final_ours = side[j] * (ours.qpos(j, 0) - stop[j]);
    std::printf("%s past the stop: at rest MuJoCo %.5g, ours %.5g; deepest MuJoCo %.5g, ours %.5g; worst gap %.3g\n",
                name[j], final_mj, final_ours, deepest_mj[j], deepest_ours[j], worst_gap[j]);
    EXPECT_GT(final_mj, 0.0) << name[j] << ": MuJoCo's limit is soft";
    EXPECT_NEAR(final_ours, final_mj, 0.01 * final_mj) << name[j];
    EXPECT_NEAR(deepest_ours[j], deepest_mj[j], 0.1 * deepest_mj[j]) << name[j];
  }
  mj_deleteData(d);
}

std::string case_name(const ::testing::TestParamInfo<int>& info) { return cases()[info.param].name; }
INSTANTIATE_TEST_SUITE_P(Models, VsMujoco, ::testing::Range(0, 6), case_name);

}  // namespace
}  // namespace qmp
