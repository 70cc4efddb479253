// The narrow phase: the float lanes against the double reference on random and near-degenerate
// poses, known answers worked out by hand, the swap symmetry and the separation invariant.
//
// Tolerances (metres, scene within 1 m of the origin, sizes 3 mm to 0.3 m), each a few times
// the largest error measured on these cases (the tests print the measured maxima):
//   dist: kTolDist (2e-6) for every pair (box-box measured to 6e-7 with near-parallel edges: its
//         biases towards face axes are at most 1e-6 of the summed half-sizes);
//   normal: |n - n_ref| <= kTolNormal (1e-4) where the reference's normal is isolated
//           (kTolNormalSearch, 1e-3, for capsule-capsule and capsule-box);
//   pos: |pos - pos_ref| <= kTolPos (2e-5) where the deepest point is isolated;
//   everywhere: p1 = pos - n dist/2 is geom 1's support point along n and p2 = pos + n dist/2 geom
//   2's along -n, to kTolSupport (5e-6; kTolSupportSearch, 2e-4, for capsule-capsule and
//   capsule-box).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "kernels/contact/narrow_phase.hpp"
#include "kernels/contact/narrow_phase_reference.hpp"

namespace qmp::kernels::contact {
namespace {

using spatial::Mat3;
using spatial::Vec3;

constexpr double kTolDist = 2e-6;
constexpr double kTolNormal = 1e-4;
constexpr double kTolPos = 2e-5;
constexpr double kTolSupport = 5e-6;
// Capsule-capsule and capsule-box when separated: the closest pair comes from a search on a
// function that is flat at its minimum, refined by a closed-form step; dist stays at kTolDist but
// the direction is measured to 4e-4 at worst (near-parallel segments; 2e-5 on random poses),
// the support points to 8e-5.
constexpr double kTolNormalSearch = 1e-3;
constexpr double kTolSupportSearch = 2e-4;

// One geom of a test case, for both sides: the float pose the lanes get and the same values in
// double for the reference.
struct Geom {
  GeomType type;
  double size[3];
  PoseRef pose;
};

// Support value of a geom along unit u: max over the geom of dot(u, x).
double support(const Geom& g, const Vec3& u) {
  switch (g.type) {
    case GeomType::kSphere: return u.dot(g.pose.p) + g.size[0];
    case GeomType::kCapsule: {
      const Vec3 z = g.pose.R.col(2) * g.size[1];
      return std::max(u.dot(g.pose.p + z), u.dot(g.pose.p - z)) + g.size[0];
    }
    case GeomType::kBox: {
      double s = u.dot(g.pose.p);
      for (int k = 0; k < 3; ++k) s += g.size[k] * std::abs(u.dot(g.pose.R.col(k)));
      return s;
    }
    case GeomType::kPlane:
    case GeomType::kCylinder: break;  // no narrow phase: never generated here
  }
  return 0;
}

Mat3 random_rotation(std::mt19937& g) {
  std::normal_distribution<double> n;
  Eigen::Quaterniond q(n(g), n(g), n(g), n(g));
  return q.normalized().toRotationMatrix();
}
Mat3 small_rotation(std::mt19937& g, double angle) {
  std::normal_distribution<double> n;
  const Vec3 axis = Vec3(n(g), n(g), n(g)).normalized();
  return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

// Rounds a pose to float so that the reference sees exactly the lanes' input.
PoseRef rounded(const Vec3& p, const Mat3& R) {
  PoseRef out;
  for (int r = 0; r < 3; ++r) {
    out.p[r] = double(float(p[r]));
    for (int c = 0; c < 3; ++c) out.R(r, c) = double(float(R(r, c)));
  }
  return out;
}

void set_lane(PoseLanes& pl, int lane, const PoseRef& p) {
  for (int r = 0; r < 3; ++r) {
    pl.p[r][lane] = float(p.p[r]);
    for (int c = 0; c < 3; ++c) pl.R[3 * r + c][lane] = float(p.R(r, c));
  }
}

double bounding_radius(const Geom& g) {
  switch (g.type) {
    case GeomType::kSphere: return g.size[0];
    case GeomType::kCapsule: return g.size[0] + g.size[1];
    case GeomType::kBox: return Vec3(g.size[0], g.size[1], g.size[2]).norm();
    case GeomType::kPlane:
    case GeomType::kCylinder: return 0;
  }
  return 0;
}

ContactRef reference(const Geom& a, const Geom& b) {
  const PoseRef &p = a.pose, &q = b.pose;
  switch (a.type) {
    case GeomType::kPlane:
      if (b.type == GeomType::kSphere) return collide_plane_sphere_ref(p, q, b.size[0]);
      if (b.type == GeomType::kCapsule) return collide_plane_capsule_ref(p, q, b.size[0], b.size[1]);
      return collide_plane_box_ref(p, q, b.size);
    case GeomType::kSphere:
      if (b.type == GeomType::kSphere) return collide_sphere_sphere_ref(p, a.size[0], q, b.size[0]);
      if (b.type == GeomType::kCapsule) return collide_sphere_capsule_ref(p, a.size[0], q, b.size[0], b.size[1]);
      return collide_sphere_box_ref(p, a.size[0], q, b.size);
    case GeomType::kCapsule:
      if (b.type == GeomType::kCapsule)
        return collide_capsule_capsule_ref(p, a.size[0], a.size[1], q, b.size[0], b.size[1]);
      return collide_capsule_box_ref(p, a.size[0], a.size[1], q, b.size);
    case GeomType::kBox: return collide_box_box_ref(p, a.size, q, b.size);
    case GeomType::kCylinder: break;
  }
  return {};
}

ContactLanes lanes(const Geom& a, const PoseLanes& pa, const Geom& b, const PoseLanes& pb) {
  float sa[3], sb[3];
  for (int k = 0; k < 3; ++k) sa[k] = float(a.size[k]), sb[k] = float(b.size[k]);
  return collide(a.type, sa, pa, b.type, sb, pb);
}

struct LaneResult {
  double dist;
  Vec3 pos, normal;
};
LaneResult lane(const ContactLanes& c, int i) {
  return {c.dist[i], Vec3(c.pos[0][i], c.pos[1][i], c.pos[2][i]), Vec3(c.normal[0][i], c.normal[1][i], c.normal[2][i])};
}

// Largest errors over a batch, printed so the tolerances can be read against them.
struct Errors {
  double dist = 0, normal = 0, pos = 0, support = 0, unit = 0;
  int n = 0, n_normal = 0, n_pos = 0, n_pen = 0;
  void print(const std::string& what) const {
    std::printf("%-34s %5d cases (%4d penetrating, %4d normal, %4d pos compared): max err dist %.2e normal %.2e "
                "pos %.2e support %.2e |n|-1 %.1e\n",
                what.c_str(), n, n_pen, n_normal, n_pos, dist, normal, pos, support, unit);
  }
};

// Compares one lane with the reference, and checks the contact's defining properties.
void check(const Geom& a, const Geom& b, const LaneResult& got, const ContactRef& ref, double tol_dist,
           double tol_pos, Errors& e, const std::string& where) {
  const bool search = a.type == GeomType::kCapsule && b.type != GeomType::kSphere;
  const double tol_normal = search ? kTolNormalSearch : kTolNormal;
  const double tol_support = search ? kTolSupportSearch : kTolSupport;
  e.n++;
  e.n_pen += ref.dist < 0;
  if (ref.dist_unique) {
    const double dd = std::abs(got.dist - ref.dist);
    e.dist = std::max(e.dist, dd);
    EXPECT_LE(dd, tol_dist) << where << " dist " << got.dist << " ref " << ref.dist;
  }
  const double unit = std::abs(got.normal.norm() - 1);
  e.unit = std::max(e.unit, unit);
  EXPECT_LE(unit, 1e-5) << where;
  if (ref.normal_unique) {
    e.n_normal++;
    const double dn = (got.normal - ref.normal).norm();
    e.normal = std::max(e.normal, dn);
    EXPECT_LE(dn, tol_normal) << where << " normal " << got.normal.transpose() << " ref " << ref.normal.transpose();
  }
  if (ref.pos_unique && ref.normal_unique) {
    e.n_pos++;
    const double dp = (got.pos - ref.pos).norm();
    e.pos = std::max(e.pos, dp);
    EXPECT_LE(dp, tol_pos) << where << " pos " << got.pos.transpose() << " ref " << ref.pos.transpose();
  }
  // p1 is geom 1's support point along n, p2 geom 2's along -n (for a plane: on the plane).
  const Vec3 n = got.normal.normalized();
  const Vec3 p1 = got.pos - 0.5 * got.dist * n, p2 = got.pos + 0.5 * got.dist * n;
  const double s1 = a.type == GeomType::kPlane ? std::abs(a.pose.R.col(2).dot(p1 - a.pose.p))
                                               : std::abs(support(a, n) - n.dot(p1));
  const double s2 = std::abs(support(b, -n) + n.dot(p2));
  e.support = std::max({e.support, s1, s2});
  EXPECT_LE(s1, tol_support) << where << " p1 not a support point";
  EXPECT_LE(s2, tol_support) << where << " p2 not a support point";
}

std::string pair_name(GeomType a, GeomType b) {
  const char* names[] = {"plane", "sphere", "capsule", "box"};
  return std::string(names[int(a)]) + "-" + names[int(b)];
}

// How a batch places its geoms.
enum class Placement { kRandom, kNearAligned, kNearAlignedTiny };

// n_block blocks of kLanes random cases of the pair (ta, tb): sizes in [3 mm, 0.3 m], geom 1
// within 1 m of the origin, geom 2's centre within 1.1 bounding radii (so most overlap or
// nearly do). kNearAligned: geom 2's axes within 1e-2..1e-7 rad of geom 1's (faces and edges
// near-parallel); kNearAlignedTiny: the same, 1e-7 and below.
Errors run_batch(GeomType ta, GeomType tb, Placement placement, unsigned seed, int n_block,
                 std::function<bool(const Geom&, const Geom&, const LaneResult&, const ContactRef&)> extra = {}) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<double> u(-1, 1), logsize(std::log(0.003), std::log(0.3)), logangle(-7, -2);
  Errors e;
  for (int blk = 0; blk < n_block; ++blk) {
    Geom a{ta, {}, {}}, b{tb, {}, {}};
    for (int k = 0; k < 3; ++k) a.size[k] = double(float(std::exp(logsize(g)))), b.size[k] = double(float(std::exp(logsize(g))));
    PoseLanes pa{}, pb{};
    std::vector<Geom> ga(kLanes, a), gb(kLanes, b);
    for (int i = 0; i < kLanes; ++i) {
      const Vec3 c1 = ta == GeomType::kPlane ? Vec3(0, 0, u(g) * 0.1) : Vec3(u(g), u(g), u(g));
      const Mat3 R1 = random_rotation(g);
      Mat3 R2 = random_rotation(g);
      if (placement != Placement::kRandom) {
        // Geom 2's frame: geom 1's with its axes permuted/flipped, then turned by a tiny angle.
        Mat3 P = Mat3::Zero();
        const int perm = int(g() % 3);
        for (int k = 0; k < 3; ++k) P((k + perm) % 3, k) = (g() % 2) ? 1 : -1;
        if (P.determinant() < 0) P.col(0) *= -1;
        const double angle = placement == Placement::kNearAligned ? std::pow(10.0, logangle(g)) : 1e-8 * (g() % 10);
        R2 = R1 * P * small_rotation(g, angle);
      }
      const double reach = 0.8 * (bounding_radius(a) + bounding_radius(b));
      const Vec3 c2 = ta == GeomType::kPlane ? Vec3(u(g), u(g), c1.z() + u(g) * reach) : c1 + reach * Vec3(u(g), u(g), u(g));
      ga[i].pose = rounded(c1, R1);
      gb[i].pose = rounded(c2, R2);
      set_lane(pa, i, ga[i].pose);
      set_lane(pb, i, gb[i].pose);
    }
    const ContactLanes got = lanes(a, pa, b, pb);
    for (int i = 0; i < kLanes; ++i) {
      const ContactRef ref = reference(ga[i], gb[i]);
      const LaneResult r = lane(got, i);
      const std::string where = pair_name(ta, tb) + " block " + std::to_string(blk) + " lane " + std::to_string(i);
      check(ga[i], gb[i], r, ref, kTolDist, kTolPos, e, where);
      if (extra) extra(ga[i], gb[i], r, ref);
    }
  }
  return e;
}

const GeomType kPairs[][2] = {
    {GeomType::kPlane, GeomType::kBox},      {GeomType::kCapsule, GeomType::kBox},
    {GeomType::kBox, GeomType::kBox},        {GeomType::kPlane, GeomType::kCapsule},
    {GeomType::kPlane, GeomType::kSphere},   {GeomType::kSphere, GeomType::kSphere},
    {GeomType::kSphere, GeomType::kCapsule}, {GeomType::kCapsule, GeomType::kCapsule},
    {GeomType::kSphere, GeomType::kBox}};

TEST(NarrowPhase, LanesMatchReferenceOnRandomPoses) {
  for (const auto& pair : kPairs) {
    const Errors e = run_batch(pair[0], pair[1], Placement::kRandom, 1 + int(pair[0]) * 4 + int(pair[1]), 250);
    e.print(pair_name(pair[0], pair[1]) + " random");
    EXPECT_GT(e.n_pen, e.n / 8) << "the batch should exercise penetration";
    EXPECT_GT(e.n_pos, e.n / 4) << "the batch should compare positions";
  }
}

TEST(NarrowPhase, LanesMatchReferenceNearParallel) {
  for (const auto& pair : kPairs) {
    if (pair[0] == GeomType::kPlane && pair[1] == GeomType::kSphere) continue;  // no orientation
    for (Placement pl : {Placement::kNearAligned, Placement::kNearAlignedTiny}) {
      const Errors e = run_batch(pair[0], pair[1], pl, 100 + int(pair[0]) * 4 + int(pair[1]), 125);
      e.print(pair_name(pair[0], pair[1]) + (pl == Placement::kNearAligned ? " near-aligned" : " aligned 1e-7"));
    }
  }
}

// Box-box separated: the SAT separation is a lower bound on the true distance.
TEST(NarrowPhase, BoxBoxSeparationIsALowerBound) {
  int separated = 0;
  double gap_max = 0;
  run_batch(GeomType::kBox, GeomType::kBox, Placement::kRandom, 7, 20,
            [&](const Geom& a, const Geom& b, const LaneResult& got, const ContactRef& ref) {
              if (ref.dist <= 0) return true;
              ++separated;
              const double d = box_box_distance_ref(a.pose, a.size, b.pose, b.size);
              EXPECT_LE(got.dist, d + kTolDist);
              gap_max = std::max(gap_max, d - got.dist);
              return true;
            });
  std::printf("box-box separated: %d cases, true distance - SAT separation up to %.3g m\n", separated, gap_max);
  EXPECT_GT(separated, 20);
}

// Box-box separated: box_box_closest (lanes) against its brute-force twin, on random and on
// near-aligned poses (near-parallel faces, where alternating projections creep), every lane wanted.
TEST(NarrowPhase, BoxBoxClosestMatchesTwin) {
  for (bool aligned : {false, true}) {
    std::mt19937 g(aligned ? 23 : 29);
    std::uniform_real_distribution<double> u(-1, 1), logsize(std::log(0.003), std::log(0.3)), logangle(-7, -1);
    int cases = 0, compared_pos = 0;
    double err_dist = 0, err_pos = 0, err_normal = 0;
    for (int blk = 0; blk < 200; ++blk) {
      double h1[3], h2[3];
      float f1[3], f2[3];
      for (int k = 0; k < 3; ++k) {
        f1[k] = float(std::exp(logsize(g))), f2[k] = float(std::exp(logsize(g)));
        h1[k] = f1[k], h2[k] = f2[k];
      }
      PoseLanes pa{}, pb{};
      std::vector<PoseRef> ra(kLanes), rb(kLanes);
      for (int i = 0; i < kLanes; ++i) {
        const Mat3 R1 = random_rotation(g);
        Mat3 R2 = random_rotation(g);
        if (aligned) {
          Mat3 P = Mat3::Zero();
          const int perm = int(g() % 3);
          for (int k = 0; k < 3; ++k) P((k + perm) % 3, k) = (g() % 2) ? 1 : -1;
          if (P.determinant() < 0) P.col(0) *= -1;
          R2 = R1 * P * small_rotation(g, std::pow(10.0, logangle(g)));
        }
        const Vec3 c1(u(g), u(g), u(g));
        const double r1 = Vec3(h1[0], h1[1], h1[2]).norm(), r2 = Vec3(h2[0], h2[1], h2[2]).norm();
        Vec3 c2;
        do {  // separated, mostly by less than the larger box
          c2 = c1 + 1.2 * (r1 + r2) * Vec3(u(g), u(g), u(g));
          ra[i] = rounded(c1, R1), rb[i] = rounded(c2, R2);
        } while (collide_box_box_ref(ra[i], h1, rb[i], h2).dist < 1e-4);  // SAT: surely apart
        set_lane(pa, i, ra[i]);
        set_lane(pb, i, rb[i]);
      }
      const ContactLanes got = box_box_closest(pa, f1, pb, f2, LanesI{} == 0);
      for (int i = 0; i < kLanes; ++i) {
        const ContactRef ref = box_box_closest_ref(ra[i], h1, rb[i], h2);
        const LaneResult r = lane(got, i);
        ++cases;
        const double dd = std::abs(r.dist - ref.dist);
        err_dist = std::max(err_dist, dd);
        EXPECT_LE(dd, kTolDist) << "block " << blk << " lane " << i << " ref " << ref.dist;
        // Two double references over different feature sets (clamped vertices and segment pairs
        // against signed distances): they agree to 1e-9 in the release build and to 2.7e-8 in the
        // sanitizer build, whose code generation rounds the near-parallel edge pairs differently.
        // Both bounds sit far below the float kernel's kTolDist.
        EXPECT_NEAR(ref.dist, box_box_distance_ref(ra[i], h1, rb[i], h2), 1e-7);
        if (ref.pos_unique) {
          ++compared_pos;
          err_pos = std::max(err_pos, (r.pos - ref.pos).norm());
          err_normal = std::max(err_normal, (r.normal - ref.normal).norm());
          // The closest point along an edge nearly parallel to a face is a flat minimum, as in
          // capsule-box: the search tolerances.
          EXPECT_LE((r.pos - ref.pos).norm(), kTolSupportSearch) << "block " << blk << " lane " << i;
          EXPECT_LE((r.normal - ref.normal).norm(), kTolNormalSearch) << "block " << blk << " lane " << i;
        }
      }
    }
    std::printf("box-box closest (%s): %d cases, %d pos compared: max err dist %.2e pos %.2e normal %.2e\n",
                aligned ? "near-aligned" : "random", cases, compared_pos, err_dist, err_pos, err_normal);
    EXPECT_GT(compared_pos, cases / (aligned ? 8 : 2));
  }
}

// ---- known answers, worked out by hand ----

PoseLanes pose_all(const Vec3& p, const Mat3& R) {
  PoseLanes pl{};
  for (int i = 0; i < kLanes; ++i) set_lane(pl, i, rounded(p, R));
  return pl;
}
Mat3 rot(const Vec3& axis, double angle) { return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix(); }

void expect_contact(const ContactLanes& c, int i, double dist, const Vec3& pos, const Vec3& normal, double tol) {
  const LaneResult r = lane(c, i);
  EXPECT_NEAR(r.dist, dist, tol) << "lane " << i;
  EXPECT_LE((r.pos - pos).norm(), tol) << "lane " << i << " pos " << r.pos.transpose() << " want " << pos.transpose();
  EXPECT_LE((r.normal - normal).norm(), 1e-5) << "lane " << i << " normal " << r.normal.transpose();
}

TEST(NarrowPhaseKnown, BoxRestingOnPlaneAtDepthOneMillimetre) {
  // Table plane z = 0; box half-sizes (0.1, 0.2, 0.05), centre at z 0.049, turned about z by a
  // different yaw per lane: the bottom face is 1 mm deep, and pos is its centre, 0.5 mm down.
  const PoseLanes plane = pose_all(Vec3::Zero(), Mat3::Identity());
  PoseLanes box{};
  for (int i = 0; i < kLanes; ++i) set_lane(box, i, rounded(Vec3(0.01 * i, -0.3, 0.049), rot(Vec3::UnitZ(), 0.4 * i)));
  const float half[3] = {0.1f, 0.2f, 0.05f};
  const ContactLanes c = collide_plane_box(plane, box, half);
  for (int i = 0; i < kLanes; ++i) expect_contact(c, i, -0.001, Vec3(0.01 * i, -0.3, -0.0005), Vec3::UnitZ(), 1e-6);
}

TEST(NarrowPhaseKnown, CapsulePressedIntoBoxFace) {
  // Box half-sizes (0.2, 0.2, 0.1) at the origin; capsule r 0.02, half-length 0.05.
  const PoseLanes box = pose_all(Vec3::Zero(), Mat3::Identity());
  const float half[3] = {0.2f, 0.2f, 0.1f};
  // Upright at (0.05, -0.03), its lower end 3 mm into the top face: dist -0.003, normal from the
  // capsule into the box (-z), pos midway between z 0.1 and 0.097.
  const ContactLanes up = collide_capsule_box(pose_all(Vec3(0.05, -0.03, 0.1 + 0.05 + 0.02 - 0.003), Mat3::Identity()),
                                              0.02f, 0.05f, box, half);
  expect_contact(up, 0, -0.003, Vec3(0.05, -0.03, 0.0985), -Vec3::UnitZ(), 2e-6);
  // Lying along x and tilted by 0.01 rad so the +x end is lowest, 3 mm deep: the lower end's
  // sphere centre at x = 0.05 cos 0.01, z = c_z - 0.05 sin 0.01.
  const double tilt = 0.01, cz = 0.1 + 0.02 - 0.003 + 0.05 * std::sin(tilt);
  const Mat3 lying = rot(Vec3::UnitY(), tilt) * rot(Vec3::UnitY(), M_PI / 2);  // capsule z -> world +x, end +x down
  const ContactLanes flat = collide_capsule_box(pose_all(Vec3(0, 0, cz), lying), 0.02f, 0.05f, box, half);
  expect_contact(flat, 0, -0.003, Vec3(0.05 * std::cos(tilt), 0, 0.0985), -Vec3::UnitZ(), 2e-6);
  // The segment inside the box, 3 cm from the +y face: dist -0.03 - 0.02, normal -y (the box
  // moves -y to let it out), pos midway between the capsule's deepest side (y 0.15) and the
  // face (y 0.2).
  const Mat3 along_x = rot(Vec3::UnitY(), M_PI / 2);
  const ContactLanes inside = collide_capsule_box(pose_all(Vec3(0.01, 0.17, 0), along_x), 0.02f, 0.05f, box, half);
  const LaneResult r = lane(inside, 0);
  EXPECT_NEAR(r.dist, -0.05, 2e-6);
  EXPECT_LE((r.normal + Vec3::UnitY()).norm(), 1e-6);
  EXPECT_NEAR(r.pos.y(), 0.175, 2e-6);
  EXPECT_NEAR(r.pos.z(), 0.0, 2e-6);
  EXPECT_LE(std::abs(r.pos.x() - 0.01), 0.05 + 1e-6);  // anywhere along the segment
}

TEST(NarrowPhaseKnown, HandleBarParallelToClawEdge) {
  // The scene's case: a claw (box, half-sizes (0.045, 0.003, 0.015)) and a door-handle bar
  // (capsule r 0.019, half-length 0.075) along x, exactly parallel to the claw's x edges.
  const PoseLanes claw = pose_all(Vec3::Zero(), Mat3::Identity());
  const float half[3] = {0.045f, 0.003f, 0.015f};
  const float r = 0.019f, hl = 0.075f;
  const Mat3 along_x = rot(Vec3::UnitY(), M_PI / 2);
  // Beside the +y face, 2 mm apart, then 1 mm into it: normal -y (from the bar into the claw),
  // pos midway between the bar's surface and the face, anywhere along the claw's length.
  for (const double gap : {0.002, -0.001}) {
    const LaneResult c = lane(collide_capsule_box(pose_all(Vec3(0.01, 0.003 + r + gap, 0), along_x), r, hl, claw, half), 0);
    EXPECT_NEAR(c.dist, gap, 1e-6);
    EXPECT_LE((c.normal + Vec3::UnitY()).norm(), 1e-5);
    EXPECT_NEAR(c.pos.y(), 0.003 + gap / 2, 1e-6);
    EXPECT_NEAR(c.pos.z(), 0.0, 1e-6);
    EXPECT_LE(std::abs(c.pos.x()), 0.045 + 1e-6);
  }
  // Over the claw's top +y edge (y 0.003, z 0.015), diagonally, 1 mm from it: the edge is the
  // closest feature, normal -(0, 1, 1)/sqrt 2, pos 0.5 mm out from the edge.
  const double a = (r + 0.001) / std::sqrt(2.0);
  const Vec3 diag = Vec3(0, 1, 1) / std::sqrt(2.0);
  const LaneResult c = lane(collide_capsule_box(pose_all(Vec3(0.02, 0.003 + a, 0.015 + a), along_x), r, hl, claw, half), 0);
  EXPECT_NEAR(c.dist, 0.001, 1e-6);
  EXPECT_LE((c.normal + diag).norm(), 1e-5);
  EXPECT_LE((Vec3(0, c.pos.y(), c.pos.z()) - (Vec3(0, 0.003, 0.015) + 0.0005 * diag)).norm(), 1e-6);
  EXPECT_LE(std::abs(c.pos.x()), 0.045 + 1e-6);
}

TEST(NarrowPhaseKnown, BoxBoxFaceContacts) {
  // Box 1: half 0.5 at the origin. Box 2: half 0.1, above it at (0.1, -0.05).
  const PoseLanes b1 = pose_all(Vec3::Zero(), Mat3::Identity());
  const float h1[3] = {0.5f, 0.5f, 0.5f}, h2[3] = {0.1f, 0.1f, 0.1f};
  // Turned 45 deg about x: its lowest feature is an edge along x, 0.1 sqrt 2 below its centre;
  // 2 mm deep, pos at the edge's centre, 1 mm below the top face.
  const double zc = 0.5 + 0.1 * std::sqrt(2.0) - 0.002;
  const ContactLanes edge = collide_box_box(b1, h1, pose_all(Vec3(0.1, -0.05, zc), rot(Vec3::UnitX(), M_PI / 4)), h2);
  expect_contact(edge, 0, -0.002, Vec3(0.1, -0.05, 0.499), Vec3::UnitZ(), 2e-6);
  // Turned 45 deg about z, face on face, 2 mm deep: pos at the bottom face's centre.
  const ContactLanes face = collide_box_box(b1, h1, pose_all(Vec3(0.1, -0.05, 0.598), rot(Vec3::UnitZ(), M_PI / 4)), h2);
  expect_contact(face, 0, -0.002, Vec3(0.1, -0.05, 0.499), Vec3::UnitZ(), 2e-6);
  // The same pair swapped: box 1 is now the incident box, normal -z, same point.
  const ContactLanes swapped = collide_box_box(pose_all(Vec3(0.1, -0.05, 0.598), rot(Vec3::UnitZ(), M_PI / 4)), h2, b1, h1);
  expect_contact(swapped, 0, -0.002, Vec3(0.1, -0.05, 0.499), -Vec3::UnitZ(), 2e-6);
  // Pushed in from the side (+x face), 4 mm: normal +x.
  const ContactLanes side = collide_box_box(b1, h1, pose_all(Vec3(0.596, 0.2, 0.1), Mat3::Identity()), h2);
  const LaneResult s = lane(side, 0);
  EXPECT_NEAR(s.dist, -0.004, 1e-6);
  EXPECT_LE((s.normal - Vec3::UnitX()).norm(), 1e-6);
  EXPECT_NEAR(s.pos.x(), 0.498, 1e-6);
}

TEST(NarrowPhaseKnown, BoxBoxEdgeEdge) {
  // Two cubes of half 0.1: box 1 turned 45 deg about y (top edge along y at z = 0.1 sqrt 2),
  // box 2 turned 45 deg about x (bottom edge along x, 0.1 sqrt 2 below its centre), at
  // (0.02, -0.03) and 3 mm of overlap. The edges cross above (0, -0.03): dist -0.003, normal +z.
  const float h[3] = {0.1f, 0.1f, 0.1f};
  const double top = 0.1 * std::sqrt(2.0);
  const PoseLanes b1 = pose_all(Vec3::Zero(), rot(Vec3::UnitY(), M_PI / 4));
  const PoseLanes b2 = pose_all(Vec3(0.02, -0.03, 2 * top - 0.003), rot(Vec3::UnitX(), M_PI / 4));
  expect_contact(collide_box_box(b1, h, b2, h), 0, -0.003, Vec3(0, -0.03, top - 0.0015), Vec3::UnitZ(), 2e-6);
  // Separated by 5 mm instead: the edge-edge distance is exact.
  const PoseLanes b3 = pose_all(Vec3(0.02, -0.03, 2 * top + 0.005), rot(Vec3::UnitX(), M_PI / 4));
  expect_contact(collide_box_box(b1, h, b3, h), 0, 0.005, Vec3(0, -0.03, top + 0.0025), Vec3::UnitZ(), 2e-6);
}

TEST(NarrowPhaseKnown, SpheresAndPlanes) {
  const PoseLanes o = pose_all(Vec3::Zero(), Mat3::Identity());
  // r 0.1 at the origin, r 0.2 at x 0.25: 5 cm deep, pos midway between x 0.1 and 0.05.
  expect_contact(collide_sphere_sphere(o, 0.1f, pose_all(Vec3(0.25, 0, 0), Mat3::Identity()), 0.2f), 0, -0.05,
                 Vec3(0.075, 0, 0), Vec3::UnitX(), 1e-6);
  // A tilted plane (normal (0, -sin 0.3, cos 0.3)) and a sphere 1 cm into it.
  const Mat3 tilt = rot(Vec3::UnitX(), 0.3);
  const Vec3 n = tilt.col(2);
  expect_contact(collide_plane_sphere(pose_all(Vec3::Zero(), tilt), pose_all(0.04 * n, Mat3::Identity()), 0.05f), 0,
                 -0.01, -0.005 * n, n, 1e-6);
  // An upright capsule (r 0.02, half-length 0.1) standing 2 mm into the table: its lower end.
  expect_contact(collide_plane_capsule(o, pose_all(Vec3(0.3, 0.1, 0.118), Mat3::Identity()), 0.02f, 0.1f), 0, -0.002,
                 Vec3(0.3, 0.1, -0.001), Vec3::UnitZ(), 1e-6);
  // A sphere r 0.05 whose centre is 1 cm inside a box's +x face (half 0.2): dist -0.06, normal -x.
  const float hb[3] = {0.2f, 0.2f, 0.2f};
  expect_contact(collide_sphere_box(pose_all(Vec3(0.19, 0.05, 0), Mat3::Identity()), 0.05f, o, hb), 0, -0.06,
                 Vec3(0.19 - 0.05 + 0.03, 0.05, 0), -Vec3::UnitX(), 1e-6);
}

// ---- symmetry and invariants ----

TEST(NarrowPhase, SwappingTheGeomsFlipsTheNormal) {
  for (const auto& pair : kPairs) {
    if (pair[0] == GeomType::kPlane) continue;
    std::mt19937 g(11 + int(pair[0]) * 4 + int(pair[1]));
    std::uniform_real_distribution<double> u(-1, 1);
    int compared = 0;
    for (int blk = 0; blk < 40; ++blk) {
      float sa[3], sb[3];
      for (int k = 0; k < 3; ++k) sa[k] = float(0.02 + 0.2 * (u(g) + 1)), sb[k] = float(0.02 + 0.2 * (u(g) + 1));
      PoseLanes pa{}, pb{};
      for (int i = 0; i < kLanes; ++i) {
        set_lane(pa, i, rounded(Vec3(u(g), u(g), u(g)) * 0.1, random_rotation(g)));
        set_lane(pb, i, rounded(Vec3(u(g), u(g), u(g)) * 0.4, random_rotation(g)));
      }
      const ContactLanes ab = collide(pair[0], sa, pa, pair[1], sb, pb);
      const ContactLanes ba = collide(pair[1], sb, pb, pair[0], sa, pa);
      for (int i = 0; i < kLanes; ++i) {
        const LaneResult x = lane(ab, i), y = lane(ba, i);
        EXPECT_NEAR(x.dist, y.dist, kTolDist) << pair_name(pair[0], pair[1]);
        // Same-type pairs run the function with the roles exchanged: where the answer is unique
        // the normal flips and the point stays.
        if (x.dist < -1e-3) {
          ++compared;
          EXPECT_LE((x.normal + y.normal).norm(), 1e-3) << pair_name(pair[0], pair[1]) << " lane " << i;
        }
      }
    }
    EXPECT_GT(compared, 100) << pair_name(pair[0], pair[1]);
  }
}

TEST(NarrowPhase, MovingGeomTwoByMinusNormalTimesDistTouches) {
  for (const auto& pair : kPairs) {
    std::mt19937 g(21 + int(pair[0]) * 4 + int(pair[1]));
    std::uniform_real_distribution<double> u(-1, 1);
    double worst = 0;
    for (int blk = 0; blk < 40; ++blk) {
      float sa[3], sb[3];
      for (int k = 0; k < 3; ++k) sa[k] = float(0.02 + 0.1 * (u(g) + 1)), sb[k] = float(0.02 + 0.1 * (u(g) + 1));
      PoseLanes pa{}, pb{};
      for (int i = 0; i < kLanes; ++i) {
        set_lane(pa, i, rounded(Vec3(u(g), u(g), u(g)) * 0.1, random_rotation(g)));
        set_lane(pb, i, rounded(Vec3(u(g), u(g), u(g)) * 0.3, random_rotation(g)));
      }
      const ContactLanes c = collide(pair[0], sa, pa, pair[1], sb, pb);
      PoseLanes moved = pb;
      for (int k = 0; k < 3; ++k) moved.p[k] = pb.p[k] - c.normal[k] * c.dist;
      const ContactLanes c2 = collide(pair[0], sa, pa, pair[1], sb, moved);
      for (int i = 0; i < kLanes; ++i) {
        // Box-box when separated: the SAT gap closes along its axis but another axis may still
        // separate, so only >= 0 holds.
        const bool lower_bound = pair[0] == GeomType::kBox && c.dist[i] > 0;
        if (lower_bound) {
          EXPECT_GE(c2.dist[i], -kTolDist);
        } else {
          EXPECT_NEAR(c2.dist[i], 0.0, 4e-6) << pair_name(pair[0], pair[1]) << " was " << c.dist[i];
          worst = std::max(worst, double(std::abs(c2.dist[i])));
        }
      }
    }
    std::printf("%-16s after the move |dist| <= %.2e\n", pair_name(pair[0], pair[1]).c_str(), worst);
  }
}

TEST(NarrowPhase, PlanePlaneIsRejected) {
  const float s[3] = {0, 0, 0};
  const PoseLanes p{};
  EXPECT_THROW(collide(GeomType::kPlane, s, p, GeomType::kPlane, s, p), std::invalid_argument);
}

}  // namespace
}  // namespace qmp::kernels::contact
