// Our articulated dynamics against MuJoCo 2.2 on the same MJCF: accelerations at random states
// and controls (limits off), site world positions, and 100-step trajectories.
//
// Tolerances (asserted below):
//   double reference:  qacc  |ours - mj| <= 1e-11 (1 + |mj|);  sites 1e-10 m;  100 steps qpos/qvel 1e-10 (1 + |mj|)
//                      except arm7: 1e-7, because MuJoCo diagonalises a fullinertia at compile time
//                      (mju_eig3) to about 1e-8 relative; with diaginertia arm7 agrees to 1e-13.
//   float SIMD engine: qacc  |ours - mj| <= 5e-5 (1 + |mj|);  sites 1e-6 m;   100 steps qpos 1e-4 rad|m, qvel 5e-4 (1 + |mj|)
// (the float bounds are about 20x the largest errors seen, which are printed: float32 rounding
// through 6-7 levels of recursion, grown over 100 steps).
#include <gtest/gtest.h>
#include <unistd.h>
#include <mujoco/mujoco.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>

#include "kernels/articulated/reference.hpp"
#include "sim/articulated/engine.hpp"
#include "sim/mjcf/mjcf.hpp"
#include "test_models.hpp"

namespace qmp {
namespace {

struct MjDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using MjModelPtr = std::unique_ptr<mjModel, MjDeleter>;
using MjDataPtr = std::unique_ptr<mjData, MjDeleter>;

MjModelPtr mj_load(const std::string& path) {
  char err[1000] = "";
  mjModel* m = mj_loadXML(path.c_str(), nullptr, err, sizeof(err));
  if (!m) ADD_FAILURE() << "MuJoCo failed to load " << path << ": " << err;
  return MjModelPtr(m);
}

struct Case {
  std::string name;
  std::string path;  // an MJCF file both engines load
  double tol;        // double-precision tolerance (see the header)
};

std::vector<Case> cases() {
  // One directory per process: ctest runs each test as its own process, in parallel.
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("qmp_articulated_mj_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::vector<Case> out{{"arm6", test::arm6_path(), 1e-11}};
  for (const test::NamedModel& nm : std::vector<test::NamedModel>{
           {"arm7", test::kArm7}, {"tree", test::kTree}, {"slides", test::kSlideChain}}) {
    const std::string p = (dir / (nm.name + ".xml")).string();
    std::ofstream(p) << nm.xml;
    out.push_back({nm.name, p, nm.name == "arm7" ? 1e-7 : 1e-11});
  }
  return out;
}

class VsMujoco : public ::testing::TestWithParam<int> {
 protected:
  void SetUp() override {
    c_ = cases()[GetParam()];
    model_ = sim::mjcf::load_mjcf_file(c_.path);
    m_ = mj_load(c_.path);
    ASSERT_TRUE(m_);
    // No contacts and no limits: both engines integrate the same smooth dynamics.
    m_->opt.disableflags |= mjDSBL_CONTACT | mjDSBL_LIMIT;
    d_ = MjDataPtr(mj_makeData(m_.get()));
    ASSERT_EQ(m_->nq, model_.nq());
    ASSERT_EQ(m_->nv, model_.nv());
    ASSERT_EQ(m_->nu, model_.nu);
    for (int i = 0; i < model_.nlink; ++i) ASSERT_NEAR(m_->qpos0[i], model_.qpos0[i], 1e-12);
    ASSERT_NEAR(m_->opt.timestep, model_.timestep, 1e-15);
  }

  void random_state(std::mt19937& gen, std::vector<double>& q, std::vector<double>& v, std::vector<double>& u) {
    std::uniform_real_distribution<double> uq(-3.0, 3.0), uv(-2.0, 2.0), uu(-1.0, 1.0);
    q.resize(model_.nq());
    v.resize(model_.nv());
    u.resize(model_.nu);
    for (auto& x : q) x = uq(gen);
    for (auto& x : v) x = uv(gen);
    for (auto& x : u) x = uu(gen);
  }

  void set_mj(const std::vector<double>& q, const std::vector<double>& v, const std::vector<double>& u) {
    mj_resetData(m_.get(), d_.get());
    std::copy(q.begin(), q.end(), d_->qpos);
    std::copy(v.begin(), v.end(), d_->qvel);
    std::copy(u.begin(), u.end(), d_->ctrl);
  }

  Case c_;
  kernels::ArticulatedModel model_;
  MjModelPtr m_;
  MjDataPtr d_;
};

TEST_P(VsMujoco, QaccAtRandomStatesDouble) {
  kernels::RefData data(model_);
  std::mt19937 gen(11);
  std::vector<double> q, v, u, tau(model_.nv()), qacc(model_.nv());
  double worst = 0.0;
  for (int trial = 0; trial < 50; ++trial) {
    random_state(gen, q, v, u);
    set_mj(q, v, u);
    mj_forward(m_.get(), d_.get());
    kernels::actuator_force(model_, u, tau);
    for (int i = 0; i < model_.nv(); ++i) tau[i] -= model_.damping[i] * v[i];
    kernels::aba(model_, data, q, v, tau, qacc);
    for (int i = 0; i < model_.nv(); ++i) {
      const double err = std::abs(qacc[i] - d_->qacc[i]) / (1.0 + std::abs(d_->qacc[i]));
      worst = std::max(worst, err);
      ASSERT_LE(err, c_.tol) << c_.name << " trial " << trial << " dof " << i << ": ours " << qacc[i] << " mujoco "
                           << d_->qacc[i];
    }
  }
  std::printf("[%s] qacc double: max rel err %.3g\n", c_.name.c_str(), worst);
}

TEST_P(VsMujoco, SitePositionsDouble) {
  kernels::RefData data(model_);
  std::mt19937 gen(12);
  std::vector<double> q, v, u;
  for (int trial = 0; trial < 20; ++trial) {
    random_state(gen, q, v, u);
    set_mj(q, v, u);
    mj_kinematics(m_.get(), d_.get());
    kernels::forward_kinematics(model_, data, q);
    for (int s = 0; s < model_.nsite; ++s) {
      const int id = mj_name2id(m_.get(), mjOBJ_SITE, model_.site_name[s].c_str());
      ASSERT_GE(id, 0) << model_.site_name[s];
      const kernels::spatial::Vec3 p = kernels::site_position(model_, data, s);
      for (int k = 0; k < 3; ++k) ASSERT_NEAR(p[k], d_->site_xpos[3 * id + k], 1e-10) << c_.name << " site " << s;
      const kernels::spatial::Mat3 R = kernels::site_rotation(model_, data, s);
      for (int r = 0; r < 3; ++r)
        for (int cc = 0; cc < 3; ++cc) ASSERT_NEAR(R(r, cc), d_->site_xmat[9 * id + 3 * r + cc], 1e-10);
    }
  }
}

TEST_P(VsMujoco, HundredStepTrajectoryDouble) {
  kernels::RefData data(model_);
  std::mt19937 gen(13);
  std::vector<double> q, v, u;
  random_state(gen, q, v, u);
  for (auto& x : q) x *= 0.3;
  set_mj(q, v, u);
  double worst = 0.0;
  for (int step = 0; step < 100; ++step) {
    std::uniform_real_distribution<double> uu(-1.0, 1.0);
    for (int k = 0; k < model_.nu; ++k) d_->ctrl[k] = u[k] = uu(gen);
    mj_step(m_.get(), d_.get());
    kernels::step_reference(model_, data, q, v, u, /*enforce_limits=*/false);
    for (int i = 0; i < model_.nv(); ++i) {
      const double eq = std::abs(q[i] - d_->qpos[i]) / (1.0 + std::abs(d_->qpos[i]));
      const double ev = std::abs(v[i] - d_->qvel[i]) / (1.0 + std::abs(d_->qvel[i]));
      worst = std::max({worst, eq, ev});
      ASSERT_LE(eq, c_.tol) << c_.name << " step " << step << " dof " << i;
      ASSERT_LE(ev, c_.tol) << c_.name << " step " << step << " dof " << i;
    }
  }
  std::printf("[%s] 100 steps double: max rel err %.3g\n", c_.name.c_str(), worst);
}

// The float SIMD engine on the same states: lanes are instances, each with its own state.
TEST_P(VsMujoco, FloatEngineQaccSitesAndTrajectory) {
  constexpr int kN = 37;  // not a multiple of the lane width: exercises the padded tail
  sim::articulated::Engine engine(model_);
  sim::articulated::BatchData bd(engine, kN);
  std::mt19937 gen(14);
  std::vector<std::vector<double>> Q(kN), V(kN), U(kN);
  for (int i = 0; i < kN; ++i) {
    random_state(gen, Q[i], V[i], U[i]);
    for (auto& x : Q[i]) x *= 0.5;
    bd.set_state(i, Q[i], V[i]);
    bd.set_ctrl(i, U[i]);
  }
  // Accelerations, explicit damping (as mj_forward reports them).
  engine.forward(bd, /*implicit_damping=*/false);
  double worst_acc = 0.0, worst_site = 0.0;
  for (int i = 0; i < kN; ++i) {
    set_mj(Q[i], V[i], U[i]);
    mj_forward(m_.get(), d_.get());
    for (int j = 0; j < model_.nv(); ++j) {
      const double err = std::abs(bd.qacc(j, i) - d_->qacc[j]) / (1.0 + std::abs(d_->qacc[j]));
      worst_acc = std::max(worst_acc, err);
      ASSERT_LE(err, 5e-5) << c_.name << " instance " << i << " dof " << j;
    }
    engine.site_positions(bd);
    for (int s = 0; s < model_.nsite; ++s) {
      const int id = mj_name2id(m_.get(), mjOBJ_SITE, model_.site_name[s].c_str());
      for (int k = 0; k < 3; ++k) {
        const double err = std::abs(bd.site_pos(s, k, i) - d_->site_xpos[3 * id + k]);
        worst_site = std::max(worst_site, err);
        ASSERT_LE(err, 1e-6) << c_.name << " site " << s;
      }
    }
  }
  // 100 steps, the same random controls per instance. One mjData steps every instance in turn
  // (Euler without constraints has no state beyond qpos and qvel).
  std::vector<std::vector<double>> mq = Q, mv = V;
  double worst_q = 0.0, worst_v = 0.0;
  std::uniform_real_distribution<double> uu(-1.0, 1.0);
  for (int step = 0; step < 100; ++step) {
    for (int i = 0; i < kN; ++i) {
      for (int k = 0; k < model_.nu; ++k) U[i][k] = uu(gen);
      bd.set_ctrl(i, U[i]);
      set_mj(mq[i], mv[i], U[i]);
      mj_step(m_.get(), d_.get());
      std::copy(d_->qpos, d_->qpos + model_.nq(), mq[i].begin());
      std::copy(d_->qvel, d_->qvel + model_.nv(), mv[i].begin());
    }
    engine.step(bd, /*enforce_limits=*/false);
    for (int i = 0; i < kN; ++i)
      for (int j = 0; j < model_.nv(); ++j) {
        const double eq = std::abs(bd.qpos(j, i) - mq[i][j]);
        const double ev = std::abs(bd.qvel(j, i) - mv[i][j]) / (1.0 + std::abs(mv[i][j]));
        worst_q = std::max(worst_q, eq);
        worst_v = std::max(worst_v, ev);
        ASSERT_LE(eq, 1e-4) << c_.name << " step " << step << " instance " << i << " dof " << j;
        ASSERT_LE(ev, 5e-4) << c_.name << " step " << step << " instance " << i << " dof " << j;
      }
  }
  std::printf("[%s] float engine: qacc rel %.3g, site %.3g m, 100-step qpos %.3g, qvel rel %.3g\n", c_.name.c_str(),
              worst_acc, worst_site, worst_q, worst_v);
}

std::string case_name(const ::testing::TestParamInfo<int>& info) { return cases()[info.param].name; }
INSTANTIATE_TEST_SUITE_P(Models, VsMujoco, ::testing::Range(0, 4), case_name);

}  // namespace
}  // namespace qmp
