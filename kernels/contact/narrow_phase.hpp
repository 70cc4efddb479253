// The contact narrow phase over kLanes instances: for one pair of geoms, one contact candidate
// per lane, the single deepest point. Branch-free per lane (candidates computed, picked with lane
// masks); the branches on geom type and size are uniform, as every lane holds the same pair.
//
// Conventions (MuJoCo's):
//   sphere: radius; capsule: radius and half_length of its segment, the segment along geom z;
//   box: half-sizes along geom x, y, z; plane: normal = geom z, infinite.
//   dist:   signed distance between the surfaces, < 0 when penetrating (the depth);
//   pos:    the contact point, midway between the two surfaces:
//             p1 = pos - normal * dist / 2 is geom 1's deepest point (its support in +normal),
//             p2 = pos + normal * dist / 2 is geom 2's deepest point (its support in -normal);
//   normal: unit, from geom 1 toward geom 2 (the direction geom 2 must move to separate).
// Every function is exact (to float rounding) for every dist < 0 and every dist >= 0, except
// box-box when separated (see collide_box_box; box_box_closest is exact there). "Exact" for penetration means the minimum
// translation distance for box-box and the sign-distance of the deepest point for the others.
// The scalar double twins are in narrow_phase_reference.hpp; the tests state the tolerances.
#pragma once

#include "kernels/articulated/lanes.hpp"

namespace qmp::kernels::contact {

// One contact candidate per lane.
struct ContactLanes {
  Lanes dist;       // (kLanes) signed distance, < 0: penetration depth
  Lanes pos[3];     // (3 x kLanes) contact point in world, midway between the surfaces
  Lanes normal[3];  // (3 x kLanes) unit normal in world, from geom 1 toward geom 2
};

// A geom's world pose for one block of lanes.
struct PoseLanes {
  Lanes p[3];  // (3 x kLanes) position in world
  Lanes R[9];  // (9 x kLanes) R_WG row-major: column k is the geom's axis k in world
};

// The model's geom types (kernels/articulated/model.hpp); the dispatcher handles all but
// kCylinder, which the loader refuses in a contact pair.
using GeomType = kernels::GeomType;

// Plane-sphere: exact for any dist.
ContactLanes collide_plane_sphere(const PoseLanes& plane, const PoseLanes& s, float radius);
// Plane-capsule: the deeper end of the segment (the first end, -half_length, on a tie); exact.
ContactLanes collide_plane_capsule(const PoseLanes& plane, const PoseLanes& c, float radius, float half_length);
// Plane-box: the deepest vertex; exact. When a box axis is within 1e-5 of parallel to the plane
// (|cos| < 1e-5), pos is the centre of the deepest edge or face instead of one of its corners.
ContactLanes collide_plane_box(const PoseLanes& plane, const PoseLanes& b, const float half[3]);

// Sphere-sphere: exact; concentric spheres get normal +z.
ContactLanes collide_sphere_sphere(const PoseLanes& s1, float r1, const PoseLanes& s2, float r2);
// Sphere-capsule: the centre's closest point on the segment; exact.
ContactLanes collide_sphere_capsule(const PoseLanes& s, float radius, const PoseLanes& c, float c_radius,
                                    float c_half_length);
// Sphere-box: the centre's closest box point when outside; when inside (or within 1e-6 m of the
// surface) the normal is the box face of least penetration. Exact.
ContactLanes collide_sphere_box(const PoseLanes& s, float radius, const PoseLanes& b, const float half[3]);

// Capsule-capsule: the closest points of the two segments (golden-section search on the first
// segment's parameter, 30 steps: the distance to a segment is convex; then a closed-form step
// on the piece it ended on and two alternating projections), exact in dist to float rounding
// including parallel segments (pos is then one of the closest pairs).
ContactLanes collide_capsule_capsule(const PoseLanes& c1, float r1, float half_length1, const PoseLanes& c2,
                                     float r2, float half_length2);
// Capsule-box. Segment apart from the box (by more than 1e-6 m): its point of least distance to
// the box (in closed form: the root of the squared distance's derivative, piecewise linear
// between the segment's crossings of the box's face planes; then two alternating projections)
// and the closest box point: exact. Segment touching or crossing the box: the exact penetration depth of segment and box
// by the separating axis test over the 3 box faces and the 3 cross products of the segment with
// the box axes (near-parallel ones, shorter than 1e-3, skipped), plus the radius; normal along
// that axis (a box face unless an edge axis is better by 1e-6 of the sizes); pos: the segment's
// deepest end (its centre when within 1e-5 of parallel) clamped into the box, or for an edge
// axis the midpoint of the closest points of segment and box edge, moved midway along normal.
ContactLanes collide_capsule_box(const PoseLanes& c, float radius, float half_length, const PoseLanes& b,
                                 const float half[3]);
// Box-box: separating axis test over the 15 axes (3 + 3 face normals, 9 edge-edge cross products;
// a cross product shorter than 1e-3, near-parallel edges, is skipped); the axis of largest
// separation (least penetration) gives normal and dist. Penetrating: dist is the exact
// penetration depth (minimum translation distance). Separated: dist is the SAT separation, a
// lower bound on the true distance (equal to it when the closest features are a face and a
// vertex or two edges; smaller near edge-vertex and vertex-vertex approaches).
// pos: for a face axis, the incident box's deepest vertex (the centre of its deepest edge or
// face when within 1e-5 of a tie) clamped into the reference box, moved along the normal to
// midway; for an edge axis, the midpoint of the closest points of the two support edges. Ties
// between parallel faces go to the larger face as reference (a later face axis must win by 2e-7
// of the summed half-sizes), so a small box flat on a large one gets the small face's centre; an
// edge axis must beat the best face axis by 1e-6 of the summed half-sizes, so rounding cannot
// pick it for face contacts. dist may be off by those biases (at most 1e-6 * summed half-sizes).
ContactLanes collide_box_box(const PoseLanes& b1, const float half1[3], const PoseLanes& b2, const float half2[3]);

// Separated boxes: the true distance and closest points (collide_box_box's SAT value is only a
// lower bound there). Two disjoint convex polytopes always have a closest pair with a point on an
// edge of one of them (the extreme points of the set of closest pairs lie on face boundaries), so
// the least of the 24 edge-box distances (each in closed form, as capsule-box) is exact; an edge
// whose separation along a trial direction already exceeds the best distance in every wanted
// lane is skipped. dist = |p2 - p1|, normal = (p2 - p1) / dist, pos = the midpoint. Meaningful
// only in lanes where the boxes are apart by more than about 1e-6 m; `want` marks the lanes the
// caller will use (the others only cost nothing).
ContactLanes box_box_closest(const PoseLanes& b1, const float half1[3], const PoseLanes& b2, const float half2[3],
                             LanesI want);

// The pair (type1, type2) in either order: the arguments are swapped and the normal flipped when
// the pair comes as (box, plane) etc. size: MuJoCo's geom_size, sphere {radius}, capsule {radius,
// half_length}, box {half x, y, z}; a plane's is unused. Throws std::invalid_argument for
// plane-plane.
ContactLanes collide(GeomType type1, const float size1[3], const PoseLanes& g1, GeomType type2, const float size2[3],
                     const PoseLanes& g2);

}  // namespace qmp::kernels::contact
