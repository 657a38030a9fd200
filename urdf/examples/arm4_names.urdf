<?xml version="1.0"?>
<!-- A 4-DOF arm written for cl-planner's arm check (docs/arms-baseline.md) with two defects
     users' URDFs have: each joint is named like its child link (shoulder, elbow, wrist), and
     the tool plate has mass but zero inertia (a point mass on the roll axis), as exported by
     some CAD tools -->
<robot name="arm4_names">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0 0 0"/>
  </joint>
  <link name="base">
    <inertial><origin xyz="0 0 0.05"/><mass value="2"/>
      <inertia ixx="0.0048667" ixy="0" ixz="0" iyy="0.0048667" iyz="0" izz="0.0064"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.1"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="shoulder"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="3" effort="20"/>
  </joint>
  <link name="shoulder">
    <inertial><origin xyz="0 0 0.05"/><mass value="1"/>
      <inertia ixx="0.0014583" ixy="0" ixz="0" iyy="0.0014583" iyz="0" izz="0.00125"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="shoulder"/><child link="elbow"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.8" velocity="3" effort="15"/>
  </joint>
  <link name="elbow">
    <inertial><origin xyz="0.15 0 0"/><mass value="0.8"/>
      <inertia ixx="0.00021333" ixy="0" ixz="0" iyy="0.0061067" iyz="0" izz="0.0061067"/></inertial>
    <visual><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></visual>
    <collision><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="wrist" type="revolute">
    <parent link="elbow"/><child link="wrist"/>
    <origin xyz="0.3 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2" upper="2.2" velocity="4" effort="5"/>
  </joint>
  <link name="wrist">
    <inertial><origin xyz="0.1 0 0"/><mass value="0.3"/>
      <inertia ixx="4.5e-05" ixy="0" ixz="0" iyy="0.0010225" iyz="0" izz="0.0010225"/></inertial>
    <visual><origin xyz="0.1 0 0" rpy="0 0 0"/><geometry><box size="0.2 0.03 0.03"/></geometry></visual>
    <collision><origin xyz="0.1 0 0" rpy="0 0 0"/><geometry><box size="0.2 0.03 0.03"/></geometry></collision>
  </link>
  <joint name="tool_roll" type="revolute">
    <parent link="wrist"/><child link="tool_plate"/>
    <origin xyz="0.2 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" velocity="6" effort="1"/>
  </joint>
  <link name="tool_plate">
    <inertial><origin xyz="0 0 0"/><mass value="0.1"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
</robot>
