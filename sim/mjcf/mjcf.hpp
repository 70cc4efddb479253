// A loader for the subset of MuJoCo's MJCF that our articulated engine and its contacts need
// (an arm; the door-and-drawer scene), producing the shared constants kernels::ArticulatedModel.
//
// Supported (everything else is an error naming the element or attribute and its line):
//   <mujoco model>
//   <compiler angle="degree|radian" eulerseq inertiafromgeom="true|auto" autolimits coordinate="local">
//   <option timestep gravity integrator="Euler" cone solver iterations tolerance noslip_iterations>
//   <default class> (nested), holding <joint> <geom> <site> <motor> <position> defaults
//   <worldbody> / <body name pos quat euler axisangle childclass>, nested; each direct child of
//         <worldbody> is a top-level body (a placement, model.hpp's top_*)
//   <joint name class type="hinge|slide" axis pos range limited damping armature ref>  (one per body)
//   <geom name class type="plane|sphere|capsule|cylinder|box" size fromto pos quat euler axisangle
//         density mass rgba contype conaffinity condim friction margin group>
//         (mass from density where no <inertial> is given; planes only where nothing moves)
//   <inertial pos quat euler mass diaginertia fullinertia>
//   <site name class type size pos quat euler axisangle rgba group>
//   <actuator><motor name class joint gear ctrlrange ctrllimited forcerange forcelimited>
//             <position name class joint kp gear ctrlrange ctrllimited forcerange forcelimited>
//   <contact><pair name geom1 geom2 friction margin condim> <exclude name body1 body2>
// Notes: rgba, group and site type/size are accepted and have no effect (no renderer). The
// <option> contact-solver attributes (cone, solver, iterations, tolerance, noslip_iterations)
// are checked and have no effect: our contact solver is not MuJoCo's. Of friction only the
// first (sliding) value is kept. contype/conaffinity/<pair>/<exclude> build the fixed contact
// pair list as MuJoCo 2.2 selects pairs (model.hpp states the rule). limited/ctrllimited/
// forcelimited "auto" means "true when a range is given" (MuJoCo's autolimits). <motor> and
// <position> defaults share one actuator default, as in MuJoCo.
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
