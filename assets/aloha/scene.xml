<!--
  ALOHA bimanual work cell in ACT's layout (kinematics.md §2.2, §2.5): table top at z = 0 centred
  at (0, 0.6), arm bases at (-0.469, 0.5, 0) and (0.469, 0.5, 0) (frames "left_base" / "right_base"
  below; envs/aloha.py attaches assets/aloha/vx300s.xml there), cameras top and angle as ACT places
  them (the wrist cameras live in the arm file). Props come from insertion.xml / transfer_cube.xml.
  Physics: timestep 2 ms (10 substeps per 50 Hz action); elliptic cone + impratio 10 keep pinched
  objects from creeping (grasp-stability.md §4-5); implicitfast integrates the servo damping stably.
  Rendering: offsamples 0 and a 1536 shadow map (~38 ms per 480x640 frame on CPU instead of ~95 ms
  with MuJoCo's defaults) - shadows kept because they help depth perception from the top camera.
-->
<mujoco model="aloha">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <!-- 1536 shadow map, fitted to each camera's view at every frame (envs/shadow_fit.py): the top
         view's box is the table, the wrist views' a few centimetres around the gripper. The scene-wide
         map it replaces (1024 over 0.6 of a 24 deg spot, 0.8 mm texels) stair-stepped the gripper's
         shadow in 5 px steps in the wrist views. -->
    <quality offsamples="0" shadowsize="1536"/>
    <global offwidth="640" offheight="480" azimuth="90" elevation="-30"/>
    <headlight ambient="0.32 0.32 0.32" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
  </visual>
  <statistic center="0 0.5 0.1" extent="0.8"/>

  <asset>
    <!-- a light grey room (skybox) so no camera looks into black; floor, table and arms in clearly
         separated brightness bands: floor mid grey, table light warm grey, arms near-black -->
    <texture name="room" type="skybox" builtin="gradient" rgb1="0.78 0.80 0.82" rgb2="0.52 0.53 0.55" width="256" height="256"/>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.50 0.51 0.53" rgb2="0.43 0.44 0.46" width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="6 6"/>
    <material name="tabletop" rgba="0.62 0.58 0.52 1" specular="0.1"/>
    <material name="table_leg" rgba="0.45 0.45 0.47 1"/>
    <material name="extrusion" rgba="0.72 0.73 0.75 1" specular="0.4"/>
  </asset>

  <worldbody>
    <!-- key light over the table, the one shadow caster: directional, so that its shadow map can
         follow each camera (envs/shadow_fit.py). The 30 deg spot it replaces had to end its cone in
         the dark (MuJoCo lights per vertex with a hard cut-off) to hide a jagged disc on the floor;
         a directional light has no cone. Fill from the front. -->
    <light name="top" type="directional" pos="0 0.6 1.6" dir="0 0 -1" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <!-- everything that casts a shadow (table, cage, arms, props): the shadow map covers no more than
         this (envs/shadow_fit.py), so the top view's texels (~0.9 mm) stay below its pixels -->
    <site name="shadow_region" type="box" pos="0 0.6 0.1" size="0.625 0.4 0.9" group="5" rgba="0 0 0 0"/>
    <light name="fill" pos="0 -0.6 1.0" dir="0 0.6 -0.8" diffuse="0.3 0.3 0.3" castshadow="false"/>
    <geom name="floor" type="plane" size="2 2 0.05" pos="0 0.6 -0.75" material="floor" contype="0" conaffinity="0"/>

    <!-- ACT tabletop: 1.2192 x 0.762 x 0.03 m, top surface at z = 0. -->
    <body name="table" pos="0 0.6 0">
      <geom name="table" type="box" size="0.6096 0.381 0.015" pos="0 0 -0.015" material="tabletop"
            contype="1" conaffinity="0" condim="3" friction="1 0.005 0.0001"/>
      <geom type="box" size="0.02 0.02 0.36" pos="-0.57 -0.34 -0.39" material="table_leg" contype="0" conaffinity="0"/>
      <geom type="box" size="0.02 0.02 0.36" pos="0.57 -0.34 -0.39" material="table_leg" contype="0" conaffinity="0"/>
      <geom type="box" size="0.02 0.02 0.36" pos="-0.57 0.34 -0.39" material="table_leg" contype="0" conaffinity="0"/>
      <geom type="box" size="0.02 0.02 0.36" pos="0.57 0.34 -0.39" material="table_leg" contype="0" conaffinity="0"/>
      <!-- Aluminium frame behind the arms that carries the top camera on the real cell (visual only). -->
      <geom type="box" size="0.015 0.015 0.5" pos="-0.59 0.36 0.5" material="extrusion" contype="0" conaffinity="0"/>
      <geom type="box" size="0.015 0.015 0.5" pos="0.59 0.36 0.5" material="extrusion" contype="0" conaffinity="0"/>
      <geom type="box" size="0.605 0.015 0.015" pos="0 0.36 1.0" material="extrusion" contype="0" conaffinity="0"/>
    </body>

    <frame name="left_base" pos="-0.469 0.5 0"/>
    <frame name="right_base" pos="0.469 0.5 0" quat="0 0 0 1"/>

    <!-- ACT cameras (fovy 78): top straight down over the table centre; angle 45 deg down from the front edge. -->
    <camera name="top" pos="0 0.6 0.8" xyaxes="1 0 0 0 1 0" fovy="78"/>
    <camera name="angle" pos="0 0 0.6" xyaxes="1 0 0 0 0.7071 0.7071" fovy="78"/>
  </worldbody>
</mujoco>
