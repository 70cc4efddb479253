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
</mujoco>