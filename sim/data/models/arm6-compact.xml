<!-- qmp's 6-DoF arm (arm6.xml: same links, masses, joints and motors) with a Jaco-like workspace,
     as the authors' Jaco (jaco_reach_multistage.xml) has one: at q = 0 the arm is bent with the
     hand at about (0.41, 0.12, 0.24), where the Jaco's hand starts (0.17 m from g1, 0.38 from g0,
     0.45 from g2, 0.19 from g3), and the joints are limited to a box about that pose (72-135
     degrees wide; the Jaco's are 80-126), which holds every subgoal's IK solution reached from
     the start with about 25 degrees to spare. arm6.xml starts straight up, 0.7-1.1 m from every
     subgoal, with joints of 260-360 degrees. Each body's axisangle is its joint's start angle
     (start q = 16, 27, 100, 0, 64, 0 degrees in arm6.xml's coordinates). -->
<mujoco model="qmp_arm6_compact">
  <compiler angle="degree"/>
  <option timestep="0.01" gravity="0 0 -9.81" integrator="Euler"/>
  <default>
    <joint type="hinge" damping="0.5" armature="0.01" limited="true"/>
    <geom type="capsule" density="500" contype="0" conaffinity="0"/>
    <motor ctrlrange="-1 1" ctrllimited="true"/>
    <default class="wrist">
      <geom size="0.025"/>
    </default>
  </default>
  <worldbody>
    <geom name="pedestal" type="cylinder" size="0.06 0.05" pos="0 0 0.05"/>
    <body name="base" pos="0 0 0.1" axisangle="0 0 1 16">
      <joint name="j1" axis="0 0 1" range="-75 60"/>
      <geom name="base_g" fromto="0 0 0 0 0 0.18" size="0.04"/>
      <body name="upper_arm" pos="0 0 0.18" axisangle="0 1 0 27">
        <joint name="j2" axis="0 1 0" range="-60 36"/>
        <geom name="upper_g" fromto="0 0 0 0 0 0.35" size="0.03"/>
        <body name="forearm" pos="0 0 0.35" axisangle="0 1 0 100">
          <joint name="j3" axis="0 1 0" range="-40 42"/>
          <geom name="fore_g" fromto="0 0 0 0 0 0.30" size="0.025"/>
          <body name="wrist1" pos="0 0 0.30" childclass="wrist">
            <joint name="j4" axis="0 0 1" range="-40 37"/>
            <geom name="wrist1_g" fromto="0 0 0 0 0 0.07"/>
            <body name="wrist2" pos="0 0 0.07" axisangle="0 1 0 64">
              <joint name="j5" axis="0 1 0" range="-33 39"/>
              <geom name="wrist2_g" fromto="0 0 0 0 0 0.07"/>
              <body name="hand" pos="0 0 0.07">
                <joint name="j6" axis="0 0 1" range="-40 40"/>
                <geom name="hand_g" type="box" size="0.03 0.015 0.03" pos="0 0 0.03"/>
                <site name="hand" pos="0 0 0.06" size="0.01"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m1" joint="j1" gear="5"/>
    <motor name="m2" joint="j2" gear="10"/>
    <motor name="m3" joint="j3" gear="10"/>
    <motor name="m4" joint="j4" gear="10"/>
    <motor name="m5" joint="j5" gear="10"/>
    <motor name="m6" joint="j6" gear="10"/>
  </actuator>
</mujoco>
