<?xml version="1.0"?>
<!--
  MANUTEC r3, original DLR geometry (ModelicaAdditions r3 package, Otter 2000):
  a PUMA-type chain without offsets. J1 vertical; J2 on J1's axis; upper arm J2->J3 0.50 m;
  J4 along the forearm; J3 -> wrist centre 0.73 m; spherical wrist (J4-J6 axes meet at the
  wrist centre); tool point 0.25 m beyond the wrist centre.
  Published limits: J1-J3 +-2.97 / +-2.01 / +-2.86 rad; speeds {3.0, 1.5, 5.2, 3.1, 3.1, 4.1} rad/s.
  Accelerations {15, 15, 15, 60, 60, 60} rad/s^2 are in manutec_r3.joint_limits.json (URDF has
  no acceleration limits).

  NOT published, chosen here (sensible values, documented so nobody mistakes them for facts):
  - pedestal height 0.45 m (radius 0.20 m) and J1 -> J2 column 0.40 m: shoulder at 0.85 m;
  - split of the forearm at J4: 0.36 m from J3, then 0.37 m to the wrist centre;
  - J4 +-2.97 rad, J5 +-2.36 rad, J6 +-4.71 rad;
  - link radii: column 0.16, upper arm 0.09, forearm 0.07 / 0.06, wrist 0.07 m;
  - parallel-jaw gripper: body 0.12-0.17 m beyond the wrist centre, jaws 0.10 m long reaching
    0.02 m past the tool point, stroke 0-0.10 m between the jaws.
  Zero configuration: arm pointing straight up, every link frame aligned with the world.
-->
<robot name="manutec_r3">
  <link name="base_link">
    <collision name="pedestal">
      <origin xyz="0 0 0.225" rpy="0 0 0"/>
      <geometry><cylinder radius="0.20" length="0.45"/></geometry>
    </collision>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.45" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.97" upper="2.97" effort="1000" velocity="3.0"/>
  </joint>
  <link name="link1">
    <collision name="column">
      <origin xyz="0 0 0.17" rpy="0 0 0"/>
      <geometry><cylinder radius="0.16" length="0.34"/></geometry>
    </collision>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.40" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.01" upper="2.01" effort="1000" velocity="1.5"/>
  </joint>
  <link name="link2">
    <collision name="upper_arm">
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><capsule radius="0.09" length="0.50"/></geometry>
    </collision>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.50" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.86" upper="2.86" effort="500" velocity="5.2"/>
  </joint>
  <link name="link3">
    <collision name="forearm_inner">
      <origin xyz="0 0 0.18" rpy="0 0 0"/>
      <geometry><capsule radius="0.07" length="0.36"/></geometry>
    </collision>
  </link>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.36" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.97" upper="2.97" effort="100" velocity="3.1"/>
  </joint>
  <link name="link4">
    <collision name="forearm_outer">
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><capsule radius="0.06" length="0.30"/></geometry>
    </collision>
  </link>

  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.37" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.36" upper="2.36" effort="100" velocity="3.1"/>
  </joint>
  <link name="link5">
    <collision name="wrist">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>

  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71" upper="4.71" effort="50" velocity="4.1"/>
  </joint>
  <link name="link6">
    <collision name="flange">
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.05"/></geometry>
    </collision>
  </link>

  <joint name="gripper_mount" type="fixed">
    <parent link="link6"/>
    <child link="gripper"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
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
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
