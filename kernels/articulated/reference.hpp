// Scalar double reference algorithms for one instance of an ArticulatedModel: forward
// kinematics, RNEA, CRBA, ABA, the site Jacobian and the energies. They are the twins the SIMD
// batched kernel (aba_lanes.hpp) and the engine are tested against; they allocate nothing after
// RefData is sized, but they are written to be read, not to be fast.
//
// Dynamics convention: the joint-space mass matrix M(q) includes joint armature (as MuJoCo's
// does); damping is a passive force the caller adds to tau. Gravity is the model's.
//   rnea:  tau = M(q) qacc + bias(q, qvel)
//   aba:   qacc = (M(q) + diag(extra))^-1 (tau - bias(q, qvel))
#pragma once

#include <span>
#include <vector>

#include <Eigen/Dense>

#include "kernels/articulated/model.hpp"

namespace qmp::kernels {

// Scratch and results of the reference algorithms for one instance.
struct RefData {
  explicit RefData(const ArticulatedModel& model);
  std::vector<spatial::Transform> X_up;  // (nlink) X_i(q): parent link -> link
  std::vector<spatial::Transform> X_LW;  // (nlink) world -> link: E = R_LW, r = p_WL
  std::vector<spatial::Vec6> v, a, c, f, pA, U;  // (nlink) link-frame spatial vectors
  std::vector<spatial::Mat6> IA;         // (nlink) articulated inertias
  std::vector<double> D, u;              // (nlink)
};

// X_up and X_LW for every link.
void forward_kinematics(const ArticulatedModel& model, RefData& data, std::span<const double> q);
// World position / orientation of a site, after forward_kinematics.
spatial::Vec3 site_position(const ArticulatedModel& model, const RefData& data, int site);
spatial::Mat3 site_rotation(const ArticulatedModel& model, const RefData& data, int site);
// World pose of a link origin, after forward_kinematics.
spatial::Vec3 link_position(const RefData& data, int link);

// Inverse dynamics (recursive Newton-Euler, RBDA table 5.1): tau (nv) = M qacc + bias.
void rnea(const ArticulatedModel& model, RefData& data, std::span<const double> q, std::span<const double> qvel,
          std::span<const double> qacc, std::span<double> tau);
// Joint-space mass matrix by the composite-rigid-body algorithm (RBDA table 6.2), with armature.
void crba(const ArticulatedModel& model, RefData& data, std::span<const double> q, Eigen::MatrixXd& M);
// Forward dynamics by the articulated-body algorithm (RBDA table 7.1). extra_diag (nv, may be
// empty) is added to M's diagonal, which is how implicit damping enters: (M + h D) qacc = ...
void aba(const ArticulatedModel& model, RefData& data, std::span<const double> q, std::span<const double> qvel,
         std::span<const double> tau, std::span<double> qacc, std::span<const double> extra_diag = {});
// Jacobian of a site (6 x nv): rows [angular; linear velocity of the site point], world frame.
void site_jacobian(const ArticulatedModel& model, RefData& data, std::span<const double> q, int site,
                   Eigen::Matrix<double, 6, Eigen::Dynamic>& J);
// Kinetic energy 1/2 v^T M v (armature included) and gravitational potential energy.
double kinetic_energy(const ArticulatedModel& model, RefData& data, std::span<const double> q,
                      std::span<const double> qvel);
double potential_energy(const ArticulatedModel& model, RefData& data, std::span<const double> q);

// One semi-implicit Euler step as MuJoCo 2.2 takes it: damping implicit, actuator forces
// explicit (at the q the step starts from),
//   (M + h diag(damping)) qacc = tau_act(q, ctrl) - damping*qvel - bias;  qvel += h qacc;  qpos += h qvel;
// then joint limits by projection (when enforce_limits). ctrl is clamped if ctrllimited.
// qacc_out (nv, may be empty) receives the acceleration used.
void step_reference(const ArticulatedModel& model, RefData& data, std::span<double> q, std::span<double> qvel,
                    std::span<const double> ctrl, bool enforce_limits, std::span<double> qacc_out = {});
// Generalized force of the actuators (nv), as model.hpp states it: per actuator
// s = gain * clamp(ctrl) + bias_q * gear * q[joint] (then clamped to the force range when
// forcelimited), joint force += gear * s. A motor gives gear * ctrl; a position servo
// gear * kp * (ctrl - gear * q).
void actuator_force(const ArticulatedModel& model, std::span<const double> q, std::span<const double> ctrl,
                    std::span<double> tau);

}  // namespace qmp::kernels
