<mujoco>
  <option timestep="0.0025" cone="elliptic" solver="Newton" iterations="50"/>
  <default><position kp="100"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" friction="0.8"/>
    <body name="cart" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0" damping="5"/>
      <geom name="box" type="box" size="0.1 0.1 0.1" margin="0.001" contype="0" conaffinity="0"/>
      <body name="pole"><joint name="h" axis="0 1 0" range="-1 1" limited="true"/>
        <geom name="rod" type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" condim="1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="px" joint="x" kp="400" gear="2" forcerange="-50 50"/>
    <motor name="mh" joint="h" ctrlrange="-1 1"/>
  </actuator>
  <contact>
    <pair geom1="box" geom2="floor" friction="1.2 1.2 0.005 0.0001 0.0001" condim="3"/>
    <exclude body1="world" body2="pole"/>
  </contact>
</mujoco>
