<?xml version="1.0"?>
<!-- A 2-link arm in a vertical plane (both axes along y, gravity in the plane) with a continuous
     shoulder, written for cl-planner's arm check (docs/arms-baseline.md); inertias of solid boxes -->
<robot name="link2_continuous">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0 0 0"/>
  </joint>
  <link name="base">
    <inertial><origin xyz="0 0 0.05"/><mass value="3"/>
      <inertia ixx="0.0073" ixy="0" ixz="0" iyy="0.0073" iyz="0" izz="0.0096"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.1"/></geometry></collision>
  </link>
  <joint name="shoulder" type="continuous">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 1 0"/>
    <limit velocity="6" effort="25"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.5"/>
      <inertia ixx="0.000625" ixy="0" ixz="0" iyy="0.020313" iyz="0" izz="0.020313"/></inertial>
    <visual><origin xyz="0.2 0 0" rpy="0 0 0"/><geometry><box size="0.4 0.05 0.05"/></geometry></visual>
    <collision><origin xyz="0.2 0 0" rpy="0 0 0"/><geometry><box size="0.4 0.05 0.05"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" velocity="8" effort="10"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.15 0 0"/><mass value="0.8"/>
      <inertia ixx="0.00021333" ixy="0" ixz="0" iyy="0.0061067" iyz="0" izz="0.0061067"/></inertial>
    <visual><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></visual>
    <collision><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="link2_tip" type="fixed">
    <parent link="link2"/><child link="tip"/>
    <origin xyz="0.3 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
