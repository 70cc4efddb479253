// The articulated engine's step as named stages: free functions over (the engine's constants,
// the batch's state, one block of kLanes instances). Engine::step (engine.hpp) lists them:
//
//   without contacts, each substep:   forces, dynamics, velocities, positions, checks
//   with contacts, each control step: collision, then each substep
//                                      forces, dynamics, velocities, constraints (with bias),
//                                      positions, constraints (relax), checks
//                                      (blocks in twos: only their constraint passes interleave)
//
// Every stage reads and writes only its block's columns, so blocks run on any thread in any
// order and the results do not depend on the thread count.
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
// back on it and loses the velocity into it: an inelastic stop, stable under any torque).
// Returns the lanes whose state is finite (x - x == 0 fails exactly for NaN and Inf).
kernels::LanesI stage_positions(const Engine& e, BatchData& d, int block, bool enforce_limits);

// The narrow phase over the pair list and the active rows' Jacobians and effective masses, once
// per control step (contact.hpp).
void stage_collision(const Engine& e, BatchData& d, int block, ContactScratch& scratch);

// A substep's constraint passes for blocks b .. b + nb - 1 (nb is 1 or 2), scratch[i] block
// b + i's: with_bias, the warm start and the `iterations` soft-bias passes; without, the
// `relax_iterations` passes. Two blocks' passes interleave (two independent chains of dependent
// impulses keep the core busy), and each block gets exactly the results it gets alone.
void stage_constraints(const Engine& e, BatchData& d, int b, int nb, const ContactScratch* scratch, bool with_bias);

// Flags the lanes that blew up: not finite (`finite` from stage_positions) or kinetic energy
// above the engine's max_kinetic_energy (false for NaN too).
void stage_checks(const Engine& e, BatchData& d, int block, kernels::LanesI finite);

}  // namespace qmp::sim::articulated
