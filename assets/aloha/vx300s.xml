<!--
  One ViperX-300s 6-DOF arm with a parallel-jaw gripper, primitives only; attached twice
  (prefixes left/ and right/) by envs/aloha.py with mujoco.MjSpec.
  Chain, joint axes/ranges, link masses, finger slides: shared/reference/kinematics.md §2.1
  (ACT vx300s_left.xml = menagerie aloha.xml). Frame: base_link at the origin, arm reaching +x at q = 0.
  Gains are proposed: position servos stiff enough that one 50 Hz joint-target stream tracks to ~1 mm,
  critically damped (dampratio 1), with gravcomp standing in for the servos' integral term (the
  Dynamixel PID holds a pose without steady-state sag).
  Contact bits (contype / conaffinity): 1 table, 2 props, 4 arm links, 8 grippers. Arm links touch
  the table and props only; grippers touch table, props and the other gripper.
-->
<mujoco model="vx300s">
  <compiler angle="radian" autolimits="true"/>

  <asset>
    <material name="black" rgba="0.12 0.12 0.13 1"/>
    <material name="dark" rgba="0.22 0.22 0.24 1"/>
    <material name="silver" rgba="0.62 0.63 0.66 1" specular="0.5"/>
    <!-- light grey grip pads (the real fingers carry light grip tape): they stand out against the
         black palm and the table in the wrist views -->
    <material name="pad" rgba="0.80 0.80 0.78 1"/>
  </asset>

  <default>
    <default class="vx300s">
      <joint type="hinge" damping="0.5" armature="0.05" frictionloss="0.05"/>
      <geom contype="4" conaffinity="1" condim="3" material="black" density="0"/>
      <position ctrllimited="true" dampratio="1"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" mass="0"/>
      </default>
      <default class="gripper">
        <geom contype="8" conaffinity="9"/>
      </default>
      <default class="finger">
        <joint type="slide" axis="0 1 0" damping="0.5" armature="0.01" frictionloss="0.01" solreflimit="0.005 1"/>
        <!-- Pads: flat 40 x 24 mm boxes, condim 4 with torsional friction 0.05 (grasp-stability.md §5). -->
        <geom type="box" contype="8" conaffinity="9" condim="4" friction="1 0.05 0.001"
              solref="0.01 1" solimp="0.95 0.99 0.001" material="pad"/>
        <position kp="1000" forcerange="-8 8"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base_link" childclass="vx300s">
      <geom name="base_plate" type="box" size="0.065 0.065 0.012" pos="0 0 0.012" mass="0.969"/>
      <geom class="visual" type="cylinder" size="0.048 0.034" pos="0 0 0.045" material="dark"/>
      <body name="shoulder_link" pos="0 0 0.079" gravcomp="1">
        <joint name="waist" axis="0 0 1" range="-3.14158 3.14158"/>
        <geom name="shoulder" type="cylinder" size="0.045 0.022" pos="0 0 0.022" mass="0.798614"/>
        <body name="upper_arm_link" pos="0 0 0.04805" gravcomp="1">
          <joint name="shoulder" axis="0 1 0" range="-1.85005 1.25664" armature="0.2" damping="2"/>
          <geom name="upper_arm" type="capsule" fromto="0 0 0 0.05955 0 0.3" size="0.028" mass="0.792592"/>
          <geom class="visual" type="cylinder" size="0.036 0.036" euler="1.5708 0 0" material="dark"/>
          <body name="upper_forearm_link" pos="0.05955 0 0.3" gravcomp="1">
            <joint name="elbow" axis="0 1 0" range="-1.76278 1.6057" armature="0.2" damping="2"/>
            <geom name="upper_forearm" type="capsule" fromto="0.02 0 0 0.2 0 0" size="0.024" mass="0.322228"/>
            <geom class="visual" type="cylinder" size="0.032 0.032" euler="1.5708 0 0" material="dark"/>
            <body name="lower_forearm_link" pos="0.2 0 0" gravcomp="1">
              <joint name="forearm_roll" axis="1 0 0" range="-3.14158 3.14158"/>
              <geom name="lower_forearm" type="capsule" fromto="0 0 0 0.085 0 0" size="0.022" mass="0.414823" material="silver"/>
              <body name="wrist_link" pos="0.1 0 0" gravcomp="1">
                <joint name="wrist_angle" axis="0 1 0" range="-1.8675 2.23402"/>
                <geom name="wrist" type="box" size="0.03 0.024 0.022" pos="0.025 0 0" mass="0.115395"/>
                <body name="gripper_link" pos="0.069744 0 0" gravcomp="1">
                  <joint name="wrist_rotate" axis="1 0 0" range="-3.14158 3.14158"/>
                  <geom name="palm" class="gripper" type="box" size="0.022 0.048 0.02" pos="0.045 0 0" mass="0.251652"/>
                  <!-- Tool centre point: between the jaws, 10 mm in from the pads' distal end (pads span x 0.064-0.124). -->
                  <site name="tcp" pos="0.1137 0 0" size="0.004" rgba="1 0.5 0 1" group="4"/>
                  <body name="camera_focus" pos="0.15 0 0.01"/>
                  <!-- Wrist camera as on the real ALOHA: a D405 (58 deg vertical field of view, menagerie) on a
                       bracket on top of the gripper, 65 mm above the jaw plane at the palm's front edge, pitched
                       34 deg down so both fingers sit in the lower corners and the object between the jaws fills
                       the middle of the image (ACT's camera 10 cm behind / 16 cm above the flange looked over the
                       palm, which hid the fingers). The box behind it is the camera body (visual only). -->
                  <geom class="visual" type="box" size="0.01 0.021 0.012" pos="0.025 0 0.062" material="dark"/>
                  <camera name="wrist" pos="0.045 0 0.065" xyaxes="0 -1 0 0.5623 0 0.8269" fovy="58"/>
                  <!-- Fingers slide in y; pad inner face at |q| - 28 mm: gap 58 mm open (q 0.057). The closed end
                       stop (joint limit q 0.0285) leaves the pads 1 mm apart; the servo's range still reaches
                       q 0.021 (ACT's scale), so it presses into the stop, and on any object >= 20 mm it is
                       saturated at its 8 N as before: grasps are unchanged, only the empty closed gripper stops
                       before its pads would pass through each other (they overlapped by 6 mm). -->
                  <body name="left_finger_link" pos="0.0687 0 0" gravcomp="1">
                    <joint name="left_finger" class="finger" range="0.0285 0.057"/>
                    <geom name="left_pad" class="finger" size="0.03 0.005 0.012" pos="0.025 -0.023 0" mass="0.034796"/>
                  </body>
                  <body name="right_finger_link" pos="0.0687 0 0" gravcomp="1">
                    <joint name="right_finger" class="finger" range="-0.057 -0.0285"/>
                    <geom name="right_pad" class="finger" size="0.03 0.005 0.012" pos="0.025 0.023 0" mass="0.034796"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- The two fingers of one gripper never meet inside their travel; skip the pair. -->
    <exclude body1="left_finger_link" body2="right_finger_link"/>
  </contact>

  <equality>
    <!-- Mirror the fingers (right = -left), as the real gripper's linkage does. Two independent
         force-saturated servos would leave a pinched object free to slide sideways with both fingers. -->
    <joint joint1="right_finger" joint2="left_finger" polycoef="0 -1 0 0 0" solref="0.005 1"/>
  </equality>

  <actuator>
    <position name="waist" class="vx300s" joint="waist" kp="800" ctrlrange="-3.14158 3.14158" forcerange="-150 150"/>
    <position name="shoulder" class="vx300s" joint="shoulder" kp="1600" ctrlrange="-1.85005 1.25664" forcerange="-300 300"/>
    <position name="elbow" class="vx300s" joint="elbow" kp="800" ctrlrange="-1.76278 1.6057" forcerange="-100 100"/>
    <position name="forearm_roll" class="vx300s" joint="forearm_roll" kp="200" ctrlrange="-3.14158 3.14158" forcerange="-50 50"/>
    <position name="wrist_angle" class="vx300s" joint="wrist_angle" kp="200" ctrlrange="-1.8675 2.23402" forcerange="-50 50"/>
    <position name="wrist_rotate" class="vx300s" joint="wrist_rotate" kp="100" ctrlrange="-3.14158 3.14158" forcerange="-30 30"/>
    <position name="left_finger" class="finger" joint="left_finger" ctrlrange="0.021 0.057"/>
    <position name="right_finger" class="finger" joint="right_finger" ctrlrange="-0.057 -0.021"/>
  </actuator>
</mujoco>
