<!-- qmp's own 6-DoF arm with Jaco-like proportions, for the Multistage Reacher.
     Base yaw, shoulder pitch, elbow pitch, wrist roll, wrist pitch, hand roll. Shoulder at
     z = 0.28; upper arm 0.35, forearm 0.30, wrist 0.07 + 0.07, hand site 0.06 beyond the last
     joint: reach about 0.85 m from the shoulder. Straight up at q = 0.
     Light links (density 500) so that the motors (gear 5 on joint 1, 10 on joints 2-6, ctrl 1)
     hold the arm against gravity at every subgoal with margin (tests/sim/reacher checks it). -->
<mujoco model="qmp_arm6">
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
    <body name="base" pos="0 0 0.1">
      <joint name="j1" axis="0 0 1" range="-180 180"/>
      <geom name="base_g" fromto="0 0 0 0 0 0.18" size="0.04"/>
      <body name="upper_arm" pos="0 0 0.18">
        <joint name="j2" axis="0 1 0" range="-150 150"/>
        <geom name="upper_g" fromto="0 0 0 0 0 0.35" size="0.03"/>
        <body name="forearm" pos="0 0 0.35">
          <joint name="j3" axis="0 1 0" range="-160 160"/>
          <geom name="fore_g" fromto="0 0 0 0 0 0.30" size="0.025"/>
          <body name="wrist1" pos="0 0 0.30" childclass="wrist">
            <joint name="j4" axis="0 0 1" range="-180 180"/>
            <geom name="wrist1_g" fromto="0 0 0 0 0 0.07"/>
            <body name="wrist2" pos="0 0 0.07">
              <joint name="j5" axis="0 1 0" range="-130 130"/>
              <geom name="wrist2_g" fromto="0 0 0 0 0 0.07"/>
              <body name="hand" pos="0 0 0.07">
                <joint name="j6" axis="0 0 1" range="-180 180"/>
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
