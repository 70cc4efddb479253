<mujoco model="m">
  <compiler angle="radian" eulerseq="ZYX" autolimits="false" inertiafromgeom="auto" coordinate="local"/>
  <option timestep="0.002" gravity="0 0 -9.81" integrator="Euler"/>
  <worldbody>
    <geom type="box" size="1 1 0.1"/>
    <body name="b" pos="0 0 1" euler="0.1 0.2 0.3">
      <joint name="j" type="slide" axis="1 0 0" range="-1 1" limited="true" damping="0.1" armature="0.01" ref="0.2"/>
      <geom type="cylinder" size="0.05 0.2" pos="0 0 0.1" axisangle="1 0 0 0.5" mass="1"/>
      <site name="s" type="box" size="0.01 0.01 0.01" pos="0 0 0.2" quat="1 0 0 0" rgba="1 0 0 1" group="1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="m" joint="j" gear="2 0 0 0 0 0" ctrlrange="-1 1" ctrllimited="auto"/>
  </actuator>
</mujoco>
