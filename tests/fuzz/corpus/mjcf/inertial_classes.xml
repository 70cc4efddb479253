<mujoco>
  <default>
    <joint damping="0.2"/>
    <default class="a">
      <geom density="500" rgba="0 1 0 1"/>
      <default class="b">
        <joint armature="0.1" limited="false"/>
        <site size="0.02"/>
        <motor gear="3"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="root" childclass="a">
      <joint name="r" axis="0 1 0"/>
      <inertial pos="0 0 0.1" mass="2" fullinertia="0.1 0.1 0.05 0 0 0" euler="0 0 45"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.03" contype="0" conaffinity="0"/>
      <body name="weld" pos="0 0 0.4">
        <geom type="sphere" size="0.05"/>
        <body name="leaf" pos="0 0 0.1" class="b" childclass="b">
          <joint name="l" class="b" axis="1 1 0" pos="0 0 0.01"/>
          <inertial mass="0.5" diaginertia="0.01 0.01 0.01"/>
          <site name="tip" class="b" pos="0 0 0.2"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="r" class="b"/>
    <motor joint="l" ctrlrange="-2 2"/>
  </actuator>
</mujoco>
