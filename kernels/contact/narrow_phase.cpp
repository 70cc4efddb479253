// The narrow phase in float over kLanes instances. Every per-lane decision is a mask and a
// select: both sides are computed, except that a path no lane of the block takes is skipped.
//
// ISO C++ mode turns floating-point contraction off; in this file a*b+c should be one FMA.
#pragma GCC optimize("fp-contract=fast")

#include "kernels/contact/narrow_phase.hpp"

#include <algorithm>
#include <stdexcept>
#include <utility>

namespace qmp::kernels::contact {

namespace {

using L = Lanes;
using M = LanesI;

struct V3 {
  L x, y, z;
};

inline L splat(float s) { return lanes_splat(s); }
inline L sel(M m, L a, L b) { return m ? a : b; }
inline V3 sel(M m, const V3& a, const V3& b) { return {m ? a.x : b.x, m ? a.y : b.y, m ? a.z : b.z}; }
inline L vmin(L a, L b) { return a < b ? a : b; }
inline L vmax(L a, L b) { return a > b ? a : b; }
inline L vabs(L a) { return a < 0.0f ? -a : a; }
inline L clamp(L x, L lo, L hi) { return vmin(vmax(x, lo), hi); }
// -fno-math-errno (CMakeLists.txt) lets this loop become one vsqrtps.
inline L vsqrt(L x) {
  L r;
  for (int i = 0; i < kLanes; ++i) r[i] = __builtin_sqrtf(x[i]);
  return r;
}
// No lane set: a path no lane takes is skipped for the whole block (results unchanged).
inline bool none(M m) {
  bool any = false;
  for (int i = 0; i < kLanes; ++i) any |= m[i] != 0;
  return !any;
}
// +1 for x >= 0, -1 below: the side of a support point; ties pick the + side.
inline L sgn(L x) { return x >= 0.0f ? splat(1.0f) : splat(-1.0f); }
// As sgn, but 0 for |x| < 1e-5: the centre of an edge or face that is (nearly) tied.
inline L sgn_dz(L x) { return x > 1e-5f ? splat(1.0f) : (x < -1e-5f ? splat(-1.0f) : splat(0.0f)); }

inline V3 add(const V3& a, const V3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 sub(const V3& a, const V3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 mul(const V3& a, L s) { return {a.x * s, a.y * s, a.z * s}; }
inline V3 fma3(const V3& a, const V3& d, L s) { return {a.x + d.x * s, a.y + d.y * s, a.z + d.z * s}; }
inline V3 neg(const V3& a) { return {-a.x, -a.y, -a.z}; }
inline L dot(const V3& a, const V3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross(const V3& a, const V3& b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }

// a*b + c with one rounding, per lane (a loop GCC turns into one vfmadd where the ISA has it).
inline L fma_exact(L a, L b, L c) {
  L r;
  for (int i = 0; i < kLanes; ++i) r[i] = __builtin_fmaf(a[i], b[i], c[i]);
  return r;
}
// a*b - c*d to within about one rounding of the result (Kahan's difference of products): the
// cross product of two nearly parallel unit axes is such a difference, and in plain float its
// direction would carry an error of 1e-7 / |a x b|.
inline L diff_of_products(L a, L b, L c, L d) {
  const L w = c * d;
  const L e = fma_exact(-c, d, w);  // the rounding error of w
  return fma_exact(a, b, -w) + e;
}
inline V3 cross_accurate(const V3& a, const V3& b) {
  return {diff_of_products(a.y, b.z, a.z, b.y), diff_of_products(a.z, b.x, a.x, b.z),
          diff_of_products(a.x, b.y, a.y, b.x)};
}

inline V3 position(const PoseLanes& g) { return {g.p[0], g.p[1], g.p[2]}; }
// Column k of R_WG: the geom's axis k in world.
inline V3 axis(const PoseLanes& g, int k) { return {g.R[k], g.R[3 + k], g.R[6 + k]}; }
// R_WG^T (x - p): a world point in geom coordinates.
inline V3 to_local(const PoseLanes& g, const V3& x) {
  const V3 d = sub(x, position(g));
  return {dot(axis(g, 0), d), dot(axis(g, 1), d), dot(axis(g, 2), d)};
}
// R_WG v: a geom-frame direction in world.
inline V3 rotate(const PoseLanes& g, const V3& v) {
  return {g.R[0] * v.x + g.R[1] * v.y + g.R[2] * v.z, g.R[3] * v.x + g.R[4] * v.y + g.R[5] * v.z,
          g.R[6] * v.x + g.R[7] * v.y + g.R[8] * v.z};
}

inline ContactLanes make_contact(L dist, const V3& pos, const V3& n) {
  ContactLanes c;
  c.dist = dist;
  c.pos[0] = pos.x, c.pos[1] = pos.y, c.pos[2] = pos.z;
  c.normal[0] = n.x, c.normal[1] = n.y, c.normal[2] = n.z;
  return c;
}
inline ContactLanes flipped(ContactLanes c) {
  for (int k = 0; k < 3; ++k) c.normal[k] = -c.normal[k];
  return c;
}

// A sphere of radius r at x whose centre is at signed distance s from geom 2 along the unit n
// (from the centre toward geom 2): dist = s - r, and the midpoint of its deepest point x + r n
// and geom 2's surface point x + (s) n.
inline ContactLanes sphere_contact(const V3& x, L r, L s, const V3& n) {
  const L d = s - r;
  return make_contact(d, fma3(x, n, r + 0.5f * d), n);
}

// Signed distance of a box-frame point l from the box, and the unit box-frame direction n from
// l toward the box's surface point that realises it (outside: toward the closest point; inside,
// or within 1e-6 m of the surface where that direction is rounding noise: minus the outward
// normal of the face of least penetration, x first on ties).
inline void point_box(const V3& l, const float h[3], L& s, V3& n) {
  const V3 q = {clamp(l.x, splat(-h[0]), splat(h[0])), clamp(l.y, splat(-h[1]), splat(h[1])),
                clamp(l.z, splat(-h[2]), splat(h[2]))};
  const V3 r = sub(q, l);
  const L out = vsqrt(dot(r, r));
  const L px = vabs(l.x) - h[0], py = vabs(l.y) - h[1], pz = vabs(l.z) - h[2];
  const L g = vmax(px, vmax(py, pz));
  const M kx = (px >= py) & (px >= pz), ky = ~kx & (py >= pz), kz = ~kx & ~ky;
  const L zero = splat(0.0f);
  const V3 n_face = {sel(kx, -sgn(l.x), zero), sel(ky, -sgn(l.y), zero), sel(kz, -sgn(l.z), zero)};
  const M inside = out < 1e-6f;
  const L inv = 1.0f / vmax(out, splat(1e-30f));
  s = sel(inside, g, out);
  n = sel(inside, n_face, mul(r, inv));
}

// The parameter t in [0, 1] of the point of the box-frame segment a + t d closest to the box
// (half-sizes h), in closed form. f(t) = sum_k o_k(t)^2, o_k the part of coordinate k outside
// [-h_k, h_k], is convex and C1, and g = f'/2 = sum_k d_k o_k is nondecreasing and linear between
// the <= 6 breakpoints where a coordinate crosses a face plane. With g sampled at the breakpoints
// and the ends, no breakpoint lies strictly between the last sample with g <= 0 and the first
// with g >= 0, so the root is one linear interpolation between those two. Where the segment
// meets the box, g is 0 on the meeting interval and t lands in it (f = 0: the SAT path takes over).
inline L segment_box_g(const V3& a, const V3& d, L t, const float h[3]) {
  const V3 x = fma3(a, d, t);
  const L ox = x.x - clamp(x.x, splat(-h[0]), splat(h[0]));
  const L oy = x.y - clamp(x.y, splat(-h[1]), splat(h[1]));
  const L oz = x.z - clamp(x.z, splat(-h[2]), splat(h[2]));
  return d.x * ox + d.y * oy + d.z * oz;
}
inline L segment_box_param(const V3& a, const V3& d, const float h[3]) {
  const L zero = splat(0.0f), one = splat(1.0f);
  L lo = zero, g_lo = segment_box_g(a, d, zero, h);
  L hi = one, g_hi = segment_box_g(a, d, one, h);
  const L ac[3] = {a.x, a.y, a.z}, dc[3] = {d.x, d.y, d.z};
  for (int k = 0; k < 3; ++k) {
    const M moves = vabs(dc[k]) > 1e-30f;  // a coordinate that does not move has no breakpoint
    const L inv = 1.0f / sel(moves, dc[k], one);
    for (float side : {-1.0f, 1.0f}) {
      const L b = sel(moves, clamp((side * h[k] - ac[k]) * inv, zero, one), zero);
      const L g = segment_box_g(a, d, b, h);
      const M to_lo = (g <= 0.0f) & (b > lo), to_hi = (g >= 0.0f) & (b < hi);
      lo = sel(to_lo, b, lo), g_lo = sel(to_lo, g, g_lo);
      hi = sel(to_hi, b, hi), g_hi = sel(to_hi, g, g_hi);
    }
  }
  // g(0) >= 0: hi = 0 and t = lo = 0; g(1) <= 0: lo = 1 = t. Otherwise g_lo <= 0 <= g_hi.
  const L den = g_hi - g_lo;
  const L t = lo - g_lo * (hi - lo) / sel(den > 0.0f, den, one);
  return clamp(sel(den > 0.0f, t, lo), zero, one);
}

// Golden-section search for the minimum of a convex (so unimodal) f on [0, 1]: each step keeps
// the part of the bracket holding the smaller of two interior values and evaluates one new
// point. After n steps the bracket is 0.618^n wide (30 steps: 5e-7); returns the better point.
// 0.618^30 = 5e-7 of the segment: the closed-form step that follows each search is exact once
// the search has found the right piece, and a search that has not is within 5e-7 of the length
// of the minimum in t, so within about that much in distance.
inline constexpr int kGoldenSteps = 30;
template <class F>
inline L golden_min(F f, int steps) {
  const float rho = 0.6180339887f;
  L a = splat(0.0f), b = splat(1.0f);
  L x1 = splat(1.0f - rho), x2 = splat(rho);
  L f1 = f(x1), f2 = f(x2);
  for (int it = 0; it < steps; ++it) {
    const M left = f1 < f2;  // the minimum is in [a, x2], else in [x1, b]
    const L na = sel(left, a, x1), nb = sel(left, x2, b);
    const L x_new = sel(left, nb - rho * (nb - na), na + rho * (nb - na));
    const L f_new = f(x_new);
    const L nx1 = sel(left, x_new, x2), nf1 = sel(left, f_new, f2);
    const L nx2 = sel(left, x1, x_new), nf2 = sel(left, f1, f_new);
    a = na, b = nb, x1 = nx1, f1 = nf1, x2 = nx2, f2 = nf2;
  }
  return sel(f1 < f2, x1, x2);
}

// Whether to take a closed-form step t -> t_new after a golden search on f (a squared distance
// |v|^2, >= 0 where the step applies): near the minimum f is flat and its float values are noise
// (about 2 |v| times a coordinate's rounding, 1e-7 m within a metre or two of the origin), so
// "not worse" means within 1e-6 |v|. A step computed on the wrong piece of f lands where f
// (evaluated exactly, clamps and all) is clearly worse, and is refused.
inline M refine_ok(L f_t, L f_new) { return f_new <= f_t + 1e-6f * vsqrt(f_t) + 1e-14f; }

// The segment point closest to x: parameter in [0, 1] along a + t d.
inline L segment_param(const V3& a, const V3& d, const V3& x) {
  const L dd = dot(d, d);
  return clamp(dot(sub(x, a), d) / vmax(dd, splat(1e-30f)), splat(0.0f), splat(1.0f));
}

// Closest points of segments p1 + s d1 and p2 + t d2 (Ericson, Real-Time Collision Detection
// 5.1.9), for segments known not to be near-parallel (box-box edge axes): parallel ones get s = 0
// and stay exact in distance but not unique in position.
inline void segment_segment(const V3& p1, const V3& d1, const V3& p2, const V3& d2, V3& c1, V3& c2) {
  const V3 r = sub(p1, p2);
  const L a = dot(d1, d1), e = dot(d2, d2), f = dot(d2, r), c = dot(d1, r), b = dot(d1, d2);
  const L denom = a * e - b * b;
  const L zero = splat(0.0f), one = splat(1.0f), tiny = splat(1e-30f);
  L s = sel(denom > 1e-12f * a * e, clamp((b * f - c * e) / vmax(denom, tiny), zero, one), zero);
  L t = (b * s + f) / vmax(e, tiny);
  // t outside [0, 1]: clamp it and recompute s for the clamped t.
  const L tc = clamp(t, zero, one);
  s = sel(t != tc, clamp((b * tc - c) / vmax(a, tiny), zero, one), s);
  c1 = fma3(p1, d1, s);
  c2 = fma3(p2, d2, tc);
}

// Box with centre c, axes ax[3] (world), half-sizes h: its support point in direction n and its
// support value dot(n, support). sgn_dz: the centre of a tied edge or face.
inline V3 support_box(const V3& c, const V3 ax[3], const float h[3], const V3& n, bool centre_ties) {
  V3 s = c;
  for (int k = 0; k < 3; ++k) {
    const L dk = dot(n, ax[k]);
    s = fma3(s, ax[k], (centre_ties ? sgn_dz(dk) : sgn(dk)) * h[k]);
  }
  return s;
}
// The point of the box (centre c, axes ax, half-sizes h) closest to x.
inline V3 clamp_into_box(const V3& c, const V3 ax[3], const float h[3], const V3& x) {
  const V3 d = sub(x, c);
  V3 q = c;
  for (int k = 0; k < 3; ++k) q = fma3(q, ax[k], clamp(dot(ax[k], d), splat(-h[k]), splat(h[k])));
  return q;
}
inline L support_value(const V3& c, const V3 ax[3], const float h[3], const V3& n) {
  return dot(n, c) + vabs(dot(n, ax[0])) * h[0] + vabs(dot(n, ax[1])) * h[1] + vabs(dot(n, ax[2])) * h[2];
}

}  // namespace

ContactLanes collide_plane_sphere(const PoseLanes& plane, const PoseLanes& s, float radius) {
  const V3 n = axis(plane, 2), c = position(s);
  const L h = dot(n, sub(c, position(plane)));
  // The sphere's deepest point is c - r n; geom 2 (the sphere) separates along +n.
  const L d = h - radius;
  return make_contact(d, fma3(c, n, -(radius + 0.5f * d)), n);
}

ContactLanes collide_plane_capsule(const PoseLanes& plane, const PoseLanes& c, float radius, float half_length) {
  const V3 n = axis(plane, 2), z = axis(c, 2), o = position(plane);
  const V3 e0 = fma3(position(c), z, splat(-half_length)), e1 = fma3(position(c), z, splat(half_length));
  const L h0 = dot(n, sub(e0, o)), h1 = dot(n, sub(e1, o));
  const M first = h0 <= h1;
  const V3 e = sel(first, e0, e1);
  const L d = sel(first, h0, h1) - radius;
  return make_contact(d, fma3(e, n, -(radius + 0.5f * d)), n);
}

ContactLanes collide_plane_box(const PoseLanes& plane, const PoseLanes& b, const float half[3]) {
  const V3 n = axis(plane, 2), c = position(b);
  const V3 ax[3] = {axis(b, 0), axis(b, 1), axis(b, 2)};
  // Deepest vertex: the support in -n; its height above the plane is dist.
  const L d = dot(n, sub(c, position(plane))) - (support_value(c, ax, half, n) - dot(n, c));
  const V3 v = support_box(c, ax, half, neg(n), true);
  // Put the (possibly face-centred) point at height d/2 exactly.
  const L hv = dot(n, sub(v, position(plane)));
  return make_contact(d, fma3(v, n, 0.5f * d - hv), n);
}

ContactLanes collide_sphere_sphere(const PoseLanes& s1, float r1, const PoseLanes& s2, float r2) {
  const V3 c1 = position(s1), c2 = position(s2);
  const V3 v = sub(c2, c1);
  const L len = vsqrt(dot(v, v));
  const M apart = len > 1e-12f;
  const L inv = 1.0f / vmax(len, splat(1e-30f));
  const V3 n = sel(apart, mul(v, inv), V3{splat(0.0f), splat(0.0f), splat(1.0f)});
  return sphere_contact(c1, splat(r1), len - r2, n);
}

ContactLanes collide_sphere_capsule(const PoseLanes& s, float radius, const PoseLanes& c, float c_radius,
                                    float c_half_length) {
  const V3 z = axis(c, 2);
  const V3 a = fma3(position(c), z, splat(-c_half_length));
  const V3 d = mul(z, splat(2.0f * c_half_length));
  const V3 x = position(s);
  const V3 q = fma3(a, d, segment_param(a, d, x));
  const V3 v = sub(q, x);
  const L len = vsqrt(dot(v, v));
  const M apart = len > 1e-12f;
  const L inv = 1.0f / vmax(len, splat(1e-30f));
  // Concentric: any direction normal to the axis; the capsule's x axis.
  const V3 n = sel(apart, mul(v, inv), axis(c, 0));
  return sphere_contact(x, splat(radius), len - c_radius, n);
}

ContactLanes collide_sphere_box(const PoseLanes& s, float radius, const PoseLanes& b, const float half[3]) {
  const V3 x = position(s);
  L sd;
  V3 n_local;
  point_box(to_local(b, x), half, sd, n_local);
  return sphere_contact(x, splat(radius), sd, rotate(b, n_local));
}

ContactLanes collide_capsule_capsule(const PoseLanes& c1, float r1, float half_length1, const PoseLanes& c2,
                                     float r2, float half_length2) {
  const V3 z1 = axis(c1, 2), z2 = axis(c2, 2);
  const V3 a1 = fma3(position(c1), z1, splat(-half_length1)), d1 = mul(z1, splat(2.0f * half_length1));
  const V3 a2 = fma3(position(c2), z2, splat(-half_length2)), d2 = mul(z2, splat(2.0f * half_length2));
  // Squared distance from a1 + t d1 to segment 2: convex in t.
  auto f = [&](L t) {
    const V3 x = fma3(a1, d1, t);
    const V3 q = fma3(a2, d2, segment_param(a2, d2, x));
    const V3 v = sub(q, x);
    return dot(v, v);
  };
  L t = golden_min(f, kGoldenSteps);
  // The search pins the distance but, the function being flat at its minimum, t only to about
  // sqrt(rounding). On the piece of f it ended on, f is a quadratic in t (segment 2's point
  // interior: distance to its line; clamped: distance to that end), whose minimum is one step
  // away; the step is kept where it does not make f worse (twice: the first may change piece).
  // Then two alternating projections (each can only shorten the pair) make the pair mutually
  // closest.
  for (int pass = 0; pass < 2; ++pass) {
    const V3 x0 = fma3(a1, d1, t);
    const L u = segment_param(a2, d2, x0);
    const M interior = (u > 0.0f) & (u < 1.0f);
    const L k2 = vmax(dot(d2, d2), splat(1e-30f));
    const V3 w = sub(a1, a2);
    const V3 pw = fma3(w, d2, -dot(w, d2) / k2), pd = fma3(d1, d2, -dot(d1, d2) / k2);
    const L t_int = -dot(pw, pd) / vmax(dot(pd, pd), splat(1e-30f));
    const L t_end = -dot(sub(a1, fma3(a2, d2, u)), d1) / vmax(dot(d1, d1), splat(1e-30f));
    const L t_new = clamp(sel(interior, t_int, t_end), splat(0.0f), splat(1.0f));
    t = sel(refine_ok(f(t), f(t_new)), t_new, t);
  }
  V3 x = fma3(a1, d1, t);
  V3 q = fma3(a2, d2, segment_param(a2, d2, x));
  for (int it = 0; it < 2; ++it) {
    x = fma3(a1, d1, segment_param(a1, d1, q));
    q = fma3(a2, d2, segment_param(a2, d2, x));
  }
  const V3 v = sub(q, x);
  const L len = vsqrt(dot(v, v));
  const M apart = len > 1e-12f;
  const L inv = 1.0f / vmax(len, splat(1e-30f));
  // Crossing axes: their common normal (or, parallel and coincident, capsule 1's x axis).
  const V3 cr = cross(z1, z2);
  const L crl = vsqrt(dot(cr, cr));
  const V3 n_touch = sel(crl > 1e-6f, mul(cr, 1.0f / vmax(crl, splat(1e-30f))), axis(c1, 0));
  const V3 n = sel(apart, mul(v, inv), n_touch);
  return sphere_contact(x, splat(r1), len - r2, n);
}

ContactLanes collide_capsule_box(const PoseLanes& c, float radius, float half_length, const PoseLanes& b,
                                 const float half[3]) {
  const L zero = splat(0.0f);
  const V3 z = axis(c, 2);
  // The segment in box coordinates: centre cl, unit direction zl, a + t d for t in [0, 1].
  const V3 cl = to_local(b, position(c));
  const V3 zl = {dot(axis(b, 0), z), dot(axis(b, 1), z), dot(axis(b, 2), z)};
  const V3 a = fma3(cl, zl, splat(-half_length)), d = mul(zl, splat(2.0f * half_length));
  const V3 hv = {splat(half[0]), splat(half[1]), splat(half[2])};
  auto clamp_box = [&](const V3& l) {
    return V3{clamp(l.x, -hv.x, hv.x), clamp(l.y, -hv.y, hv.y), clamp(l.z, -hv.z, hv.z)};
  };

  // 1. Separated: the segment point of least distance to the box (closed form below), polished
  //    by alternating projections as in capsule-capsule, so q is the box point closest to x.
  L t = segment_box_param(a, d, half);
  V3 x = fma3(a, d, t);
  V3 q = clamp_box(x);
  for (int it = 0; it < 2; ++it) {
    x = fma3(a, d, segment_param(a, d, q));
    q = clamp_box(x);
  }
  const V3 v = sub(q, x);
  const L out = vsqrt(dot(v, v));
  const V3 n_out = mul(v, 1.0f / vmax(out, splat(1e-30f)));
  const M inside = out < 1e-6f;
  const V3 pos_out = fma3(x, n_out, radius + 0.5f * (out - radius));
  if (none(inside)) return make_contact(out - radius, add(position(b), rotate(b, pos_out)), rotate(b, n_out));

  // 2. The segment touches or crosses the box (or is within 1e-6 m, where the direction above
  //    is rounding noise): its exact penetration depth by the separating axis test over the 3
  //    box faces and the 3 cross products of the segment with the box axes, as box-box.
  //    Separation along the unit u (local), u oriented from the capsule toward the box.
  auto separation = [&](const V3& u) {
    return -dot(cl, u) - (vabs(u.x) * half[0] + vabs(u.y) * half[1] + vabs(u.z) * half[2]) -
           vabs(dot(zl, u)) * half_length;
  };
  const V3 e[3] = {{splat(1.0f), zero, zero}, {zero, splat(1.0f), zero}, {zero, zero, splat(1.0f)}};
  L best = splat(-3.0e38f);
  V3 n = e[0];
  for (int k = 0; k < 3; ++k) {
    const V3 u = mul(e[k], -sgn(dot(cl, e[k])));
    const L s = separation(u);
    const M better = s > best;
    best = sel(better, s, best);
    n = sel(better, u, n);
  }
  const float edge_bias = 1e-6f * (half[0] + half[1] + half[2] + half_length);
  M edge = {};
  LanesI ke = {};
  for (int k = 0; k < 3; ++k) {
    const V3 w = cross(zl, e[k]);
    const L len2 = dot(w, w);
    const V3 u0 = mul(w, 1.0f / vsqrt(vmax(len2, splat(1e-30f))));
    const V3 u = mul(u0, -sgn(dot(cl, u0)));
    const L s = sel(len2 > 1e-6f, separation(u), splat(-3.0e38f));
    const M better = s > best + edge_bias;
    best = sel(better, s, best);
    n = sel(better, u, n);
    edge = edge | better;
    ke = better ? LanesI{} + k : ke;
  }
  // Levels along n: the segment's highest, the box's lowest; the point goes midway.
  const L level1 = dot(n, cl) + vabs(dot(zl, n)) * half_length;
  const L level2 = -(vabs(n.x) * half[0] + vabs(n.y) * half[1] + vabs(n.z) * half[2]);
  const L mid = 0.5f * (level1 + radius + level2);
  // Face axis: the segment's deepest end (its centre when within 1e-5 of parallel to the face),
  // clamped into the box. Edge axis: the closest points of the segment and the box's support edge.
  V3 lateral = clamp_box(fma3(cl, zl, sgn_dz(dot(zl, n)) * half_length));
  V3 e0 = {zero, zero, zero}, ek = e[0];
  L hk = hv.x;
  for (int k = 0; k < 3; ++k) {
    const M is_k = ke == k;
    const L nk = k == 0 ? n.x : (k == 1 ? n.y : n.z);
    const L coord = sel(is_k, zero, -sgn(nk) * half[k]);
    if (k == 0) e0.x = coord;
    if (k == 1) e0.y = coord;
    if (k == 2) e0.z = coord;
    ek = sel(is_k, e[k], ek);
    hk = sel(is_k, splat(half[k]), hk);
  }
  V3 p1, p2;
  segment_segment(a, d, fma3(e0, ek, -hk), mul(ek, 2.0f * hk), p1, p2);
  lateral = sel(edge, mul(add(p1, p2), splat(0.5f)), lateral);
  const V3 pos_in = fma3(lateral, n, mid - dot(n, lateral));

  const V3 n_local = sel(inside, n, n_out);
  const L dist = sel(inside, best, out) - radius;
  const V3 pos_local = sel(inside, pos_in, pos_out);
  const V3 pos = add(position(b), rotate(b, pos_local));
  return make_contact(dist, pos, rotate(b, n_local));
}

ContactLanes collide_box_box(const PoseLanes& b1, const float half1[3], const PoseLanes& b2, const float half2[3]) {
  const V3 c1 = position(b1), c2 = position(b2);
  const V3 A[3] = {axis(b1, 0), axis(b1, 1), axis(b1, 2)};
  const V3 B[3] = {axis(b2, 0), axis(b2, 1), axis(b2, 2)};
  const V3 C = sub(c2, c1);
  const L minus_inf = splat(-3.0e38f);

  // Separation along axis n (oriented so that box 2 is on its + side): gap between box 1's
  // support value and box 2's lowest value.
  auto separation = [&](const V3& n) {
    const L r1 = vabs(dot(n, A[0])) * half1[0] + vabs(dot(n, A[1])) * half1[1] + vabs(dot(n, A[2])) * half1[2];
    const L r2 = vabs(dot(n, B[0])) * half2[0] + vabs(dot(n, B[1])) * half2[1] + vabs(dot(n, B[2])) * half2[2];
    return dot(C, n) - r1 - r2;
  };

  // The 6 face axes, largest face first: a later one must win by face_bias, so that when two
  // parallel faces tie (face on face) the larger is the reference face and the smaller, whose
  // centre then lies on it, the incident one.
  const float sum_half = half1[0] + half1[1] + half1[2] + half2[0] + half2[1] + half2[2];
  const float face_bias = 2e-7f * sum_half;
  int order[6];
  float area[6];
  for (int k = 0; k < 6; ++k) {
    const float* h = k < 3 ? half1 : half2;
    order[k] = k;
    area[k] = h[(k + 1) % 3] * h[(k + 2) % 3];
  }
  std::stable_sort(order, order + 6, [&](int a, int b) { return area[a] > area[b]; });
  L best = minus_inf;
  V3 n = A[0];
  M face_of_1 = {};
  for (int o = 0; o < 6; ++o) {
    const int k = order[o];
    const V3 ax = k < 3 ? A[k] : B[k - 3];
    const V3 on = mul(ax, sgn(dot(C, ax)));
    const L s = separation(on);
    const M better = s > best + (o == 0 ? 0.0f : face_bias);
    best = sel(better, s, best);
    n = sel(better, on, n);
    face_of_1 = k < 3 ? (face_of_1 | better) : (face_of_1 & ~better);
  }
  // The 9 edge axes, each by a margin over the faces; near-parallel edges are skipped.
  const float edge_bias = 1e-6f * sum_half;
  L best_edge = minus_inf;
  V3 n_edge = n;
  LanesI ie = {}, je = {};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const V3 L_ij = cross_accurate(A[i], B[j]);
      const L len2 = dot(L_ij, L_ij);
      const V3 u = mul(L_ij, 1.0f / vsqrt(vmax(len2, splat(1e-30f))));
      const V3 on = mul(u, sgn(dot(C, u)));
      const L s = sel(len2 > 1e-6f, separation(on), minus_inf);
      const M better = s > best_edge;
      best_edge = sel(better, s, best_edge);
      n_edge = sel(better, on, n_edge);
      ie = better ? LanesI{} + i : ie;
      je = better ? LanesI{} + j : je;
    }
  const M edge = best_edge > best + edge_bias;
  best = sel(edge, best_edge, best);
  n = sel(edge, n_edge, n);

  // Support levels along n: box 1's highest, box 2's lowest; the midplane is their mean.
  const L level1 = support_value(c1, A, half1, n);
  const L level2 = -support_value(c2, B, half2, neg(n));
  const L mid = 0.5f * (level1 + level2);

  // Face axis: the incident box's deepest vertex (box 2's for a face of box 1 and vice versa),
  // clamped into the reference box so that the point lies on the reference face.
  const V3 v1 = support_box(c1, A, half1, n, true), v2 = support_box(c2, B, half2, neg(n), true);
  V3 lateral = sel(face_of_1, clamp_into_box(c1, A, half1, v2), clamp_into_box(c2, B, half2, v1));

  // Edge axis: the two support edges, along A[ie] and B[je], through the support points with
  // that axis' component removed.
  V3 e1 = c1, e2 = c2, a_i = A[0], b_j = B[0];
  L h_i = splat(half1[0]), h_j = splat(half2[0]);
  for (int k = 0; k < 3; ++k) {
    const M is_i = ie == k, is_j = je == k;
    e1 = fma3(e1, A[k], sel(is_i, splat(0.0f), sgn(dot(n, A[k])) * half1[k]));
    e2 = fma3(e2, B[k], sel(is_j, splat(0.0f), -sgn(dot(n, B[k])) * half2[k]));
    a_i = sel(is_i, A[k], a_i);
    b_j = sel(is_j, B[k], b_j);
    h_i = sel(is_i, splat(half1[k]), h_i);
    h_j = sel(is_j, splat(half2[k]), h_j);
  }
  V3 p1, p2;
  segment_segment(fma3(e1, a_i, -h_i), mul(a_i, 2.0f * h_i), fma3(e2, b_j, -h_j), mul(b_j, 2.0f * h_j), p1, p2);
  lateral = sel(edge, mul(add(p1, p2), splat(0.5f)), lateral);

  // Midway along n, so that pos -+ n dist/2 are the support points.
  const V3 pos = fma3(lateral, n, mid - dot(n, lateral));
  return make_contact(best, pos, n);
}

ContactLanes box_box_closest(const PoseLanes& b1, const float half1[3], const PoseLanes& b2, const float half2[3],
                             LanesI want) {
  const V3 c1 = position(b1), c2 = position(b2);
  const V3 A[3] = {axis(b1, 0), axis(b1, 1), axis(b1, 2)};
  const V3 B[3] = {axis(b2, 0), axis(b2, 1), axis(b2, 2)};
  // 1. A few alternating projections from box 2's centre: an upper bound (any pair of points is
  //    one) and a direction u for the lower bounds below.
  V3 q2 = c2, q1 = clamp_into_box(c1, A, half1, q2);
  for (int it = 0; it < 3; ++it) {
    q2 = clamp_into_box(c2, B, half2, q1);
    q1 = clamp_into_box(c1, A, half1, q2);
  }
  V3 dv = sub(q2, q1);
  L best2 = dot(dv, dv);
  const V3 u = mul(dv, 1.0f / vmax(vsqrt(best2), splat(1e-30f)));
  const L uA[3] = {dot(u, A[0]), dot(u, A[1]), dot(u, A[2])}, uB[3] = {dot(u, B[0]), dot(u, B[1]), dot(u, B[2])};
  const L top1 = dot(u, c1) + vabs(uA[0]) * half1[0] + vabs(uA[1]) * half1[1] + vabs(uA[2]) * half1[2];
  const L low2 = dot(u, c2) - vabs(uB[0]) * half2[0] - vabs(uB[1]) * half2[1] - vabs(uB[2]) * half2[2];
  // 2. Every edge of either box against the other box, in closed form (segment_box_param), an
  //    edge skipped when no wanted lane needs it: its separation along u, a lower bound on its
  //    distance to the other box, is already at least the best distance found.
  for (int side = 0; side < 2; ++side) {
    const V3& c = side == 0 ? c1 : c2;
    const V3* X = side == 0 ? A : B;
    const float* h = side == 0 ? half1 : half2;
    const L* uX = side == 0 ? uA : uB;
    const PoseLanes& other = side == 0 ? b2 : b1;
    const float* ho = side == 0 ? half2 : half1;
    for (int k = 0; k < 3; ++k) {
      const int i = (k + 1) % 3, j = (k + 2) % 3;
      for (float si : {-1.0f, 1.0f})
        for (float sj : {-1.0f, 1.0f}) {
          // Box 1's edge: its highest level along u; box 2's: its lowest.
          const L mid_level = dot(u, c) + (si * h[i]) * uX[i] + (sj * h[j]) * uX[j];
          const L lower = side == 0 ? low2 - (mid_level + vabs(uX[k]) * h[k]) : (mid_level - vabs(uX[k]) * h[k]) - top1;
          const M need = want & ~((lower > 0.0f) & (lower * lower >= best2));
          if (none(need)) continue;
          const V3 p0 = fma3(fma3(fma3(c, X[i], splat(si * h[i])), X[j], splat(sj * h[j])), X[k], splat(-h[k]));
          const V3 a = to_local(other, p0);
          const V3 w = mul(X[k], splat(2.0f * h[k]));
          const V3 d = {dot(axis(other, 0), w), dot(axis(other, 1), w), dot(axis(other, 2), w)};
          auto clamp_box = [&](const V3& l) {
            return V3{clamp(l.x, splat(-ho[0]), splat(ho[0])), clamp(l.y, splat(-ho[1]), splat(ho[1])),
                      clamp(l.z, splat(-ho[2]), splat(ho[2]))};
          };
          V3 x = fma3(a, d, segment_box_param(a, d, ho));
          V3 q = clamp_box(x);
          for (int it = 0; it < 2; ++it) {  // polish, as capsule-box
            x = fma3(a, d, segment_param(a, d, q));
            q = clamp_box(x);
          }
          const V3 r = sub(q, x);
          const L d2 = dot(r, r);
          const M better = need & (d2 < best2);
          if (none(better)) continue;
          best2 = sel(better, d2, best2);
          const V3 xw = add(position(other), rotate(other, x)), qw = add(position(other), rotate(other, q));
          // x lies on the edge's box, q on the other.
          q1 = sel(better, side == 0 ? xw : qw, q1);
          q2 = sel(better, side == 0 ? qw : xw, q2);
        }
    }
  }
  dv = sub(q2, q1);
  const L len = vsqrt(dot(dv, dv));
  return make_contact(len, mul(add(q1, q2), splat(0.5f)), mul(dv, 1.0f / vmax(len, splat(1e-30f))));
}

ContactLanes collide(GeomType type1, const float size1[3], const PoseLanes& g1, GeomType type2, const float size2[3],
                     const PoseLanes& g2) {
  if (type1 == GeomType::kCylinder || type2 == GeomType::kCylinder)
    throw std::invalid_argument("contact::collide: cylinders have no narrow phase (the loader refuses them in pairs)");
  // Canonical order: plane < sphere < capsule < box.
  if (type1 > type2) return flipped(collide(type2, size2, g2, type1, size1, g1));
  switch (type1) {
    case GeomType::kPlane:
      switch (type2) {
        case GeomType::kSphere: return collide_plane_sphere(g1, g2, size2[0]);
        case GeomType::kCapsule: return collide_plane_capsule(g1, g2, size2[0], size2[1]);
        case GeomType::kBox: return collide_plane_box(g1, g2, size2);
        case GeomType::kPlane:
        case GeomType::kCylinder: break;
      }
      throw std::invalid_argument("contact::collide: plane-plane is not a contact pair");
    case GeomType::kSphere:
      switch (type2) {
        case GeomType::kSphere: return collide_sphere_sphere(g1, size1[0], g2, size2[0]);
        case GeomType::kCapsule: return collide_sphere_capsule(g1, size1[0], g2, size2[0], size2[1]);
        default: return collide_sphere_box(g1, size1[0], g2, size2);
      }
    case GeomType::kCapsule:
      if (type2 == GeomType::kCapsule) return collide_capsule_capsule(g1, size1[0], size1[1], g2, size2[0], size2[1]);
      return collide_capsule_box(g1, size1[0], size1[1], g2, size2);
    case GeomType::kBox: return collide_box_box(g1, size1, g2, size2);
    case GeomType::kCylinder: break;
  }
  throw std::invalid_argument("contact::collide: unknown geom type");
}

}  // namespace qmp::kernels::contact
