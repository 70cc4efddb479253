// Spatial (6-D) vector algebra in double, after Featherstone, "Rigid Body Dynamics Algorithms"
// (RBDA, 2008), chapter 2. The scalar reference algorithms in kernels/articulated/ use it.
//
// Conventions (RBDA's):
//   motion vector m = [w; v]  (angular, then linear velocity of the point at the frame origin)
//   force vector  f = [n; f]  (moment about the frame origin, then force)
//   X_BA = Transform{E, r} maps motion vectors from A coordinates to B coordinates, where
//   E = R_BA (A coordinates -> B coordinates) and r = position of B's origin in A coordinates:
//     X_BA = [E, 0; -E rx, E],  X_BA^T maps forces from B to A.
#pragma once

#include <Eigen/Dense>

namespace qmp::kernels::spatial {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// a x b == skew(a) * b.
inline Mat3 skew(const Vec3& a) {
  Mat3 s;
  s << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  return s;
}

// Motion cross product m x (RBDA 2.31): (m x) applied to a motion vector.
inline Vec6 cross_motion(const Vec6& m, const Vec6& u) {
  const Vec3 w = m.head<3>(), v = m.tail<3>();
  Vec6 out;
  out << w.cross(u.head<3>()), w.cross(u.tail<3>()) + v.cross(u.head<3>());
  return out;
}

// Force cross product m x* (RBDA 2.32): (m x*) applied to a force vector.
inline Vec6 cross_force(const Vec6& m, const Vec6& f) {
  const Vec3 w = m.head<3>(), v = m.tail<3>();
  Vec6 out;
  out << w.cross(f.head<3>()) + v.cross(f.tail<3>()), w.cross(f.tail<3>());
  return out;
}

// A Plücker transform X_BA, stored as (E = R_BA, r = p_AB in A coordinates).
struct Transform {
  Mat3 E = Mat3::Identity();
  Vec3 r = Vec3::Zero();

  static Transform identity() { return {}; }

  // X_BA m_A: a motion vector in B coordinates.
  Vec6 apply(const Vec6& m) const {
    const Vec3 w = m.head<3>(), v = m.tail<3>();
    Vec6 out;
    out << E * w, E * (v - r.cross(w));
    return out;
  }
  // X_BA^T f_B: a force vector in A coordinates (the dual map, RBDA 2.25).
  Vec6 apply_transpose_force(const Vec6& f) const {
    const Vec3 n = E.transpose() * f.head<3>(), fl = E.transpose() * f.tail<3>();
    Vec6 out;
    out << n + r.cross(fl), fl;
    return out;
  }
  // X_AB = X_BA^-1.
  Transform inverse() const { return {E.transpose(), -(E * r)}; }
  // X_CA = X_CB * X_BA  (this = X_CB).
  Transform operator*(const Transform& X_BA) const { return {E * X_BA.E, X_BA.r + X_BA.E.transpose() * r}; }
  // The 6x6 motion-transform matrix.
  Mat6 matrix() const {
    Mat6 X = Mat6::Zero();
    X.topLeftCorner<3, 3>() = E;
    X.bottomRightCorner<3, 3>() = E;
    X.bottomLeftCorner<3, 3>() = -E * skew(r);
    return X;
  }
  // A point given in A coordinates, expressed in B coordinates.
  Vec3 point(const Vec3& p_A) const { return E * (p_A - r); }
};

// Rigid-body inertia: mass m, centre of mass c and rotational inertia Ic about the centre of mass,
// both in the body frame.
struct RigidInertia {
  double m = 0.0;
  Vec3 c = Vec3::Zero();
  Mat3 Ic = Mat3::Zero();

  // The 6x6 spatial inertia about the frame origin (RBDA 2.63).
  Mat6 matrix() const {
    const Mat3 cx = skew(c);
    Mat6 I;
    I.topLeftCorner<3, 3>() = Ic + m * cx * cx.transpose();
    I.topRightCorner<3, 3>() = m * cx;
    I.bottomLeftCorner<3, 3>() = m * cx.transpose();
    I.bottomRightCorner<3, 3>() = m * Mat3::Identity();
    return I;
  }
};

// I_A = X_BA^T I_B X_BA: an inertia given in B coordinates, expressed in A coordinates.
inline Mat6 transform_inertia_to_parent(const Transform& X_BA, const Mat6& I_B) {
  const Mat6 X = X_BA.matrix();
  return X.transpose() * I_B * X;
}

// Rotation about a unit axis by angle (right-handed): R such that p_A = R p_B for a frame B
// rotated by +angle about axis relative to A.
inline Mat3 axis_angle(const Vec3& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

}  // namespace qmp::kernels::spatial
