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
// Collision primitives, with MuJoCo's size semantics (geom_size below).
enum class GeomType : unsigned char { kPlane, kSphere, kCapsule, kBox, kCylinder };
// kMotor: force = gear * ctrl. kPosition (MJCF <position kp>): a spring to the target ctrl,
// force = kp * (ctrl - gear * q). Both are rows of the same affine law (actuator_gain below).
enum class ActuatorType : unsigned char { kMotor, kPosition };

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

  // ---- geoms (ngeom): every geom of the file, world ones included, in file order ----
  // Poses are in the link frame above (z along the joint axis, the frame sites use); a world
  // geom (link -1) is given in world coordinates. Only contacts use them; masses are in inertia.
  int ngeom = 0;
  std::vector<GeomType> geom_type;             // (ngeom)
  std::vector<int> geom_link;                  // (ngeom) link it is fixed to, -1 = world
  std::vector<spatial::Vec3> geom_pos;         // (ngeom) centre in the link frame
  std::vector<spatial::Mat3> geom_R;           // (ngeom) orientation R_LG
  // (ngeom) MuJoCo semantics: sphere (r, -, -); capsule, cylinder (radius, half-length along
  // geom z, -); box half-sizes; plane (half-x, half-y, -), 0 = infinite, normal = geom z.
  std::vector<spatial::Vec3> geom_size;
  std::vector<double> geom_friction;           // (ngeom) sliding friction (the first MJCF value)
  std::vector<double> geom_margin;             // (ngeom) contact margin (m)
  std::vector<unsigned> geom_contype;          // (ngeom) bitmask
  std::vector<unsigned> geom_conaffinity;      // (ngeom) bitmask
  std::vector<std::string> geom_name;          // (ngeom) the MJCF name (or "geom<k>")

  // ---- top-level bodies (ntop): each direct child of <worldbody> is a placement ----
  // The env may translate one whole top-level body per instance (the door, the drawer): its
  // world-welded geoms and its links and sites, by top_pos(new) - top_pos. Moving a subtree
  // whose root link hangs from the world changes none of its joint-space dynamics (gravity is
  // uniform), so one model serves every placement: add the offset to the world positions of
  // the geoms and sites with that top (through link_top for those on links).
  int ntop = 0;
  std::vector<std::string> top_name;           // (ntop) the body's name (or "body<k>")
  std::vector<spatial::Vec3> top_pos;          // (ntop) its pos in the world, as in the file
  std::vector<int> link_top;                   // (nlink) the top-level body the link is under
  std::vector<int> geom_top;                   // (ngeom) -1 for <worldbody>'s own geoms
  std::vector<int> site_top;                   // (nsite) -1 for <worldbody>'s own sites

  // ---- contact pairs (npair): the geom pairs that may touch, fixed at load ----
  // MuJoCo 2.2's rule, done once at load: first the explicit <contact><pair> list (in file
  // order); then every other geom pair g1 < g2 with (contype1 & conaffinity2) ||
  // (contype2 & conaffinity1), except pairs on one link (welded, the world's included:
  // world-world never collides), pairs of a link and its parent link unless that parent is the
  // world, and pairs whose MJCF bodies are named by a <contact><exclude>. A filtered pair that
  // repeats an explicit one is dropped. An explicit pair's friction, margin and condim are its
  // own (MuJoCo 2.2's pair defaults 1, 0, 3 when not given: not the geoms' values); a filtered
  // pair takes the max of the two geoms' values (MuJoCo's rule for equal priority).
  int npair = 0;
  std::vector<int> pair_geom1, pair_geom2;     // (npair)
  std::vector<double> pair_friction;           // (npair) sliding friction
  std::vector<double> pair_margin;             // (npair) m
  std::vector<int> pair_condim;                // (npair) 1 (frictionless), 3, 4 or 6 (MuJoCo's)

  // ---- actuators (nu), each on one joint, as MuJoCo's with a joint transmission ----
  // length = gear * q; scalar force s = gain * clamp(ctrl) + bias_q * length, clamped to
  // [force_lo, force_hi] when forcelimited; joint force = gear * s. A motor has gain 1, bias_q 0;
  // <position kp> has gain kp, bias_q -kp. The force is explicit (computed at the start of the
  // step), as MuJoCo's Euler integrator does.
  int nu = 0;
  std::vector<int> actuator_link;              // (nu) the joint (link) it drives
  std::vector<ActuatorType> actuator_type;     // (nu)
  std::vector<double> gear;                    // (nu)
  std::vector<double> actuator_gain;           // (nu) 1 for a motor, kp for a position servo
  std::vector<double> actuator_bias_q;         // (nu) 0 for a motor, -kp for a position servo
  std::vector<unsigned char> ctrllimited;      // (nu)
  std::vector<double> ctrl_lo, ctrl_hi;        // (nu)
  std::vector<unsigned char> forcelimited;     // (nu)
  std::vector<double> force_lo, force_hi;      // (nu) bounds of the scalar force s
  std::vector<std::string> actuator_name;      // (nu)

  // ---- options ----
  double timestep = 0.002;
  spatial::Vec3 gravity{0.0, 0.0, -9.81};

  int nq() const { return nlink; }
  int nv() const { return nlink; }
  // Index of a site / link / joint / geom / actuator / top-level body by name; throws
  // std::out_of_range naming it. A joint's index is its link's (and its dof's).
  int site_id(const std::string& name) const;
  int link_id(const std::string& name) const;
  int joint_id(const std::string& name) const;
  int geom_id(const std::string& name) const;
  int actuator_id(const std::string& name) const;
  int top_id(const std::string& name) const;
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
