<!--
  Insertion props (ACT sim insertion, kinematics.md §2.6): a 120 x 20 x 20 mm peg and a socket of
  four 120 mm walls (36 x 36 mm opening) with a 80 x 20 x 20 mm pin at its centre, 50 g each.
  The pin ends sit 20 mm inside each mouth, so touching the pin means the peg is 20 mm deep.
  Both are free bodies; envs/aloha.py places them on the table and attaches the arms. Contact bit 2 = props (see vx300s.xml).
-->
<mujoco model="aloha_insertion">
  <include file="scene.xml"/>
  <default>
    <default class="prop">
      <geom contype="2" conaffinity="15" condim="4" friction="1 0.005 0.0001" density="0"/>
    </default>
  </default>
  <worldbody>
    <body name="peg" pos="0.15 0.5 0.01" childclass="prop">
      <freejoint name="peg"/>
      <geom name="peg" type="box" size="0.06 0.01 0.01" mass="0.05" rgba="0.85 0.15 0.12 1"/>
    </body>
    <body name="socket" pos="-0.15 0.5 0.022" childclass="prop">
      <freejoint name="socket"/>
      <geom name="socket_bottom" type="box" size="0.06 0.018 0.002" pos="0 0 -0.02" mass="0.01" rgba="0.15 0.35 0.85 1"/>
      <geom name="socket_top" type="box" size="0.06 0.018 0.002" pos="0 0 0.02" mass="0.01" rgba="0.15 0.35 0.85 1"/>
      <geom name="socket_left" type="box" size="0.06 0.002 0.022" pos="0 0.02 0" mass="0.01" rgba="0.15 0.35 0.85 1"/>
      <geom name="socket_right" type="box" size="0.06 0.002 0.022" pos="0 -0.02 0" mass="0.01" rgba="0.15 0.35 0.85 1"/>
      <geom name="pin" type="box" size="0.04 0.01 0.01" mass="0.01" rgba="0.95 0.8 0.1 1"/>
    </body>
  </worldbody>
</mujoco>
