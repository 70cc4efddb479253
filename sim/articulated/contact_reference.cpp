#include "sim/articulated/contact_reference.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "kernels/articulated/reference.hpp"
#include "kernels/contact/narrow_phase_reference.hpp"

namespace qmp::sim::articulated::reference {

namespace {

using kernels::GeomType;
using kernels::spatial::Mat3;
using kernels::spatial::Vec3;
namespace kc = kernels::contact;

constexpr double kInf = std::numeric_limits<double>::infinity();

// One constraint row: J maps qvel to a relative velocity, W = A^-1 J^T is the qvel change per
// unit impulse, inv_mass = 1 / (J W).
struct Row {
  Eigen::VectorXd J, W;
  double inv_mass = 0;
};

// A pair closer than the speculative distance: its three rows (normal, tangent 1, tangent 2).
struct ActiveContact {
  int pair = 0;
  Row rows[3];
  double s_const = 0;  // s0 - J_n q0: the separation at q is s_const + J_n q
  double mu = 0;
};

// The scene at the collision's q: link frames with the top-level offsets added.
struct Frames {
  const kernels::ArticulatedModel& model;
  const kernels::RefData& data;
  const double* top_offset;

  Vec3 offset(int top) const {
    if (!top_offset || top < 0) return Vec3::Zero();
    return Vec3(top_offset[3 * top], top_offset[3 * top + 1], top_offset[3 * top + 2]);
  }
  Mat3 R_WL(int link) const { return data.X_LW[link].E.transpose(); }
  Vec3 origin(int link) const { return data.X_LW[link].r + offset(model.link_top[link]); }
  kc::PoseRef geom_pose(int g) const {
    kc::PoseRef P;
    const int l = model.geom_link[g];
    if (l < 0) {  // world geoms are given in world coordinates
      P.R = model.geom_R[g];
      P.p = model.geom_pos[g] + offset(model.geom_top[g]);
    } else {
      P.R = R_WL(l) * model.geom_R[g];
      P.p = origin(l) + R_WL(l) * model.geom_pos[g];
    }
    return P;
  }
};

// Radius of a sphere about the geom's centre that holds it (planes: 0, their bound is the half-space).
double enclosing_radius(GeomType type, const Vec3& size) {
  if (type == GeomType::kSphere) return size[0];
  if (type == GeomType::kCapsule) return size[0] + size[1];
  if (type == GeomType::kBox) return size.norm();
  if (type == GeomType::kPlane) return 0.0;
  return std::hypot(size[0], size[1]);  // cylinder
}

// A lower bound on the distance of two geoms' surfaces: the plane's half-space against the other
// geom's sphere, or the two spheres.
double bounding_gap(const kernels::ArticulatedModel& model, int g1, const kc::PoseRef& P1, int g2,
                    const kc::PoseRef& P2) {
  const double r1 = enclosing_radius(model.geom_type[g1], model.geom_size[g1]);
  const double r2 = enclosing_radius(model.geom_type[g2], model.geom_size[g2]);
  if (model.geom_type[g1] == GeomType::kPlane) return P1.R.col(2).dot(P2.p - P1.p) - r2;
  if (model.geom_type[g2] == GeomType::kPlane) return P2.R.col(2).dot(P1.p - P2.p) - r1;
  return (P2.p - P1.p).norm() - (r1 + r2);
}

// The reference narrow phase for any pair order: the kernels take plane < sphere < capsule <
// box, so a pair given the other way round is swapped and its normal turned (it points from
// geom 1 to geom 2).
kc::ContactRef narrow_phase(GeomType t1, const Vec3& size1, const kc::PoseRef& P1, GeomType t2, const Vec3& size2,
                            const kc::PoseRef& P2) {
  if (t1 > t2) {
    kc::ContactRef c = narrow_phase(t2, size2, P2, t1, size1, P1);
    c.normal = -c.normal;
    return c;
  }
  const double s2[3] = {size2[0], size2[1], size2[2]};
  if (t1 == GeomType::kPlane && t2 == GeomType::kSphere) return kc::collide_plane_sphere_ref(P1, P2, s2[0]);
  if (t1 == GeomType::kPlane && t2 == GeomType::kCapsule) return kc::collide_plane_capsule_ref(P1, P2, s2[0], s2[1]);
  if (t1 == GeomType::kPlane && t2 == GeomType::kBox) return kc::collide_plane_box_ref(P1, P2, s2);
  if (t1 == GeomType::kSphere && t2 == GeomType::kSphere) return kc::collide_sphere_sphere_ref(P1, size1[0], P2, s2[0]);
  if (t1 == GeomType::kSphere && t2 == GeomType::kCapsule)
    return kc::collide_sphere_capsule_ref(P1, size1[0], P2, s2[0], s2[1]);
  if (t1 == GeomType::kSphere && t2 == GeomType::kBox) return kc::collide_sphere_box_ref(P1, size1[0], P2, s2);
  if (t1 == GeomType::kCapsule && t2 == GeomType::kCapsule)
    return kc::collide_capsule_capsule_ref(P1, size1[0], size1[1], P2, s2[0], s2[1]);
  if (t1 == GeomType::kCapsule && t2 == GeomType::kBox)
    return kc::collide_capsule_box_ref(P1, size1[0], size1[1], P2, s2);
  if (t1 == GeomType::kBox && t2 == GeomType::kBox) {
    const double s1[3] = {size1[0], size1[1], size1[2]};
    return kc::collide_box_box_ref(P1, s1, P2, s2);
  }
  throw std::invalid_argument("step_contact_reference: no narrow phase for this geom pair (plane-plane or cylinder)");
}

// Separated boxes: the SAT value is only a lower bound on their distance (contact.cpp says why
// a contact built on it is a ghost), so the contact becomes the boxes' closest points, by brute
// force over every feature pair (box_box_closest_ref), in the lanes' rule: only when the SAT
// separation is under the speculative distance (farther pairs cannot become active).
void refine_separated_boxes(const kc::PoseRef& A, const Vec3& half_a, const kc::PoseRef& B, const Vec3& half_b,
                            double speculative_distance, kc::ContactRef& c) {
  if (c.dist <= 0 || !(c.dist < speculative_distance)) return;
  const double ha[3] = {half_a[0], half_a[1], half_a[2]}, hb[3] = {half_b[0], half_b[1], half_b[2]};
  const kc::ContactRef r = kc::box_box_closest_ref(A, ha, B, hb);
  if (r.dist <= 1e-6) return;
  c.dist = r.dist;
  c.normal = r.normal;
  c.pos = r.pos;
  c.pos_unique = r.pos_unique;
  c.normal_unique = true;
}

// Row of the contact Jacobian along dir at point: the velocity of geom 2's material point
// there minus geom 1's, projected on dir, per unit qvel of each joint that moves them.
Eigen::VectorXd contact_jacobian(const Frames& f, int g1, int g2, const Vec3& dir, const Vec3& point) {
  const kernels::ArticulatedModel& model = f.model;
  Eigen::VectorXd J = Eigen::VectorXd::Zero(model.nv());
  for (const auto& [g, sign] : {std::pair{g2, 1.0}, std::pair{g1, -1.0}})
    for (int j = model.geom_link[g]; j >= 0; j = model.parent[j]) {
      const Vec3 axis = f.R_WL(j).col(2);  // each joint moves its link along / about the link's z
      const Vec3 point_velocity =
          model.joint_type[j] == kernels::JointType::kHinge ? Vec3(axis.cross(point - f.origin(j))) : axis;
      J[j] += sign * dir.dot(point_velocity);
    }
  return J;
}

// Two unit tangents orthogonal to n: n crossed with the world axis it is least aligned with
// (z when |n_x| >= 1/sqrt(3), else x), then n x t1.
void tangents(const Vec3& n, Vec3& t1, Vec3& t2) {
  t1 = std::abs(n.x()) >= 0.57735 ? Vec3(n.y(), -n.x(), 0.0) : Vec3(0.0, n.z(), -n.y());
  t1.normalize();
  t2 = n.cross(t1);
}

// A = M + h diag(damping): what the implicit-damping velocity update inverts.
Eigen::MatrixXd damped_mass(const kernels::ArticulatedModel& model, kernels::RefData& data,
                            const std::vector<double>& q) {
  Eigen::MatrixXd A;
  kernels::crba(model, data, q, A);
  for (int j = 0; j < model.nv(); ++j) A(j, j) += model.timestep * model.damping[j];
  return A;
}

// The collision stage: every pair through the narrow phase; the pairs closer than the
// speculative distance become active contacts (pair order), every other pair's impulses are zeroed.
std::vector<ActiveContact> collide(const kernels::ArticulatedModel& model, const ContactOptions& opt,
                                   kernels::RefData& data, const std::vector<double>& q, const double* top_offset,
                                   std::vector<double>& lambda, ContactStepReport& report) {
  kernels::forward_kinematics(model, data, q);
  const Frames f{model, data, top_offset};
  const Eigen::LDLT<Eigen::MatrixXd> A = damped_mass(model, data, q).ldlt();
  const Eigen::Map<const Eigen::VectorXd> q_vec(q.data(), model.nv());
  std::vector<ActiveContact> active;
  report.dist.assign(model.npair, kInf);
  report.pos_unique.assign(model.npair, 1);
  report.normal_unique.assign(model.npair, 1);
  report.jacobian.assign(model.npair, {});
  for (int p = 0; p < model.npair; ++p) {
    const int g1 = model.pair_geom1[p], g2 = model.pair_geom2[p];
    const kc::PoseRef P1 = f.geom_pose(g1), P2 = f.geom_pose(g2);
    const bool in_reach = bounding_gap(model, g1, P1, g2, P2) < opt.speculative_distance;
    kc::ContactRef c;
    if (in_reach) {
      const GeomType t1 = model.geom_type[g1], t2 = model.geom_type[g2];
      c = narrow_phase(t1, model.geom_size[g1], P1, t2, model.geom_size[g2], P2);
      if (t1 == GeomType::kBox && t2 == GeomType::kBox)
        refine_separated_boxes(P1, model.geom_size[g1], P2, model.geom_size[g2], opt.speculative_distance, c);
      report.dist[p] = c.dist;
      report.pos_unique[p] = c.pos_unique;
      report.normal_unique[p] = c.normal_unique;
    }
    if (!in_reach || !(c.dist < opt.speculative_distance)) {
      for (int r = 0; r < 3; ++r) lambda[3 * p + r] = 0.0;  // no contact: no history to warm-start from
      continue;
    }
    ActiveContact e;
    e.pair = p;
    Vec3 t1, t2;
    tangents(c.normal, t1, t2);
    const Vec3 dirs[3] = {c.normal, t1, t2};
    for (int r = 0; r < 3; ++r) {
      Row& row = e.rows[r];
      row.J = contact_jacobian(f, g1, g2, dirs[r], c.pos);
      report.jacobian[p].insert(report.jacobian[p].end(), row.J.data(), row.J.data() + model.nv());
      row.W = A.solve(row.J);
      const double k = row.J.dot(row.W);
      row.inv_mass = k > 1e-12 ? 1.0 / k : 0.0;
    }
    e.s_const = c.dist - e.rows[0].J.dot(q_vec);
    // condim 1 is frictionless; 3, 4 and 6 slide (torsion and rolling are not modelled).
    e.mu = model.pair_condim[p] == 1 ? 0.0 : model.pair_friction[p];
    active.push_back(std::move(e));
  }
  report.n_active = static_cast<int>(active.size());
  return active;
}

// Box2D's soft constraint: a spring-damper of contact_hertz and damping_ratio integrated
// implicitly over h (b2MakeSoft).
struct Softness {
  double bias_rate, mass_scale, impulse_scale;
  Softness(const ContactOptions& opt, double h) {
    const double omega = 2.0 * std::numbers::pi * opt.contact_hertz;
    const double a1 = 2.0 * opt.damping_ratio + h * omega;
    const double a2 = h * omega * a1;
    const double a3 = 1.0 / (1.0 + a2);
    bias_rate = omega / a1;
    mass_scale = a2 * a3;
    impulse_scale = a3;
  }
};

// One sequential-impulse pass over the active contacts, in pair order: the normal row, then both
// tangents from the same velocity, clamped together to the elliptic cone |lambda_t| <= mu lambda_n.
void solve_pass(const std::vector<ActiveContact>& active, const ContactOptions& opt, const Softness& soft, double h,
                bool use_bias, const Eigen::VectorXd& q, std::vector<double>& lambda, Eigen::VectorXd& qvel,
                double& closest_to_touching) {
  for (const ActiveContact& e : active) {
    double* lam = &lambda[3 * e.pair];
    const Row& normal = e.rows[0];
    const double separation = e.s_const + normal.J.dot(q);
    closest_to_touching = std::min(closest_to_touching, std::abs(separation));
    // Apart: speculative, the impulse may only remove the velocity that would close the gap in h.
    // Penetrating: with bias, the soft spring pushes out (at most max_push_velocity); without, rigid.
    double bias = 0, mass_scale = 1, impulse_scale = 0;
    if (separation > 0) {
      bias = separation / h;
    } else if (use_bias) {
      bias = std::max(separation * soft.bias_rate, -static_cast<double>(opt.max_push_velocity));
      mass_scale = soft.mass_scale;
      impulse_scale = soft.impulse_scale;
    }
    const double old_n = lam[0];
    const double vn = normal.J.dot(qvel);
    lam[0] = std::max(old_n - normal.inv_mass * mass_scale * (vn + bias) - impulse_scale * old_n, 0.0);
    qvel += normal.W * (lam[0] - old_n);

    const double old_t[2] = {lam[1], lam[2]};
    double new_t[2];
    for (int k = 0; k < 2; ++k) new_t[k] = old_t[k] - e.rows[1 + k].inv_mass * e.rows[1 + k].J.dot(qvel);
    const double limit = e.mu * lam[0], norm = std::hypot(new_t[0], new_t[1]);
    if (norm > limit)
      for (double& t : new_t) t *= limit / norm;
    for (int k = 0; k < 2; ++k) {
      lam[1 + k] = new_t[k];
      qvel += e.rows[1 + k].W * (new_t[k] - old_t[k]);
    }
  }
}

// Stages 1-3 of engine.hpp: actuation and damping, the dynamics (M + h diag(damping)) qacc =
// qfrc - bias at the substep's start, qvel += h qacc.
void velocity_update(const kernels::ArticulatedModel& model, kernels::RefData& data, const std::vector<double>& q,
                     Eigen::VectorXd& qvel, const std::vector<double>& ctrl) {
  const int nv = model.nv();
  std::vector<double> qfrc(nv), bias(nv), v(qvel.data(), qvel.data() + nv), zero(nv, 0.0);
  kernels::actuator_force(model, q, ctrl, qfrc);
  for (int j = 0; j < nv; ++j) qfrc[j] -= model.damping[j] * v[j];
  kernels::rnea(model, data, q, v, zero, bias);  // gravity and velocity-product forces
  const Eigen::Map<const Eigen::VectorXd> f(qfrc.data(), nv), b(bias.data(), nv);
  const Eigen::VectorXd qacc = damped_mass(model, data, q).ldlt().solve(f - b);
  qvel += model.timestep * qacc;
}

// Stage 4: qpos += h qvel, then a limited joint past its range goes back onto it and keeps no
// velocity into it.
void position_update(const kernels::ArticulatedModel& model, bool enforce_limits, Eigen::VectorXd& q,
                     Eigen::VectorXd& qvel) {
  for (int j = 0; j < model.nv(); ++j) {
    q[j] += model.timestep * qvel[j];
    if (!enforce_limits || !model.limited[j]) continue;
    if (q[j] < model.range_lo[j]) q[j] = model.range_lo[j], qvel[j] = std::max(qvel[j], 0.0);
    if (q[j] > model.range_hi[j]) q[j] = model.range_hi[j], qvel[j] = std::min(qvel[j], 0.0);
  }
}

}  // namespace

ContactStepReport step_contact_reference(const kernels::ArticulatedModel& model, const ContactOptions& opt,
                                         std::vector<double>& qpos, std::vector<double>& qvel,
                                         const std::vector<double>& ctrl, const double* top_offset,
                                         std::vector<double>& lambda, int n_steps, bool enforce_limits) {
  const int nv = model.nv();
  if (int(qpos.size()) != nv || int(qvel.size()) != nv || int(ctrl.size()) != model.nu ||
      int(lambda.size()) != 3 * model.npair)
    throw std::invalid_argument("step_contact_reference: wrong sizes");
  kernels::RefData data(model);
  ContactStepReport report;
  report.dist.assign(model.npair, kInf);
  const bool contacts = opt.enabled && model.npair > 0;
  std::vector<ActiveContact> active;
  if (contacts) active = collide(model, opt, data, qpos, top_offset, lambda, report);

  const double h = model.timestep;
  const Softness soft(opt, h);
  Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(qpos.data(), nv);
  Eigen::VectorXd v = Eigen::Map<const Eigen::VectorXd>(qvel.data(), nv);
  for (int k = 0; k < n_steps; ++k) {
    velocity_update(model, data, std::vector<double>(q.data(), q.data() + nv), v, ctrl);
    for (const ActiveContact& e : active)  // warm start: the impulses carried in
      for (int r = 0; r < 3; ++r) v += e.rows[r].W * lambda[3 * e.pair + r];
    for (int it = 0; it < opt.iterations && !active.empty(); ++it)
      solve_pass(active, opt, soft, h, true, q, lambda, v, report.closest_to_touching);
    position_update(model, enforce_limits, q, v);
    for (int it = 0; it < opt.relax_iterations && !active.empty(); ++it)
      solve_pass(active, opt, soft, h, false, q, lambda, v, report.closest_to_touching);
  }
  std::copy(q.data(), q.data() + nv, qpos.begin());
  std::copy(v.data(), v.data() + nv, qvel.begin());
  return report;
}

}  // namespace qmp::sim::articulated::reference
