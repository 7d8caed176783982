<?xml version="1.0"?>
<!--
  Unimation PUMA 560: a 6R arm whose arm plane lies beside J1's axis (lateral shoulder offset)
  with a small elbow offset.

  Kinematics from the standard Denavit-Hartenberg parameters of P. Corke and B. Armstrong-
  Helouvry, "A search for consensus among model parameters reported for the PUMA 560 robot"
  (ICRA 1994), as used by Corke's Robotics Toolbox (mdl_puma560; also J. J. Craig, Introduction
  to Robotics, with a3 = 0.0203 m):
      i   alpha_{i-1}..  standard DH:  d_i       a_i      alpha_i
      1                                0         0        +pi/2
      2                                0         0.4318   0
      3                                0.15005   0.0203   -pi/2
      4                                0.4318    0        +pi/2
      5                                0         0        -pi/2
      6                                0         0        0
  Each joint's <origin> below is the DH transform Tz(d) Tx(a) Rx(alpha) of the link before it,
  so joint values, zero configuration and signs are exactly the toolbox's (qz: upper arm
  horizontal along +x, forearm vertical, the arm's plane 0.15005 m beside J1's axis).
  Joint ranges from the same model (qlim, degrees): J1 -160/160, J2 -45/225, J3 -225/45,
  J4 -110/170, J5 -100/100, J6 -266/266 (written here in radians, rounded to 4 decimals, inward).

  NOT published in those sources, chosen here (so nobody mistakes them for facts):
  - the mounting: the DH base frame (J2's axis height) 0.86 m above the floor, on a column of
    radius 0.15 m;
  - joint speeds 2.0 rad/s for J1-J3 and 4.0 rad/s for J4-J6, and accelerations
    (puma_560.joint_limits.json) 10 rad/s^2 for J1-J3 and 30 for J4-J6;
  - every collision shape: shoulder housing radius 0.13 m, upper arm 0.07 m (0.05 m beside the
    DH plane towards the forearm), elbow housing and forearm 0.06 / 0.05 m, wrist ball 0.06 m,
    flange 0.04 m at 0.056 m beyond the wrist centre;
  - the gripper: the MANUTEC r3's parallel-jaw gripper (body 0.07-0.12 m beyond the wrist centre,
    jaws 0.10 m, stroke 0-0.10 m), the tool point 0.20 m beyond the wrist centre.
-->
<robot name="puma_560">
  <link name="base_link">
    <collision name="column">
      <origin xyz="0 0 0.35" rpy="0 0 0"/>
      <geometry><cylinder radius="0.15" length="0.70"/></geometry>
    </collision>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.86" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.7925" upper="2.7925" effort="1000" velocity="2.0"/>
  </joint>
  <link name="link1">
    <collision name="shoulder_housing">
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><capsule radius="0.13" length="0.12"/></geometry>
    </collision>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7853" upper="3.9269" effort="1000" velocity="2.0"/>
  </joint>
  <link name="link2">
    <collision name="upper_arm">
      <origin xyz="0.2159 0 0.05" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.07" length="0.4318"/></geometry>
    </collision>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4318 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.9269" upper="0.7853" effort="500" velocity="2.0"/>
  </joint>
  <link name="link3">
    <collision name="elbow_housing">
      <origin xyz="0.01 0 0.1" rpy="0 0 0"/>
      <geometry><capsule radius="0.06" length="0.10"/></geometry>
    </collision>
    <collision name="forearm_inner">
      <origin xyz="0.0203 0.05 0.15005" rpy="-1.5707963267948966 0 0"/>
      <geometry><capsule radius="0.06" length="0.10"/></geometry>
    </collision>
  </link>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0203 0 0.15005" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198" upper="2.9670" effort="100" velocity="4.0"/>
  </joint>
  <link name="link4">
    <collision name="forearm_outer">
      <origin xyz="0 0 0.24" rpy="0 0 0"/>
      <geometry><capsule radius="0.05" length="0.20"/></geometry>
    </collision>
  </link>

  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.4318" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7453" upper="1.7453" effort="100" velocity="4.0"/>
  </joint>
  <link name="link5">
    <collision name="wrist">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
  </link>

  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.6425" upper="4.6425" effort="50" velocity="4.0"/>
  </joint>
  <link name="link6">
    <collision name="flange">
      <origin xyz="0 0 0.056" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.02"/></geometry>
    </collision>
  </link>

  <joint name="gripper_mount" type="fixed">
    <parent link="link6"/>
    <child link="gripper"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
  </joint>
  <link name="gripper">
    <collision name="gripper_body">
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><box size="0.06 0.16 0.05"/></geometry>
    </collision>
  </link>

  <joint name="jaw_left_joint" type="prismatic">
    <parent link="gripper"/>
    <child link="jaw_left"/>
    <origin xyz="0 0.01 0.05" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.05" effort="200" velocity="0.1"/>
  </joint>
  <link name="jaw_left">
    <collision name="jaw_left_finger">
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.03 0.02 0.10"/></geometry>
    </collision>
  </link>

  <joint name="jaw_right_joint" type="prismatic">
    <parent link="gripper"/>
    <child link="jaw_right"/>
    <origin xyz="0 -0.01 0.05" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.05" effort="200" velocity="0.1"/>
    <mimic joint="jaw_left_joint" multiplier="1" offset="0"/>
  </joint>
  <link name="jaw_right">
    <collision name="jaw_right_finger">
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.03 0.02 0.10"/></geometry>
    </collision>
  </link>

  <joint name="tool_point" type="fixed">
    <parent link="link6"/>
    <child link="tool"/>
    <origin xyz="0 0 0.20" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
