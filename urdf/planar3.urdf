<?xml version="1.0"?>
<!--
  Planar 3-DOF arm of Luu & Nguyen (2022), Tables 1 and 2.
  Links are uniform slender rods (radius 0.02 m) along their local x axis, centre of mass at
  mid-length, inertia m L^2 / 12 about the two transverse axes. All joints turn about z and the
  base z axis points up, so the arm moves in the horizontal plane and gravity does no work
  (see docs/modelling.md for why).
-->
<robot name="planar3">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link_orange"><color rgba="0.95 0.45 0.10 1"/></material>
  <material name="link_blue"><color rgba="0.15 0.45 0.85 1"/></material>
  <material name="link_green"><color rgba="0.20 0.70 0.30 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><box size="0.2 0.2 0.1"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.3" upper="4.0" velocity="10" effort="25"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.125" iyz="0" izz="0.125"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="1.0"/></geometry>
      <material name="link_orange"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" velocity="10" effort="25"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00024" ixy="0" ixz="0" iyy="0.064" iyz="0" izz="0.064"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.8"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.7" upper="2.7" velocity="10" effort="25"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/>
    </inertial>
    <visual>
      <origin xyz="0.3 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.6"/></geometry>
      <material name="link_green"/>
    </visual>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link3"/>
    <child link="tip"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tip">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
</robot>
