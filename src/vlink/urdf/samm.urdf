<?xml version="1.0"?>
<!--
  Samm: the 9-DOF mobile manipulator of the paper (vlink bundled robot, docs/design.md section 5).

  * Omnidirectional base (Nomad XR4000-like), Euclidean coordinates under the fixed root
    link `world`: base_x (prismatic along world x), base_y (prismatic along world y),
    base_yaw (revolute about z). base_link: cylinder r = 0.31 m, h = 0.75 m, z in [0, 0.75].
  * Puma 560 on top of the base, standard DH table of Corke's model (Robotics Toolbox for
    Python, models.DH.Puma560), T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i), offsets 0:
      a     = [0, 0.4318, 0.0203, 0, 0, 0] m
      d     = [0.2, 0, 0.15005, 0.4318, 0, 0] m   (d1 = 0.2 m: no factory pedestal)
      alpha = [pi/2, 0, -pi/2, pi/2, -pi/2, 0]
    `puma_base` is DH frame 0 (z = 0.75 m on the base axis, z up, x along base x).
    Each DH row is split in two URDF joints:
      puma_joint{i} (revolute about z of DH frame i-1, identity origin): puma_link{i-1} -> puma_axis{i}
      puma_dh{i}    (fixed, xyz="a_i 0 d_i" rpy="alpha_i 0 0"):            puma_axis{i}  -> puma_link{i}
    so that the link (and Pinocchio frame) `puma_link{i}` IS DH frame i (puma_link0 = puma_base).
    `flange` = DH frame 6 (fixed joint, identity from puma_link6).
  * Stereo head: optical frames (z = optical axis = flange z, x right, y down; same axes as the
    flange), 0.1 m in front of the flange along its z (the flange is Corke's DH frame 6, at
    the wrist centre, so 0.1 m clears the wrist housing): `camera` (midpoint), `camera_left`
    (x = -0.05 m), `camera_right` (x = +0.05 m); baseline 0.1 m along camera x. The head box
    lies behind the camera origins (flange z in [0.065, 0.095] m, cameras at 0.1 m).
    Start pose looking level along world +x from 1.10 m height (camera at x = 0.60 m, y = 0):
      q = [0, 0.15005, 0, 0, 70, -193, 0, 33, -90] (m, m, rad; arm in degrees)

  Limits: base x, y in [-20, 20] m (1.0 m/s), yaw in [-2pi, 2pi] (1.5 rad/s).
  Puma joint limits (deg) [-160, 160], [-45, 225], [-225, 45], [-110, 170], [-100, 100], [-266, 266].
  Puma velocity limits (rad/s) [2.0, 2.0, 2.0, 3.0, 3.0, 3.0]: chosen as reasonable values for a
  Puma 560 (vendor no-load speeds are of this order), not manufacturer data.
  Efforts are approximate Puma 560 peak torques (N m); base efforts are plausible guesses.
  Masses/inertias of links 2..6 follow Corke's Puma560 model (COM in DH frame i, diagonal
  inertia about the COM); link 1 (m = 0 in Corke, fixed pedestal) gets a plausible 10 kg.
  Principal moments must satisfy the triangle inequality (A + B >= C, else no mass
  distribution has them; MuJoCo refuses them). Corke's link 1 (Ixx, Iyy, Izz) = (0.1, 0.35, 0.1)
  and link 3 (0.066, 0.086, 0.0125) violate it: each keeps Corke's moment about its joint
  axis (Iyy: the DH frame's y is the joint axis for links 1 and 3) and the two others are raised
  equally by the least amount that satisfies it: link 1 (0.175, 0.35, 0.175), link 3
  (0.06975, 0.086, 0.01625) kg m^2.
  Geometry: primitives only (cylinders, spheres, boxes); each visual duplicates its collision.
  Pinocchio 4.1's URDF parser (urdfdom) does not accept <capsule>, hence cylinders + spheres.
-->
<robot name="samm">
  <material name="base_blue"><color rgba="0.2 0.3 0.6 1"/></material>
  <material name="puma_white"><color rgba="0.9 0.9 0.88 1"/></material>
  <material name="puma_grey"><color rgba="0.55 0.55 0.58 1"/></material>
  <material name="puma_dark"><color rgba="0.2 0.2 0.2 1"/></material>
  <material name="head_black"><color rgba="0.1 0.1 0.1 1"/></material>

  <link name="world"/>
  <link name="base_x_link"/>
  <link name="base_y_link"/>
  <joint name="base_x" type="prismatic">
    <parent link="world"/>
    <child link="base_x_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-20" upper="20" effort="500" velocity="1.0"/>
  </joint>
  <joint name="base_y" type="prismatic">
    <parent link="base_x_link"/>
    <child link="base_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-20" upper="20" effort="500" velocity="1.0"/>
  </joint>
  <joint name="base_yaw" type="revolute">
    <parent link="base_y_link"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="200" velocity="1.5"/>
  </joint>
  <!-- base: XR4000-like cylinder, 160 kg, standing on the floor (z from 0 to 0.75 m) -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.375" rpy="0 0 0"/>
      <mass value="160"/>
      <inertia ixx="11.344" ixy="0" ixz="0" iyy="11.344" iyz="0" izz="7.688"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.31" length="0.75"/></geometry>
      <material name="base_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.31" length="0.75"/></geometry>
    </collision>
  </link>
  <joint name="base_to_puma" type="fixed">
    <parent link="base_link"/>
    <child link="puma_base"/>
    <origin xyz="0 0 0.75" rpy="0 0 0"/>
  </joint>
  <!-- DH frame 0 -->
  <link name="puma_base"/>

  <!-- DH row 1: a = 0, d = 0.2, alpha = 1.5707963267948966 -->
  <joint name="puma_joint1" type="revolute">
    <parent link="puma_base"/>
    <child link="puma_axis1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.792526803190927" upper="2.792526803190927" effort="100" velocity="2"/>
  </joint>
  <link name="puma_axis1"/>
  <joint name="puma_dh1" type="fixed">
    <parent link="puma_axis1"/>
    <child link="puma_link1"/>
    <origin xyz="0 0 0.2" rpy="1.5707963267948966 0 0"/>
  </joint>
  <!-- DH frame 1 -->
  <link name="puma_link1">
    <inertial>
      <origin xyz="0 -0.1 0" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.175" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0.175"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.0975 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.09" length="0.195"/></geometry>
      <material name="puma_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.26"/></geometry>
      <material name="puma_grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.0975 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.09" length="0.195"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.26"/></geometry>
    </collision>
  </link>

  <!-- DH row 2: a = 0.4318, d = 0, alpha = 0 -->
  <joint name="puma_joint2" type="revolute">
    <parent link="puma_link1"/>
    <child link="puma_axis2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7853981633974483" upper="3.9269908169872414" effort="190" velocity="2"/>
  </joint>
  <link name="puma_axis2"/>
  <joint name="puma_dh2" type="fixed">
    <parent link="puma_axis2"/>
    <child link="puma_link2"/>
    <origin xyz="0.4318 0 0" rpy="0 0 0"/>
  </joint>
  <!-- DH frame 2 -->
  <link name="puma_link2">
    <inertial>
      <origin xyz="-0.3638 0.006 0.2275" rpy="0 0 0"/>
      <mass value="17.4"/>
      <inertia ixx="0.13" ixy="0" ixz="0" iyy="0.524" iyz="0" izz="0.539"/>
    </inertial>
    <visual>
      <origin xyz="-0.2159 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.08" length="0.4318"/></geometry>
      <material name="puma_white"/>
    </visual>
    <visual>
      <origin xyz="-0.4318 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
      <material name="puma_white"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.22"/></geometry>
      <material name="puma_white"/>
    </visual>
    <collision>
      <origin xyz="-0.2159 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.08" length="0.4318"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.4318 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.22"/></geometry>
    </collision>
  </link>

  <!-- DH row 3: a = 0.0203, d = 0.15005, alpha = -1.5707963267948966 -->
  <joint name="puma_joint3" type="revolute">
    <parent link="puma_link2"/>
    <child link="puma_axis3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.9269908169872414" upper="0.7853981633974483" effort="90" velocity="2"/>
  </joint>
  <link name="puma_axis3"/>
  <joint name="puma_dh3" type="fixed">
    <parent link="puma_axis3"/>
    <child link="puma_link3"/>
    <origin xyz="0.0203 0 0.15005" rpy="-1.5707963267948966 0 0"/>
  </joint>
  <!-- DH frame 3 -->
  <link name="puma_link3">
    <inertial>
      <origin xyz="-0.0203 -0.0141 0.07" rpy="0 0 0"/>
      <mass value="4.8"/>
      <inertia ixx="0.06975" ixy="0" ixz="0" iyy="0.086" iyz="0" izz="0.01625"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.185" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.37"/></geometry>
      <material name="puma_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.185" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.37"/></geometry>
    </collision>
  </link>

  <!-- DH row 4: a = 0, d = 0.4318, alpha = 1.5707963267948966 -->
  <joint name="puma_joint4" type="revolute">
    <parent link="puma_link3"/>
    <child link="puma_axis4"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198621771937625" upper="2.9670597283903604" effort="25" velocity="3"/>
  </joint>
  <link name="puma_axis4"/>
  <joint name="puma_dh4" type="fixed">
    <parent link="puma_axis4"/>
    <child link="puma_link4"/>
    <origin xyz="0 0 0.4318" rpy="1.5707963267948966 0 0"/>
  </joint>
  <!-- DH frame 4 -->
  <link name="puma_link4">
    <inertial>
      <origin xyz="0 0.019 0" rpy="0 0 0"/>
      <mass value="0.82"/>
      <inertia ixx="0.0018" ixy="0" ixz="0" iyy="0.0013" iyz="0" izz="0.0018"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="puma_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>

  <!-- DH row 5: a = 0, d = 0, alpha = -1.5707963267948966 -->
  <joint name="puma_joint5" type="revolute">
    <parent link="puma_link4"/>
    <child link="puma_axis5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7453292519943295" upper="1.7453292519943295" effort="20" velocity="3"/>
  </joint>
  <link name="puma_axis5"/>
  <joint name="puma_dh5" type="fixed">
    <parent link="puma_axis5"/>
    <child link="puma_link5"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
  </joint>
  <!-- DH frame 5 -->
  <link name="puma_link5">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.34"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0003"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.12"/></geometry>
      <material name="puma_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.12"/></geometry>
    </collision>
  </link>

  <!-- DH row 6: a = 0, d = 0, alpha = 0 -->
  <joint name="puma_joint6" type="revolute">
    <parent link="puma_link5"/>
    <child link="puma_axis6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.642575810304916" upper="4.642575810304916" effort="20" velocity="3"/>
  </joint>
  <link name="puma_axis6"/>
  <joint name="puma_dh6" type="fixed">
    <parent link="puma_axis6"/>
    <child link="puma_link6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- DH frame 6 -->
  <link name="puma_link6">
    <inertial>
      <origin xyz="0 0 0.032" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="0.00015" ixy="0" ixz="0" iyy="0.00015" iyz="0" izz="4e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.058" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.012"/></geometry>
      <material name="puma_dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.058" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.012"/></geometry>
    </collision>
  </link>

  <!-- DH frame 6 -->
  <joint name="puma_flange" type="fixed">
    <parent link="puma_link6"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="flange"/>

  <!-- stereo head: box behind the camera origins (flange z in [0.065, 0.095]) -->
  <joint name="flange_to_head" type="fixed">
    <parent link="flange"/>
    <child link="stereo_head"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="stereo_head">
    <inertial>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0012" iyz="0" izz="0.0012"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><box size="0.16 0.05 0.03"/></geometry>
      <material name="head_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><box size="0.16 0.05 0.03"/></geometry>
    </collision>
  </link>
  <joint name="head_to_camera" type="fixed">
    <parent link="flange"/>
    <child link="camera"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="camera"/>
  <joint name="head_to_camera_left" type="fixed">
    <parent link="flange"/>
    <child link="camera_left"/>
    <origin xyz="-0.05 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="camera_left"/>
  <joint name="head_to_camera_right" type="fixed">
    <parent link="flange"/>
    <child link="camera_right"/>
    <origin xyz="0.05 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="camera_right"/>
</robot>
