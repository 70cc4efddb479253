// The articulated engine's step as named stages: free functions over (the engine's constants,
// the batch's state, one block of kLanes instances). Engine::step (engine.hpp) lists them:
//
//   without contacts, each substep:   forces, dynamics, velocities, positions, checks
//   with contacts, each control step of a unit of blocks: collision per block, the contacts
//                                      packed into solver blocks, then each substep
//                                      forces, dynamics, velocities (per block), constraints
//                                      with bias (per solver block), positions, constraints
//                                      (relax), checks
//
// Every stage reads and writes only its block's (or its solver block's) columns, so units run on
// any thread in any order; units are fixed blocks of the batch, so the results do not depend on
// the thread count.
#pragma once

#include "kernels/articulated/lanes.hpp"
#include "sim/articulated/contact.hpp"

namespace qmp::sim::articulated {

class Engine;
struct BatchData;

// Actuation and damping: qfrc = gear * s - damping * qvel, with the actuator's scalar force
// s = gain * clamp(ctrl) + bias_q * gear * q, clamped to the force range when forcelimited
// (a motor: gain 1, bias_q 0; a position servo: kp, -kp). Explicit: q at the substep's start.
void stage_forces(const Engine& e, BatchData& d, int block);

// qacc = (M + h diag(damping))^-1 (qfrc - bias) by ABA (damping implicit), and the kinetic
// energy at the substep's start.
void stage_dynamics(const Engine& e, BatchData& d, int block);

// Semi-implicit Euler, first half: qvel += h qacc.
void stage_velocities(const Engine& e, BatchData& d, int block);

// Second half: qpos += h qvel, then the joint limits (a limited joint past its range is put
// back on it and loses the velocity into it: an inelastic stop, stable under any torque), but
// for the lanes whose limit is a soft limit row of the solver this control step (limit_row_).
// Returns the lanes whose state is finite (x - x == 0 fails exactly for NaN and Inf).
kernels::LanesI stage_positions(const Engine& e, BatchData& d, int block, bool enforce_limits);

// The narrow phase over the pair list and the contacts' Jacobian rows for the unit of blocks
// first_block .. first_block + nb - 1, once per control step (collide_unit, contact.hpp), then
// the soft limits' rows (collect_limits; none unless soft_limits and enforce_limits) for a
// control step of `horizon` seconds.
void stage_collision(const Engine& e, BatchData& d, int first_block, int nb, UnitContacts& unit, float horizon,
                     bool enforce_limits);

// The unit's contacts regrouped into solver blocks by how many each instance has
// (pack_contacts), with their effective masses. Returns the number of solver blocks.
int stage_pack_contacts(const Engine& e, const BatchData& d, int first_block, int nb, const UnitContacts& unit,
                        ContactScratch* solver);

// A substep's constraint passes over the solver blocks: with_bias, the soft limits' laws for the
// substep (set_limit_laws), the warm start and the `iterations` soft-bias passes; without, the
// `relax_iterations` passes. Solver blocks go in twos
// whose passes interleave (two independent chains of dependent impulses keep the core busy), and
// each gets exactly the results it gets alone.
void stage_constraints(const Engine& e, BatchData& d, ContactScratch* solver, int n_solver, bool with_bias);

// Flags the lanes that blew up: not finite (`finite` from stage_positions) or kinetic energy
// above the engine's max_kinetic_energy (false for NaN too).
void stage_checks(const Engine& e, BatchData& d, int block, kernels::LanesI finite);

}  // namespace qmp::sim::articulated
