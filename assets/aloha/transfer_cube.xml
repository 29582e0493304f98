<!--
  Transfer-cube prop (ACT sim transfer cube, kinematics.md §2.6): a 40 mm, 50 g cube on a free joint.
  envs/aloha.py places it on the table and attaches the arms. Contact bit 2 = props (see vx300s.xml).
-->
<mujoco model="aloha_transfer_cube">
  <include file="scene.xml"/>
  <worldbody>
    <body name="box" pos="0.1 0.5 0.02">
      <freejoint name="box"/>
      <geom name="box" type="box" size="0.02 0.02 0.02" mass="0.05" rgba="0.85 0.15 0.12 1"
            contype="2" conaffinity="15" condim="4" friction="1 0.005 0.0001"/>
    </body>
  </worldbody>
</mujoco>
