<?xml version="1.0"?>
<!--
  planar3: the robot of eq. (1) of Kurazume, "Visual Servoing utilizing Redundant Control".
  A base sliding along world x (prismatic x_b, y_b = 0), and two revolute links about z,
  l1 = 0.5 m and l2 = 0.4 m. The frame `camera` sits at the end of link 2 with its x axis
  along link 2 (the planar virtual link attaches there: theta about z, r along x).
  Everything moves in the world x-y plane (z = 0).
  Collision: a box for the base, capsules for the two links (radius 0.04 m). urdfdom has no
  capsule tag: vlink reads a <collision name="capsule"> holding a cylinder as a capsule whose
  segment is the cylinder's axis (see vlink/robot.py).
  Velocity limits: 0.5 m/s for the base, 1.5 rad/s for the revolute joints.
-->
<robot name="planar3">
  <material name="grey"><color rgba="0.55 0.55 0.6 1"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="black"><color rgba="0.1 0.1 0.1 1"/></material>

  <link name="world"/>

  <joint name="x_b" type="prismatic">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-5.0" upper="5.0" velocity="0.5" effort="100"/>
  </joint>

  <link name="base">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.15 0"/>
      <geometry><box size="0.3 0.2 0.1"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.15 0"/>
      <geometry><box size="0.3 0.2 0.1"/></geometry>
    </collision>
  </link>

  <joint name="phi1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" velocity="1.5" effort="50"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.021" iyz="0" izz="0.021"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.5"/></geometry>
      <material name="blue"/>
    </visual>
    <collision name="capsule">
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.5"/></geometry>
    </collision>
  </link>

  <joint name="phi2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" velocity="1.5" effort="50"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.011" iyz="0" izz="0.011"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.4"/></geometry>
      <material name="orange"/>
    </visual>
    <collision name="capsule">
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.4"/></geometry>
    </collision>
  </link>

  <joint name="camera_joint" type="fixed">
    <parent link="link2"/>
    <child link="camera"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>

  <link name="camera">
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><box size="0.06 0.06 0.06"/></geometry>
      <material name="black"/>
    </visual>
  </link>
</robot>
