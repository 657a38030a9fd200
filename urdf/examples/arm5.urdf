<?xml version="1.0"?>
<!-- A 5-DOF desktop arm written for cl-planner's arm check (docs/arms-baseline.md): base yaw,
     shoulder, elbow and wrist pitch, wrist roll about the forearm. Masses and limits of the order
     of a 0.5 kg-payload servo arm; inertias of solid boxes and cylinders -->
<robot name="arm5">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0 0 0"/>
  </joint>
  <link name="base">
    <inertial><origin xyz="0 0 0.04"/><mass value="2"/>
      <inertia ixx="0.0042667" ixy="0" ixz="0" iyy="0.0042667" iyz="0" izz="0.0064"/></inertial>
    <visual><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.08"/></geometry></visual>
    <collision><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.08"/></geometry></collision>
  </link>
  <joint name="base_yaw" type="revolute">
    <parent link="base"/><child link="turret"/>
    <origin xyz="0 0 0.08"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="3" effort="12"/>
  </joint>
  <link name="turret">
    <inertial><origin xyz="0 0 0.03"/><mass value="0.6"/>
      <inertia ixx="0.000555" ixy="0" ixz="0" iyy="0.000555" iyz="0" izz="0.00075"/></inertial>
    <visual><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.06"/></geometry></visual>
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.06"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/><child link="upper_arm"/>
    <origin xyz="0 0 0.06"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.7" upper="1.7" velocity="3" effort="12"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0 0 0.1"/><mass value="0.5"/>
      <inertia ixx="0.0017333" ixy="0" ixz="0" iyy="0.0017333" iyz="0" izz="0.00013333"/></inertial>
    <visual><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><box size="0.04 0.04 0.2"/></geometry></visual>
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><box size="0.04 0.04 0.2"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 0.2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2" upper="2.2" velocity="3" effort="6"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.09 0 0"/><mass value="0.35"/>
      <inertia ixx="7.1458e-05" ixy="0" ixz="0" iyy="0.00098073" iyz="0" izz="0.00098073"/></inertial>
    <visual><origin xyz="0.09 0 0" rpy="0 0 0"/><geometry><box size="0.18 0.035 0.035"/></geometry></visual>
    <collision><origin xyz="0.09 0 0" rpy="0 0 0"/><geometry><box size="0.18 0.035 0.035"/></geometry></collision>
  </link>
  <joint name="wrist_pitch" type="revolute">
    <parent link="forearm"/><child link="wrist"/>
    <origin xyz="0.18 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.9" upper="1.9" velocity="4.5" effort="2.5"/>
  </joint>
  <link name="wrist">
    <inertial><origin xyz="0.03 0 0"/><mass value="0.15"/>
      <inertia ixx="2.25e-05" ixy="0" ixz="0" iyy="5.625e-05" iyz="0" izz="5.625e-05"/></inertial>
    <visual><origin xyz="0.03 0 0" rpy="0 0 0"/><geometry><box size="0.06 0.03 0.03"/></geometry></visual>
    <collision><origin xyz="0.03 0 0" rpy="0 0 0"/><geometry><box size="0.06 0.03 0.03"/></geometry></collision>
  </link>
  <joint name="wrist_roll" type="revolute">
    <parent link="wrist"/><child link="hand"/>
    <origin xyz="0.06 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.9" upper="2.9" velocity="6" effort="1.5"/>
  </joint>
  <link name="hand">
    <inertial><origin xyz="0.03 0 0"/><mass value="0.12"/>
      <inertia ixx="2.9e-05" ixy="0" ixz="0" iyy="4e-05" iyz="0" izz="6.1e-05"/></inertial>
    <visual><origin xyz="0.03 0 0" rpy="0 0 0"/><geometry><box size="0.06 0.05 0.02"/></geometry></visual>
    <collision><origin xyz="0.03 0 0" rpy="0 0 0"/><geometry><box size="0.06 0.05 0.02"/></geometry></collision>
  </link>
  <joint name="hand_tcp" type="fixed">
    <parent link="hand"/><child link="tcp"/>
    <origin xyz="0.08 0 0"/>
  </joint>
  <link name="tcp"/>
</robot>
