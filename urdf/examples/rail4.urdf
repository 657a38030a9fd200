<?xml version="1.0"?>
<!-- A 4-DOF arm on a linear rail, written for cl-planner's arms check (docs/robots.md,
     "Default controller"): a prismatic carriage along x, then base yaw, shoulder and elbow
     pitch. Three position components for four joints: the rail and the yaw are redundant.
     Masses and limits of the order of a small rail-mounted handling arm; inertias of solid
     boxes and cylinders -->
<robot name="rail4">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="rail_base"/>
    <origin xyz="0 0 0"/>
  </joint>
  <link name="rail_base">
    <inertial><origin xyz="0.4 0 0.025"/><mass value="8"/>
      <inertia ixx="0.0166667" ixy="0" ixz="0" iyy="0.961667" iyz="0" izz="0.975"/></inertial>
    <visual><origin xyz="0.4 0 0.025" rpy="0 0 0"/><geometry><box size="1.2 0.15 0.05"/></geometry></visual>
    <collision><origin xyz="0.4 0 0.025" rpy="0 0 0"/><geometry><box size="1.2 0.15 0.05"/></geometry></collision>
  </link>
  <joint name="rail" type="prismatic">
    <parent link="rail_base"/><child link="carriage"/>
    <origin xyz="0 0 0.05"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.8" velocity="0.8" effort="300"/>
  </joint>
  <link name="carriage">
    <inertial><origin xyz="0 0 0.03"/><mass value="3"/>
      <inertia ixx="0.0109" ixy="0" ixz="0" iyy="0.0109" iyz="0" izz="0.02"/></inertial>
    <visual><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.2 0.2 0.06"/></geometry></visual>
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.2 0.2 0.06"/></geometry></collision>
  </link>
  <joint name="yaw" type="revolute">
    <parent link="carriage"/><child link="turret"/>
    <origin xyz="0 0 0.06"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="2.5" effort="40"/>
  </joint>
  <link name="turret">
    <inertial><origin xyz="0 0 0.05"/><mass value="1.5"/>
      <inertia ixx="0.0026" ixy="0" ixz="0" iyy="0.0026" iyz="0" izz="0.0027"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/><child link="upper_arm"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.8" velocity="2.5" effort="60"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0 0 0.175"/><mass value="1.4"/>
      <inertia ixx="0.0145833" ixy="0" ixz="0" iyy="0.0145833" iyz="0" izz="0.000583333"/></inertial>
    <visual><origin xyz="0 0 0.175" rpy="0 0 0"/><geometry><box size="0.05 0.05 0.35"/></geometry></visual>
    <collision><origin xyz="0 0 0.175" rpy="0 0 0"/><geometry><box size="0.05 0.05 0.35"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 0.35"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="2.4" velocity="3" effort="30"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.15 0 0"/><mass value="0.8"/>
      <inertia ixx="0.000213333" ixy="0" ixz="0" iyy="0.00610667" iyz="0" izz="0.00610667"/></inertial>
    <visual><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></visual>
    <collision><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="forearm_tcp" type="fixed">
    <parent link="forearm"/><child link="tcp"/>
    <origin xyz="0.33 0 0"/>
  </joint>
  <link name="tcp"/>
</robot>
