<!--
  The Manipulation scene (docs: ../shared/spec ENVIRONMENTS.md section 3): a gripper hand on
  three slides, a hinged door and a sliding drawer on one table. Our own model: the facts (sizes,
  joints, masses) are the spec's; the geometry is boxes, capsules and a plane so our contact
  narrow phase handles every geom. World frame: y away from the robot, z up, table top z = 0.

  Loads in our loader (sim/mjcf) and in MuJoCo 2.2 (tests/sim/articulated/articulated_mujoco_test.cpp).
  Names are an interface: the env and the task logic find joints, geoms, sites and actuators by
  them.

  Contacts: every geom has contype = conaffinity = 0, so only the explicit <pair> list collides,
  in both engines: the five hand geoms against the door panel and handle, the drawer front and
  handle, and the table. A <pair> has its own friction (MuJoCo 2.2 does not take the geoms'),
  so the pads' pairs say friction 2; the others keep the default 1.
-->
<mujoco model="door_drawer">
  <compiler angle="radian"/>
  <!-- The cone/solver/iterations are MuJoCo's (what Meta-World runs); ours ignores them. -->
  <option timestep="0.0025" gravity="0 0 -9.81" integrator="Euler" cone="elliptic" solver="Newton" iterations="50"/>

  <default>
    <geom contype="0" conaffinity="0" rgba="0.7 0.7 0.7 1"/>
    <joint limited="false"/>
    <default class="handle">
      <geom type="capsule" rgba="0.3 0.3 0.3 1"/>
    </default>
    <!-- Claws and pads: Meta-World's boxes (0.045, 0.003, 0.015) in its hand frame, whose x
         points down: in the world 3 cm along x, 6 mm along y, 9 cm tall, centred at the hand's
         height, so the fingers reach 4.5 cm below the hand (the tool centre) and 4.5 cm above. -->
    <default class="claw">
      <geom type="box" size="0.015 0.003 0.045" rgba="0.2 0.2 0.2 1"/>
    </default>
    <!-- Pads: the claws' size, 3 mm inside them (Meta-World's rightpad / leftpad). -->
    <default class="pad">
      <geom type="box" size="0.015 0.003 0.045" friction="2 0.005 0.0001" rgba="0.5 0.2 0.2 1"/>
    </default>
  </default>

  <worldbody>
    <!-- Table: top at z = 0, x in [-0.7, 0.7], y in [0.2, 1.0]; low walls 0.12 high. -->
    <geom name="table" type="plane" pos="0 0.6 0" size="0.7 0.4 0.05" rgba="0.6 0.5 0.4 1"/>
    <geom name="wall_near" type="box" pos="0 0.21 0.06" size="0.7 0.01 0.06"/>
    <geom name="wall_far" type="box" pos="0 0.99 0.06" size="0.7 0.01 0.06"/>
    <geom name="wall_left" type="box" pos="-0.69 0.6 0.06" size="0.01 0.4 0.06"/>
    <geom name="wall_right" type="box" pos="0.69 0.6 0.06" size="0.01 0.4 0.06"/>

    <!--
      Hand: slides along world x, y, z, so (hand_x, hand_y, hand_z) is the hand's world position
      (qpos0 = 0: the hand at the origin; the env sets the start). Position servos track the
      target ctrl (m), each axis critically damped with time constant tau = 0.02 s:
        kp = m / tau^2, damping = 2 m / tau, m = the mass that axis moves:
        z: hand 0.8 + fingers 2 x 0.1 = 1.00 kg  -> kp 2500, damping 100
        y: + carriage_y 0.01      = 1.01 kg  -> kp 2525, damping 101
        x: + carriage_x 0.01      = 1.02 kg  -> kp 2550, damping 102
      Gravity sags hand_z by m g / kp = 3.9 mm below its target (no gravity compensation here).
    -->
    <body name="hand_carriage_x" pos="0 0 0">
      <joint name="hand_x" type="slide" axis="1 0 0" damping="102"/>
      <inertial pos="0 0 0" mass="0.01" diaginertia="1e-5 1e-5 1e-5"/>
      <body name="hand_carriage_y" pos="0 0 0">
        <joint name="hand_y" type="slide" axis="0 1 0" damping="101"/>
        <inertial pos="0 0 0" mass="0.01" diaginertia="1e-5 1e-5 1e-5"/>
        <body name="hand" pos="0 0 0">
          <joint name="hand_z" type="slide" axis="0 0 1" damping="100"/>
          <inertial pos="0 0 -0.02" mass="0.8" diaginertia="0.002 0.002 0.002"/>
          <site name="hand" pos="0 0 0" size="0.01"/>
          <!-- The tool centre point is tcp_base + (0, (q_r + q_l) / 2, 0): the mid-point of the pads. -->
          <site name="tcp_base" pos="0 0 -0.045" size="0.005"/>
          <!-- The gripper base: Meta-World's "rail", the bar the fingers ride on, 5 cm above the
               hand. (Its gripper housing, 9-12 cm above the hand, is left out: no task reaches it.) -->
          <geom name="gripper_base" type="box" pos="0 0 0.05" size="0.005 0.055 0.005"/>
          <!--
            Fingers close along world y: a3 = +1 sends ctrl (+1, -1), finger_r moves toward +y
            and finger_l toward -y. Pad inner faces at hand y - 0.044 + q_r and hand y + 0.044 + q_l:
            88 mm apart open (q = 0, 0), 18 mm closed (q = 0.04, -0.03). Armature 100 and damping
            1000 make the finger slow (0.1 s, at most 400 N / 1000 = 0.4 m/s); kp 400 squeezes
            with about 400 N.
          -->
          <body name="finger_r" pos="0 0 0">
            <joint name="finger_r" type="slide" axis="0 1 0" range="0 0.04" limited="true" armature="100" damping="1000"/>
            <inertial pos="0 -0.05 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
            <geom name="claw_r" class="claw" pos="0 -0.05 0"/>
            <geom name="pad_r" class="pad" pos="0 -0.047 0"/>
            <!-- At the pad's centre line, at the finger tips: where Meta-World's tool centre is. -->
            <site name="pad_r_site" pos="0 -0.047 -0.045" size="0.004"/>
          </body>
          <body name="finger_l" pos="0 0 0">
            <joint name="finger_l" type="slide" axis="0 1 0" range="-0.03 0" limited="true" armature="100" damping="1000"/>
            <inertial pos="0 0.05 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
            <geom name="claw_l" class="claw" pos="0 0.05 0"/>
            <geom name="pad_l" class="pad" pos="0 0.047 0"/>
            <site name="pad_l_site" pos="0 0.047 -0.045" size="0.004"/>
          </body>
        </body>
      </body>
    </body>

    <!--
      Door: the body sits at (x_d, y_d, 0.15); (-0.1, 0.9) is the drawer tasks' fixed value, the
      door tasks move it. The hinge is at door + (-0.185, -0.1, 0), axis +z; negative angles swing
      the free edge toward the robot. Coordinates below door_link are in the hinge frame.
      Mass: the panel and the four handle geoms at density 1000 with the handle pieces' masses
      those of the spec's cylinders (pi r^2 2 l rho), so the link weighs 2.23 kg with 0.150 kg m^2
      about the hinge, as the spec derives.
    -->
    <body name="door" pos="-0.1 0.9 0.15">
      <!-- The static post the door hangs on (no contacts). -->
      <geom name="door_post" type="box" pos="-0.2 -0.1 0" size="0.012 0.012 0.15"/>
      <body name="door_link" pos="-0.185 -0.1 0">
        <joint name="door_hinge" type="hinge" axis="0 0 1" range="-2 0" limited="true" damping="2" armature="0.001"/>
        <geom name="door_panel" type="box" pos="0.185 0 0" size="0.18 0.01 0.123" density="1000" rgba="0.6 0.4 0.3 1"/>
        <!-- Handle: base disc and stem along -y from the panel, two bars along x 0.12 in front. -->
        <geom name="door_handle_base" class="handle" fromto="0.325 0.006 0 0.325 -0.018 0" size="0.028" mass="0.059112"/>
        <geom name="door_handle_stem" class="handle" fromto="0.325 -0.018 0 0.325 -0.112 0" size="0.013" mass="0.049907"/>
        <geom name="door_handle_bar1" class="handle" fromto="0.325 -0.12 0 0.437 -0.12 0" size="0.019" mass="0.170117"/>
        <geom name="door_handle_bar2" class="handle" fromto="0.364 -0.12 0 0.426 -0.12 0" size="0.023" mass="0.179485"/>
        <!--
          What Meta-World observes as the door handle is the handle mesh geom's position: its
          volume centroid (MuJoCo puts a mesh geom's origin there), (0.380, -0.112, 0) from the
          hinge: on the bars, 8 mm from their axis toward the door.
        -->
        <site name="door_handle" pos="0.380 -0.112 0" size="0.01"/>
      </body>
    </body>

    <!--
      Drawer: the body sits at (x_dr, 0.9, 0) with the static cabinet; x_dr is U[0.3, 0.4] in the
      drawer tasks, 0.4 in the door tasks. drawer_link's origin is at (x_dr, 0.89 + q, 0.09);
      q in [-0.16, 0], opening is negative. Its front face is at y = 0.80 + q and the handle bar
      at y = 0.74 + q, z = 0.09. In drawer_link coordinates: face y = -0.09, bar y = -0.15.
    -->
    <body name="drawer" pos="0.4 0.9 0">
      <geom name="cabinet_left" type="box" pos="-0.11 0 0.09" size="0.01 0.1 0.09"/>
      <geom name="cabinet_right" type="box" pos="0.11 0 0.09" size="0.01 0.1 0.09"/>
      <geom name="cabinet_top" type="box" pos="0 0 0.17" size="0.12 0.1 0.01"/>
      <geom name="cabinet_bottom" type="box" pos="0 0 0.01" size="0.12 0.1 0.01"/>
      <geom name="cabinet_back" type="box" pos="0 0.09 0.09" size="0.1 0.01 0.07"/>
      <body name="drawer_link" pos="0 -0.01 0.09">
        <joint name="drawer_slide" type="slide" axis="0 1 0" range="-0.16 0" limited="true" damping="2" armature="0.001"/>
        <inertial pos="0 0 0" mass="0.38" diaginertia="0.002 0.002 0.002"/>
        <geom name="drawer_front" type="box" pos="0 -0.08 0" size="0.1 0.01 0.07" rgba="0.5 0.5 0.7 1"/>
        <geom name="drawer_bin_left" type="box" pos="-0.095 0.005 -0.01" size="0.005 0.075 0.05"/>
        <geom name="drawer_bin_right" type="box" pos="0.095 0.005 -0.01" size="0.005 0.075 0.05"/>
        <geom name="drawer_bin_bottom" type="box" pos="0 0.005 -0.065" size="0.1 0.075 0.005"/>
        <geom name="drawer_bin_back" type="box" pos="0 0.075 -0.01" size="0.1 0.005 0.05"/>
        <!-- Handle: a U of capsules r 0.009, the bar along x, the supports along y to the face. -->
        <geom name="drawer_handle_bar" class="handle" fromto="-0.05 -0.15 0 0.05 -0.15 0" size="0.009"/>
        <geom name="drawer_handle_support_l" class="handle" fromto="-0.05 -0.15 0 -0.05 -0.09 0" size="0.009"/>
        <geom name="drawer_handle_support_r" class="handle" fromto="0.05 -0.15 0 0.05 -0.09 0" size="0.009"/>
        <site name="drawer_handle" pos="0 -0.15 0" size="0.01"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="hand_x" joint="hand_x" kp="2550"/>
    <position name="hand_y" joint="hand_y" kp="2525"/>
    <position name="hand_z" joint="hand_z" kp="2500"/>
    <position name="finger_r" joint="finger_r" kp="400" ctrlrange="-1 1" ctrllimited="true"/>
    <position name="finger_l" joint="finger_l" kp="400" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>

  <contact>
    <pair geom1="claw_r" geom2="door_panel"/>
    <pair geom1="claw_r" geom2="door_handle_base"/>
    <pair geom1="claw_r" geom2="door_handle_stem"/>
    <pair geom1="claw_r" geom2="door_handle_bar1"/>
    <pair geom1="claw_r" geom2="door_handle_bar2"/>
    <pair geom1="claw_r" geom2="drawer_front"/>
    <pair geom1="claw_r" geom2="drawer_handle_bar"/>
    <pair geom1="claw_r" geom2="drawer_handle_support_l"/>
    <pair geom1="claw_r" geom2="drawer_handle_support_r"/>
    <pair geom1="claw_r" geom2="table"/>

    <pair geom1="claw_l" geom2="door_panel"/>
    <pair geom1="claw_l" geom2="door_handle_base"/>
    <pair geom1="claw_l" geom2="door_handle_stem"/>
    <pair geom1="claw_l" geom2="door_handle_bar1"/>
    <pair geom1="claw_l" geom2="door_handle_bar2"/>
    <pair geom1="claw_l" geom2="drawer_front"/>
    <pair geom1="claw_l" geom2="drawer_handle_bar"/>
    <pair geom1="claw_l" geom2="drawer_handle_support_l"/>
    <pair geom1="claw_l" geom2="drawer_handle_support_r"/>
    <pair geom1="claw_l" geom2="table"/>

    <pair geom1="pad_r" geom2="door_panel" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_r" geom2="door_handle_base" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_r" geom2="door_handle_stem" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_r" geom2="door_handle_bar1" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_r" geom2="door_handle_bar2" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_r" geom2="drawer_front" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_r" geom2="drawer_handle_bar" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_r" geom2="drawer_handle_support_l" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_r" geom2="drawer_handle_support_r" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_r" geom2="table" friction="2 2 0.005 0.0001 0.0001"/>

    <pair geom1="pad_l" geom2="door_panel" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_l" geom2="door_handle_base" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_l" geom2="door_handle_stem" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_l" geom2="door_handle_bar1" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_l" geom2="door_handle_bar2" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_l" geom2="drawer_front" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_l" geom2="drawer_handle_bar" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_l" geom2="drawer_handle_support_l" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_l" geom2="drawer_handle_support_r" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="pad_l" geom2="table" friction="2 2 0.005 0.0001 0.0001"/>

    <pair geom1="gripper_base" geom2="door_panel"/>
    <pair geom1="gripper_base" geom2="door_handle_base"/>
    <pair geom1="gripper_base" geom2="door_handle_stem"/>
    <pair geom1="gripper_base" geom2="door_handle_bar1"/>
    <pair geom1="gripper_base" geom2="door_handle_bar2"/>
    <pair geom1="gripper_base" geom2="drawer_front"/>
    <pair geom1="gripper_base" geom2="drawer_handle_bar"/>
    <pair geom1="gripper_base" geom2="drawer_handle_support_l"/>
    <pair geom1="gripper_base" geom2="drawer_handle_support_r"/>
    <pair geom1="gripper_base" geom2="table"/>
  </contact>
</mujoco>
