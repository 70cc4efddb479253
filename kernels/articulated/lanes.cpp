// The ABA in float over kLanes instances. One line per Featherstone equation (RBDA table 7.1);
// the 6-D quantities are spelled out as 3-D blocks so that products with the structural zeros of
// S, of the velocity-product terms and of the projected inertias are never formed.
//
// ISO C++ mode turns floating-point contraction off; in this file a*b+c should be one FMA.
#pragma GCC optimize("fp-contract=fast")

#include "kernels/articulated/lanes.hpp"

#include <cassert>
#include <numbers>
#include <stdexcept>
#include <string>

namespace qmp::kernels {

namespace {

using L = Lanes;

struct V3 {
  L x, y, z;
};
// Row-major 3x3.
struct M3 {
  L m[9];
};

inline V3 cross(const V3& a, const V3& b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline V3 add(const V3& a, const V3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 sub(const V3& a, const V3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline L dot(const V3& a, const V3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 mul(const M3& E, const V3& v) {
  return {E.m[0] * v.x + E.m[1] * v.y + E.m[2] * v.z, E.m[3] * v.x + E.m[4] * v.y + E.m[5] * v.z,
          E.m[6] * v.x + E.m[7] * v.y + E.m[8] * v.z};
}
inline V3 mul_t(const M3& E, const V3& v) {  // E^T v
  return {E.m[0] * v.x + E.m[3] * v.y + E.m[6] * v.z, E.m[1] * v.x + E.m[4] * v.y + E.m[7] * v.z,
          E.m[2] * v.x + E.m[5] * v.y + E.m[8] * v.z};
}
// E^T A E for a 3x3 block A.
inline M3 congruence(const M3& E, const M3& A) {
  M3 T, out;  // T = A E
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) T.m[3 * i + j] = A.m[3 * i] * E.m[j] + A.m[3 * i + 1] * E.m[3 + j] + A.m[3 * i + 2] * E.m[6 + j];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.m[3 * i + j] = E.m[i] * T.m[j] + E.m[3 + i] * T.m[3 + j] + E.m[6 + i] * T.m[6 + j];
  return out;
}
// rx M (left product with the cross-product matrix of r).
inline M3 cross_left(const V3& r, const M3& M) {
  M3 o;
  for (int j = 0; j < 3; ++j) {
    o.m[j] = r.y * M.m[6 + j] - r.z * M.m[3 + j];
    o.m[3 + j] = r.z * M.m[j] - r.x * M.m[6 + j];
    o.m[6 + j] = r.x * M.m[3 + j] - r.y * M.m[j];
  }
  return o;
}
// M rx (right product with the cross-product matrix of r).
inline M3 cross_right(const M3& M, const V3& r) {
  M3 o;
  for (int i = 0; i < 3; ++i) {
    const L a = M.m[3 * i], b = M.m[3 * i + 1], c = M.m[3 * i + 2];
    o.m[3 * i] = r.z * b - r.y * c;
    o.m[3 * i + 1] = r.x * c - r.z * a;
    o.m[3 * i + 2] = r.y * a - r.x * b;
  }
  return o;
}

// A spatial motion/force vector [ang; lin].
struct S6 {
  V3 a, l;
};
// Spatial articulated inertia [A B; B^T C] (A, C symmetric), force = I * motion.
struct I6 {
  M3 A, B, C;
};

// X^T I X: an inertia in child coordinates, in parent coordinates (X = (E, r)).
inline I6 inertia_to_parent(const M3& E, const V3& r, const I6& I) {
  const M3 A1 = congruence(E, I.A), B1 = congruence(E, I.B), C1 = congruence(E, I.C);
  const M3 D1 = cross_left(r, C1);  // rx C1
  M3 B1t;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) B1t.m[3 * i + j] = B1.m[3 * j + i];
  const M3 G = cross_left(r, B1t);  // rx B1^T
  const M3 K = cross_right(D1, r);  // rx C1 rx
  I6 out;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      out.A.m[3 * i + j] = A1.m[3 * i + j] + G.m[3 * i + j] + G.m[3 * j + i] - K.m[3 * i + j];
      out.B.m[3 * i + j] = B1.m[3 * i + j] + D1.m[3 * i + j];
    }
  out.C = C1;
  return out;
}

// X m: a motion vector from parent to child coordinates.
inline S6 motion_to_child(const M3& E, const V3& r, const S6& m) { return {mul(E, m.a), mul(E, sub(m.l, cross(r, m.a)))}; }
// X^T f: a force vector from child to parent coordinates.
inline S6 force_to_parent(const M3& E, const V3& r, const S6& f) {
  const V3 fl = mul_t(E, f.l);
  return {add(mul_t(E, f.a), cross(r, fl)), fl};
}

// Component k of a 3-vector, and of the 6-vector (0..2 angular, 3..5 linear). Named members,
// not (&v.x)[k]: indexing past a member is undefined behaviour even when the layout allows it.
inline L& comp(V3& v, int k) { return k == 0 ? v.x : k == 1 ? v.y : v.z; }
inline L& comp(S6& s, int k) { return k < 3 ? comp(s.a, k) : comp(s.l, k - 3); }
// Column k of I (= I S for S = e_k).
inline S6 column(const I6& I, int k) {
  S6 c;
  if (k < 3) {
    c.a = {I.A.m[k], I.A.m[3 + k], I.A.m[6 + k]};
    c.l = {I.B.m[3 * k], I.B.m[3 * k + 1], I.B.m[3 * k + 2]};  // (B^T)(:, k) = row k of B
  } else {
    const int j = k - 3;
    c.a = {I.B.m[j], I.B.m[3 + j], I.B.m[6 + j]};
    c.l = {I.C.m[j], I.C.m[3 + j], I.C.m[6 + j]};
  }
  return c;
}
inline S6 mul(const I6& I, const S6& m) {
  S6 f;
  f.a = add(mul(I.A, m.a), mul(I.B, m.l));
  f.l = add(mul_t(I.B, m.a), mul(I.C, m.l));
  return f;
}

struct LinkScratch {
  M3 E;     // R_LP(q) of X_i
  V3 r;     // p_PL(q)
  S6 v, c, pA, U, a;
  I6 IA;
  L Dinv, u;
};

}  // namespace

void lanes_sincos(Lanes x, Lanes& s, Lanes& c) {
  const L magic = lanes_splat(12582912.0f);  // 1.5 * 2^23: adding it rounds to an integer
  const L kf = (x * (2.0f / std::numbers::pi_v<float>) + magic) - magic;
  const LanesI k = __builtin_convertvector(kf, LanesI);
  // pi/2 in three parts; the first two have short mantissas so k * part is exact for |k| < 2^12
  // whether or not the compiler contracts to FMA.
  L r = x - kf * 1.5703125f;
  r = r - kf * 4.837512969970703125e-4f;
  r = r - kf * 7.54978995489188216e-8f;
  const L r2 = r * r;
  const L sp = r + r * r2 * (-1.6666654611e-1f + r2 * (8.3321608736e-3f + r2 * -1.9515295891e-4f));
  const L cp = 1.0f - 0.5f * r2 + r2 * r2 * (4.166664568298827e-2f + r2 * (-1.388731625493765e-3f + r2 * 2.443315711809948e-5f));
  const LanesI swap = (k & 1) != 0;
  const L s0 = swap ? cp : sp, c0 = swap ? sp : cp;
  s = ((k & 2) != 0) ? -s0 : s0;
  c = (((k + 1) & 2) != 0) ? -c0 : c0;
}

LanesModel::LanesModel(const ArticulatedModel& model) : nlink(model.nlink) {
  if (nlink > kMaxLanesLinks)
    throw std::invalid_argument("LanesModel: " + std::to_string(nlink) + " links, at most " +
                                std::to_string(kMaxLanesLinks) + " supported");
  for (int i = 0; i < nlink; ++i) {
    parent.push_back(model.parent[i]);
    hinge.push_back(model.joint_type[i] == JointType::kHinge);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) E_tree.push_back(static_cast<float>(model.X_tree[i].E(r, c)));
    for (int k = 0; k < 3; ++k) r_tree.push_back(static_cast<float>(model.X_tree[i].r[k]));
    qpos0.push_back(static_cast<float>(model.qpos0[i]));
    const spatial::RigidInertia& I = model.inertia[i];
    mass.push_back(static_cast<float>(I.m));
    for (int k = 0; k < 3; ++k) com.push_back(static_cast<float>(I.c[k]));
    const spatial::Mat3 Io = I.Ic + I.m * (I.c.squaredNorm() * spatial::Mat3::Identity() - I.c * I.c.transpose());
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) I_o.push_back(static_cast<float>(Io(r, c)));
    armature.push_back(static_cast<float>(model.armature[i]));
  }
  for (int k = 0; k < 3; ++k) gravity[k] = static_cast<float>(model.gravity[k]);
}

namespace {
// X_i(q) = X_J(q) X_tree: for a hinge E = Rz(theta)^T E_tree, r = r_tree; for a slide
// E = E_tree, r = r_tree + theta * (row 2 of E_tree).
inline void joint_frame(const LanesModel& m, int i, L theta, M3& E, V3& r) {
  const float* Et = &m.E_tree[9 * i];
  const float* rt = &m.r_tree[3 * i];
  if (m.hinge[i]) {
    L s, c;
    lanes_sincos(theta, s, c);
    for (int j = 0; j < 3; ++j) {
      E.m[j] = c * Et[j] + s * Et[3 + j];
      E.m[3 + j] = c * Et[3 + j] - s * Et[j];
      E.m[6 + j] = lanes_splat(Et[6 + j]);
    }
    r = {lanes_splat(rt[0]), lanes_splat(rt[1]), lanes_splat(rt[2])};
  } else {
    for (int j = 0; j < 9; ++j) E.m[j] = lanes_splat(Et[j]);
    r = {rt[0] + theta * Et[6], rt[1] + theta * Et[7], rt[2] + theta * Et[8]};
  }
}
}  // namespace

void aba_lanes(const LanesModel& m, const float* q, const float* qvel, const float* tau, float* qacc, size_t stride,
               const float* extra_diag, float* kinetic) {
  const int n = m.nlink;
  assert(n <= kMaxLanesLinks);
  LinkScratch s[kMaxLanesLinks];
  L ke = {};

  // Pass 1, root to leaves: v_i = X_i v_p + S qd_i;  c_i = v_i x S qd_i;  p_i = v_i x* I_i v_i.
  for (int i = 0; i < n; ++i) {
    LinkScratch& b = s[i];
    const int p = m.parent[i];
    const L qd = lanes_load(qvel + i * stride);
    joint_frame(m, i, lanes_load(q + i * stride) - m.qpos0[i], b.E, b.r);
    b.v = p < 0 ? S6{} : motion_to_child(b.E, b.r, s[p].v);
    const int k = m.hinge[i] ? 2 : 5;
    comp(b.v, k) += qd;
    const V3& w = b.v.a;
    if (m.hinge[i])
      b.c = {{w.y * qd, -w.x * qd, L{}}, {b.v.l.y * qd, -b.v.l.x * qd, L{}}};
    else
      b.c = {V3{L{}, L{}, L{}}, V3{w.y * qd, -w.x * qd, L{}}};
    // Rigid-body inertia about the link origin: [I_o, m cx; m cx^T, m 1].
    const float mass = m.mass[i];
    const V3 mc = {lanes_splat(mass * m.com[3 * i]), lanes_splat(mass * m.com[3 * i + 1]), lanes_splat(mass * m.com[3 * i + 2])};
    for (int j = 0; j < 9; ++j) b.IA.A.m[j] = lanes_splat(m.I_o[9 * i + j]);
    b.IA.B = {{L{}, -mc.z, mc.y, mc.z, L{}, -mc.x, -mc.y, mc.x, L{}}};
    b.IA.C = {{lanes_splat(mass), L{}, L{}, L{}, lanes_splat(mass), L{}, L{}, L{}, lanes_splat(mass)}};
    // h = I v = [I_o w + mc x v; m v - mc x w]
    const S6 h = {add(mul(b.IA.A, w), cross(mc, b.v.l)), sub(V3{mass * b.v.l.x, mass * b.v.l.y, mass * b.v.l.z}, cross(mc, w))};
    b.pA = {add(cross(w, h.a), cross(b.v.l, h.l)), cross(w, h.l)};
    ke += 0.5f * (dot(w, h.a) + dot(b.v.l, h.l));
  }

  // Pass 2, leaves to root: U = I^A S; D = S^T U; u = tau - S^T p^A; project and hand to the parent.
  for (int i = n - 1; i >= 0; --i) {
    LinkScratch& b = s[i];
    const int k = m.hinge[i] ? 2 : 5;
    b.U = column(b.IA, k);
    const L D = comp(b.U, k) + (m.armature[i] + (extra_diag ? extra_diag[i] : 0.0f));
    b.Dinv = 1.0f / D;
    b.u = lanes_load(tau + i * stride) - comp(b.pA, k);
    const int p = m.parent[i];
    if (p < 0) continue;
    // I^a = I^A - U D^-1 U^T;  p^a = p^A + I^a c + U D^-1 u
    const S6 UD = {{b.U.a.x * b.Dinv, b.U.a.y * b.Dinv, b.U.a.z * b.Dinv}, {b.U.l.x * b.Dinv, b.U.l.y * b.Dinv, b.U.l.z * b.Dinv}};
    I6 Ia = b.IA;
    const L Ua[3] = {b.U.a.x, b.U.a.y, b.U.a.z}, Ul[3] = {b.U.l.x, b.U.l.y, b.U.l.z};
    const L Da[3] = {UD.a.x, UD.a.y, UD.a.z}, Dl[3] = {UD.l.x, UD.l.y, UD.l.z};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        Ia.A.m[3 * r + c] -= Da[r] * Ua[c];
        Ia.B.m[3 * r + c] -= Da[r] * Ul[c];
        Ia.C.m[3 * r + c] -= Dl[r] * Ul[c];
      }
    const L Duu = b.Dinv * b.u;
    S6 pa = mul(Ia, b.c);
    pa.a = {pa.a.x + b.pA.a.x + b.U.a.x * Duu, pa.a.y + b.pA.a.y + b.U.a.y * Duu, pa.a.z + b.pA.a.z + b.U.a.z * Duu};
    pa.l = {pa.l.x + b.pA.l.x + b.U.l.x * Duu, pa.l.y + b.pA.l.y + b.U.l.y * Duu, pa.l.z + b.pA.l.z + b.U.l.z * Duu};
    const I6 Ip = inertia_to_parent(b.E, b.r, Ia);
    LinkScratch& P = s[p];
    for (int j = 0; j < 9; ++j) {
      P.IA.A.m[j] += Ip.A.m[j];
      P.IA.B.m[j] += Ip.B.m[j];
      P.IA.C.m[j] += Ip.C.m[j];
    }
    const S6 fp = force_to_parent(b.E, b.r, pa);
    P.pA.a = add(P.pA.a, fp.a);
    P.pA.l = add(P.pA.l, fp.l);
  }

  // Pass 3, root to leaves: a' = X_i a_p + c_i;  qdd = D^-1 (u - U^T a');  a_i = a' + S qdd.
  const S6 a0 = {{}, {lanes_splat(-m.gravity[0]), lanes_splat(-m.gravity[1]), lanes_splat(-m.gravity[2])}};
  for (int i = 0; i < n; ++i) {
    LinkScratch& b = s[i];
    const int p = m.parent[i];
    S6 a = motion_to_child(b.E, b.r, p < 0 ? a0 : s[p].a);
    a.a = add(a.a, b.c.a);
    a.l = add(a.l, b.c.l);
    const L qdd = b.Dinv * (b.u - (dot(b.U.a, a.a) + dot(b.U.l, a.l)));
    comp(a, m.hinge[i] ? 2 : 5) += qdd;
    b.a = a;
    lanes_store(qacc + i * stride, qdd);
  }
  if (kinetic) lanes_store(kinetic, ke);
}

void bias_lanes(const LanesModel& m, const float* q, const float* qvel, float* bias, size_t stride, float* kinetic) {
  const int n = m.nlink;
  assert(n <= kMaxLanesLinks);
  struct Link {
    M3 E;
    V3 r;
    S6 v, a, f;
  };
  Link s[kMaxLanesLinks];
  L ke = {};
  const S6 a0 = {{}, {lanes_splat(-m.gravity[0]), lanes_splat(-m.gravity[1]), lanes_splat(-m.gravity[2])}};
  // Pass 1, root to leaves: v_i = X_i v_p + S qd_i;  a_i = X_i a_p + v_i x S qd_i (qdd = 0,
  // gravity as the base's acceleration);  f_i = I_i a_i + v_i x* I_i v_i.
  for (int i = 0; i < n; ++i) {
    Link& b = s[i];
    const int p = m.parent[i];
    const L qd = lanes_load(qvel + i * stride);
    joint_frame(m, i, lanes_load(q + i * stride) - m.qpos0[i], b.E, b.r);
    b.v = p < 0 ? S6{} : motion_to_child(b.E, b.r, s[p].v);
    b.a = motion_to_child(b.E, b.r, p < 0 ? a0 : s[p].a);
    comp(b.v, m.hinge[i] ? 2 : 5) += qd;
    const V3& w = b.v.a;
    if (m.hinge[i]) {
      b.a.a = add(b.a.a, V3{w.y * qd, -w.x * qd, L{}});
      b.a.l = add(b.a.l, V3{b.v.l.y * qd, -b.v.l.x * qd, L{}});
    } else {
      b.a.l = add(b.a.l, V3{w.y * qd, -w.x * qd, L{}});
    }
    // I x = [I_o x_a + mc x x_l; m x_l - mc x x_a] (inertia about the link origin).
    const float mass = m.mass[i];
    const V3 mc = {lanes_splat(mass * m.com[3 * i]), lanes_splat(mass * m.com[3 * i + 1]), lanes_splat(mass * m.com[3 * i + 2])};
    M3 Io;
    for (int j = 0; j < 9; ++j) Io.m[j] = lanes_splat(m.I_o[9 * i + j]);
    const S6 h = {add(mul(Io, w), cross(mc, b.v.l)), sub(V3{mass * b.v.l.x, mass * b.v.l.y, mass * b.v.l.z}, cross(mc, w))};
    const S6 Ia = {add(mul(Io, b.a.a), cross(mc, b.a.l)),
                   sub(V3{mass * b.a.l.x, mass * b.a.l.y, mass * b.a.l.z}, cross(mc, b.a.a))};
    b.f = {add(Ia.a, add(cross(w, h.a), cross(b.v.l, h.l))), add(Ia.l, cross(w, h.l))};
    ke += 0.5f * (dot(w, h.a) + dot(b.v.l, h.l));
  }
  // Pass 2, leaves to root: bias_i = S^T f_i;  f_p += X_i^T f_i.
  for (int i = n - 1; i >= 0; --i) {
    Link& b = s[i];
    lanes_store(bias + i * stride, comp(b.f, m.hinge[i] ? 2 : 5));
    const int p = m.parent[i];
    if (p < 0) continue;
    const S6 fp = force_to_parent(b.E, b.r, b.f);
    s[p].f.a = add(s[p].f.a, fp.a);
    s[p].f.l = add(s[p].f.l, fp.l);
  }
  if (kinetic) lanes_store(kinetic, ke);
}

void link_frames_lanes(const LanesModel& m, const float* q, size_t stride, const float* root_offset,
                       const int* root_group, LinkFramesLanes& out) {
  const int n = m.nlink;
  assert(n <= kMaxLanesLinks);
  for (int i = 0; i < n; ++i) {
    M3 E;
    V3 r;
    joint_frame(m, i, lanes_load(q + i * stride) - m.qpos0[i], E, r);
    const int p = m.parent[i];
    L* R = out.R_LW[i];
    L* x = out.p_WL[i];
    if (p < 0) {
      for (int j = 0; j < 9; ++j) R[j] = E.m[j];
      x[0] = r.x, x[1] = r.y, x[2] = r.z;
      if (root_offset && root_group && root_group[i] >= 0)
        for (int k = 0; k < 3; ++k) x[k] += lanes_load(root_offset + (3 * root_group[i] + k) * stride);
    } else {
      // X_LW = X_i X_PW:  E = E_i E_PW;  p_WL = p_WP + E_PW^T r
      const L* RP = out.R_LW[p];
      const L* xp = out.p_WL[p];
      for (int a = 0; a < 3; ++a)
        for (int c = 0; c < 3; ++c) R[3 * a + c] = E.m[3 * a] * RP[c] + E.m[3 * a + 1] * RP[3 + c] + E.m[3 * a + 2] * RP[6 + c];
      x[0] = xp[0] + (RP[0] * r.x + RP[3] * r.y + RP[6] * r.z);
      x[1] = xp[1] + (RP[1] * r.x + RP[4] * r.y + RP[7] * r.z);
      x[2] = xp[2] + (RP[2] * r.x + RP[5] * r.y + RP[8] * r.z);
    }
  }
}

void site_positions_lanes(const LanesModel& m, const ArticulatedModel& model, const float* q, size_t stride,
                          float* site_xpos, const float* top_offset) {
  LinkFramesLanes f;
  link_frames_lanes(m, q, stride, top_offset, top_offset ? model.link_top.data() : nullptr, f);
  for (int st = 0; st < model.nsite; ++st) {
    const int l = model.site_link[st];
    const V3 ps = {lanes_splat(static_cast<float>(model.site_pos[st][0])), lanes_splat(static_cast<float>(model.site_pos[st][1])),
                   lanes_splat(static_cast<float>(model.site_pos[st][2]))};
    V3 x = ps;
    if (l < 0 && top_offset && model.site_top[st] >= 0) {
      const float* o = top_offset + 3 * model.site_top[st] * stride;
      x = {x.x + lanes_load(o), x.y + lanes_load(o + stride), x.z + lanes_load(o + 2 * stride)};
    }
    if (l >= 0) {
      const L* R = f.R_LW[l];
      const L* p = f.p_WL[l];
      x = {p[0] + (R[0] * ps.x + R[3] * ps.y + R[6] * ps.z), p[1] + (R[1] * ps.x + R[4] * ps.y + R[7] * ps.z),
           p[2] + (R[2] * ps.x + R[5] * ps.y + R[8] * ps.z)};
    }
    lanes_store(site_xpos + (3 * st + 0) * stride, x.x);
    lanes_store(site_xpos + (3 * st + 1) * stride, x.y);
    lanes_store(site_xpos + (3 * st + 2) * stride, x.z);
  }
}

}  // namespace qmp::kernels
