// A loader for the subset of MuJoCo's MJCF that a serial or branched arm needs, producing the
// shared constants of our articulated engine (kernels::ArticulatedModel).
//
// Supported (everything else is an error naming the element or attribute and its line):
//   <mujoco model>
//   <compiler angle="degree|radian" eulerseq inertiafromgeom="true|auto" autolimits coordinate="local">
//   <option timestep gravity integrator="Euler">
//   <default class> (nested), holding <joint> <geom> <site> <motor> defaults
//   <worldbody> / <body name pos quat euler axisangle childclass>, nested
//   <joint name class type="hinge|slide" axis pos range limited damping armature ref>  (one per body)
//   <geom name class type="sphere|capsule|cylinder|box" size fromto pos quat euler axisangle density mass
//         rgba contype conaffinity group>   (mass from density where no <inertial> is given)
//   <inertial pos quat euler mass diaginertia fullinertia>
//   <site name class type size pos quat euler axisangle rgba group>
//   <actuator><motor name class joint gear ctrlrange ctrllimited>
// Notes: rgba, group, contype, conaffinity and site type/size are accepted and have no effect
// (the engine has no contacts and no renderer). limited/ctrllimited "auto" means "true when a
// range is given" (MuJoCo's autolimits). Geoms of the world body are accepted and have no effect.
#pragma once

#include <stdexcept>
#include <string>

#include "kernels/articulated/model.hpp"

namespace qmp::sim::mjcf {

// Thrown for malformed or unsupported input; what() reads "<source>:<line>: <message>".
class MjcfError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

kernels::ArticulatedModel load_mjcf_file(const std::string& path);
// source_name is used in error messages in place of a file name.
kernels::ArticulatedModel load_mjcf_string(const std::string& xml, const std::string& source_name = "<string>");

}  // namespace qmp::sim::mjcf
