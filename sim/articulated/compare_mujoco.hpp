// Our articulated dynamics against MuJoCo 2.2 on one MJCF file, as numbers: accelerations at
// random states and controls, site world positions and orientations, and 100-step trajectories,
// with the double reference (kernels/articulated/reference.hpp) and with the float SIMD engine
// (sim/articulated/engine.hpp). Contacts and limits are off in both engines: this compares the
// smooth dynamics (the contact solvers differ; sim/manipulation/expert_mujoco.hpp compares outcomes).
// Used by `qmp model check` and tests/sim/articulated/articulated_mujoco_test.cpp. Built only
// with MuJoCo (library qmp_sim_mujoco, QMP_HAVE_MUJOCO).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace qmp::sim::articulated {

// Largest error allowed per measure. Relative ones are |ours - mj| / (1 + |mj|).
//   double: qacc rel 1e-11; sites 1e-10 m (and rotation entries); 100 steps qpos/qvel rel 1e-10.
//   float:  qacc rel 5e-5;  sites 1e-6 m;  100 steps qpos 1e-4 (abs), qvel rel 5e-4 (about 20x
//           the largest errors seen: float32 rounding through 6-7 levels of recursion, grown
//           over 100 steps).
// MuJoCo diagonalises a fullinertia at compile time (mju_eig3) to about 1e-8 relative, so a
// model with one agrees in double only to about 1e-8: with_fullinertia() relaxes the double
// bounds to 1e-7 (with diaginertia the same model agrees to 1e-13).
struct MujocoTolerances {
  double qacc_double = 1e-11;
  double site_double = 1e-10;
  double traj_double = 1e-10;
  double qacc_float = 5e-5;
  double site_float = 1e-6;
  double traj_qpos_float = 1e-4;
  double traj_qvel_float = 5e-4;
  MujocoTolerances with_fullinertia() const;
  MujocoTolerances scaled_double(double tol) const;  // every double bound set to tol
};

struct MujocoMeasure {
  std::string what;   // "qacc, double", "site position, float", ...
  double error = 0;   // the largest error seen
  double tolerance = 0;
  std::string where;  // the worst case: trial/step, instance, dof or site name
  bool ok() const { return error <= tolerance; }
};

struct MujocoComparison {
  std::vector<MujocoMeasure> measures;
  bool ok() const;
};

// Thrown when the two engines do not even describe the same system (MuJoCo refuses the file,
// or nq / nv / nu / qpos0 / timestep / site names differ); what() names the mismatch.
struct MujocoMismatch : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// True when the file gives any <inertial fullinertia> (see MujocoTolerances).
bool mjcf_uses_fullinertia(const std::string& path);

// Loads `path` with our loader (sim/mjcf; errors name the line) and with MuJoCo, then measures.
// seed: the random states and controls. Never stops at the first error: every measure is run.
MujocoComparison compare_with_mujoco(const std::string& path, const MujocoTolerances& tol, uint64_t seed = 11);

}  // namespace qmp::sim::articulated
