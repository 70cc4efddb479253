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
// Or a soft limit row (limit_joint >= 0): the normal row only, on one joint.
struct ActiveContact {
  int pair = 0;
  Row rows[3];
  double s_const = 0;  // s0 - J_n q0: the separation at q is s_const + J_n q
  double mu = 0;
  int limit_joint = -1;
  double limit_sign = 0, limit_inv_weight0 = 0;
  // This substep's law (set_law): impulse += -inv_mass * mass_scale * (v + bias) - impulse_scale * impulse.
  double law_mass_scale = 0, law_impulse_scale = 0, law_bias = 0;
};

// The unactuated limited joints' sides: joint, sign and s_const, with r = s_const + sign q.
// inv_weight0: (M^-1)_jj at qpos0, MuJoCo's dof_invweight0. quiet: only a contact can move it
// (alone in its tree; a slide across gravity, a hinge along it).
struct LimitSide {
  int joint;
  double sign, s_const, inv_weight0;
  bool quiet;
};
std::vector<LimitSide> limit_sides(const kernels::ArticulatedModel& model) {
  std::vector<LimitSide> sides;
  kernels::RefData data(model);
  Eigen::MatrixXd M;
  kernels::crba(model, data, model.qpos0, M);
  const Eigen::MatrixXd M_inv = M.inverse();
  for (int j = 0; j < model.nv(); ++j) {
    bool driven = false;
    for (int k = 0; k < model.nu; ++k) driven = driven || model.actuator_link[k] == j;
    if (!model.limited[j] || driven) continue;
    bool alone = model.parent[j] < 0;
    for (int i = 0; i < model.nlink; ++i) alone = alone && model.parent[i] != j;
    const Vec3 axis = model.X_tree[j].E.row(2).transpose();
    const Vec3 g = model.gravity;
    const bool along = model.joint_type[j] == kernels::JointType::kSlide ? std::abs(axis.dot(g)) > 1e-12 * g.norm()
                                                                       : axis.cross(g).norm() > 1e-12 * g.norm();
    sides.push_back({j, 1.0, -model.range_lo[j], M_inv(j, j), alone && !along});
    sides.push_back({j, -1.0, model.range_hi[j], M_inv(j, j), alone && !along});
  }
  return sides;
}

// MuJoCo's soft limit at r <= 0, off at r > 0 (mj_makeImpedance: the impedance's sigmoid, solref's K and B,
// refsafe), as a regularised velocity row J v + R lambda = v_ref with R = (1 - d) / d
// inv_weight0 and v_ref = v0 + h (-B v0 - K d r): impulse += -(J v + R impulse - v_ref) / (J W + R).
void set_law(const ContactOptions& opt, double h, double r, double v0, double inv_weight0, ActiveContact& e) {
  if (r > 0) {  // short of the stop: off (no impulse, and the warm start's cleared)
    e.law_mass_scale = 0, e.law_impulse_scale = 1, e.law_bias = 0;
    return;
  }
  const double dmin = std::clamp(double(opt.limit_dmin), 1e-4, 0.9999);
  const double dmax = std::clamp(double(opt.limit_dmax), 1e-4, 0.9999);
  const double width = opt.limit_width, mid = opt.limit_midpoint, power = opt.limit_power;
  double d = dmax;
  const double x = std::abs(r) / width;
  if (width > 0 && x < 1) {
    const double y = x <= mid ? std::pow(x, power) * std::pow(mid, 1 - power)
                              : 1 - std::pow(1 - x, power) * std::pow(1 - mid, 1 - power);
    d = dmin + y * (dmax - dmin);
  }
  const double tc = std::max(double(opt.limit_timeconst), 2 * h), ratio = opt.limit_dampratio;
  const double B = 2 / (dmax * tc), K = 1 / (dmax * dmax * tc * tc * ratio * ratio);
  // In the pass's form: mass scale (J W) / (J W + R) (times inv_mass = 1 / (J W)), impulse scale R / (J W + R).
  const double a = 1 / e.rows[0].inv_mass, R = (1 - d) / d * inv_weight0;
  e.law_mass_scale = a / (a + R);
  e.law_impulse_scale = R / (a + R);
  e.law_bias = -(v0 + h * (-B * v0 - K * d * r));
}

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

// The soft limits' rows of the step: a side past its stop, or within twice its travel at the
// current speed over the control step (horizon), or under the speculative distance when one of
// the active contacts moves the joint or, for a joint that is not quiet, gravity may push it;
// the others' impulses are zeroed.
void collect_limit_rows(const kernels::ArticulatedModel& model, const ContactOptions& opt, kernels::RefData& data,
                        const std::vector<LimitSide>& sides, const std::vector<double>& q,
                        const std::vector<double>& v, double horizon, bool enabled, std::vector<double>& lambda,
                        std::vector<ActiveContact>& active) {
  std::vector<char> touched(model.nv(), 0);  // moved by a contact: a joint on either geom's chain
  for (const ActiveContact& e : active)
    for (int g : {model.pair_geom1[e.pair], model.pair_geom2[e.pair]})
      for (int j = model.geom_link[g]; j >= 0; j = model.parent[j]) touched[j] = 1;
  const Eigen::LDLT<Eigen::MatrixXd> A = damped_mass(model, data, q).ldlt();
  for (size_t k = 0; k < sides.size(); ++k) {
    const LimitSide& side = sides[k];
    const int p = model.npair + int(k);
    const double r = side.s_const + side.sign * q[side.joint];
    const bool pushed = touched[side.joint] || !side.quiet;
    const bool has_row = r < 0 || r < 2 * horizon * std::abs(v[side.joint]) || (pushed && r < opt.speculative_distance);
    if (!enabled || !has_row) {
      for (int row = 0; row < 3; ++row) lambda[3 * p + row] = 0.0;
      continue;
    }
    ActiveContact e;
    e.pair = p;
    e.limit_joint = side.joint;
    e.limit_sign = side.sign;
    e.limit_inv_weight0 = side.inv_weight0;
    for (Row& row : e.rows) {
      row.J = Eigen::VectorXd::Zero(model.nv());
      row.W = Eigen::VectorXd::Zero(model.nv());
    }
    e.rows[0].J[side.joint] = side.sign;
    e.rows[0].W = A.solve(e.rows[0].J);
    e.rows[0].inv_mass = 1.0 / e.rows[0].J.dot(e.rows[0].W);
    e.s_const = side.s_const;
    active.push_back(std::move(e));
  }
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
                double& closest_to_touching, bool& limit_past_stop) {
  for (const ActiveContact& e : active) {
    double* lam = &lambda[3 * e.pair];
    const Row& normal = e.rows[0];
    const double separation = e.s_const + normal.J.dot(q);
    if (e.limit_joint < 0) closest_to_touching = std::min(closest_to_touching, std::abs(separation));
    else limit_past_stop = limit_past_stop || separation < 0;
    // Apart: speculative, the impulse may only remove the velocity that would close the gap in h.
    // Penetrating: with bias, the soft spring pushes out (at most max_push_velocity); without, rigid.
    // A limit: its law for the substep in every pass (MuJoCo's past the stop, none short of it).
    double bias = 0, mass_scale = 1, impulse_scale = 0;
    if (e.limit_joint >= 0) {
      bias = e.law_bias;
      mass_scale = e.law_mass_scale;
      impulse_scale = e.law_impulse_scale;
    } else if (separation > 0) {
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
// velocity into it, unless a soft limit row holds it (soft_row[j]).
void position_update(const kernels::ArticulatedModel& model, bool enforce_limits, const std::vector<char>& soft_row,
                     Eigen::VectorXd& q, Eigen::VectorXd& qvel) {
  for (int j = 0; j < model.nv(); ++j) {
    q[j] += model.timestep * qvel[j];
    if (!enforce_limits || !model.limited[j] || soft_row[j]) continue;
    if (q[j] < model.range_lo[j]) q[j] = model.range_lo[j], qvel[j] = std::max(qvel[j], 0.0);
    if (q[j] > model.range_hi[j]) q[j] = model.range_hi[j], qvel[j] = std::min(qvel[j], 0.0);
  }
}

}  // namespace

int soft_limit_rows(const kernels::ArticulatedModel& model) { return static_cast<int>(limit_sides(model).size()); }

ContactStepReport step_contact_reference(const kernels::ArticulatedModel& model, const ContactOptions& opt,
                                         std::vector<double>& qpos, std::vector<double>& qvel,
                                         const std::vector<double>& ctrl, const double* top_offset,
                                         std::vector<double>& lambda, int n_steps, bool enforce_limits) {
  const int nv = model.nv();
  const std::vector<LimitSide> sides = limit_sides(model);
  if (int(qpos.size()) != nv || int(qvel.size()) != nv || int(ctrl.size()) != model.nu ||
      int(lambda.size()) != 3 * (model.npair + int(sides.size())))
    throw std::invalid_argument("step_contact_reference: wrong sizes");
  kernels::RefData data(model);
  ContactStepReport report;
  report.dist.assign(model.npair, kInf);
  const bool contacts = opt.enabled && model.npair > 0;
  const double h = model.timestep;
  std::vector<ActiveContact> active;
  std::vector<char> soft_row(nv, 0);
  if (contacts) {
    active = collide(model, opt, data, qpos, top_offset, lambda, report);
    collect_limit_rows(model, opt, data, sides, qpos, qvel, n_steps * h, opt.soft_limits && enforce_limits, lambda,
                       active);
    for (const ActiveContact& e : active)
      if (e.limit_joint >= 0) soft_row[e.limit_joint] = 1, ++report.n_limit_rows;
  }

  const Softness soft(opt, h);
  Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(qpos.data(), nv);
  Eigen::VectorXd v = Eigen::Map<const Eigen::VectorXd>(qvel.data(), nv);
  for (int k = 0; k < n_steps; ++k) {
    for (ActiveContact& e : active)  // the limits' laws, from the substep's start
      if (e.limit_joint >= 0) {
        const double r = e.s_const + e.limit_sign * q[e.limit_joint];
        set_law(opt, h, r, e.limit_sign * v[e.limit_joint], e.limit_inv_weight0, e);
        // A limit switches on at r = 0 here; an exact 0 (a joint placed on its stop) is 0 in float too.
        if (r != 0) report.closest_to_touching = std::min(report.closest_to_touching, std::abs(r));
      }
    velocity_update(model, data, std::vector<double>(q.data(), q.data() + nv), v, ctrl);
    for (const ActiveContact& e : active)  // warm start: the impulses carried in
      for (int r = 0; r < 3; ++r) v += e.rows[r].W * lambda[3 * e.pair + r];
    for (int it = 0; it < opt.iterations && !active.empty(); ++it)
      solve_pass(active, opt, soft, h, true, q, lambda, v, report.closest_to_touching, report.limit_past_stop);
    position_update(model, enforce_limits, soft_row, q, v);
    for (int it = 0; it < opt.relax_iterations && !active.empty(); ++it)
      solve_pass(active, opt, soft, h, false, q, lambda, v, report.closest_to_touching, report.limit_past_stop);
  }
  std::copy(q.data(), q.data() + nv, qpos.begin());
  std::copy(v.data(), v.data() + nv, qvel.begin());
  return report;
}

}  // namespace qmp::sim::articulated::reference
