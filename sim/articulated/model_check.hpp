// The limits of an articulated model, in one place, and the check every model passes before
// the engine takes it (sim/mjcf checks each attribute against these with its file and line;
// this is the backstop for models built any other way).
//
// Values are checked in float, the type the engine steps in: a double that is finite but
// overflows float (1e39) or underflows it (a mass of 1e-46) is as bad as NaN.
#pragma once

#include <stdexcept>

#include "kernels/articulated/lanes.hpp"
#include "kernels/articulated/model.hpp"

namespace qmp::sim::articulated {

// ---- structure ----
inline constexpr int kMaxLinks = kernels::kMaxLanesLinks;  // the lanes engine's fixed scratch arrays
inline constexpr int kMaxBodies = 1024;       // MJCF bodies, welded ones included
inline constexpr int kMaxBodyDepth = 64;      // <body> nesting (the loader recurses this deep)
inline constexpr int kMaxDefaultDepth = 16;   // <default> nesting
inline constexpr int kMaxDefaultClasses = 256;
inline constexpr int kMaxGeoms = 4096;
inline constexpr int kMaxSites = 256;
inline constexpr int kMaxActuators = 4 * kMaxLinks;

// ---- magnitudes (SI units; generous for any arm, far below where float loses the state) ----
// Gravity has no bound but float's: an absurd one is how tests make the engine blow up, and the
// engine flags a blow-up (max_kinetic_energy).
inline constexpr double kMaxLength = 1e3;        // m: positions, sizes, fromto, joint anchors
inline constexpr double kMaxMass = 1e6;          // kg: a geom's or an <inertial>'s mass
inline constexpr double kMaxDensity = 1e5;       // kg/m^3 (osmium is 2.3e4)
inline constexpr double kMaxDamping = 1e5;       // N m s/rad or N s/m
inline constexpr double kMaxArmature = 1e5;      // kg m^2 or kg
inline constexpr double kMaxGear = 1e5;
inline constexpr double kMaxCtrl = 1e5;          // |ctrlrange|
inline constexpr double kMaxGain = 1e7;          // |kp| of a position servo (N/m or N m/rad)
inline constexpr double kMaxForce = 1e7;         // |forcerange|
inline constexpr double kMaxFriction = 1e3;      // sliding friction coefficient
inline constexpr int kMaxPairs = 1 << 16;        // contact pairs (explicit and filtered)
inline constexpr double kMaxJointValue = 1e3;    // rad or m: |range|, |ref| (float keeps 1e-4 there)
inline constexpr double kMinTimestep = 1e-6;     // s: below, h * qvel vanishes against qpos in float
inline constexpr double kMaxTimestep = 1.0;      // s
inline constexpr double kMinMovingMass = 1e-15;  // kg: MuJoCo's mjMINVAL for bodies with a joint

struct ModelError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// Sizes consistent, parents before children, indices in range, every value finite in float
// and within the limits above. Throws ModelError naming the field and index.
void check_model(const kernels::ArticulatedModel& m);

}  // namespace qmp::sim::articulated
