#include "sim/articulated/compare_mujoco.hpp"

#include <mujoco/mujoco.h>
#include <pugixml.hpp>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>

#include "kernels/articulated/reference.hpp"
#include "sim/articulated/engine.hpp"
#include "sim/mjcf/mjcf.hpp"

namespace qmp::sim::articulated {

MujocoTolerances MujocoTolerances::with_fullinertia() const { return scaled_double(1e-7); }

MujocoTolerances MujocoTolerances::scaled_double(double tol) const {
  MujocoTolerances t = *this;
  t.qacc_double = t.site_double = t.traj_double = tol;
  return t;
}

bool MujocoComparison::ok() const {
  return std::all_of(measures.begin(), measures.end(), [](const MujocoMeasure& m) { return m.ok(); });
}

bool mjcf_uses_fullinertia(const std::string& path) {
  pugi::xml_document doc;
  if (!doc.load_file(path.c_str())) return false;  // the loaders report the parse error
  return !doc.select_nodes("//inertial[@fullinertia]").empty();
}

namespace {

struct MjDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
  void operator()(mjData* d) const { mj_deleteData(d); }
};

// The largest error of one measure and where it was seen.
struct Worst {
  double error = 0;
  std::string where;
  void see(double e, const std::string& at) {
    if (!(e <= error)) {  // NaN counts as the worst
      error = std::isnan(e) ? INFINITY : e;
      where = at;
    }
  }
};

double rel(double ours, double mj) { return std::abs(ours - mj) / (1.0 + std::abs(mj)); }

class Comparer {
 public:
  Comparer(const std::string& path, uint64_t seed) : model_(mjcf::load_mjcf_file(path)), seed_(seed) {
    char err[1000] = "";
    m_.reset(mj_loadXML(path.c_str(), nullptr, err, sizeof(err)));
    if (!m_) throw MujocoMismatch(path + ": MuJoCo refuses the file: " + err);
    // No contacts and no limits: both engines integrate the same smooth dynamics.
    m_->opt.disableflags |= mjDSBL_CONTACT | mjDSBL_LIMIT;
    d_.reset(mj_makeData(m_.get()));
    auto same = [&](const char* what, double ours, double mj, double tol) {
      if (!(std::abs(ours - mj) <= tol))
        throw MujocoMismatch(path + ": " + what + ": ours " + std::to_string(ours) + ", MuJoCo's " + std::to_string(mj));
    };
    same("nq", model_.nq(), m_->nq, 0);
    same("nv", model_.nv(), m_->nv, 0);
    same("nu", model_.nu, m_->nu, 0);
    for (int i = 0; i < model_.nlink; ++i) same(("qpos0 of " + model_.joint_name[i]).c_str(), model_.qpos0[i], m_->qpos0[i], 1e-12);
    same("timestep", model_.timestep, m_->opt.timestep, 1e-15);
    for (int s = 0; s < model_.nsite; ++s) {
      const int id = mj_name2id(m_.get(), mjOBJ_SITE, model_.site_name[s].c_str());
      if (id < 0) throw MujocoMismatch(path + ": site '" + model_.site_name[s] + "' is not in MuJoCo's model (unnamed sites cannot be compared)");
      mj_site_.push_back(id);
    }
  }

  MujocoComparison run(const MujocoTolerances& tol) {
    MujocoComparison out;
    qacc_double(tol, out);
    sites_double(tol, out);
    trajectory_double(tol, out);
    float_engine(tol, out);
    return out;
  }

 private:
  void random_state(std::mt19937_64& gen, std::vector<double>& q, std::vector<double>& v, std::vector<double>& u) {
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

  std::string dof(int j) const { return "dof " + std::to_string(j) + " (" + model_.joint_name[j] + ")"; }

  static void add(MujocoComparison& out, const char* what, const Worst& w, double tol) {
    out.measures.push_back({what, w.error, tol, w.where});
  }

  void qacc_double(const MujocoTolerances& tol, MujocoComparison& out) {
    kernels::RefData data(model_);
    std::mt19937_64 gen(seed_);
    std::vector<double> q, v, u, tau(model_.nv()), qacc(model_.nv());
    Worst w;
    for (int trial = 0; trial < 50; ++trial) {
      random_state(gen, q, v, u);
      set_mj(q, v, u);
      mj_forward(m_.get(), d_.get());
      kernels::actuator_force(model_, q, u, tau);
      for (int i = 0; i < model_.nv(); ++i) tau[i] -= model_.damping[i] * v[i];
      kernels::aba(model_, data, q, v, tau, qacc);
      for (int i = 0; i < model_.nv(); ++i) w.see(rel(qacc[i], d_->qacc[i]), "state " + std::to_string(trial) + ", " + dof(i));
    }
    add(out, "qacc at 50 random states, double (relative)", w, tol.qacc_double);
  }

  void sites_double(const MujocoTolerances& tol, MujocoComparison& out) {
    kernels::RefData data(model_);
    std::mt19937_64 gen(seed_ + 1);
    std::vector<double> q, v, u;
    Worst wp, wr;
    for (int trial = 0; trial < 20; ++trial) {
      random_state(gen, q, v, u);
      set_mj(q, v, u);
      mj_kinematics(m_.get(), d_.get());
      kernels::forward_kinematics(model_, data, q);
      for (int s = 0; s < model_.nsite; ++s) {
        const int id = mj_site_[s];
        const std::string at = "state " + std::to_string(trial) + ", site " + model_.site_name[s];
        const kernels::spatial::Vec3 p = kernels::site_position(model_, data, s);
        for (int k = 0; k < 3; ++k) wp.see(std::abs(p[k] - d_->site_xpos[3 * id + k]), at);
        const kernels::spatial::Mat3 R = kernels::site_rotation(model_, data, s);
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) wr.see(std::abs(R(r, c) - d_->site_xmat[9 * id + 3 * r + c]), at);
      }
    }
    if (model_.nsite == 0) wp.where = wr.where = "no sites";
    add(out, "site positions at 20 random states, double (m)", wp, tol.site_double);
    add(out, "site orientations at 20 random states, double", wr, tol.site_double);
  }

  void trajectory_double(const MujocoTolerances& tol, MujocoComparison& out) {
    kernels::RefData data(model_);
    std::mt19937_64 gen(seed_ + 2);
    std::vector<double> q, v, u;
    random_state(gen, q, v, u);
    for (auto& x : q) x *= 0.3;
    set_mj(q, v, u);
    Worst w;
    std::uniform_real_distribution<double> uu(-1.0, 1.0);
    for (int step = 0; step < 100; ++step) {
      for (int k = 0; k < model_.nu; ++k) d_->ctrl[k] = u[k] = uu(gen);
      mj_step(m_.get(), d_.get());
      kernels::step_reference(model_, data, q, v, u, /*enforce_limits=*/false);
      for (int i = 0; i < model_.nv(); ++i) {
        const std::string at = "step " + std::to_string(step + 1) + ", " + dof(i);
        w.see(rel(q[i], d_->qpos[i]), at);
        w.see(rel(v[i], d_->qvel[i]), at);
      }
    }
    add(out, "100-step trajectory qpos/qvel, double (relative)", w, tol.traj_double);
  }

  // The float SIMD engine: lanes are instances, each with its own state.
  void float_engine(const MujocoTolerances& tol, MujocoComparison& out) {
    constexpr int kN = 37;  // not a multiple of the lane width: exercises the padded tail
    Engine engine(model_);
    engine.contact.enabled = false;  // as MuJoCo's contacts are off here
    BatchData bd(engine, kN);
    std::mt19937_64 gen(seed_ + 3);
    std::vector<std::vector<double>> Q(kN), V(kN), U(kN);
    for (int i = 0; i < kN; ++i) {
      random_state(gen, Q[i], V[i], U[i]);
      for (auto& x : Q[i]) x *= 0.5;
      bd.set_state(i, Q[i], V[i]);
      bd.set_ctrl(i, U[i]);
    }
    engine.forward(bd, /*implicit_damping=*/false);  // explicit damping, as mj_forward reports qacc
    engine.site_positions(bd);
    Worst wa, ws;
    for (int i = 0; i < kN; ++i) {
      set_mj(Q[i], V[i], U[i]);
      mj_forward(m_.get(), d_.get());
      const std::string inst = "instance " + std::to_string(i);
      for (int j = 0; j < model_.nv(); ++j) wa.see(rel(bd.qacc(j, i), d_->qacc[j]), inst + ", " + dof(j));
      for (int s = 0; s < model_.nsite; ++s)
        for (int k = 0; k < 3; ++k)
          ws.see(std::abs(bd.site_pos(s, k, i) - d_->site_xpos[3 * mj_site_[s] + k]), inst + ", site " + model_.site_name[s]);
    }
    if (model_.nsite == 0) ws.where = "no sites";
    add(out, "qacc at 37 random states, float engine (relative)", wa, tol.qacc_float);
    add(out, "site positions, float engine (m)", ws, tol.site_float);
    // 100 steps with the same random controls per instance. One mjData steps every instance in
    // turn (Euler without constraints has no state beyond qpos and qvel).
    std::vector<std::vector<double>> mq = Q, mv = V;
    Worst wq, wv;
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
          const std::string at = "step " + std::to_string(step + 1) + ", instance " + std::to_string(i) + ", " + dof(j);
          wq.see(std::abs(bd.qpos(j, i) - mq[i][j]), at);
          wv.see(rel(bd.qvel(j, i), mv[i][j]), at);
        }
    }
    add(out, "100-step trajectory qpos, float engine (absolute)", wq, tol.traj_qpos_float);
    add(out, "100-step trajectory qvel, float engine (relative)", wv, tol.traj_qvel_float);
  }

  kernels::ArticulatedModel model_;
  uint64_t seed_;
  std::unique_ptr<mjModel, MjDeleter> m_;
  std::unique_ptr<mjData, MjDeleter> d_;
  std::vector<int> mj_site_;  // (nsite) MuJoCo's id of each of our sites
};

}  // namespace

MujocoComparison compare_with_mujoco(const std::string& path, const MujocoTolerances& tol, uint64_t seed) {
  return Comparer(path, seed).run(tol);
}

}  // namespace qmp::sim::articulated
