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
