<?xml version="1.0"?>
<!--
  Reach Robotics Reach Alpha 5 (5-function electric manipulator), written for uvms from
  published numbers. Sources (full table: docs/models/bluerov2-alpha5.md):

  [K] Kinematics - joint origins, axes, ranges, effort/velocity limits, collision cylinders
      (radius 0.020 m and lengths, except link_e's, see [M]): Reach Robotics' own
      description of the arm (no masses or inertias),
      github.com/Reach-Robotics/reach_robotics_sdk, ROS2/bpl_alpha_description/urdf/
      alpha_5.urdf.xacro and end_effectors/standard_jaws.urdf.xacro (commit 9467034).
  [M] Link masses 0.341 / 0.194 / 0.429 / 0.115 / 0.200 kg (sum 1.279 kg, against the
      1.3 kg in air Reach Robotics publishes for the Alpha 5) and link_e's 0.033 m
      cylinder: the Alpha 5 description of the Oregon State RDML driver,
      github.com/Robotic-Decision-Making-Lab/alpha, alpha_description/xacro/
      alpha.urdf.xacro (commit 1625a6f), used with a BlueROV2 in Kolano, Palmer &
      Davidson, "The Coupling Effect", arXiv:2209.13577. In [M] 0.200 kg is the RS1 wrist
      (m1_link) alone; [M]'s end_effectors/standard_jaws.urdf.xacro gives the jaws a
      further 0.133 kg (0.023 + 2 x 0.055), which this file does NOT carry (open item,
      docs/models/bluerov2-alpha5.md "Re-check"; with them the arm is 1.412 kg, the total
      edxmorgan/uvms-simulator also has, with 0.333 kg in its wrist link).
  [C] Centres of mass and inertias: no measured values are published. Each link is a
      uniform solid cylinder of radius r = 0.020 m [K] and the length below, mass from
      [M], CoM at the cylinder centre; I_axial = m r^2/2, I_transverse = m (3 r^2 + L^2)/12
      (computed for this file, tests/test_bluerov_model.py recomputes them). [M] publishes
      cylinder inertias of the same form; base, link_e and link_c agree with them, link_d
      and link_b do not (lengths differ; see the docs).

  Choices made here (not in the sources):
  * The base housing (M3 inline) lies along -z behind joint E, i.e. in line with the E
    axis as on the real arm; Reach's collision cylinder for it lies along x, which does not
    match the inline base (the base's mass is fixed to the vehicle either way).
  * Jaws: LOCKED and massless. link_b carries [M]'s RS1 wrist mass only (see [M] above:
    the jaws' 0.133 kg is not included); the push rod (prismatic axis_a, [K]) carries no
    mass and is locked closed by the model file (arm.lock = ["axis_a"]).
  * ee_link is the fingertip: jaws base 0.09975 m along link_b's z [K], the fingers'
    pivot 0.0069 m further and their 0.09 m collision boxes [K].
-->
<robot name="reach_alpha_5">

  <!-- M3 inline base housing, fixed to the vehicle: m = 0.341 kg [M], cylinder L = 0.150 m [K] [C] -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 -0.075" rpy="0 0 0"/>
      <mass value="0.341"/>
      <inertia ixx="6.735e-04" iyy="6.735e-04" izz="6.820e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.020" length="0.150"/></geometry>
    </collision>
  </link>

  <!-- joint E, base rotate: origin z 0.014 m, axis z, range 0..6.3 rad, 9.0 N m, 0.5 rad/s [K] -->
  <joint name="axis_e" type="revolute">
    <parent link="base_link"/>
    <child link="link_e"/>
    <origin xyz="0 0 0.014" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="6.3" effort="9.0" velocity="0.5"/>
  </joint>

  <!-- M2-1-1 (E to D): m = 0.194 kg [M]; cylinder L = 0.033 m at z 0.0165, joint E to D, as [M]
       ([K]'s collision cylinder is 0.066 m centred on joint E) [C] -->
  <link name="link_e">
    <inertial>
      <origin xyz="0 0 0.0165" rpy="0 0 0"/>
      <mass value="0.194"/>
      <inertia ixx="3.701e-05" iyy="3.701e-05" izz="3.880e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.0165" rpy="0 0 0"/>
      <geometry><cylinder radius="0.020" length="0.033"/></geometry>
    </collision>
  </link>

  <!-- joint D, shoulder: origin (-0.02, 0, 0.033) m, axis y, range 0..3.8 rad, 9.0 N m [K] -->
  <joint name="axis_d" type="revolute">
    <parent link="link_e"/>
    <child link="link_d"/>
    <origin xyz="-0.02 0 0.033" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="3.8" effort="9.0" velocity="0.5"/>
  </joint>

  <!-- M2 upper arm: m = 0.429 kg [M]; cylinder L = 0.145 m at (-0.02, 0, -0.0725) [K] [C] -->
  <link name="link_d">
    <inertial>
      <origin xyz="-0.02 0 -0.0725" rpy="0 0 0"/>
      <mass value="0.429"/>
      <inertia ixx="7.945e-04" iyy="7.945e-04" izz="8.580e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="-0.02 0 -0.0725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.020" length="0.145"/></geometry>
    </collision>
  </link>

  <!-- joint C, elbow: origin (-0.04, 0, -0.1453) m, yaw pi, axis y, range 0..3.5 rad, 9.0 N m [K] -->
  <joint name="axis_c" type="revolute">
    <parent link="link_d"/>
    <child link="link_c"/>
    <origin xyz="-0.04 0 -0.1453" rpy="0 0 3.14159"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="3.5" effort="9.0" velocity="0.5"/>
  </joint>

  <!-- M2-1-3 (C to B): m = 0.115 kg [M]; cylinder L = 0.033 m at (0.02, 0, 0.0165) [K] [C] -->
  <link name="link_c">
    <inertial>
      <origin xyz="0.02 0 0.0165" rpy="0 0 0"/>
      <mass value="0.115"/>
      <inertia ixx="2.194e-05" iyy="2.194e-05" izz="2.300e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0.02 0 0.0165" rpy="0 0 0"/>
      <geometry><cylinder radius="0.020" length="0.033"/></geometry>
    </collision>
  </link>

  <!-- joint B, wrist rotate: origin (0.02, 0, 0.033) m, yaw 2.09439, axis -z, range 0..6.2 rad, 9.0 N m [K] -->
  <joint name="axis_b" type="revolute">
    <parent link="link_c"/>
    <child link="link_b"/>
    <origin xyz="0.02 0 0.033" rpy="0 0 2.09439"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0.0" upper="6.2" effort="9.0" velocity="0.5"/>
  </joint>

  <!-- RS1 wrist: m = 0.200 kg, [M]'s wrist alone (its jaws' 0.133 kg not included, open);
       cylinder L = 0.10975 m at z 0.054875 [K] [C] -->
  <link name="link_b">
    <inertial>
      <origin xyz="0 0 0.054875" rpy="0 0 0"/>
      <mass value="0.200"/>
      <inertia ixx="2.208e-04" iyy="2.208e-04" izz="4.000e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.054875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.020" length="0.10975"/></geometry>
    </collision>
  </link>

  <!-- jaw push rod (axis A): origin z 0.09975 + 0.009 m, prismatic 0..0.015 m, 10 N [K];
       massless, locked by the model file -->
  <joint name="axis_a" type="prismatic">
    <parent link="link_b"/>
    <child link="push_rod"/>
    <origin xyz="0 0 0.10875" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.015" effort="10.0" velocity="10.0"/>
  </joint>
  <link name="push_rod"/>

  <!-- fingertip: 0.09975 (jaws base) + 0.0069 (finger pivot) + 0.09 (finger) m along link_b z [K] -->
  <joint name="ee_joint" type="fixed">
    <parent link="link_b"/>
    <child link="ee_link"/>
    <origin xyz="0 0 0.19665" rpy="0 0 0"/>
  </joint>
  <link name="ee_link"/>

</robot>
