// Contacts for the batched articulated engine: the collision and constraint stages, as free
// functions over one block of kLanes instances (one SIMD lane per instance).
//
// The solver is Box2D v3's soft step carried into reduced (joint) coordinates:
//   collision (once per env step, for a unit of lane blocks):  every pair of the model's fixed
//     pair list is bounded, and the (pair, instance) candidates the bounds leave are run through
//     the narrow phase (kernels/contact); a pair whose surfaces are closer than the speculative
//     distance in an instance is one of its contacts, with three rows (normal and two
//     tangents). The solver then runs each instance's contacts in pair order, in lanes regrouped
//     by their number of contacts (pack_contacts). A row's Jacobian J (nv) maps qvel to the relative velocity of geom 2's
//     material point at the contact against geom 1's along the row's direction; W = A^-1 J^T
//     with A = M + h diag(damping), the matrix the implicit-damping velocity update inverts, and
//     the row's effective mass is 1 / (J W). The separation is kept as s = s0 + J_n (q - q0),
//     linear in q, so each substep sees how far the bodies have moved since the collision.
//   per substep: velocities from the forces; warm start (apply the accumulated impulses);
//     `iterations` passes with the soft bias; positions; joint limits; `relax_iterations`
//     passes without bias (which removes the bias's energy). Impulses stay in fixed per-pair
//     slots, so the next env step warm-starts from them.
//   A row's impulse: normal lambda_n >= 0, soft (spring-damper of contact_hertz and
//   damping_ratio) when penetrating, speculative (s / h) when apart; friction on each tangent
//   with the pair's friction coefficient, clamped to the elliptic cone |lambda_t| <= mu lambda_n.
// Why this and not penalty contact: the drawer weighs 0.38 kg against 100-400 N of finger and
// hand force; holding penetration under 2 mm with a spring needs about 1e5 N/m and h < 1 ms.
// Joint limits of joints no actuator drives (the door's hinge, the drawer's slide: the objects)
// are rows of the same solver, with MuJoCo's soft limit law instead of Box2D's spring
// (soft_limits below; LimitLaw). MuJoCo's limit is soft: pulled against its stop, the drawer
// goes 16 mm past it under the scripted expert, and an inelastic stop (what every limit was here
// before, and what the actuated joints keep: stage_positions) holds it at the stop, so the
// opening reward saturates where MuJoCo's keeps paying (docs/ENVIRONMENTS.md, "Joint limits").
// A limit row is one-sided on J = +e_j (lower) or -e_j (upper) with the separation r = q - lo or
// hi - q, and no friction.
// Why one point per pair: every body that can touch another here moves on slides or on a hinge
// whose axis is the contact plane's normal (the door), so no face-on-face rotation needs a
// manifold; the pair list is data, and a pair of rotating bodies would need more.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "kernels/articulated/lanes.hpp"
#include "kernels/articulated/model.hpp"
#include "kernels/contact/narrow_phase.hpp"

namespace qmp::sim::articulated {

struct ContactOptions {
  bool enabled = true;                 // false: the pair list is ignored (contact-free dynamics)
  float speculative_distance = 0.02f;  // m: larger than any body's travel in one env step (no tunnelling)
  float contact_hertz = 100.0f;        // soft-contact stiffness, at most a quarter of the substep rate (Box2D)
  float damping_ratio = 10.0f;         // Box2D's default: heavily damped, no bounce
  float max_push_velocity = 3.0f;      // m/s: cap on the velocity that pushes penetrating bodies apart
  int iterations = 2;                  // solver passes per substep, with bias
  int relax_iterations = 1;            // passes per substep without bias
  // Unactuated limited joints: MuJoCo's soft limit (true) or the inelastic stop (false, as the
  // actuated joints always are). MuJoCo's defaults for the law: solreflimit = (timeconst,
  // dampratio), solimplimit = (dmin, dmax, width, midpoint, power).
  bool soft_limits = true;
  float limit_timeconst = 0.02f, limit_dampratio = 1.0f;
  float limit_dmin = 0.9f, limit_dmax = 0.95f, limit_width = 0.001f, limit_midpoint = 0.5f, limit_power = 2.0f;
};

// MuJoCo's soft limit law at separation r < 0 (past the stop) for one substep of h, on a row
// whose velocity was v0 at the substep's start: the constrained acceleration is
//   a1 = (1 - d) a0 + d a_ref,   a_ref = -B v0 - K d r,
// with a0 the row's acceleration without it, d = impedance(r) (solimp's sigmoid from dmin at
// r = 0 to dmax at |r| >= width), B = 2 / (dmax timeconst), K = 1 / (dmax^2 timeconst^2
// dampratio^2) (MuJoCo's mj_makeImpedance, engine_core_constraint.c). As a velocity-level row
// this is the regularised constraint v + R lambda = v_ref, v_ref = v0 + h a_ref, with MuJoCo's
// R = (1 - d) / d * a0inv, a0inv = (M^-1)_jj at qpos0 (dof_invweight0). The row's own inverse
// mass a = J (M + h damping)^-1 J^T is a little smaller (damping is implicit here), so with
// rho = a0inv / a the sequential-impulse update has the soft contact's form:
//   lambda += -(1 / a) * mass_scale * (v + bias) - impulse_scale * lambda,
//   mass_scale = d / (d + (1 - d) rho), impulse_scale = 1 - mass_scale, bias = -v_ref.
// Pulled by a steady force F it rests at r = -(1 - d) a0inv F / (d^2 K): MuJoCo's penetration.
// Short of the stop (r > 0 at the substep's start) the row does nothing, as MuJoCo's limit does
// nothing until the joint has crossed (not speculative like a contact: braking before the stop
// halved the depth a falling body reaches past it, against MuJoCo's).
struct LimitLaw {
  float mass_scale, impulse_scale, bias;
};
float limit_impedance(const ContactOptions& opt, float r);
LimitLaw limit_law(const ContactOptions& opt, float h, float r, float v0, float rho);

// The constants the contact stages need, derived once from the model.
struct ContactModel {
  explicit ContactModel(const kernels::ArticulatedModel& model);
  int npair = 0, nv = 0;
  std::vector<std::vector<int>> chain;  // (nlink) the joints whose motion moves link i: its ancestors and itself
  std::vector<float> bound_radius;      // (ngeom) bounding-sphere radius about the geom centre (planes: 0)
  std::vector<float> size;              // (ngeom x 3) geom sizes, float
  std::vector<float> local;             // (ngeom x 12) R_LG row-major then p_LG, float
  std::vector<int> pair_geoms;          // the geoms of the pair list, each once
  std::vector<int> geom_slot;           // (ngeom) a geom's index in pair_geoms, -1 if in no pair
  // (nlink) 1 where link i's rotation cannot depend on the state (only slides from its root to
  // it): the same in every lane, so the contact stages take it from one lane instead of gathering.
  std::vector<char> fixed_rotation;
  std::vector<std::vector<int>> pair_joints;  // (npair) the joints that move either geom of the pair, ascending
  // The soft limits' rows (ContactOptions::soft_limits): each unactuated limited joint's lower
  // (sign +1) then upper (sign -1) side, in joint order. Row k is the solver's pair npair + k: its
  // impulses are lambda's rows 3 (npair + k) .. + 2 (the tangents stay 0).
  struct Limit {
    int joint = 0;
    float sign = 1.0f;     // J = sign * e_joint
    float s_const = 0.0f;  // r = s_const + sign * q: -lo (lower) or hi (upper)
    float inv_weight0 = 0.0f;  // (M^-1)_jj at qpos0: MuJoCo's regulariser scale (LimitLaw)
    // Nothing but a contact can set it moving: alone in its tree, and a slide across gravity or
    // a hinge along it (the door and the drawer). A quiet joint at rest short of its stop and
    // out of contact needs no row (collect_limits).
    bool quiet = false;
  };
  std::vector<Limit> limits;
  std::vector<int> soft_limit_joints;  // the joints of `limits`, each once, ascending
  int nlimit() const { return static_cast<int>(limits.size()); }
  int nrow_pairs() const { return npair + nlimit(); }  // pairs and limit rows: the solver's pairs
  // A broad phase above the pairs' bounds: the pair list's geoms grouped by the rigid body they
  // move with, each body's bounding sphere, and the pairs grouped by their two bodies. In a block
  // where two bodies' spheres are farther apart than the speculative distance in every lane, none
  // of their pairs can be a candidate (a body's sphere holds its geoms' bounding spheres, with a
  // margin for float rounding), so their bounds are skipped: the same candidates, less work.
  struct Body {
    int link = -1;          // the link its geoms are fixed to; -1: <worldbody> geoms of placement `top`
    int top = -1;           // (link -1) the top-level body whose per-instance offset moves them, -1: none
    float center[3] = {};   // in the link's frame (link >= 0), else in the world before the offset
    float radius = 0.0f;    // +inf when it holds a plane
  };
  std::vector<Body> bodies;
  std::vector<int> geom_body;                     // (ngeom) index in bodies, -1 if in no pair
  std::vector<std::array<int, 2>> body_pairs;     // the distinct (body of geom 1, body of geom 2) of the pairs
  std::vector<int> pair_body_pair;                // (npair) index in body_pairs
  std::vector<std::vector<int>> body_pair_slots;  // (body_pairs) the pose slots of their pairs' geoms

 private:
  void build_bodies(const kernels::ArticulatedModel& model);
};

// The most lane blocks a unit (collide_unit, pack_contacts) holds.
inline constexpr int kMaxUnitBlocks = 16;

// The contacts of a unit of lane blocks (collide_unit), grouped by pair: group g holds up to
// kLanes instances in contact through pair group_pair[g], lane l the instance column
// group_column[g * kLanes + l] (-1: none). Each instance's contacts are listed in pair order.
// Each thread keeps one (grown, never shrunk), so a step does not allocate.
struct UnitContacts {
  int first_column = 0, n_inst = 0;  // the unit's instances: columns first_column .. + n_inst - 1
  int npair = 0;                     // the solver's pairs: the pair list, then the limit rows
  int n_group = 0;
  std::vector<int> group_pair;           // (groups)
  std::vector<int> group_column;         // (groups x kLanes)
  std::vector<kernels::Lanes> rows;      // (groups x 3 x nv) J of the normal and the two tangents, 0 in empty lanes
  std::vector<kernels::Lanes> s_const;   // (groups) s0 - J_n q0
  std::vector<kernels::Lanes> mu;        // (groups) friction coefficient, 0 in empty lanes
  // Instance i of the unit (column first_column + i) has count[i] contacts; its k-th (in pair
  // order) is lane ref[i * npair + k] % kLanes of group ref[i * npair + k] / kLanes.
  std::vector<int> count, ref;
  // Per block: link frames and the pair list's geom poses (blocks x pair_geoms, by geom_slot;
  // only the slots of the body pairs that pass the broad phase in the block, and every slot of
  // block 0, whose rotations stand for all lanes where they are fixed), and whether each body
  // pair passes (blocks x body_pairs).
  std::vector<kernels::LinkFramesLanes> frames;
  std::vector<kernels::contact::PoseLanes> pose;
  std::vector<uint8_t> body_pair_near;
  // One block's scratch for the broad phase: the bodies' sphere centres (bodies x 3) and which
  // pose slots its near body pairs need (pair_geoms).
  std::vector<kernels::Lanes> body_center;
  std::vector<uint8_t> slot_needed;
  void reserve_groups(int n, int nv);
};

// A solver block (pack_contacts): up to kLanes instances in contact, lane l instance column
// column[l]; the entries are slots, each lane's contacts in pair order with no gaps, and the
// impulses live in slot_lambda until scatter_impulses. Each thread keeps its own.
struct ContactScratch {
  int n_active = 0;                         // slots
  std::vector<kernels::Lanes> rows;         // (npair x 3 x 2nv) J then W per row
  std::vector<kernels::Lanes> inv_mass;     // (npair x 3) 1 / (J W), 0 where the row is empty
  std::vector<kernels::Lanes> s_const;      // (npair) s0 - J_n q0
  std::vector<kernels::Lanes> mu;           // (npair) friction coefficient, 0 in empty lanes
  std::vector<kernels::Lanes> coupling;     // (npair x 2) J_t W_n of the two tangents
  std::vector<kernels::Lanes> slot_lambda;  // (npair x 3) impulses per slot and row
  std::vector<int> slot_pair;               // (npair x kLanes) the pair of slot k in lane l, -1: none
  std::vector<int> column;                  // (kLanes) the instance column of each lane, -1: none
  // The soft limits' law per slot for this substep (set_limit_laws), in the lanes whose slot is a
  // limit row (impulse scale > 0 marks them); all 0 in the others.
  bool has_limits = false;
  std::vector<kernels::Lanes> law_mass_scale, law_impulse_scale, law_bias;  // (npair)
  void reserve(int npair, int nv);
};

// The narrow phase for every pair of the unit of nb lane blocks whose first instance is column
// first_column, and the Jacobian rows of the contacts. Per block, dense over its lanes: the link
// frames, the bodies' spheres (ContactModel::bodies: a body pair apart in every lane skips its
// pairs), the poses of the geoms of the body pairs left, and each of their pairs' bound (bounding
// spheres, a box's distance to the other's sphere, a plane's half-space), which rules most
// (pair, instance) candidates out (about 32 of the 800 in a block of the manipulation scene); the
// narrow phase and the rows then run on the
// remaining candidates gathered kLanes at a time across the unit's blocks, so their lanes are
// full (per block they had about 2 of 16 busy).
//   q: (nv x stride) joint values; top_offset (ntop x 3 x stride) per-instance placement of the
//   model's top-level bodies (may be null); lambda: (npair x 3 x stride) accumulated impulses,
//   zeroed for instances not in contact; live (stride / kLanes x npair, may be null: all live):
//   BatchData::impulses_live, read and updated; dist_out: (npair x stride) each pair's signed distance,
//   or +inf where the bounds rule the pair out (may be null); for two boxes at or beyond the
//   speculative distance, the SAT separation (a lower bound); dist_live (stride / kLanes x npair,
//   may be null: all live): BatchData::distances_live, read and updated. All arrays at column 0.
void collide_unit(const kernels::ArticulatedModel& model, const kernels::LanesModel& lanes, const ContactModel& cm,
                  const ContactOptions& opt, int nb, int first_column, const float* q, const float* top_offset,
                  size_t stride, float* lambda, uint8_t* live, float* dist_out, uint8_t* dist_live,
                  UnitContacts& u);
// The soft limits' rows of the unit (ContactModel::limits; call after collide_unit, whose groups
// they follow, so each instance's rows stay in pair order). A lane gets limit k's row when its
// separation r is past the stop (r < 0), or within twice its travel at its current velocity over
// `horizon` (the control step), or under the speculative distance while a contact of the
// instance moves the joint or the joint is not quiet: so a joint cannot pass the stop between
// two collisions unseen, and a closed door or drawer that nothing touches (most instances) stays
// out of the solver. The other lanes' row impulses are cleared. has_row (nv x stride, by joint)
// is set to 1 where a lane has a row on the joint, 0 elsewhere, for stage_positions' inelastic
// stop, which stays the backstop for the lanes without one. enabled false (soft limits off): no
// rows, every limit the inelastic stop.
void collect_limits(const ContactModel& cm, bool enabled, int nb, int first_column, const float* q, const float* qvel,
                    size_t stride, float horizon, float speculative_distance, float* lambda, float* has_row,
                    UnitContacts& u);
// The law of each limit slot of a solver block for the substep (limit_law), from the joints'
// values, velocities and smooth accelerations at the substep's start (q, qvel - h qacc).
void set_limit_laws(const ContactModel& cm, const ContactOptions& opt, float h, const float* q, const float* qvel,
                    const float* qacc, size_t stride, ContactScratch& s);
// Regroups a unit's contacts into solver blocks, and returns how many. Instances have few
// contacts each, and unevenly (about 1.2 on average and 7 at most in a block of the
// manipulation scene), so a solver block per lane block would run mostly empty slots: here the
// instances in contact are ordered by their number of contacts (most first, then by column) and
// taken kLanes at a time. Solver lane l of solver[v] is instance column solver[v].column[l] (-1:
// none), its contacts in pair order in the first slots, so each instance's solve is the same
// sequence of impulses whatever it shares a solver block with, the empty entries left out (they
// add nothing). The impulses are gathered from lambda (npair x 3 x stride) into slot_lambda.
// Before effective_masses; the solver then runs on slot_lambda and on q and qvel gathered by
// column. solver has room for u.n_inst / kLanes scratches.
int pack_contacts(const UnitContacts& u, int nv, const float* lambda, size_t stride, ContactScratch* solver);
// Writes the solver block's impulses back to their pairs' rows of lambda, at its lanes' columns.
void scatter_impulses(const ContactScratch& s, float* lambda, size_t stride);
// W = A^-1 J^T and the effective masses of the active rows. A_inv: (nv x nv) lanes, element (i, j)
// at A_inv[i * nv + j]; called only when s.n_active > 0.
void effective_masses(ContactScratch& s, int nv, const kernels::Lanes* A_inv);

// The solver's impulses (lambda below) are the slots' (s.slot_lambda: n_active x 3 x kLanes);
// stride is qvel's and q's.
// Adds W lambda of every active row to qvel (the warm start).
void warm_start_block(const ContactScratch& s, int nv, const float* lambda, size_t stride, float* qvel);
// One sequential-impulse pass over the active entries. use_bias: the soft position correction.
void solve_block(const ContactScratch& s, const ContactOptions& opt, int nv, float h, bool use_bias, const float* q,
                 float* lambda, size_t stride, float* qvel);
// solve_block for two blocks at once (q, lambda, qvel: each block's, at its lane offset): a pass
// is a chain of dependent impulses, and two independent chains keep the core busy. Same results
// as solve_block on each.
void solve_blocks(const ContactScratch& s0, const ContactScratch& s1, const ContactOptions& opt, int nv, float h,
                  bool use_bias, const float* const q[2], float* const lambda[2], size_t stride, float* const qvel[2]);

}  // namespace qmp::sim::articulated
