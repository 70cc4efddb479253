// The constants of an articulated rigid-body tree: loaded once (sim/mjcf builds it from an MJCF
// file) and shared, read-only, by every instance and every algorithm.
//
// One link per degree of freedom: nq == nv == nlink. A link's frame L has its origin on the
// joint axis and its z axis along it (the loader rotates MJCF body frames to make it so), which
// makes the joint transform a rotation about z (hinge) or a shift along z (slide), and the motion
// subspace S a unit vector: [0 0 1 0 0 0] for a hinge, [0 0 0 0 0 1] for a slide.
// MJCF bodies without a joint are welded into their parent link.
#pragma once

#include <string>
#include <vector>

#include "kernels/spatial/spatial.hpp"

namespace qmp::kernels {

enum class JointType : unsigned char { kHinge, kSlide };

struct ArticulatedModel {
  // ---- tree (nlink) ----
  int nlink = 0;
  std::vector<int> parent;                     // (nlink) parent link, -1 = world; parent[i] < i
  std::vector<spatial::Transform> X_tree;      // (nlink) X_LP: parent link P -> link L at q = qpos0
  std::vector<JointType> joint_type;           // (nlink)
  std::vector<double> qpos0;                   // (nlink) joint value at which X_tree holds (MJCF ref)
  std::vector<spatial::RigidInertia> inertia;  // (nlink) in L coordinates (welded bodies merged in)
  std::vector<double> armature;                // (nlink) rotor inertia added to M's diagonal
  std::vector<double> damping;                 // (nlink) viscous joint damping, force = -damping * qvel
  std::vector<unsigned char> limited;          // (nlink) 1 if the range below is enforced
  std::vector<double> range_lo, range_hi;      // (nlink) joint limits (radians or metres)
  std::vector<std::string> link_name;          // (nlink) the MJCF body name (or "body<k>")
  std::vector<std::string> joint_name;         // (nlink) the MJCF joint name (or "joint<k>")

  // ---- sites (nsite) ----
  int nsite = 0;
  std::vector<int> site_link;                  // (nsite) link the site is fixed to, -1 = world
  std::vector<spatial::Vec3> site_pos;         // (nsite) position in the link frame
  std::vector<spatial::Mat3> site_R;           // (nsite) orientation R_LS
  std::vector<std::string> site_name;          // (nsite)

  // ---- actuators (nu): motors, force = gear * ctrl on one joint ----
  int nu = 0;
  std::vector<int> actuator_link;              // (nu) the joint (link) it drives
  std::vector<double> gear;                    // (nu)
  std::vector<unsigned char> ctrllimited;      // (nu)
  std::vector<double> ctrl_lo, ctrl_hi;        // (nu)
  std::vector<std::string> actuator_name;      // (nu)

  // ---- options ----
  double timestep = 0.002;
  spatial::Vec3 gravity{0.0, 0.0, -9.81};

  int nq() const { return nlink; }
  int nv() const { return nlink; }
  // Index of a site / link / actuator by name; throws std::out_of_range naming it.
  int site_id(const std::string& name) const;
  int link_id(const std::string& name) const;
};

// The joint transform X_J(q): link frame at q=qpos0 -> link frame at q.
inline spatial::Transform joint_transform(JointType type, double q_minus_ref) {
  spatial::Transform X;
  if (type == JointType::kHinge) {
    X.E = spatial::axis_angle(spatial::Vec3::UnitZ(), q_minus_ref).transpose();
  } else {
    X.r = spatial::Vec3(0.0, 0.0, q_minus_ref);
  }
  return X;
}

// The motion subspace S of a joint in its link frame.
inline spatial::Vec6 motion_subspace(JointType type) {
  spatial::Vec6 S = spatial::Vec6::Zero();
  S[type == JointType::kHinge ? 2 : 5] = 1.0;
  return S;
}

}  // namespace qmp::kernels
