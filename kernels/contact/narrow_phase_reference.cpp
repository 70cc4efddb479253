// The narrow phase in double, by enumeration: vertices, edges and faces of boxes are listed and
// searched; a distance minimised along a segment is sampled densely, then refined by
// golden-section search (the functions minimised are convex, so the refinement converges).
#include "kernels/contact/narrow_phase_reference.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

namespace qmp::kernels::contact {

namespace {

using spatial::Mat3;
using spatial::Vec3;

constexpr double kInf = std::numeric_limits<double>::infinity();

// The 8 vertices of a box: bit k of the index is the sign of the half-size along axis k.
std::array<Vec3, 8> box_vertices(const PoseRef& b, const double h[3]) {
  std::array<Vec3, 8> v;
  for (int i = 0; i < 8; ++i) {
    const Vec3 l((i & 1) ? h[0] : -h[0], (i & 2) ? h[1] : -h[1], (i & 4) ? h[2] : -h[2]);
    v[i] = b.p + b.R * l;
  }
  return v;
}

// The 12 edges as vertex index pairs: the edge along axis k joins i and i | (1 << k).
std::array<std::array<int, 2>, 12> box_edges() {
  std::array<std::array<int, 2>, 12> e;
  int n = 0;
  for (int k = 0; k < 3; ++k)
    for (int i = 0; i < 8; ++i)
      if (!(i & (1 << k))) e[n++] = {i, i | (1 << k)};
  return e;
}

// Minimum of a convex f on [0, 1]: the best of n + 1 samples, then 100 golden-section steps in
// the bracket of its two neighbours (which holds the minimum, f being convex).
template <class F>
double minimise_convex(F f, int n = 2000) {
  int best = 0;
  double fbest = kInf;
  for (int i = 0; i <= n; ++i) {
    const double v = f(double(i) / n);
    if (v < fbest) fbest = v, best = i;
  }
  double a = std::max(0, best - 1) / double(n), b = std::min(n, best + 1) / double(n);
  const double rho = (std::sqrt(5.0) - 1) / 2;
  double x1 = b - rho * (b - a), x2 = a + rho * (b - a), f1 = f(x1), f2 = f(x2);
  for (int it = 0; it < 100; ++it) {
    if (f1 < f2) {
      b = x2, x2 = x1, f2 = f1, x1 = b - rho * (b - a), f1 = f(x1);
    } else {
      a = x1, x1 = x2, f1 = f2, x2 = a + rho * (b - a), f2 = f(x2);
    }
  }
  // The ends themselves, in case the minimum is there.
  double t = f1 < f2 ? x1 : x2;
  if (f(0.0) <= f(t)) t = 0.0;
  if (f(1.0) < f(t)) t = 1.0;
  return t;
}

Vec3 closest_on_segment(const Vec3& a, const Vec3& b, const Vec3& x) {
  const Vec3 d = b - a;
  const double dd = d.squaredNorm();
  const double t = dd > 0 ? std::clamp((x - a).dot(d) / dd, 0.0, 1.0) : 0.0;
  return a + t * d;
}

// A box point's closest box point and signed distance; inside, the face of least penetration.
struct BoxPoint {
  double sdf;
  Vec3 toward;  // unit, from x toward the box surface point (inside: minus that face's normal)
  bool unique;  // inside: no second face within 1e-3 * scale
};
BoxPoint box_point(const PoseRef& b, const double h[3], const Vec3& x, double scale) {
  const Vec3 l = b.R.transpose() * (x - b.p);
  Vec3 q;
  for (int k = 0; k < 3; ++k) q[k] = std::clamp(l[k], -h[k], h[k]);
  BoxPoint r;
  if ((q - l).norm() > 0) {
    r.sdf = (q - l).norm();
    r.toward = b.R * (q - l) / r.sdf;
    r.unique = true;
    return r;
  }
  std::array<double, 3> pen;
  for (int k = 0; k < 3; ++k) pen[k] = std::abs(l[k]) - h[k];
  const int k = int(std::max_element(pen.begin(), pen.end()) - pen.begin());
  r.sdf = pen[k];
  r.toward = -(l[k] >= 0 ? 1.0 : -1.0) * b.R.col(k);
  r.unique = true;
  for (int j = 0; j < 3; ++j)
    if (j != k && pen[k] - pen[j] < 1e-3 * scale) r.unique = false;
  return r;
}

double max_half(const double h[3]) { return std::max({h[0], h[1], h[2]}); }

// Contact between a sphere (radius r, centre x) and a geom whose surface point closest to x is
// at signed distance s along the unit `toward`.
ContactRef sphere_against(const Vec3& x, double r, double s, const Vec3& toward) {
  ContactRef c;
  c.dist = s - r;
  c.normal = toward;
  const Vec3 p1 = x + r * toward, p2 = x + s * toward;  // the two deepest points
  c.pos = (p1 + p2) / 2;
  return c;
}

// The separating axis test between the convex hulls of two point sets (box vertices, segment
// ends) over the given candidate axes, each hull's extent along an axis found by projecting its
// points. Returns the axis of largest separation (ties: the earliest; an axis flagged `edge`
// must win by 1e-12), oriented so that hull 2 lies on its + side.
struct SatAxis {
  Vec3 n;
  int kind;  // 0 face of geom 1, 1 face of geom 2, 2 edge-edge (or edge-segment)
  double sep = 0;
};
struct SatResult {
  SatAxis best;
  bool unique;  // no distinct axis within 1e-4 * scale of the best
};
SatResult sat(const std::vector<Vec3>& hull1, const std::vector<Vec3>& hull2, std::vector<SatAxis> axes, double scale) {
  for (SatAxis& a : axes) {
    double lo1 = kInf, hi1 = -kInf, lo2 = kInf, hi2 = -kInf;
    for (const Vec3& v : hull1) lo1 = std::min(lo1, a.n.dot(v)), hi1 = std::max(hi1, a.n.dot(v));
    for (const Vec3& v : hull2) lo2 = std::min(lo2, a.n.dot(v)), hi2 = std::max(hi2, a.n.dot(v));
    const double plus = lo2 - hi1, minus = lo1 - hi2;
    if (minus > plus) a.n = -a.n;
    a.sep = std::max(plus, minus);
  }
  size_t best = 0;
  for (size_t k = 1; k < axes.size(); ++k)
    if (axes[k].sep > axes[best].sep + (axes[k].kind == 2 ? 1e-12 : 0.0)) best = k;
  SatResult r{axes[best], true};
  for (const SatAxis& a : axes)
    if (std::abs(a.n.dot(r.best.n)) < 1 - 1e-9 && r.best.sep - a.sep < 1e-4 * scale) r.unique = false;
  return r;
}

// Edge-edge axes whose edges are closer to parallel than this are left out, as in the lanes
// (narrow_phase.hpp): that choice changes a separated SAT value, never a penetration depth.
constexpr double kParallelCross = 1e-3;

// The points of `pts` within tol of the highest along u.
std::vector<Vec3> highest(const std::vector<Vec3>& pts, const Vec3& u, double tol) {
  double top = -kInf;
  for (const Vec3& v : pts) top = std::max(top, u.dot(v));
  std::vector<Vec3> out;
  for (const Vec3& v : pts)
    if (top - u.dot(v) < tol) out.push_back(v);
  return out;
}
Vec3 centre_of(const std::vector<Vec3>& s) {
  Vec3 m = Vec3::Zero();
  for (const Vec3& v : s) m += v;
  return m / double(s.size());
}
Vec3 clamp_into(const PoseRef& b, const double h[3], const Vec3& x) {
  Vec3 l = b.R.transpose() * (x - b.p);
  for (int k = 0; k < 3; ++k) l[k] = std::clamp(l[k], -h[k], h[k]);
  return b.p + b.R * l;
}

}  // namespace

double box_sdf_ref(const PoseRef& b, const double half[3], const Vec3& x) {
  return box_point(b, half, x, 1.0).sdf;
}

void closest_segment_segment_ref(const Vec3& a1, const Vec3& b1, const Vec3& a2, const Vec3& b2, Vec3& c1,
                                 Vec3& c2) {
  // The distance from a point of segment 1 to segment 2 is convex along segment 1.
  auto f = [&](double s) {
    const Vec3 x = a1 + s * (b1 - a1);
    return (closest_on_segment(a2, b2, x) - x).norm();
  };
  c1 = a1 + minimise_convex(f, 16) * (b1 - a1);
  c2 = closest_on_segment(a2, b2, c1);
}

ContactRef collide_plane_sphere_ref(const PoseRef& plane, const PoseRef& s, double radius) {
  const Vec3 n = plane.R.col(2);
  const Vec3 p2 = s.p - radius * n;                 // the sphere's lowest point
  const Vec3 p1 = p2 - n.dot(p2 - plane.p) * n;     // below it on the plane
  ContactRef c;
  c.dist = n.dot(p2 - plane.p);
  c.normal = n;
  c.pos = (p1 + p2) / 2;
  return c;
}

ContactRef collide_plane_capsule_ref(const PoseRef& plane, const PoseRef& c, double radius, double half_length) {
  // The capsule's lowest point is above one of its two end spheres (the first on a tie).
  PoseRef e0 = c, e1 = c;
  e0.p = c.p - half_length * c.R.col(2);
  e1.p = c.p + half_length * c.R.col(2);
  const ContactRef c0 = collide_plane_sphere_ref(plane, e0, radius), c1 = collide_plane_sphere_ref(plane, e1, radius);
  ContactRef out = c0.dist <= c1.dist ? c0 : c1;
  out.pos_unique = std::abs(c0.dist - c1.dist) > 1e-3 * std::max(radius, half_length);
  return out;
}

ContactRef collide_plane_box_ref(const PoseRef& plane, const PoseRef& b, const double half[3]) {
  const Vec3 n = plane.R.col(2);
  const auto v = box_vertices(b, half);
  std::array<double, 8> height;
  for (int i = 0; i < 8; ++i) height[i] = n.dot(v[i] - plane.p);
  const double lowest = *std::min_element(height.begin(), height.end());
  // The deepest point: the lowest vertex, or the centre of the lowest vertices when tied.
  Vec3 p2 = Vec3::Zero();
  int tied = 0, near = 0;
  for (int i = 0; i < 8; ++i) {
    if (height[i] - lowest < 1e-9 * max_half(half)) p2 += v[i], ++tied;
    if (height[i] - lowest < 1e-3 * max_half(half)) ++near;
  }
  p2 /= tied;
  ContactRef c;
  c.dist = lowest;
  c.normal = n;
  c.pos = p2 - 0.5 * lowest * n;
  c.pos_unique = near == 1;
  return c;
}

ContactRef collide_sphere_sphere_ref(const PoseRef& s1, double r1, const PoseRef& s2, double r2) {
  const Vec3 v = s2.p - s1.p;
  const Vec3 n = v.norm() > 0 ? Vec3(v / v.norm()) : Vec3::UnitZ();
  return sphere_against(s1.p, r1, v.norm() - r2, n);
}

ContactRef collide_sphere_capsule_ref(const PoseRef& s, double radius, const PoseRef& c, double c_radius,
                                      double c_half_length) {
  const Vec3 q = closest_on_segment(c.p - c_half_length * c.R.col(2), c.p + c_half_length * c.R.col(2), s.p);
  const Vec3 v = q - s.p;
  const Vec3 n = v.norm() > 0 ? Vec3(v / v.norm()) : Vec3(c.R.col(0));
  ContactRef out = sphere_against(s.p, radius, v.norm() - c_radius, n);
  out.normal_unique = out.pos_unique = v.norm() > 1e-3 * c_radius;
  return out;
}

ContactRef collide_sphere_box_ref(const PoseRef& s, double radius, const PoseRef& b, const double half[3]) {
  const BoxPoint bp = box_point(b, half, s.p, max_half(half));
  ContactRef c = sphere_against(s.p, radius, bp.sdf, bp.toward);
  // Near the surface the direction to the closest point is rounding noise in float.
  c.normal_unique = c.pos_unique = bp.unique && std::abs(bp.sdf) > 1e-4 * max_half(half);
  return c;
}

ContactRef collide_capsule_capsule_ref(const PoseRef& c1, double r1, double half_length1, const PoseRef& c2,
                                       double r2, double half_length2) {
  const Vec3 a1 = c1.p - half_length1 * c1.R.col(2), b1 = c1.p + half_length1 * c1.R.col(2);
  const Vec3 a2 = c2.p - half_length2 * c2.R.col(2), b2 = c2.p + half_length2 * c2.R.col(2);
  Vec3 x1, x2;
  closest_segment_segment_ref(a1, b1, a2, b2, x1, x2);
  const Vec3 v = x2 - x1;
  const double scale = std::max({r1, r2, half_length1, half_length2});
  ContactRef c = sphere_against(x1, r1, v.norm() - r2, v.norm() > 0 ? Vec3(v / v.norm()) : Vec3::UnitZ());
  c.normal_unique = v.norm() > 1e-3 * scale;
  // Parallel segments have a whole range of closest pairs.
  const double sin_angle = c1.R.col(2).cross(c2.R.col(2)).norm();
  c.pos_unique = c.normal_unique && sin_angle > 1e-2;
  return c;
}

ContactRef collide_capsule_box_ref(const PoseRef& c, double radius, double half_length, const PoseRef& b,
                                   const double half[3]) {
  const Vec3 a = c.p - half_length * c.R.col(2), e = c.p + half_length * c.R.col(2);
  const double scale = std::max({radius, half_length, max_half(half)});
  // The box's signed distance is convex, so it is along the segment.
  auto f = [&](double t) { return box_sdf_ref(b, half, a + t * (e - a)); };
  const double t = minimise_convex(f);
  const double f0 = f(t);
  if (f0 > 0) {
    // Separated segment: the closest points.
    const Vec3 x = a + t * (e - a);
    const BoxPoint bp = box_point(b, half, x, scale);
    ContactRef out = sphere_against(x, radius, bp.sdf, bp.toward);
    out.normal_unique = std::abs(bp.sdf) > 1e-4 * scale;
    // The point is isolated when moving 1e-3 along the segment either way costs more than
    // 1e-6 * scale of distance (the float search resolves about 1e-7).
    const bool lo_ok = t < 1e-3 || f(t - 1e-3) - f0 > 1e-6 * scale;
    const bool hi_ok = t > 1 - 1e-3 || f(t + 1e-3) - f0 > 1e-6 * scale;
    out.pos_unique = out.normal_unique && lo_ok && hi_ok;
    return out;
  }
  // The segment touches or crosses the box: the penetration depth of segment and box by SAT
  // over the box's face normals and the segment's cross products with the box's edges; the
  // capsule adds its radius.
  const auto bv = box_vertices(b, half);
  const std::vector<Vec3> seg = {a, e}, box(bv.begin(), bv.end());
  std::vector<SatAxis> axes;
  for (int k = 0; k < 3; ++k) axes.push_back({b.R.col(k), 1});
  for (int k = 0; k < 3; ++k) {
    const Vec3 w = c.R.col(2).cross(b.R.col(k));
    if (w.norm() > kParallelCross) axes.push_back({w / w.norm(), 2});
  }
  const SatResult r = sat(seg, box, axes, scale);
  const Vec3 n = r.best.n;
  ContactRef out;
  out.dist = r.best.sep - radius;
  out.normal = n;
  out.normal_unique = r.unique;
  const std::vector<Vec3> s1 = highest(seg, n, 1e-9 * scale), s2 = highest(box, -n, 1e-9 * scale);
  const double mid = (n.dot(s1[0]) + radius + n.dot(s2[0])) / 2;
  Vec3 lateral;
  if (r.best.kind == 1) {
    lateral = clamp_into(b, half, centre_of(s1));  // the deepest end, or the centre if tied
    out.pos_unique = highest(seg, n, 1e-3 * scale).size() == 1;
  } else {
    Vec3 x1 = s1[0], x2 = s2[0];
    if (s2.size() == 2) closest_segment_segment_ref(a, e, s2[0], s2[1], x1, x2);
    lateral = (x1 + x2) / 2;
    out.pos_unique = s2.size() == 2 && highest(box, -n, 1e-3 * scale).size() == 2;
  }
  out.pos_unique = out.pos_unique && out.normal_unique;
  out.pos = lateral + (mid - n.dot(lateral)) * n;
  return out;
}

ContactRef collide_box_box_ref(const PoseRef& b1, const double half1[3], const PoseRef& b2, const double half2[3]) {
  const auto a1 = box_vertices(b1, half1), a2 = box_vertices(b2, half2);
  const std::vector<Vec3> v1(a1.begin(), a1.end()), v2(a2.begin(), a2.end());
  const double scale = std::max(max_half(half1), max_half(half2));
  // Candidate axes: 3 + 3 face normals, then the edge-edge cross products of edges that are not
  // near-parallel.
  auto axes_with = [&](double parallel) {
    std::vector<SatAxis> axes;
    for (int k = 0; k < 3; ++k) axes.push_back({b1.R.col(k), 0});
    for (int k = 0; k < 3; ++k) axes.push_back({b2.R.col(k), 1});
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        const Vec3 L = b1.R.col(i).cross(b2.R.col(j));
        if (L.norm() > parallel) axes.push_back({L / L.norm(), 2});
      }
    return axes;
  };
  const SatResult r = sat(v1, v2, axes_with(kParallelCross), scale);
  const Vec3 n = r.best.n;
  ContactRef c;
  c.dist = r.best.sep;
  c.normal = n;
  c.normal_unique = r.unique;
  // A cross product within 10% of the cut-off might go either way in float: when that changes
  // the separation, say so.
  const double lo = sat(v1, v2, axes_with(0.9 * kParallelCross), scale).best.sep;
  const double hi = sat(v1, v2, axes_with(1.1 * kParallelCross), scale).best.sep;
  c.dist_unique = std::abs(lo - hi) < 1e-9 * scale;

  // Box 1's support vertices along +n, box 2's along -n, and the midplane between them.
  const std::vector<Vec3> s1 = highest(v1, n, 1e-9 * scale), s2 = highest(v2, -n, 1e-9 * scale);
  const size_t near1 = highest(v1, n, 1e-3 * scale).size(), near2 = highest(v2, -n, 1e-3 * scale).size();
  const double mid = (n.dot(s1[0]) + n.dot(s2[0])) / 2;
  Vec3 lateral;
  if (r.best.kind == 0) {
    lateral = clamp_into(b1, half1, centre_of(s2));  // box 2's deepest vertex onto box 1's face
    c.pos_unique = near2 == 1;
  } else if (r.best.kind == 1) {
    lateral = clamp_into(b2, half2, centre_of(s1));
    c.pos_unique = near1 == 1;
  } else if (s1.size() == 2 && s2.size() == 2) {
    Vec3 x1, x2;
    closest_segment_segment_ref(s1[0], s1[1], s2[0], s2[1], x1, x2);
    lateral = (x1 + x2) / 2;
    c.pos_unique = near1 == 2 && near2 == 2;
  } else {
    lateral = (centre_of(s1) + centre_of(s2)) / 2;
    c.pos_unique = false;
  }
  c.pos_unique = c.pos_unique && c.normal_unique;
  c.pos = lateral + (mid - n.dot(lateral)) * n;
  return c;
}

double box_box_distance_ref(const PoseRef& b1, const double half1[3], const PoseRef& b2, const double half2[3]) {
  const auto v1 = box_vertices(b1, half1), v2 = box_vertices(b2, half2);
  double d = kInf;
  for (const Vec3& v : v1) d = std::min(d, box_sdf_ref(b2, half2, v));
  for (const Vec3& v : v2) d = std::min(d, box_sdf_ref(b1, half1, v));
  const auto edges = box_edges();
  for (const auto& e1 : edges)
    for (const auto& e2 : edges) {
      Vec3 x1, x2;
      closest_segment_segment_ref(v1[e1[0]], v1[e1[1]], v2[e2[0]], v2[e2[1]], x1, x2);
      d = std::min(d, (x2 - x1).norm());
    }
  return std::max(d, 0.0);
}

}  // namespace qmp::kernels::contact

namespace qmp::kernels::contact {

ContactRef box_box_closest_ref(const PoseRef& b1, const double half1[3], const PoseRef& b2, const double half2[3]) {
  const auto v1 = box_vertices(b1, half1), v2 = box_vertices(b2, half2);
  // Every feature pair that can hold a closest pair: vertex-box both ways, edge-edge.
  std::vector<std::pair<Vec3, Vec3>> cand;  // (point on box 1, point on box 2)
  for (const Vec3& v : v1) cand.push_back({v, clamp_into(b2, half2, v)});
  for (const Vec3& v : v2) cand.push_back({clamp_into(b1, half1, v), v});
  const auto edges = box_edges();
  for (const auto& e1 : edges)
    for (const auto& e2 : edges) {
      Vec3 x1, x2;
      closest_segment_segment_ref(v1[e1[0]], v1[e1[1]], v2[e2[0]], v2[e2[1]], x1, x2);
      cand.push_back({x1, x2});
    }
  size_t best = 0;
  for (size_t i = 1; i < cand.size(); ++i)
    if ((cand[i].second - cand[i].first).norm() < (cand[best].second - cand[best].first).norm()) best = i;
  const auto& [p1, p2] = cand[best];
  ContactRef c;
  c.dist = (p2 - p1).norm();
  c.normal = c.dist > 0 ? Vec3((p2 - p1) / c.dist) : Vec3::UnitZ();
  c.pos = (p1 + p2) / 2;
  // Another pair within 1e-3 of the size scale of as close, elsewhere: parallel (or nearly) faces.
  const double scale = std::max(max_half(half1), max_half(half2));
  for (const auto& [x1, x2] : cand)
    if ((x2 - x1).norm() < c.dist + 1e-3 * scale && ((x1 + x2) / 2 - c.pos).norm() > 1e-3 * scale)
      c.pos_unique = false;
  return c;
}

}  // namespace qmp::kernels::contact
