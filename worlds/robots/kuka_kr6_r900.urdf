<?xml version="1.0"?>
<!--
  KUKA KR 6 R900 sixx (KR AGILUS): a 6R arm with an in-plane shoulder offset and an elbow offset.

  Published by the maker (KUKA data sheet / specification "KR AGILUS sixx", dimension drawing of
  the KR 6 R900 sixx; the same numbers are used by the ROS-Industrial `kuka_kr6_support` package):
  - A2 axis 0.400 m above the robot's mounting face and 0.025 m ahead of A1's axis (shoulder
    offset); A2 -> A3 0.455 m; A3 -> A4 axis 0.035 m (elbow offset); A3 -> A5 (the wrist centre)
    0.420 m along A4; A5 -> flange 0.080 m.
  - Axis ranges: A1 +-170 deg, A2 -190 / +45 deg, A3 -120 / +156 deg, A4 +-185 deg, A5 +-120 deg,
    A6 +-350 deg (written here in radians, rounded to 4 decimals, inward).
  - Axis speeds: A1 360, A2 300, A3 360, A4 381, A5 388, A6 615 deg/s (in radians/s here).
  - Axis directions and the zero configuration follow KUKA's convention (as ROS-Industrial
    writes it): at zero the arm is stretched horizontally forward; A1 turns clockwise seen from
    above (axis -z), A2 and A3 about +y (positive lowers the arm), A4 and A6 about -x.

  NOT published, chosen here (so nobody mistakes them for facts):
  - the pedestal the robot stands on: 0.50 m high, radius 0.20 m (A2 then at 0.90 m);
  - accelerations (kuka_kr6_r900.joint_limits.json): 20 rad/s^2 for A1-A3, 40 for A4-A6;
  - every collision shape: base housing radius 0.12 m, rotating column radius 0.10 m, upper arm
    radius 0.07 m, elbow housing 0.065 m, forearm 0.05 m, wrist ball 0.06 m, flange 0.04 m;
  - the gripper: the same parallel-jaw gripper as the MANUTEC r3's (body 0.09-0.14 m beyond the
    wrist centre, jaws 0.10 m long reaching 0.02 m past the tool point, stroke 0-0.10 m), with
    the tool point 0.22 m beyond the wrist centre.
-->
<robot name="kuka_kr6_r900">
  <link name="base_link">
    <collision name="pedestal">
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.20" length="0.50"/></geometry>
    </collision>
    <collision name="base_housing">
      <origin xyz="0 0 0.55" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.10"/></geometry>
    </collision>
  </link>

  <joint name="joint_a1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.50" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.9670" upper="2.9670" effort="1000" velocity="6.2832"/>
  </joint>
  <link name="link_1">
    <collision name="column">
      <origin xyz="0 0 0.27" rpy="0 0 0"/>
      <geometry><capsule radius="0.10" length="0.16"/></geometry>
    </collision>
  </link>

  <joint name="joint_a2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.025 0 0.400" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.3161" upper="0.7853" effort="1000" velocity="5.2360"/>
  </joint>
  <link name="link_2">
    <collision name="upper_arm">
      <origin xyz="0.2275 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.07" length="0.455"/></geometry>
    </collision>
  </link>

  <joint name="joint_a3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.455 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943" upper="2.7227" effort="500" velocity="6.2832"/>
  </joint>
  <link name="link_3">
    <collision name="elbow_housing">
      <origin xyz="0.05 0 0.02" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.065" length="0.10"/></geometry>
    </collision>
  </link>

  <joint name="joint_a4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.2288" upper="3.2288" effort="100" velocity="6.6497"/>
  </joint>
  <link name="link_4">
    <collision name="forearm">
      <origin xyz="0.24 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.05" length="0.24"/></geometry>
    </collision>
  </link>

  <joint name="joint_a5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.420 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943" upper="2.0943" effort="100" velocity="6.7719"/>
  </joint>
  <link name="link_5">
    <collision name="wrist">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
  </link>

  <joint name="joint_a6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.1086" upper="6.1086" effort="50" velocity="10.7338"/>
  </joint>
  <link name="link_6">
    <collision name="flange">
      <origin xyz="0.07 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.02"/></geometry>
    </collision>
  </link>

  <joint name="gripper_mount" type="fixed">
    <parent link="link_6"/>
    <child link="gripper"/>
    <origin xyz="0.09 0 0" rpy="0 1.5707963267948966 0"/>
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
    <parent link="link_6"/>
    <child link="tool"/>
    <origin xyz="0.22 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
  <link name="tool"/>
</robot>
