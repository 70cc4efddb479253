#pragma GCC optimize("fp-contract=fast")

#include "sim/articulated/contact.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "kernels/articulated/reference.hpp"
#include "kernels/contact/narrow_phase.hpp"

namespace qmp::sim::articulated {

using kernels::kLanes;
using kernels::Lanes;
using kernels::lanes_load;
using kernels::lanes_splat;
using kernels::lanes_store;
namespace kc = kernels::contact;

namespace {

float bounding_radius(kernels::GeomType type, const kernels::spatial::Vec3& size) {
  switch (type) {
    case kernels::GeomType::kPlane: return 0.0f;
    case kernels::GeomType::kSphere: return static_cast<float>(size[0]);
    case kernels::GeomType::kCapsule: return static_cast<float>(size[0] + size[1]);
    case kernels::GeomType::kCylinder: return static_cast<float>(std::hypot(size[0], size[1]));
    case kernels::GeomType::kBox: return static_cast<float>(size.norm());
  }
  return std::numeric_limits<float>::infinity();
}

struct V3 {
  Lanes x, y, z;
};
inline Lanes dot(const V3& a, const V3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross(const V3& a, const V3& b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }

inline Lanes lanes_sqrt(Lanes x) {
  Lanes r;
  for (int l = 0; l < kLanes; ++l) r[l] = std::sqrt(x[l]);
  return r;
}

// Separated boxes: the narrow phase's separating-axis value is only a lower bound on their
// distance, and a speculative contact built on it is a ghost: its plane is the face's infinite
// plane, so a box sliding past a face (apart along another axis) is stopped as if it hit it.
// In separated lanes closer than the speculative distance (the only ones that can become active)
// the contact becomes the boxes' closest points (kc::box_box_closest: exact), their distance and
// their direction. (Alternating projections, before, crept near parallel faces: 12 of them left
// the gripper base 0.57 mm from the door panel seen at 13.2 mm.)
void refine_separated_boxes(const kc::PoseLanes& A, const float* ha, const kc::PoseLanes& B, const float* hb,
                            float speculative_distance, kc::ContactLanes& c) {
  const auto want = (c.dist > 0.0f) & (c.dist < speculative_distance);
  const kc::ContactLanes r = kc::box_box_closest(A, ha, B, hb, want);
  const auto use = want & (r.dist > 1e-6f);
  c.dist = use ? r.dist : c.dist;
  for (int k = 0; k < 3; ++k) {
    c.normal[k] = use ? r.normal[k] : c.normal[k];
    c.pos[k] = use ? r.pos[k] : c.pos[k];
  }
}

// World position, in one block, of the point c fixed to link `link`, or (link -1) fixed to the
// world and moved by the top-level body `top`'s per-instance offset (none when top is -1).
V3 world_point(const kernels::LinkFramesLanes& f, int link, int top, const float c[3], const float* top_offset,
               size_t stride) {
  Lanes w[3];
  if (link >= 0) {  // p_WL + R_LW^T c
    const Lanes* R = f.R_LW[link];
    for (int a = 0; a < 3; ++a) w[a] = f.p_WL[link][a] + (R[a] * c[0] + R[3 + a] * c[1] + R[6 + a] * c[2]);
  } else {
    for (int a = 0; a < 3; ++a) w[a] = lanes_splat(c[a]);
    if (top_offset && top >= 0)
      for (int a = 0; a < 3; ++a) w[a] += lanes_load(top_offset + (3 * top + a) * stride);
  }
  return {w[0], w[1], w[2]};
}

// World pose of geom g in one block.
kc::PoseLanes geom_pose(const kernels::ArticulatedModel& model, const ContactModel& cm,
                        const kernels::LinkFramesLanes& f, const float* top_offset, size_t stride, int g) {
  const float* loc = &cm.local[12 * g];
  kc::PoseLanes P;
  const int l = model.geom_link[g];
  if (l < 0) {
    for (int j = 0; j < 9; ++j) P.R[j] = lanes_splat(loc[j]);
  } else {  // R_WG = R_LW^T R_LG
    const Lanes* R = f.R_LW[l];
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c) P.R[3 * a + c] = R[a] * loc[c] + R[3 + a] * loc[3 + c] + R[6 + a] * loc[6 + c];
  }
  const V3 p = world_point(f, l, model.geom_top[g], loc + 9, top_offset, stride);
  P.p[0] = p.x;
  P.p[1] = p.y;
  P.p[2] = p.z;
  return P;
}

// The pose of the geom in pose slot k, in lane l of the unit's instance at index[l]: the float
// offset of that instance's lane of block 0's entries in poses (blocks x slots). fixed_rotation:
// R is the same in every lane.
void gather_pose(const kc::PoseLanes* poses, int k_slot, kernels::LanesI index, bool fixed_rotation,
                 kc::PoseLanes& out) {
  const float* base = reinterpret_cast<const float*>(&poses[k_slot]);
  for (int k = 0; k < 3; ++k) out.p[k] = kernels::lanes_gather(base + k * kLanes, index);
  for (int k = 0; k < 9; ++k)
    out.R[k] = fixed_rotation ? poses[k_slot].R[k] : kernels::lanes_gather(base + (3 + k) * kLanes, index);
}

// Distance from the box (pose B, half-sizes h) to the point x; 0 inside.
Lanes box_point_distance(const kc::PoseLanes& B, const float h[3], const kc::PoseLanes& X) {
  const V3 d{X.p[0] - B.p[0], X.p[1] - B.p[1], X.p[2] - B.p[2]};
  Lanes out2 = {};
  for (int k = 0; k < 3; ++k) {  // R^T d: column k of R_WG is the box's axis k
    const Lanes u = B.R[k] * d.x + B.R[3 + k] * d.y + B.R[6 + k] * d.z;
    Lanes o = (u < 0.0f ? -u : u) - h[k];
    o = o > 0.0f ? o : Lanes{};
    out2 += o * o;
  }
  return lanes_sqrt(out2);
}

// A lower bound on the distance between two geoms' surfaces from their bounding spheres, a box's
// distance to the other's bounding sphere (flat boxes: much tighter than their sphere), and a
// plane's half-space: when it exceeds the speculative distance in every lane, the narrow phase is
// skipped for the block.
Lanes bound_gap(const kernels::ArticulatedModel& model, const ContactModel& cm, int g1, const kc::PoseLanes& P1, int g2,
                const kc::PoseLanes& P2) {
  const bool plane1 = model.geom_type[g1] == kernels::GeomType::kPlane;
  const bool plane2 = model.geom_type[g2] == kernels::GeomType::kPlane;
  if (plane1 || plane2) {
    const kc::PoseLanes& pl = plane1 ? P1 : P2;
    const kc::PoseLanes& o = plane1 ? P2 : P1;
    const float r = cm.bound_radius[plane1 ? g2 : g1];
    // The plane's normal is its z axis: column 2 of R_WG.
    const V3 n{pl.R[2], pl.R[5], pl.R[8]};
    const V3 d{o.p[0] - pl.p[0], o.p[1] - pl.p[1], o.p[2] - pl.p[2]};
    return dot(n, d) - r;
  }
  const V3 d{P2.p[0] - P1.p[0], P2.p[1] - P1.p[1], P2.p[2] - P1.p[2]};
  Lanes gap = lanes_sqrt(dot(d, d)) - (cm.bound_radius[g1] + cm.bound_radius[g2]);
  if (model.geom_type[g1] == kernels::GeomType::kBox) {
    const Lanes b = box_point_distance(P1, &cm.size[3 * g1], P2) - cm.bound_radius[g2];
    gap = b > gap ? b : gap;
  }
  if (model.geom_type[g2] == kernels::GeomType::kBox) {
    const Lanes b = box_point_distance(P2, &cm.size[3 * g2], P1) - cm.bound_radius[g1];
    gap = b > gap ? b : gap;
  }
  return gap;
}

// Adds sign * (d . column_j(point)) to J for every joint that moves link `link`.
void add_jacobian(const ContactModel& cm, const kernels::LinkFramesLanes& f, int link, const V3& d, const V3& point,
                  float sign, const kernels::ArticulatedModel& model, Lanes* J) {
  if (link < 0) return;
  for (int j : cm.chain[link]) {
    const Lanes* R = f.R_LW[j];
    const V3 axis{R[6], R[7], R[8]};  // row 2 of R_LW: link j's z (its joint axis) in world
    Lanes c;
    if (model.joint_type[j] == kernels::JointType::kHinge) {
      const V3 r{point.x - f.p_WL[j][0], point.y - f.p_WL[j][1], point.z - f.p_WL[j][2]};
      c = dot(d, cross(axis, r));
    } else {
      c = dot(d, axis);
    }
    J[j] += sign * c;
  }
}

}  // namespace

ContactModel::ContactModel(const kernels::ArticulatedModel& model) : npair(model.npair), nv(model.nv()) {
  chain.resize(model.nlink);
  for (int i = 0; i < model.nlink; ++i) {
    for (int j = i; j >= 0; j = model.parent[j]) chain[i].push_back(j);
    std::reverse(chain[i].begin(), chain[i].end());
  }
  for (int i = 0; i < model.nlink; ++i) {
    bool slides = true;
    for (int j : chain[i]) slides = slides && model.joint_type[j] == kernels::JointType::kSlide;
    fixed_rotation.push_back(slides);
  }
  // The soft limits: limited joints that no actuator drives.
  Eigen::MatrixXd M_inv0;
  for (int j = 0; j < nv; ++j) {
    const bool driven = std::find(model.actuator_link.begin(), model.actuator_link.end(), j) != model.actuator_link.end();
    if (!model.limited[j] || driven) continue;
    if (M_inv0.size() == 0) {
      kernels::RefData rd(model);
      Eigen::MatrixXd M;
      kernels::crba(model, rd, model.qpos0, M);
      M_inv0 = M.inverse();
    }
    const float w = static_cast<float>(M_inv0(j, j));
    const bool alone = model.parent[j] < 0 && std::find(model.parent.begin(), model.parent.end(), j) == model.parent.end();
    const kernels::spatial::Vec3 axis = model.X_tree[j].E.row(2).transpose();  // a root joint's axis in the world
    const double g = model.gravity.norm();
    const bool quiet = alone && (model.joint_type[j] == kernels::JointType::kSlide ? std::abs(axis.dot(model.gravity)) <= 1e-12 * g
                                                                                 : axis.cross(model.gravity).norm() <= 1e-12 * g);
    limits.push_back({j, 1.0f, static_cast<float>(-model.range_lo[j]), w, quiet});
    limits.push_back({j, -1.0f, static_cast<float>(model.range_hi[j]), w, quiet});
    soft_limit_joints.push_back(j);
  }
  for (int p = 0; p < model.npair; ++p) {
    std::vector<int> joints;
    for (int link : {model.geom_link[model.pair_geom1[p]], model.geom_link[model.pair_geom2[p]]})
      if (link >= 0) joints.insert(joints.end(), chain[link].begin(), chain[link].end());
    std::sort(joints.begin(), joints.end());
    joints.erase(std::unique(joints.begin(), joints.end()), joints.end());
    pair_joints.push_back(joints);
  }
  std::vector<char> in_pair(model.ngeom, 0);
  for (int p = 0; p < model.npair; ++p) in_pair[model.pair_geom1[p]] = in_pair[model.pair_geom2[p]] = 1;
  geom_slot.assign(model.ngeom, -1);
  for (int g = 0; g < model.ngeom; ++g)
    if (in_pair[g]) {
      geom_slot[g] = static_cast<int>(pair_geoms.size());
      pair_geoms.push_back(g);
    }
  for (int g = 0; g < model.ngeom; ++g) {
    bound_radius.push_back(bounding_radius(model.geom_type[g], model.geom_size[g]));
    for (int k = 0; k < 3; ++k) size.push_back(static_cast<float>(model.geom_size[g][k]));
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c) local.push_back(static_cast<float>(model.geom_R[g](a, c)));
    for (int k = 0; k < 3; ++k) local.push_back(static_cast<float>(model.geom_pos[g][k]));
  }
  build_bodies(model);
}

void ContactModel::build_bodies(const kernels::ArticulatedModel& model) {
  // Bodies: the pair geoms by (link), or by (-1, top) for <worldbody> geoms.
  geom_body.assign(model.ngeom, -1);
  std::vector<std::vector<int>> members;
  for (int g : pair_geoms) {
    const int link = model.geom_link[g], top = link < 0 ? model.geom_top[g] : -1;
    int b = 0;
    while (b < int(bodies.size()) && !(bodies[b].link == link && bodies[b].top == top)) ++b;
    if (b == int(bodies.size())) {
      bodies.push_back(Body{link, top});
      members.emplace_back();
    }
    geom_body[g] = b;
    members[b].push_back(g);
  }
  // Each sphere: centred on the box around its geoms' spheres (in the frame their positions are
  // in), grown by 1e-4 relative and 0.1 mm so that float rounding in the lanes cannot make it
  // tighter than a geom's own bound.
  for (size_t b = 0; b < bodies.size(); ++b) {
    Body& body = bodies[b];
    bool plane = false;
    kernels::spatial::Vec3 lo = kernels::spatial::Vec3::Constant(1e300), hi = -lo;
    for (int g : members[b]) {
      plane = plane || model.geom_type[g] == kernels::GeomType::kPlane;
      const double r = bound_radius[g];
      lo = lo.cwiseMin(model.geom_pos[g] - kernels::spatial::Vec3::Constant(r));
      hi = hi.cwiseMax(model.geom_pos[g] + kernels::spatial::Vec3::Constant(r));
    }
    const kernels::spatial::Vec3 c = 0.5 * (lo + hi);
    double radius = 0;
    for (int g : members[b]) radius = std::max(radius, (model.geom_pos[g] - c).norm() + double(bound_radius[g]));
    for (int k = 0; k < 3; ++k) body.center[k] = static_cast<float>(c[k]);
    body.radius = plane ? std::numeric_limits<float>::infinity() : static_cast<float>(radius * (1 + 1e-4) + 1e-4);
  }
  for (int p = 0; p < model.npair; ++p) {
    const std::array<int, 2> bp = {geom_body[model.pair_geom1[p]], geom_body[model.pair_geom2[p]]};
    auto it = std::find(body_pairs.begin(), body_pairs.end(), bp);
    if (it == body_pairs.end()) {
      body_pairs.push_back(bp);
      body_pair_slots.emplace_back();
      it = body_pairs.end() - 1;
    }
    const int k = int(it - body_pairs.begin());
    pair_body_pair.push_back(k);
    for (int g : {model.pair_geom1[p], model.pair_geom2[p]})
      if (std::find(body_pair_slots[k].begin(), body_pair_slots[k].end(), geom_slot[g]) == body_pair_slots[k].end())
        body_pair_slots[k].push_back(geom_slot[g]);
  }
}

void ContactScratch::reserve(int npair, int nv) {
  column.resize(kLanes, -1);
  if (static_cast<int>(s_const.size()) >= npair && rows.size() >= size_t(npair) * 3 * 2 * nv) return;
  rows.assign(size_t(npair) * 3 * 2 * nv, Lanes{});
  inv_mass.assign(size_t(npair) * 3, Lanes{});
  s_const.assign(npair, Lanes{});
  mu.assign(npair, Lanes{});
  coupling.assign(size_t(npair) * 2, Lanes{});
  slot_lambda.assign(size_t(npair) * 3, Lanes{});
  slot_pair.assign(size_t(npair) * kLanes, -1);
  law_mass_scale.assign(npair, Lanes{});
  law_impulse_scale.assign(npair, Lanes{});
  law_bias.assign(npair, Lanes{});
}

namespace {
// MuJoCo clamps the impedances to [mjMINIMP, mjMAXIMP].
float clamped_impedance(float d) { return std::clamp(d, 1e-4f, 0.9999f); }
}  // namespace

float limit_impedance(const ContactOptions& opt, float r) {
  const float dmin = clamped_impedance(opt.limit_dmin), dmax = clamped_impedance(opt.limit_dmax);
  const float x = std::abs(r) / opt.limit_width;
  if (!(opt.limit_width > 0.0f) || x >= 1.0f) return dmax;
  const float mid = opt.limit_midpoint, p = opt.limit_power;
  float y = x;
  if (p != 1.0f)
    y = x <= mid ? std::pow(x, p) / std::pow(mid, p - 1.0f) : 1.0f - std::pow(1.0f - x, p) / std::pow(1.0f - mid, p - 1.0f);
  return dmin + y * (dmax - dmin);
}

LimitLaw limit_law(const ContactOptions& opt, float h, float r, float v0, float rho) {
  const float d = limit_impedance(opt, r);
  const float dmax = clamped_impedance(opt.limit_dmax);
  const float tc = std::max(opt.limit_timeconst, 2.0f * h);  // MuJoCo's refsafe: no stiffer than the step resolves
  const float B = 2.0f / (dmax * tc);
  const float K = 1.0f / (dmax * dmax * tc * tc * opt.limit_dampratio * opt.limit_dampratio);
  const float a_ref = -B * v0 - K * d * r;
  const float mass_scale = d / (d + (1.0f - d) * rho);
  return {mass_scale, 1.0f - mass_scale, -(v0 + h * a_ref)};
}

void collide_unit(const kernels::ArticulatedModel& model, const kernels::LanesModel& lanes, const ContactModel& cm,
                  const ContactOptions& opt, int nb, int first_column, const float* q, const float* top_offset,
                  size_t stride, float* lambda, uint8_t* live, float* dist_out, uint8_t* dist_live,
                  UnitContacts& u) {
  const int nv = cm.nv, npair = cm.npair, n_inst = nb * kLanes;
  u.first_column = first_column;
  u.n_inst = n_inst;
  u.npair = cm.nrow_pairs();
  u.n_group = 0;
  u.count.assign(n_inst, 0);
  if (u.ref.size() < size_t(n_inst) * u.npair) u.ref.resize(size_t(n_inst) * u.npair);
  if (u.frames.size() < size_t(nb)) u.frames.resize(nb);
  const int ng = static_cast<int>(cm.pair_geoms.size());  // poses only of the pair list's geoms, by slot
  if (u.pose.size() < size_t(nb) * ng) u.pose.resize(size_t(nb) * ng);
  const int nbody = static_cast<int>(cm.bodies.size()), nbp = static_cast<int>(cm.body_pairs.size());
  if (u.body_pair_near.size() < size_t(nb) * nbp) u.body_pair_near.resize(size_t(nb) * nbp);
  // Dense over each block: link frames, the bodies' spheres, then the poses of the geoms of the
  // body pairs whose spheres are near in some lane.
  if (u.body_center.size() < size_t(3) * nbody) u.body_center.resize(size_t(3) * nbody);
  if (u.slot_needed.size() < size_t(ng)) u.slot_needed.resize(ng);
  Lanes* body_center = u.body_center.data();
  uint8_t* slot_needed = u.slot_needed.data();
  for (int b = 0; b < nb; ++b) {
    const size_t off = size_t(first_column) + size_t(b) * kLanes;
    const float* top = top_offset ? top_offset + off : nullptr;
    kernels::link_frames_lanes(lanes, q + off, stride, top, model.link_top.data(), u.frames[b]);
    const kernels::LinkFramesLanes& f = u.frames[b];
    for (int i = 0; i < nbody; ++i) {
      const ContactModel::Body& body = cm.bodies[i];
      const V3 w = world_point(f, body.link, body.top, body.center, top, stride);
      body_center[3 * i] = w.x;
      body_center[3 * i + 1] = w.y;
      body_center[3 * i + 2] = w.z;
    }
    std::fill_n(slot_needed, ng, uint8_t(b == 0));
    for (int k = 0; k < nbp; ++k) {
      const auto [b1, b2] = cm.body_pairs[k];
      const Lanes* c1 = &body_center[3 * b1];
      const Lanes* c2 = &body_center[3 * b2];
      const V3 d{c2[0] - c1[0], c2[1] - c1[1], c2[2] - c1[2]};
      const auto near = lanes_sqrt(dot(d, d)) - (cm.bodies[b1].radius + cm.bodies[b2].radius) < opt.speculative_distance;
      bool any = false;
      for (int l = 0; l < kLanes; ++l) any |= near[l] != 0;
      u.body_pair_near[size_t(b) * nbp + k] = any;
      if (any)
        for (int slot : cm.body_pair_slots[k]) slot_needed[slot] = 1;
    }
    for (int k = 0; k < ng; ++k)
      if (slot_needed[k]) u.pose[size_t(b) * ng + k] = geom_pose(model, cm, f, top, stride, cm.pair_geoms[k]);
  }
  const Lanes inf = lanes_splat(std::numeric_limits<float>::infinity());
  constexpr int frame_floats = sizeof(kernels::LinkFramesLanes) / sizeof(float);
  const int pose_floats = ng * int(sizeof(kc::PoseLanes) / sizeof(float));
  int cand[kMaxUnitBlocks * kLanes];  // (block b's are written 16 at a time from at most b * kLanes)
  for (int p = 0; p < npair; ++p) {
    const int g1 = model.pair_geom1[p], g2 = model.pair_geom2[p];
    float* lam = lambda + size_t(3 * p) * stride;
    float* dist_p = dist_out ? dist_out + size_t(p) * stride : nullptr;
    // The candidates: the unit's instances whose bounds do not rule the pair out. The others'
    // impulses are cleared and their distance is +inf.
    int n_cand = 0;
    for (int b = 0; b < nb; ++b) {
      const size_t off = size_t(first_column) + size_t(b) * kLanes;
      kernels::LanesI is_cand = {};
      if (u.body_pair_near[size_t(b) * nbp + cm.pair_body_pair[p]]) {
        const kc::PoseLanes& P1 = u.pose[size_t(b) * ng + cm.geom_slot[g1]];
        const kc::PoseLanes& P2 = u.pose[size_t(b) * ng + cm.geom_slot[g2]];
        is_cand = bound_gap(model, cm, g1, P1, g2, P2) < opt.speculative_distance;
      }
      uint8_t* live_pb = live ? live + off / kLanes * npair + p : nullptr;
      if (!live_pb || *live_pb)
        for (int r = 0; r < 3; ++r) {
          float* lr = lam + r * stride + off;
          lanes_store(lr, is_cand ? lanes_load(lr) : Lanes{});
        }
      if (live_pb) *live_pb = 0;  // set again below for the lanes that stay in contact
      const int n_before = n_cand;
      n_cand += kernels::lanes_compress_indices(is_cand, b * kLanes, cand + n_cand);
      if (dist_p) {
        // A row already +inf in every lane stays so without a store (most pairs in most blocks).
        uint8_t* dl = dist_live ? dist_live + off / kLanes * npair + p : nullptr;
        if (!dl || *dl || n_cand > n_before) lanes_store(dist_p + off, is_cand ? Lanes{} : inf);
        if (dl) *dl = n_cand > n_before;
      }
    }
    // The narrow phase on the candidates, kLanes at a time (a pair has few per block: gathering
    // them from the unit's blocks fills the lanes).
    for (int c0 = 0; c0 < n_cand; c0 += kLanes) {
      const int n = std::min(kLanes, n_cand - c0);
      int inst[kLanes];
      for (int l = 0; l < kLanes; ++l) inst[l] = cand[c0 + std::min(l, n - 1)];  // padding repeats a candidate
      // Gather offsets (floats) of each lane's instance: in the poses, the frames, q.
      kernels::LanesI at_pose, at_frame, at_q;
      for (int l = 0; l < kLanes; ++l) {
        const int b = inst[l] / kLanes, sl = inst[l] % kLanes;
        at_pose[l] = b * pose_floats + sl;
        at_frame[l] = b * frame_floats + sl;
        at_q[l] = first_column + inst[l];
      }
      kc::PoseLanes P1, P2;
      auto fixed = [&](int geom) { return model.geom_link[geom] < 0 || cm.fixed_rotation[model.geom_link[geom]]; };
      gather_pose(u.pose.data(), cm.geom_slot[g1], at_pose, fixed(g1), P1);
      gather_pose(u.pose.data(), cm.geom_slot[g2], at_pose, fixed(g2), P2);
      kc::ContactLanes c =
          kc::collide(model.geom_type[g1], &cm.size[3 * g1], P1, model.geom_type[g2], &cm.size[3 * g2], P2);
      if (model.geom_type[g1] == kernels::GeomType::kBox && model.geom_type[g2] == kernels::GeomType::kBox) {
        // Only a lane separated by less than the speculative distance can become active: the
        // SAT value is a lower bound, so a lane at or past it stays out whatever the refinement.
        bool refine = false;
        for (int l = 0; l < kLanes; ++l) refine |= c.dist[l] > 0.0f && c.dist[l] < opt.speculative_distance;
        if (refine) refine_separated_boxes(P1, &cm.size[3 * g1], P2, &cm.size[3 * g2], opt.speculative_distance, c);
      }
      bool any = false;
      Lanes active = {};
      for (int l = 0; l < n; ++l) {
        const size_t col = size_t(first_column + inst[l]);
        if (dist_p) dist_p[col] = c.dist[l];
        if (c.dist[l] < opt.speculative_distance) {
          active[l] = 1.0f;
          any = true;
        } else {
          for (int r = 0; r < 3; ++r) lam[r * stride + col] = 0.0f;
        }
      }
      if (!any) continue;

      const int g = u.n_group++;
      u.reserve_groups(u.n_group, nv);
      u.group_pair[g] = p;
      for (int l = 0; l < kLanes; ++l) {
        const bool near = l < n && active[l] != 0.0f;
        u.group_column[size_t(g) * kLanes + l] = near ? first_column + inst[l] : -1;
        if (!near) continue;
        u.ref[size_t(inst[l]) * u.npair + u.count[inst[l]]++] = g * kLanes + l;
        if (live) live[size_t(first_column + inst[l]) / kLanes * npair + p] = 1;
      }
      // The joint frames and values of the lanes' instances, for the Jacobian rows.
      // (add_jacobian reads a joint's axis, row 2 of R_LW, and a hinge's origin.)
      kernels::LinkFramesLanes f;
      const kernels::LinkFramesLanes& f0 = u.frames[0];
      for (int j : cm.pair_joints[p]) {
        for (int k = 6; k < 9; ++k)
          f.R_LW[j][k] = cm.fixed_rotation[j] ? f0.R_LW[j][k] : kernels::lanes_gather(&f0.R_LW[j][k][0], at_frame);
        if (model.joint_type[j] == kernels::JointType::kHinge)
          for (int k = 0; k < 3; ++k) f.p_WL[j][k] = kernels::lanes_gather(&f0.p_WL[j][k][0], at_frame);
      }

      const V3 nrm{c.normal[0], c.normal[1], c.normal[2]};
      // Tangent basis, branch-free: cross n with the world axis it is least aligned with.
      Lanes ax;
      for (int l = 0; l < kLanes; ++l) ax[l] = std::fabs(nrm.x[l]);
      const auto use_z = ax >= 0.57735f;
      V3 t1{use_z ? nrm.y : Lanes{}, use_z ? -nrm.x : nrm.z, use_z ? Lanes{} : -nrm.y};
      const Lanes inv_len = 1.0f / lanes_sqrt(dot(t1, t1));
      t1 = {t1.x * inv_len, t1.y * inv_len, t1.z * inv_len};
      const V3 t2 = cross(nrm, t1);
      const V3 point{c.pos[0], c.pos[1], c.pos[2]};
      const V3 dirs[3] = {nrm, t1, t2};
      Lanes q_dot_J = {};
      for (int r = 0; r < 3; ++r) {
        Lanes* J = &u.rows[(size_t(g) * 3 + r) * nv];
        std::fill(J, J + nv, Lanes{});
        add_jacobian(cm, f, model.geom_link[g2], dirs[r], point, 1.0f, model, J);
        add_jacobian(cm, f, model.geom_link[g1], dirs[r], point, -1.0f, model, J);
        for (int j = 0; j < nv; ++j) J[j] *= active;  // lanes out of contact get empty rows
        if (r == 0)  // J is 0 but on the pair's joints
          for (int j : cm.pair_joints[p]) q_dot_J += J[j] * kernels::lanes_gather(q + j * stride, at_q);
      }
      u.s_const[g] = c.dist - q_dot_J;
      // condim 1 is frictionless; 3 (and 4, 6: torsional and rolling friction are not modelled) slide.
      u.mu[g] = active * (model.pair_condim[p] == 1 ? 0.0f : static_cast<float>(model.pair_friction[p]));
    }
  }
}

void collect_limits(const ContactModel& cm, bool enabled, int nb, int first_column, const float* q, const float* qvel,
                    size_t stride, float horizon, float speculative_distance, float* lambda, float* has_row,
                    UnitContacts& u) {
  const int nv = cm.nv;
  for (int j : cm.soft_limit_joints)
    std::fill_n(has_row + size_t(j) * stride + first_column, size_t(nb) * kLanes, 0.0f);
  // Per instance, the joints its contacts move (bit j), from the contacts alone (before the limit
  // rows add to the counts).
  static_assert(kernels::kMaxLanesLinks <= 64);
  uint64_t touched[kMaxUnitBlocks * kLanes];
  for (int i = 0; i < nb * kLanes; ++i) {
    touched[i] = 0;
    for (int k = 0; k < u.count[i]; ++k)
      for (int j : cm.pair_joints[u.group_pair[u.ref[size_t(i) * u.npair + k] / kLanes]]) touched[i] |= uint64_t(1) << j;
  }
  for (int k = 0; k < cm.nlimit(); ++k) {
    const ContactModel::Limit& lim = cm.limits[k];
    const int slot_pair = cm.npair + k;
    float* lam = lambda + size_t(3 * slot_pair) * stride;
    for (int b = 0; b < nb; ++b) {
      const size_t off = size_t(first_column) + size_t(b) * kLanes;
      const Lanes qj = lanes_load(q + size_t(lim.joint) * stride + off);
      const Lanes vj = lanes_load(qvel + size_t(lim.joint) * stride + off);
      const Lanes r = lim.s_const + lim.sign * qj;
      Lanes speed;
      kernels::LanesI pushed;  // a contact on its body this control step (or, unless quiet, gravity) may push it
      for (int l = 0; l < kLanes; ++l) {
        speed[l] = std::abs(vj[l]);
        pushed[l] = enabled && (!lim.quiet || (touched[b * kLanes + l] >> lim.joint & 1)) ? -1 : 0;
      }
      const kernels::LanesI on = enabled ? kernels::LanesI{} - 1 : kernels::LanesI{};
      const auto near = ((r < 0.0f) & on) | ((r < 2.0f * horizon * speed) & on) | ((r < speculative_distance) & pushed);
      bool any = false;
      for (int l = 0; l < kLanes; ++l) any |= near[l] != 0;
      for (int row = 0; row < 3; ++row) {
        float* lr = lam + row * stride + off;
        lanes_store(lr, near ? lanes_load(lr) : Lanes{});
      }
      if (!any) continue;
      const int g = u.n_group++;
      u.reserve_groups(u.n_group, nv);
      u.group_pair[g] = slot_pair;
      Lanes* J = &u.rows[size_t(g) * 3 * nv];
      std::fill(J, J + 3 * nv, Lanes{});
      float* flags = has_row + size_t(lim.joint) * stride + off;
      for (int l = 0; l < kLanes; ++l) {
        const int i = b * kLanes + l;
        u.group_column[size_t(g) * kLanes + l] = near[l] ? first_column + i : -1;
        if (!near[l]) continue;
        u.ref[size_t(i) * u.npair + u.count[i]++] = g * kLanes + l;
        J[lim.joint][l] = lim.sign;
        flags[l] = 1.0f;
      }
      u.s_const[g] = near ? lanes_splat(lim.s_const) : Lanes{};
      u.mu[g] = Lanes{};
    }
  }
}

void set_limit_laws(const ContactModel& cm, const ContactOptions& opt, float h, const float* q, const float* qvel,
                    const float* qacc, size_t stride, ContactScratch& s) {
  s.has_limits = false;
  for (int k = 0; k < s.n_active; ++k) {
    Lanes ms = {}, is = {}, bias = {};
    for (int l = 0; l < kLanes; ++l) {
      const int p = s.slot_pair[size_t(k) * kLanes + l];
      if (p < cm.npair) continue;  // a contact or an empty slot
      const ContactModel::Limit& lim = cm.limits[p - cm.npair];
      const size_t at = size_t(lim.joint) * stride + size_t(s.column[l]);
      const float r = lim.s_const + lim.sign * q[at];
      const float v0 = lim.sign * (qvel[at] - h * qacc[at]);
      // Short of the stop at the substep's start, MuJoCo's limit is off: no impulse (mass scale 0,
      // impulse scale 1 clears what the warm start applied).
      const float rho = lim.inv_weight0 * s.inv_mass[size_t(k) * 3][l];  // a0inv / a
      const LimitLaw law = r > 0.0f ? LimitLaw{0.0f, 1.0f, 0.0f} : limit_law(opt, h, r, v0, rho);
      ms[l] = law.mass_scale, is[l] = law.impulse_scale, bias[l] = law.bias;
      s.has_limits = true;
    }
    s.law_mass_scale[k] = ms, s.law_impulse_scale[k] = is, s.law_bias[k] = bias;
  }
}

void UnitContacts::reserve_groups(int n, int nv) {
  // (A thread's unit serves every engine it steps: nv may differ between calls.)
  if (static_cast<int>(group_pair.size()) >= n && rows.size() >= group_pair.size() * 3 * nv) return;
  const size_t cap = std::max<size_t>(size_t(n), 2 * group_pair.size());
  group_pair.resize(cap);
  group_column.resize(cap * kLanes);
  rows.resize(cap * 3 * nv);
  s_const.resize(cap);
  mu.resize(cap);
}

int pack_contacts(const UnitContacts& u, int nv, const float* lambda, size_t stride, ContactScratch* solver) {
  const int npair = u.npair;
  int max_count = 0;
  for (int i = 0; i < u.n_inst; ++i) max_count = std::max(max_count, u.count[i]);
  // The instances in contact, most contacts first, then by column (a counting sort: stable and
  // the same whatever thread runs the unit).
  int order[kMaxUnitBlocks * kLanes];
  int n_order = 0;
  for (int k = max_count; k > 0; --k)
    for (int i = 0; i < u.n_inst; ++i)
      if (u.count[i] == k) order[n_order++] = i;
  const size_t row_len = size_t(3) * 2 * nv;  // J then W of each of the three rows
  const int n_solver = (n_order + kLanes - 1) / kLanes;
  for (int v = 0; v < n_solver; ++v) {
    ContactScratch& s = solver[v];
    s.reserve(npair, nv);
    const int n_slot = u.count[order[v * kLanes]];
    int inst[kLanes];
    for (int vl = 0; vl < kLanes; ++vl) {
      inst[vl] = v * kLanes + vl < n_order ? order[v * kLanes + vl] : -1;
      s.column[vl] = inst[vl] < 0 ? -1 : u.first_column + inst[vl];
    }
    // Slot by slot, each lane's k-th contact gathered from its group's lane; lanes with fewer
    // contacts get empty slots: zero rows, impulses and friction add nothing.
    const float* rows = reinterpret_cast<const float*>(u.rows.data());
    const float* s_const = reinterpret_cast<const float*>(u.s_const.data());
    const float* mu = reinterpret_cast<const float*>(u.mu.data());
    for (int k = 0; k < n_slot; ++k) {
      kernels::LanesI at_rows = {}, at_group = {}, at_lambda = {}, used = {};  // float offsets (< 2^31)
      for (int vl = 0; vl < kLanes; ++vl) {
        const int i = inst[vl];
        int* pair_of = &s.slot_pair[size_t(k) * kLanes + vl];
        *pair_of = -1;
        if (i < 0 || k >= u.count[i]) continue;
        const int ref = u.ref[size_t(i) * npair + k], g = ref / kLanes, l = ref % kLanes;
        *pair_of = u.group_pair[g];
        at_rows[vl] = g * 3 * nv * kLanes + l;
        at_group[vl] = g * kLanes + l;
        at_lambda[vl] = int(size_t(3 * *pair_of) * stride) + s.column[vl];
        used[vl] = -1;
      }
      // J only: W follows from J in effective_masses.
      Lanes* J = &s.rows[size_t(k) * row_len];
      for (int r = 0; r < 3; ++r)
        for (int j = 0; j < nv; ++j)
          J[r * 2 * nv + j] = used ? kernels::lanes_gather(rows + (r * nv + j) * kLanes, at_rows) : Lanes{};
      s.s_const[k] = used ? kernels::lanes_gather(s_const, at_group) : Lanes{};
      s.mu[k] = used ? kernels::lanes_gather(mu, at_group) : Lanes{};
      for (int r = 0; r < 3; ++r)
        s.slot_lambda[size_t(3 * k + r)] = used ? kernels::lanes_gather(lambda + size_t(r) * stride, at_lambda) : Lanes{};
    }
    s.n_active = n_slot;
    s.has_limits = false;  // until set_limit_laws finds a limit slot
  }
  return n_solver;
}

void scatter_impulses(const ContactScratch& s, float* lambda, size_t stride) {
  for (int k = 0; k < s.n_active; ++k) {
    kernels::LanesI at = {}, used = {};  // float offsets of the slot's rows in lambda (< 2^31)
    for (int l = 0; l < kLanes; ++l) {
      const int p = s.slot_pair[size_t(k) * kLanes + l];
      used[l] = p < 0 ? 0 : -1;
      at[l] = p < 0 ? 0 : int(size_t(3 * p) * stride) + s.column[l];
    }
    for (int r = 0; r < 3; ++r) kernels::lanes_scatter(lambda + size_t(r) * stride, at, used, s.slot_lambda[size_t(3 * k + r)]);
  }
}

void effective_masses(ContactScratch& s, int nv, const Lanes* A_inv) {
  // A^-1 is block-diagonal per tree: the products with its entries that are 0 in every lane add
  // nothing, so they are left out (same result, about half the work in the manipulation scene).
  int nz_j[kernels::kMaxLanesLinks * kernels::kMaxLanesLinks], row_end[kernels::kMaxLanesLinks];
  int n_nz = 0;
  for (int i = 0; i < nv; ++i) {
    for (int j = 0; j < nv; ++j) {
      bool zero = true;
      for (int l = 0; l < kLanes; ++l) zero &= A_inv[i * nv + j][l] == 0.0f;
      if (!zero) nz_j[n_nz++] = j;
    }
    row_end[i] = n_nz;
  }
  for (int e = 0; e < s.n_active; ++e)
    for (int r = 0; r < 3; ++r) {
      Lanes* J = &s.rows[(size_t(e) * 3 + r) * 2 * nv];
      Lanes* W = J + nv;
      Lanes k = {};
      for (int i = 0, t = 0; i < nv; ++i) {
        Lanes w = {};
        for (; t < row_end[i]; ++t) w += A_inv[i * nv + nz_j[t]] * J[nz_j[t]];
        W[i] = w;
        k += J[i] * w;
      }
      const auto ok = k > 1e-12f;
      s.inv_mass[size_t(e) * 3 + r] = ok ? 1.0f / (ok ? k : lanes_splat(1.0f)) : Lanes{};
    }
  // The tangents' couplings to the normal, J_t W_n (solve_entry).
  for (int e = 0; e < s.n_active; ++e) {
    const Lanes* Wn = &s.rows[size_t(e) * 3 * 2 * nv] + nv;
    for (int t = 0; t < 2; ++t) {
      const Lanes* Jt = &s.rows[(size_t(e) * 3 + 1 + t) * 2 * nv];
      Lanes c = {};
      for (int j = 0; j < nv; ++j) c += Jt[j] * Wn[j];
      s.coupling[size_t(e) * 2 + t] = c;
    }
  }
}

namespace {
// The solver passes run on local copies of the block's joint vectors: they do not alias lambda,
// so they stay in registers (NV > 0: nv known at compile time, loops unrolled) or in L1 (NV = 0,
// any nv) instead of being reloaded after every impulse store.
template <int NV>
struct Joints {
  static constexpr int kCap = NV > 0 ? NV : kernels::kMaxLanesLinks;
  int n;
  Lanes x[kCap];
  explicit Joints(int nv) : n(NV > 0 ? NV : nv) {}
  void load(const float* p, size_t stride) {
    for (int j = 0; j < n; ++j) x[j] = lanes_load(p + j * stride);
  }
  void store(float* p, size_t stride) const {
    for (int j = 0; j < n; ++j) lanes_store(p + j * stride, x[j]);
  }
  // J . x in two interleaved sums: half the dependent chain of one.
  Lanes dot(const Lanes* J) const {
    Lanes a0 = {}, a1 = {};
    int j = 0;
    for (; j + 1 < n; j += 2) a0 += J[j] * x[j], a1 += J[j + 1] * x[j + 1];
    if (j < n) a0 += J[j] * x[j];
    return a0 + a1;
  }
  void add(const Lanes* W, Lanes scale) {
    for (int j = 0; j < n; ++j) x[j] += W[j] * scale;
  }
};

template <int NV>
void warm_start_n(const ContactScratch& s, int nv, const float* lambda, size_t stride, float* qvel) {
  Joints<NV> v(nv);
  v.load(qvel, stride);
  for (int e = 0; e < s.n_active; ++e)
    for (int r = 0; r < 3; ++r) {
      const Lanes* W = &s.rows[(size_t(e) * 3 + r) * 2 * v.n] + v.n;
      v.add(W, lanes_load(lambda + size_t(3 * e + r) * kLanes));
    }
  v.store(qvel, stride);
}

// One block's state in a pass: its entries, impulses and joint vectors.
template <int NV>
struct BlockPass {
  const ContactScratch& s;
  float* lambda;
  Joints<NV> q, v;
  BlockPass(const ContactScratch& s_, int nv, const float* q_, float* lambda_, const float* qvel, size_t stride)
      : s(s_), lambda(lambda_), q(nv), v(nv) {
    q.load(q_, stride);
    v.load(qvel, stride);
  }
};

// Box2D's soft constraint (b2MakeSoft): a spring-damper of contact_hertz and damping_ratio,
// integrated implicitly over h.
struct Soft {
  Soft(const ContactOptions& opt, float h) {
    const float omega = 2.0f * std::numbers::pi_v<float> * opt.contact_hertz;
    const float a1 = 2.0f * opt.damping_ratio + h * omega;
    const float a2 = h * omega * a1;
    const float a3 = 1.0f / (1.0f + a2);
    bias_rate = omega / a1, mass_scale = a2 * a3, impulse_scale = a3, inv_h = 1.0f / h;
    max_push = opt.max_push_velocity;
  }
  float bias_rate, mass_scale, impulse_scale, inv_h, max_push;
};

// The impulses of active entry e of one block.
template <int NV>
[[gnu::always_inline]] inline void solve_entry(BlockPass<NV>& b, int e, const Soft& k, bool use_bias, size_t /*stride: q and qvel only*/) {
  const ContactScratch& s = b.s;
  Joints<NV>& v = b.v;
  const int n = v.n;
  const Lanes* Jn = &s.rows[size_t(e) * 3 * 2 * n];
  const Lanes* Wn = Jn + n;
  float* ln_p = b.lambda + size_t(3 * e) * kLanes;
  // Normal: lambda_n >= 0.
  const Lanes sep = s.s_const[e] + b.q.dot(Jn);
  const auto apart = sep > 0.0f;
  Lanes bias = apart ? sep * k.inv_h : Lanes{};
  Lanes ms = lanes_splat(1.0f), is = Lanes{};
  if (use_bias) {
    Lanes soft = sep * k.bias_rate;
    soft = soft < -k.max_push ? lanes_splat(-k.max_push) : soft;
    bias = apart ? bias : soft;
    ms = apart ? ms : lanes_splat(k.mass_scale);
    is = apart ? is : lanes_splat(k.impulse_scale);
  }
  if (s.has_limits) {
    // A limit row follows its law for the substep in every pass (it is the physics, not a
    // position correction): MuJoCo's past the stop, none short of it (contact.hpp).
    const Lanes law_is = s.law_impulse_scale[e];
    const auto law = law_is > 0.0f;
    bias = law ? s.law_bias[e] : bias;
    ms = law ? s.law_mass_scale[e] : ms;
    is = law ? law_is : is;
  }
  // The three rows' velocities from qvel before this entry: the tangents' after the normal
  // impulse follow from the couplings J_t W_n (J_t (v + W_n dn) = J_t v + (J_t W_n) dn), so the
  // three dot products run side by side instead of one after the other on the impulse chain.
  const Lanes* J1 = Jn + 2 * n;
  const Lanes* J2 = Jn + 4 * n;
  const Lanes vn = v.dot(Jn), vt1 = v.dot(J1), vt2 = v.dot(J2);
  const Lanes ln = lanes_load(ln_p);
  Lanes ln_new = ln - s.inv_mass[size_t(e) * 3] * ms * (vn + bias) - is * ln;
  ln_new = ln_new > 0.0f ? ln_new : Lanes{};
  lanes_store(ln_p, ln_new);
  const Lanes dn = ln_new - ln;
  v.add(Wn, dn);

  // Friction on the two tangents, then the elliptic cone |lambda_t| <= mu lambda_n.
  float* l1_p = ln_p + kLanes;
  float* l2_p = ln_p + 2 * kLanes;
  const Lanes l1 = lanes_load(l1_p), l2 = lanes_load(l2_p);
  Lanes n1 = l1 - s.inv_mass[size_t(e) * 3 + 1] * (vt1 + s.coupling[size_t(e) * 2] * dn);
  Lanes n2 = l2 - s.inv_mass[size_t(e) * 3 + 2] * (vt2 + s.coupling[size_t(e) * 2 + 1] * dn);
  const Lanes limit = s.mu[e] * ln_new;
  const Lanes norm = lanes_sqrt(n1 * n1 + n2 * n2);
  const auto over = norm > limit;
  const Lanes scale = over ? limit / (over ? norm : lanes_splat(1.0f)) : lanes_splat(1.0f);
  n1 *= scale;
  n2 *= scale;
  lanes_store(l1_p, n1);
  lanes_store(l2_p, n2);
  v.add(J1 + n, n1 - l1);
  v.add(J2 + n, n2 - l2);
}

// One pass over one or two blocks. Each entry's impulses depend on the previous entry's through
// qvel, so a pass is a chain of dependent steps; two blocks' chains are independent, and taking
// their entries in turn lets the core overlap them. Each block sees the same operations as alone.
template <int NV>
void solve_n(const ContactScratch& s0, const ContactScratch* s1, const ContactOptions& opt, int nv, float h,
             bool use_bias, const float* const q[2], float* const lambda[2], size_t stride, float* const qvel[2]) {
  const Soft k(opt, h);
  BlockPass<NV> b0(s0, nv, q[0], lambda[0], qvel[0], stride);
  if (!s1) {
    for (int e = 0; e < s0.n_active; ++e) solve_entry(b0, e, k, use_bias, stride);
    b0.v.store(qvel[0], stride);
    return;
  }
  BlockPass<NV> b1(*s1, nv, q[1], lambda[1], qvel[1], stride);
  const int n0 = s0.n_active, n1 = s1->n_active;
  for (int e = 0; e < std::max(n0, n1); ++e) {
    if (e < n0) solve_entry(b0, e, k, use_bias, stride);
    if (e < n1) solve_entry(b1, e, k, use_bias, stride);
  }
  b0.v.store(qvel[0], stride);
  b1.v.store(qvel[1], stride);
}

// Calls F<NV> with NV = nv for nv up to 12, F<0> (nv at run time) for the rest.
template <template <int> class F, int N = 12, class... Args>
void dispatch_nv(int nv, Args&&... args) {
  if constexpr (N == 0) {
    F<0>::run(args...);
  } else {
    if (nv == N) return F<N>::run(args...);
    dispatch_nv<F, N - 1>(nv, args...);
  }
}
template <int NV>
struct WarmStart {
  template <class... A>
  static void run(A&&... a) { warm_start_n<NV>(a...); }
};
template <int NV>
struct Solve {
  template <class... A>
  static void run(A&&... a) { solve_n<NV>(a...); }
};
}  // namespace

void warm_start_block(const ContactScratch& s, int nv, const float* lambda, size_t stride, float* qvel) {
  dispatch_nv<WarmStart>(nv, s, nv, lambda, stride, qvel);
}

void solve_block(const ContactScratch& s, const ContactOptions& opt, int nv, float h, bool use_bias, const float* q,
                 float* lambda, size_t stride, float* qvel) {
  const float* qs[2] = {q, nullptr};
  float* ls[2] = {lambda, nullptr};
  float* vs[2] = {qvel, nullptr};
  dispatch_nv<Solve>(nv, s, static_cast<const ContactScratch*>(nullptr), opt, nv, h, use_bias, qs, ls, stride, vs);
}

void solve_blocks(const ContactScratch& s0, const ContactScratch& s1, const ContactOptions& opt, int nv, float h,
                  bool use_bias, const float* const q[2], float* const lambda[2], size_t stride, float* const qvel[2]) {
  dispatch_nv<Solve>(nv, s0, &s1, opt, nv, h, use_bias, q, lambda, stride, qvel);
}

}  // namespace qmp::sim::articulated
