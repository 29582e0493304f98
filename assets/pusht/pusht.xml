<!--
  PushT (gym-pusht) in MuJoCo: a round pusher and a T block on a 512 x 512 table seen from above.
  Numbers: ../shared/reference/kinematics.md section 4 and pusht-expert.md (read from gym-pusht's pusht.py).

  Units: 1 gym-pusht pixel = 1 mm. The "table" body is turned 180 deg about world x, so inside it
  x points right and y points DOWN the image, exactly gym-pusht's pixel frame, and angles keep
  gym-pusht's sign (positive turns +x towards +y). Joint qpos is therefore pixel coordinate / 1000.
  Table z points down into the table: smaller z is closer to the camera.

  Physics, mirroring pymunk as gym-pusht configures it:
  - timestep 0.01 s, Euler (semi-implicit: v += a dt, then x += v dt), 10 substeps per 10 Hz step;
    this is pymunk's integration at gym-pusht's dt, so the free pusher path matches it exactly.
  - pusher: position servo kp = 100 M, kv = 20 M on slide joints, i.e. gym-pusht's PD law
    a = 100 (target - x) - 20 v for any mass M; M = 1e5 kg against the 1 kg block makes contact
    reaction on the pusher negligible (it stands for pymunk's kinematic body). It collides with the
    block only, not the walls (in gym-pusht a kinematic body passes through static segments).
  - T block: mass 1 at the pymunk centre of gravity (0, 45) px, moment 3000 px^2 = 0.003 kg m^2
    (gym-pusht's value, which counts the crossbar twice). The env zeroes its velocity before every
    substep (pymunk space damping 0), so it is quasi-static. condim 1 everywhere: every pymunk shape
    has friction 0.
  - collision bits: block contype 1 / conaffinity 3, pusher contype 2, walls conaffinity 1.
  - block and pusher are 50 mm tall, more than any sideways overlap (30 mm), so even a pusher
    spawned inside the T gets a sideways contact normal and pushes it out (not a useless z normal).
  - solref 0.02 (= 2 timesteps, the stiffest MuJoCo allows) and solimp 0.9-0.95: against a pymunk
    re-implementation of gym-pusht, one 10 Hz push step moved the T within 3 % (median) / 7 % (p90)
    of the reference's displacement over 384 pushes, and expert demos recorded here and replayed
    open loop there ended within 0.27 px / 0.21 deg (median, 20 seeds; computed here).

  Rendering: flat unlit colours (a purely ambient headlight, no other lights) like gym-pusht's
  pygame drawing; no shadows (nothing casts one in a 2-D world); offsamples 4 because 4x MSAA at
  96 x 96 costs little (about 1 ms a frame here) and gives the soft edges of gym-pusht's downscaled
  image. Camera "top": orthographic, straight down, covering exactly the 512 x 512 px table.
-->
<mujoco model="pusht">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 0" cone="pyramidal"/>
  <statistic extent="1" center="0.256 -0.256 0"/>
  <visual>
    <quality offsamples="4" shadowsize="0"/>
    <global offwidth="680" offheight="680"/>
    <headlight active="1" ambient="1 1 1" diffuse="0 0 0" specular="0 0 0"/>
    <map znear="0.1" zfar="3"/>
  </visual>

  <asset>
    <!-- gym-pusht colours: white screen, LightGreen goal, LightSlateGray T (fill 1.2x lighter),
         RoyalBlue agent (inner disk 1.2x lighter), LightGray walls -->
    <material name="background" rgba="1 1 1 1" specular="0" shininess="0"/>
    <material name="goal" rgba="0.565 0.933 0.565 1" specular="0" shininess="0"/>
    <material name="block_edge" rgba="0.467 0.533 0.600 1" specular="0" shininess="0"/>
    <material name="block_fill" rgba="0.561 0.639 0.722 1" specular="0" shininess="0"/>
    <material name="agent_edge" rgba="0.255 0.412 0.882 1" specular="0" shininess="0"/>
    <material name="agent_fill" rgba="0.306 0.494 1.000 1" specular="0" shininess="0"/>
    <material name="wall" rgba="0.827 0.827 0.827 1" specular="0" shininess="0"/>
  </asset>

  <default>
    <geom condim="1" friction="0 0 0" solref="0.02 1" solimp="0.9 0.95 0.001"/>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="wall_collision">
      <geom type="box" contype="0" conaffinity="1" group="3" rgba="0.8 0.8 0.8 0.3"/>
    </default>
    <default class="wall_visual">
      <geom type="box" contype="0" conaffinity="0" group="1" material="wall"/>
    </default>
  </default>

  <worldbody>
    <!-- looks straight down; orthographic, fovy is the visible height in metres (512 px) -->
    <camera name="top" pos="0.256 -0.256 1.0" xyaxes="1 0 0 0 1 0" projection="orthographic" fovy="0.512"/>

    <body name="table" quat="0 1 0 0">
      <geom name="floor" class="visual" type="box" size="0.4 0.4 0.001" pos="0.256 0.256 0.031" material="background"/>

      <!-- walls: gym-pusht's segments at 5 and 506 px with radius 2, so inner faces at 7 and 504 px.
           Collision boxes extend 50 mm outwards so nothing tunnels; the drawn strips are 4 px wide. -->
      <geom name="wall_left" class="wall_collision" size="0.025 0.3 0.04" pos="-0.018 0.256 0"/>
      <geom name="wall_top" class="wall_collision" size="0.3 0.025 0.04" pos="0.256 -0.018 0"/>
      <geom name="wall_right" class="wall_collision" size="0.025 0.3 0.04" pos="0.529 0.256 0"/>
      <geom name="wall_bottom" class="wall_collision" size="0.3 0.025 0.04" pos="0.256 0.529 0"/>
      <geom name="wall_left_vis" class="wall_visual" size="0.002 0.2525 0.0005" pos="0.005 0.2555 0.029"/>
      <geom name="wall_top_vis" class="wall_visual" size="0.2525 0.002 0.0005" pos="0.2555 0.005 0.029"/>
      <geom name="wall_right_vis" class="wall_visual" size="0.002 0.2525 0.0005" pos="0.506 0.2555 0.029"/>
      <geom name="wall_bottom_vis" class="wall_visual" size="0.2525 0.002 0.0005" pos="0.2555 0.506 0.029"/>

      <!-- goal T (visual only) at gym-pusht's goal pose (256, 256, pi/4), under everything else -->
      <body name="goal" pos="0.256 0.256 0" euler="0 0 0.785398163397">
        <geom name="goal_bar" class="visual" type="box" size="0.060 0.015 0.0005" pos="0 0.015 0.0275" material="goal"/>
        <geom name="goal_stem" class="visual" type="box" size="0.015 0.045 0.0005" pos="0 0.075 0.0275" material="goal"/>
      </body>

      <!-- T block: body origin = gym-pusht's block position (mid top edge of the crossbar) -->
      <body name="block">
        <joint name="block_x" type="slide" axis="1 0 0"/>
        <joint name="block_y" type="slide" axis="0 1 0"/>
        <joint name="block_theta" type="hinge" axis="0 0 1"/>
        <inertial pos="0 0.045 0" mass="1" diaginertia="0.003 0.003 0.003"/>
        <!-- collision: bar x [-60, 60] y [0, 30]; stem x [-15, 15] y [30, 120] (px) -->
        <geom name="bar" type="box" size="0.060 0.015 0.025" pos="0 0.015 0" contype="1" conaffinity="3" material="block_edge"/>
        <geom name="stem" type="box" size="0.015 0.045 0.025" pos="0 0.075 0" contype="1" conaffinity="3" material="block_edge"/>
        <!-- drawing: a 2 px outline each side of every edge (pygame fat segments), lighter fill inside -->
        <geom name="bar_outline" class="visual" type="box" size="0.062 0.017 0.0235" pos="0 0.015 0.001" material="block_edge"/>
        <geom name="stem_outline" class="visual" type="box" size="0.017 0.047 0.0235" pos="0 0.075 0.001" material="block_edge"/>
        <geom name="bar_fill" class="visual" type="box" size="0.058 0.013 0.0003" pos="0 0.015 -0.0265" material="block_fill"/>
        <geom name="stem_fill" class="visual" type="box" size="0.013 0.043 0.0003" pos="0 0.075 -0.0265" material="block_fill"/>
      </body>

      <!-- pusher: radius 15 px; huge mass so contacts do not push it back -->
      <body name="agent">
        <joint name="agent_x" type="slide" axis="1 0 0"/>
        <joint name="agent_y" type="slide" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="1e5" diaginertia="1e3 1e3 1e3"/>
        <geom name="agent" type="cylinder" size="0.015 0.025" contype="2" conaffinity="0" material="agent_edge"/>
        <geom name="agent_fill" class="visual" type="cylinder" size="0.011 0.0003" pos="0 0 -0.0265" material="agent_fill"/>
      </body>
    </body>
  </worldbody>

  <!-- gym-pusht PD: kp = 100 M, kv = 20 M with M = 1e5 kg (the agent's mass) -->
  <actuator>
    <position name="agent_x" joint="agent_x" kp="1e7" kv="2e6"/>
    <position name="agent_y" joint="agent_y" kp="1e7" kv="2e6"/>
  </actuator>
</mujoco>
