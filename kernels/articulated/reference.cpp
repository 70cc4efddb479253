#include "kernels/articulated/reference.hpp"

#include <algorithm>
#include <cassert>
#include <stdexcept>
#include <string>

namespace qmp::kernels {

using spatial::Mat3;
using spatial::Mat6;
using spatial::Transform;
using spatial::Vec3;
using spatial::Vec6;

int ArticulatedModel::site_id(const std::string& name) const {
  for (int s = 0; s < nsite; ++s)
    if (site_name[s] == name) return s;
  throw std::out_of_range("articulated model: no site named '" + name + "'");
}

int ArticulatedModel::link_id(const std::string& name) const {
  for (int i = 0; i < nlink; ++i)
    if (link_name[i] == name) return i;
  throw std::out_of_range("articulated model: no body named '" + name + "'");
}

namespace {
int index_of(const std::vector<std::string>& names, const std::string& name, const char* kind) {
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return static_cast<int>(i);
  throw std::out_of_range(std::string("articulated model: no ") + kind + " named '" + name + "'");
}
}  // namespace

int ArticulatedModel::joint_id(const std::string& name) const { return index_of(joint_name, name, "joint"); }
int ArticulatedModel::geom_id(const std::string& name) const { return index_of(geom_name, name, "geom"); }
int ArticulatedModel::actuator_id(const std::string& name) const { return index_of(actuator_name, name, "actuator"); }
int ArticulatedModel::top_id(const std::string& name) const { return index_of(top_name, name, "top-level body"); }

RefData::RefData(const ArticulatedModel& model) {
  const size_t n = model.nlink;
  X_up.resize(n);
  X_LW.resize(n);
  v.resize(n);
  a.resize(n);
  c.resize(n);
  f.resize(n);
  pA.resize(n);
  U.resize(n);
  IA.resize(n);
  D.resize(n);
  u.resize(n);
}

namespace {
void check_size(std::span<const double> x, int n, const char* what) {
  if (static_cast<int>(x.size()) != n)
    throw std::invalid_argument(std::string("articulated: ") + what + " has " + std::to_string(x.size()) +
                                " entries, expected " + std::to_string(n));
}

// Gravity as a fictitious upward acceleration of the base (RBDA section 5.3): a_0 = [0; -g].
Vec6 base_acceleration(const ArticulatedModel& model) {
  Vec6 a0;
  a0 << Vec3::Zero(), -model.gravity;
  return a0;
}
}  // namespace

void forward_kinematics(const ArticulatedModel& model, RefData& data, std::span<const double> q) {
  check_size(q, model.nq(), "q");
  for (int i = 0; i < model.nlink; ++i) {
    data.X_up[i] = joint_transform(model.joint_type[i], q[i] - model.qpos0[i]) * model.X_tree[i];
    const int p = model.parent[i];
    data.X_LW[i] = p < 0 ? data.X_up[i] : data.X_up[i] * data.X_LW[p];
  }
}

Vec3 link_position(const RefData& data, int link) { return data.X_LW[link].r; }

Vec3 site_position(const ArticulatedModel& model, const RefData& data, int site) {
  const int l = model.site_link[site];
  if (l < 0) return model.site_pos[site];
  const Transform& X_LW = data.X_LW[l];
  return X_LW.r + X_LW.E.transpose() * model.site_pos[site];
}

Mat3 site_rotation(const ArticulatedModel& model, const RefData& data, int site) {
  const int l = model.site_link[site];
  if (l < 0) return model.site_R[site];
  return data.X_LW[l].E.transpose() * model.site_R[site];
}

void rnea(const ArticulatedModel& model, RefData& data, std::span<const double> q, std::span<const double> qvel,
          std::span<const double> qacc, std::span<double> tau) {
  check_size(qvel, model.nv(), "qvel");
  check_size(qacc, model.nv(), "qacc");
  if (static_cast<int>(tau.size()) != model.nv()) throw std::invalid_argument("rnea: tau has the wrong size");
  forward_kinematics(model, data, q);
  const Vec6 a0 = base_acceleration(model);
  for (int i = 0; i < model.nlink; ++i) {
    const Vec6 S = motion_subspace(model.joint_type[i]);
    const int p = model.parent[i];
    const Vec6 vJ = S * qvel[i];
    data.v[i] = (p < 0 ? Vec6::Zero().eval() : data.X_up[i].apply(data.v[p])) + vJ;
    data.a[i] = data.X_up[i].apply(p < 0 ? a0 : data.a[p]) + S * qacc[i] + spatial::cross_motion(data.v[i], vJ);
    const Mat6 I = model.inertia[i].matrix();
    data.f[i] = I * data.a[i] + spatial::cross_force(data.v[i], I * data.v[i]);
  }
  for (int i = model.nlink - 1; i >= 0; --i) {
    tau[i] = motion_subspace(model.joint_type[i]).dot(data.f[i]) + model.armature[i] * qacc[i];
    const int p = model.parent[i];
    if (p >= 0) data.f[p] += data.X_up[i].apply_transpose_force(data.f[i]);
  }
}

void crba(const ArticulatedModel& model, RefData& data, std::span<const double> q, Eigen::MatrixXd& M) {
  forward_kinematics(model, data, q);
  const int n = model.nlink;
  M.setZero(n, n);
  for (int i = 0; i < n; ++i) data.IA[i] = model.inertia[i].matrix();  // composite inertias I^c
  for (int i = n - 1; i >= 0; --i) {
    const int p = model.parent[i];
    if (p >= 0) data.IA[p] += spatial::transform_inertia_to_parent(data.X_up[i], data.IA[i]);
  }
  for (int i = 0; i < n; ++i) {
    Vec6 F = data.IA[i] * motion_subspace(model.joint_type[i]);
    M(i, i) = motion_subspace(model.joint_type[i]).dot(F) + model.armature[i];
    int j = i;
    while (model.parent[j] >= 0) {
      F = data.X_up[j].apply_transpose_force(F);
      j = model.parent[j];
      M(i, j) = M(j, i) = motion_subspace(model.joint_type[j]).dot(F);
    }
  }
}

void aba(const ArticulatedModel& model, RefData& data, std::span<const double> q, std::span<const double> qvel,
         std::span<const double> tau, std::span<double> qacc, std::span<const double> extra_diag) {
  check_size(qvel, model.nv(), "qvel");
  check_size(tau, model.nv(), "tau");
  if (!extra_diag.empty()) check_size(extra_diag, model.nv(), "extra_diag");
  if (static_cast<int>(qacc.size()) != model.nv()) throw std::invalid_argument("aba: qacc has the wrong size");
  forward_kinematics(model, data, q);
  const int n = model.nlink;
  // Pass 1, root to leaves: velocities, velocity-product accelerations, bias forces.
  for (int i = 0; i < n; ++i) {
    const Vec6 S = motion_subspace(model.joint_type[i]);
    const int p = model.parent[i];
    const Vec6 vJ = S * qvel[i];
    data.v[i] = (p < 0 ? Vec6::Zero().eval() : data.X_up[i].apply(data.v[p])) + vJ;
    data.c[i] = spatial::cross_motion(data.v[i], vJ);
    data.IA[i] = model.inertia[i].matrix();
    data.pA[i] = spatial::cross_force(data.v[i], data.IA[i] * data.v[i]);
  }
  // Pass 2, leaves to root: articulated inertias and bias forces.
  for (int i = n - 1; i >= 0; --i) {
    const Vec6 S = motion_subspace(model.joint_type[i]);
    data.U[i] = data.IA[i] * S;
    data.D[i] = S.dot(data.U[i]) + model.armature[i] + (extra_diag.empty() ? 0.0 : extra_diag[i]);
    data.u[i] = tau[i] - S.dot(data.pA[i]);
    const int p = model.parent[i];
    if (p < 0) continue;
    const Mat6 Ia = data.IA[i] - data.U[i] * data.U[i].transpose() / data.D[i];
    const Vec6 pa = data.pA[i] + Ia * data.c[i] + data.U[i] * data.u[i] / data.D[i];
    data.IA[p] += spatial::transform_inertia_to_parent(data.X_up[i], Ia);
    data.pA[p] += data.X_up[i].apply_transpose_force(pa);
  }
  // Pass 3, root to leaves: accelerations.
  const Vec6 a0 = base_acceleration(model);
  for (int i = 0; i < n; ++i) {
    const Vec6 S = motion_subspace(model.joint_type[i]);
    const int p = model.parent[i];
    const Vec6 a_prime = data.X_up[i].apply(p < 0 ? a0 : data.a[p]) + data.c[i];
    qacc[i] = (data.u[i] - data.U[i].dot(a_prime)) / data.D[i];
    data.a[i] = a_prime + S * qacc[i];
  }
}

void site_jacobian(const ArticulatedModel& model, RefData& data, std::span<const double> q, int site,
                   Eigen::Matrix<double, 6, Eigen::Dynamic>& J) {
  if (site < 0 || site >= model.nsite) throw std::out_of_range("site_jacobian: site id out of range");
  forward_kinematics(model, data, q);
  J.setZero(6, model.nv());
  const Vec3 p_WS = site_position(model, data, site);
  // Walk from the site's link to the root: each ancestor joint moves the site.
  for (int j = model.site_link[site]; j >= 0; j = model.parent[j]) {
    const Mat3 R_WL = data.X_LW[j].E.transpose();
    const Vec3 z_W = R_WL.col(2), o_W = data.X_LW[j].r;
    if (model.joint_type[j] == JointType::kHinge) {
      J.block<3, 1>(0, j) = z_W;
      J.block<3, 1>(3, j) = z_W.cross(p_WS - o_W);
    } else {
      J.block<3, 1>(3, j) = z_W;
    }
  }
}

double kinetic_energy(const ArticulatedModel& model, RefData& data, std::span<const double> q,
                      std::span<const double> qvel) {
  Eigen::MatrixXd M;
  crba(model, data, q, M);
  const Eigen::Map<const Eigen::VectorXd> v(qvel.data(), model.nv());
  return 0.5 * v.dot(M * v);
}

double potential_energy(const ArticulatedModel& model, RefData& data, std::span<const double> q) {
  forward_kinematics(model, data, q);
  double U = 0.0;
  for (int i = 0; i < model.nlink; ++i) {
    const Vec3 c_W = data.X_LW[i].r + data.X_LW[i].E.transpose() * model.inertia[i].c;
    U -= model.inertia[i].m * model.gravity.dot(c_W);
  }
  return U;
}

void actuator_force(const ArticulatedModel& model, std::span<const double> q, std::span<const double> ctrl,
                    std::span<double> tau) {
  check_size(q, model.nq(), "q");
  check_size(ctrl, model.nu, "ctrl");
  check_size(tau, model.nv(), "tau");
  std::fill(tau.begin(), tau.end(), 0.0);
  for (int k = 0; k < model.nu; ++k) {
    double u = ctrl[k];
    if (model.ctrllimited[k]) u = std::clamp(u, model.ctrl_lo[k], model.ctrl_hi[k]);
    const int j = model.actuator_link[k];
    double s = model.actuator_gain[k] * u + model.actuator_bias_q[k] * (model.gear[k] * q[j]);
    if (model.forcelimited[k]) s = std::clamp(s, model.force_lo[k], model.force_hi[k]);
    tau[j] += model.gear[k] * s;
  }
}

void step_reference(const ArticulatedModel& model, RefData& data, std::span<double> q, std::span<double> qvel,
                    std::span<const double> ctrl, bool enforce_limits, std::span<double> qacc_out) {
  const int n = model.nv();
  const double h = model.timestep;
  std::vector<double> tau(n), hD(n), qacc(n);
  actuator_force(model, q, ctrl, tau);  // explicit: at the q the step starts from
  for (int i = 0; i < n; ++i) {
    tau[i] -= model.damping[i] * qvel[i];
    hD[i] = h * model.damping[i];
  }
  aba(model, data, q, qvel, tau, qacc, hD);
  for (int i = 0; i < n; ++i) {
    qvel[i] += h * qacc[i];
    q[i] += h * qvel[i];
    if (enforce_limits && model.limited[i]) {
      // Inelastic stop: the joint lands on its limit and keeps no velocity into it.
      if (q[i] < model.range_lo[i]) { q[i] = model.range_lo[i]; qvel[i] = std::max(qvel[i], 0.0); }
      if (q[i] > model.range_hi[i]) { q[i] = model.range_hi[i]; qvel[i] = std::min(qvel[i], 0.0); }
    }
  }
  if (!qacc_out.empty()) std::copy(qacc.begin(), qacc.end(), qacc_out.begin());
}

}  // namespace qmp::kernels
