// The contact solver's plain twin: one control step with contacts of ONE instance, in double,
// as loops over pairs, rows and joints (no lanes). It follows the stages contact.hpp and
// engine.hpp document, so that the float lane code (collide_unit, solve_block, ...,
// Engine::block_step_contact) can be compared with it on random states
// (tests/sim/articulated/contact_reference_test.cpp).
//
// Written apart from contact.cpp: the dynamics is CRBA and a dense solve (the engine runs ABA),
// the narrow phase is the double reference kernels' (kernels/contact/narrow_phase_reference.hpp),
// and separated boxes are refined until their closest points stop moving (the lanes stop after a
// fixed 12 steps).
#pragma once

#include <limits>
#include <vector>

#include "kernels/articulated/model.hpp"
#include "sim/articulated/contact.hpp"

namespace qmp::sim::articulated::reference {

// What the step's collision saw, per pair.
struct ContactStepReport {
  int n_active = 0;                   // pairs closer than the speculative distance
  std::vector<double> dist;           // (npair) signed distance; +inf where the bounding spheres are apart
  // (npair) the narrow phase says another contact point or normal would be as right (a face on a
  // face, an edge on a face: narrow_phase_reference.hpp), so a float run may pick another one.
  std::vector<unsigned char> pos_unique, normal_unique;
  // Soft limit rows the step had, and whether any pass saw one past its stop (r < 0).
  int n_limit_rows = 0;
  bool limit_past_stop = false;
  // The least |separation| any solver pass saw (a contact's or a limit's). The soft step switches
  // at 0 (apart: speculative; penetrating: the soft spring, whose mass and impulse scales differ
  // from 1 by 3%), and a speculative contact lands its bodies on 0, so near it float rounding
  // picks the branch; a limit switches on at r = 0 at a substep's start (counted there, unless
  // exactly 0).
  double closest_to_touching = std::numeric_limits<double>::infinity();
  // (npair) the rows J_n, J_t1, J_t2 (3 x nv, row-major) of each pair in contact; empty for the others.
  std::vector<std::vector<double>> jacobian;
};

// One control step of one instance: collision at the given state, then n_steps substeps.
//   qpos, qvel: (nv); ctrl: (nu); top_offset: (ntop x 3, element [3 * top + k]) per-instance
//   placement of the top-level bodies, or null; lambda: ((npair + nlimit) x 3, element
//   [3 * pair + row], rows normal, tangent 1, tangent 2; the pairs, then the soft limits' rows,
//   lower then upper side of each unactuated limited joint in joint order, as
//   ContactModel::limits): the warm-start impulses in, the step's impulses out.
// With opt.enabled false (or no pairs) the substeps are the contact-free ones and lambda is kept.
// The number of soft limit rows of the model (2 per unactuated limited joint): lambda holds
// 3 (npair + this) impulses.
int soft_limit_rows(const kernels::ArticulatedModel& model);

ContactStepReport step_contact_reference(const kernels::ArticulatedModel& model, const ContactOptions& opt,
                                         std::vector<double>& qpos, std::vector<double>& qvel,
                                         const std::vector<double>& ctrl, const double* top_offset,
                                         std::vector<double>& lambda, int n_steps, bool enforce_limits);

}  // namespace qmp::sim::articulated::reference
