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
