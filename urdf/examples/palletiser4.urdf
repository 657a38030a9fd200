<?xml version="1.0"?>
<!-- A 4-DOF palletising arm written for cl-planner's arm check (docs/arms-baseline.md): base yaw,
     shoulder and elbow pitch, flange yaw; no parallelogram, so the flange tilts with j2 + j3.
     Masses, lengths and limits of the order of a 100 kg-payload palletiser; inertias of solid boxes
     and cylinders -->
<robot name="palletiser4">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0 0 0"/>
  </joint>
  <link name="base">
    <inertial><origin xyz="0 0 0.25"/><mass value="60"/>
      <inertia ixx="2.1875" ixy="0" ixz="0" iyy="2.1875" iyz="0" izz="1.875"/></inertial>
    <visual><origin xyz="0 0 0.25" rpy="0 0 0"/><geometry><cylinder radius="0.25" length="0.5"/></geometry></visual>
    <collision><origin xyz="0 0 0.25" rpy="0 0 0"/><geometry><cylinder radius="0.25" length="0.5"/></geometry></collision>
  </link>
  <joint name="j1_yaw" type="revolute">
    <parent link="base"/><child link="turret"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" velocity="2.3" effort="2000"/>
  </joint>
  <link name="turret">
    <inertial><origin xyz="0 0 0.2"/><mass value="40"/>
      <inertia ixx="0.93333" ixy="0" ixz="0" iyy="0.93333" iyz="0" izz="0.8"/></inertial>
    <visual><origin xyz="0 0 0.2" rpy="0 0 0"/><geometry><cylinder radius="0.2" length="0.4"/></geometry></visual>
    <collision><origin xyz="0 0 0.2" rpy="0 0 0"/><geometry><cylinder radius="0.2" length="0.4"/></geometry></collision>
  </link>
  <joint name="j2_shoulder" type="revolute">
    <parent link="turret"/><child link="upper_arm"/>
    <origin xyz="0.1 0 0.4"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="1.5" velocity="2" effort="2500"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0 0 0.5"/><mass value="30"/>
      <inertia ixx="2.5562" ixy="0" ixz="0" iyy="2.5562" iyz="0" izz="0.1125"/></inertial>
    <visual><origin xyz="0 0 0.5" rpy="0 0 0"/><geometry><box size="0.15 0.15 1"/></geometry></visual>
    <collision><origin xyz="0 0 0.5" rpy="0 0 0"/><geometry><box size="0.15 0.15 1"/></geometry></collision>
  </link>
  <joint name="j3_elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 1.0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.7" velocity="2" effort="1500"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.6 0 0"/><mass value="20"/>
      <inertia ixx="0.048" ixy="0" ixz="0" iyy="2.424" iyz="0" izz="2.424"/></inertial>
    <visual><origin xyz="0.6 0 0" rpy="0 0 0"/><geometry><box size="1.2 0.12 0.12"/></geometry></visual>
    <collision><origin xyz="0.6 0 0" rpy="0 0 0"/><geometry><box size="1.2 0.12 0.12"/></geometry></collision>
  </link>
  <joint name="j4_flange" type="revolute">
    <parent link="forearm"/><child link="flange"/>
    <origin xyz="1.2 0 -0.15"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" velocity="4" effort="300"/>
  </joint>
  <link name="flange">
    <inertial><origin xyz="0 0 -0.05"/><mass value="5"/>
      <inertia ixx="0.022167" ixy="0" ixz="0" iyy="0.022167" iyz="0" izz="0.036"/></inertial>
    <visual><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><cylinder radius="0.12" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><cylinder radius="0.12" length="0.1"/></geometry></collision>
  </link>
  <joint name="flange_tool" type="fixed">
    <parent link="flange"/><child link="tool"/>
    <origin xyz="0 0 -0.2"/>
  </joint>
  <link name="tool"/>
</robot>
