// The narrow phase's scalar double twins, written to be read: brute force over vertices, edges
// and faces, dense sampling refined by golden-section search, no lane tricks. Same conventions
// and same contract as narrow_phase.hpp (dist, pos midway, normal from geom 1 toward geom 2);
// the tests compare the lanes against these.
#pragma once

#include "kernels/spatial/spatial.hpp"

namespace qmp::kernels::contact {

struct PoseRef {
  spatial::Vec3 p = spatial::Vec3::Zero();      // position in world
  spatial::Mat3 R = spatial::Mat3::Identity();  // R_WG: column k is the geom's axis k in world
};

struct ContactRef {
  double dist = 0;
  spatial::Vec3 pos = spatial::Vec3::Zero();
  spatial::Vec3 normal = spatial::Vec3::UnitZ();
  // False when the deepest point (or the normal) is not isolated: another feature is within
  // 1e-3 of the size scale of being as deep, so another answer would be as right; the tests
  // then check the contact's defining properties instead of comparing pos with this one.
  bool pos_unique = true;
  bool normal_unique = true;
  // False when float rounding may legitimately change dist: box-box separated, with an edge-edge
  // cross product near the near-parallel cut-off (narrow_phase.hpp).
  bool dist_unique = true;
};

ContactRef collide_plane_sphere_ref(const PoseRef& plane, const PoseRef& s, double radius);
ContactRef collide_plane_capsule_ref(const PoseRef& plane, const PoseRef& c, double radius, double half_length);
ContactRef collide_plane_box_ref(const PoseRef& plane, const PoseRef& b, const double half[3]);
ContactRef collide_sphere_sphere_ref(const PoseRef& s1, double r1, const PoseRef& s2, double r2);
ContactRef collide_sphere_capsule_ref(const PoseRef& s, double radius, const PoseRef& c, double c_radius,
                                      double c_half_length);
ContactRef collide_sphere_box_ref(const PoseRef& s, double radius, const PoseRef& b, const double half[3]);
ContactRef collide_capsule_capsule_ref(const PoseRef& c1, double r1, double half_length1, const PoseRef& c2,
                                       double r2, double half_length2);
// Separated segment: its closest points to the box; touching or crossing: SAT penetration of the
// segment (over the box faces and the segment's cross products with the box's edges) plus radius.
ContactRef collide_capsule_box_ref(const PoseRef& c, double radius, double half_length, const PoseRef& b,
                                   const double half[3]);
// SAT over the face normals and the edge-edge cross products (near-parallel ones left out, as in
// the lanes), each box's extent along an axis found by projecting its 8 vertices. dist as collide_box_box: exact when penetrating, the SAT
// separation when separated.
ContactRef collide_box_box_ref(const PoseRef& b1, const double half1[3], const PoseRef& b2, const double half2[3]);

// The true distance between two separated boxes (0 when they touch or overlap): the least of the
// 16 vertex-box distances and the 144 edge-edge distances.
double box_box_distance_ref(const PoseRef& b1, const double half1[3], const PoseRef& b2, const double half2[3]);

// Separated boxes, the twin of box_box_closest: the closest pair over the 16 vertex-box and 144
// edge-edge feature pairs; pos_unique is false when another pair elsewhere is within 1e-3 of the
// size scale of as close (near-parallel faces).
ContactRef box_box_closest_ref(const PoseRef& b1, const double half1[3], const PoseRef& b2, const double half2[3]);

// Signed distance from a world point to a box (negative inside), and the closest points of two
// segments; used by the tests too.
double box_sdf_ref(const PoseRef& b, const double half[3], const spatial::Vec3& x);
void closest_segment_segment_ref(const spatial::Vec3& a1, const spatial::Vec3& b1, const spatial::Vec3& a2,
                                 const spatial::Vec3& b2, spatial::Vec3& c1, spatial::Vec3& c2);

}  // namespace qmp::kernels::contact
