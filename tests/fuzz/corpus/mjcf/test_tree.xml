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
