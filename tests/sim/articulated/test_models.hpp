// Small MJCF models written inline, shared by the articulated tests (ours-only and vs MuJoCo).
// Every dynamics model keeps contacts out of the picture (contype/conaffinity 0) so both engines
// integrate the same smooth dynamics; kContactFilter, for the contact pair list, is the exception.
#pragma once

#include <string>
#include <vector>

namespace qmp::test {

struct NamedModel {
  std::string name;
  std::string xml;
};

inline std::string arm6_path() { return std::string(QMP_SOURCE_DIR) + "/sim/data/models/arm6.xml"; }
inline std::string arm6_compact_path() { return std::string(QMP_SOURCE_DIR) + "/sim/data/models/arm6-compact.xml"; }

// A 7-DoF arm with the awkward cases: non-axis joint axes, joint anchors off the body origin,
// euler and quat body frames, a joint ref, an explicit <inertial>, sphere/cylinder/box geoms,
// radian angles.
inline const char* kArm7 = R"(
<mujoco model="arm7">
  <compiler angle="radian"/>
  <option timestep="0.005" gravity="0.1 -0.2 -9.81"/>
  <default>
    <joint damping="0.2" armature="0.02" limited="false"/>
    <geom contype="0" conaffinity="0" density="800"/>
  </default>
  <worldbody>
    <body name="l1" pos="0 0 0.2">
      <joint name="a1" axis="0 0 1"/>
      <geom type="cylinder" size="0.05 0.1"/>
      <body name="l2" pos="0 0 0.1" euler="0.3 0 0.2">
        <joint name="a2" axis="0 1 0" pos="0 0 0.02" damping="0.4"/>
        <geom type="capsule" fromto="0 0 0 0.05 0 0.3" size="0.04"/>
        <body name="l3" pos="0.05 0 0.3" quat="0.9 0.1 0.3 -0.2">
          <joint name="a3" axis="1 1 0" ref="0.3"/>
          <geom type="box" size="0.03 0.04 0.12" pos="0 0 0.12"/>
          <body name="l4" pos="0 0 0.24">
            <joint name="a4" axis="0 -1 0" armature="0.05"/>
            <inertial pos="0.01 0.02 0.1" mass="0.7" fullinertia="0.01 0.012 0.004 0.001 -0.0005 0.0008"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.03"/>
            <body name="l5" pos="0 0 0.2">
              <joint name="a5" axis="0.2 0.3 0.9"/>
              <geom type="sphere" size="0.05" pos="0 0.02 0.03"/>
              <body name="l6" pos="0 0 0.06" euler="0 1.5707963 0">
                <joint name="a6" axis="-1 0 0"/>
                <geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.02"/>
                <body name="l7" pos="0 0 0.1">
                  <joint name="a7" axis="0 0 -1"/>
                  <geom type="box" size="0.02 0.02 0.04" pos="0 0 0.04"/>
                  <site name="tip" pos="0.01 0 0.08"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="a1" gear="3"/>
    <motor joint="a2" gear="8"/>
    <motor joint="a4" gear="5" ctrlrange="-1 1" ctrllimited="true"/>
    <motor joint="a7" gear="1"/>
  </actuator>
</mujoco>
)";

// A branched tree: a torso on a hinge with two 2-link arms and a welded head (no joint), sites
// on several links, default classes and childclass.
inline const char* kTree = R"(
<mujoco model="tree">
  <option timestep="0.004"/>
  <default>
    <joint damping="0.1" armature="0.01" limited="false"/>
    <geom type="capsule" size="0.03" contype="0" conaffinity="0"/>
    <default class="heavy">
      <geom density="3000"/>
      <joint damping="0.3"/>
    </default>
  </default>
  <worldbody>
    <site name="origin" pos="0 0 0"/>
    <body name="torso" pos="0 0 1">
      <joint name="t" axis="0 0 1"/>
      <geom fromto="0 0 -0.2 0 0 0.2" size="0.08"/>
      <body name="head" pos="0 0 0.3" euler="10 0 0">
        <geom type="sphere" size="0.1"/>
        <site name="eye" pos="0.08 0 0.02"/>
      </body>
      <body name="la1" pos="0 0.15 0.15" childclass="heavy">
        <joint name="l1" axis="0 1 0"/>
        <geom fromto="0 0 0 0 0.25 0"/>
        <body name="la2" pos="0 0.25 0">
          <joint name="l2" axis="1 0 0"/>
          <geom fromto="0 0 0 0 0.2 0"/>
          <site name="lhand" pos="0 0.2 0"/>
        </body>
      </body>
      <body name="ra1" pos="0 -0.15 0.15" euler="0 0 180">
        <joint name="r1" axis="0 1 0"/>
        <geom fromto="0 0 0 0 0.25 0"/>
        <body name="ra2" pos="0 0.25 0">
          <joint name="r2" axis="1 0 0"/>
          <geom fromto="0 0 0 0 0.2 -0.05" size="0.025"/>
          <site name="rhand" pos="0 0.2 -0.05"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="t" gear="2"/>
    <motor joint="l1" gear="4"/>
    <motor joint="r2" gear="4"/>
  </actuator>
</mujoco>
)";

// A chain mixing slide and hinge joints (a gantry carrying a double pendulum).
inline const char* kSlideChain = R"(
<mujoco model="slides">
  <option timestep="0.002"/>
  <default>
    <joint damping="0.5" armature="0.005" limited="false"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="cart" pos="0 0 0.5">
      <joint name="x" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.1 0.05 0.05"/>
      <body name="lift" pos="0 0 0.1">
        <joint name="z" type="slide" axis="0 0.6 0.8" ref="0.1"/>
        <geom type="box" size="0.03 0.03 0.08" mass="0.5"/>
        <body name="p1" pos="0 0 0.1">
          <joint name="h1" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02"/>
          <body name="p2" pos="0 0 -0.3">
            <joint name="h2" axis="0 1 0" pos="0 0 0.01"/>
            <geom type="cylinder" fromto="0 0 0 0.1 0 -0.2" size="0.02"/>
            <body name="slider" pos="0.1 0 -0.2">
              <joint name="s3" type="slide" axis="0 0 -1"/>
              <geom type="sphere" size="0.04"/>
              <site name="bob" pos="0 0 -0.04"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="x" gear="20"/>
    <motor joint="z" gear="20"/>
    <motor joint="h1" gear="2"/>
    <motor joint="s3" gear="5"/>
  </actuator>
</mujoco>
)";

// Contact pair selection: overlapping spheres on the world, a body welded to the world, a
// chain a > b > c with a welded child of a, a second root e, an <exclude> and explicit pairs
// (one on geoms that collide with nothing else). Every candidate pair touches at q = 0.
inline const char* kContactFilter = R"(
<mujoco>
  <worldbody>
    <geom name="w1" size="0.1"/>
    <geom name="w2" size="0.1" pos="0.01 0 0"/>
    <body name="static" pos="0.02 0 0">
      <geom name="st" size="0.1"/>
    </body>
    <body name="a" pos="0.03 0 0">
      <joint type="hinge"/>
      <geom name="ga" size="0.1"/>
      <geom name="ga2" size="0.1"/>
      <body name="weld">
        <geom name="gw" size="0.1"/>
      </body>
      <body name="b">
        <joint type="hinge"/>
        <geom name="gb" size="0.1"/>
        <body name="c">
          <joint type="hinge"/>
          <geom name="gc" size="0.1"/>
        </body>
      </body>
    </body>
    <body name="e" pos="0.05 0 0">
      <joint type="slide"/>
      <geom name="ge" size="0.1"/>
      <geom name="off" size="0.1" contype="0" conaffinity="0"/>
      <geom name="t2" size="0.1" contype="2" conaffinity="0"/>
    </body>
  </worldbody>
  <contact>
    <exclude body1="c" body2="e"/>
    <pair geom1="off" geom2="w1" friction="0.3" margin="0.01" condim="1"/>
    <pair geom1="gc" geom2="ga"/>
  </contact>
</mujoco>)";

// Two unactuated limited joints pulled onto their stops by gravity, so their limits are soft
// (sim/articulated/contact.hpp): a drawer-like slide (0.38 kg, armature 0.001, damping 2; stop at
// q = -0.1, pulled with 38 N at this gravity) and a flap on a hinge (stop at 0.5 rad). A far-away
// pair puts our model on the contact path; it never touches.
inline const char* kSoftLimits = R"(
<mujoco model="soft_limits">
  <compiler angle="radian"/>
  <option timestep="0.0025" gravity="0 0 -100" integrator="Euler"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" pos="0 0 -5"/>
    <body name="slider" pos="0 0 1">
      <joint name="slide" type="slide" axis="0 0 1" range="-0.1 0.1" limited="true" damping="2" armature="0.001"/>
      <geom name="block" type="box" size="0.02 0.02 0.02" mass="0.38"/>
    </body>
    <body name="flap" pos="1 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" range="-0.5 0.5" limited="true" damping="0.1" armature="0.001"/>
      <geom name="leaf" type="box" size="0.1 0.01 0.01" pos="0.1 0 0" mass="0.2"/>
    </body>
  </worldbody>
  <contact><pair geom1="floor" geom2="block"/></contact>
</mujoco>)";

}  // namespace qmp::test
