<?xml version="1.0"?>
<!-- A 6-DOF arm on a prismatic vertical lift, written for cl-planner's arm check (docs/arms-baseline.md):
     lift z, shoulder yaw, shoulder and elbow pitch, wrist roll (about the forearm), wrist pitch.
     Masses and limits of the order of a 3 kg-payload arm; inertias of solid boxes and cylinders -->
<robot name="lift6">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0 0 0"/>
  </joint>
  <link name="base">
    <inertial><origin xyz="0 0 0.4"/><mass value="25"/>
      <inertia ixx="1.4233" ixy="0" ixz="0" iyy="1.4233" iyz="0" izz="0.18"/></inertial>
    <visual><origin xyz="0 0 0.4" rpy="0 0 0"/><geometry><cylinder radius="0.12" length="0.8"/></geometry></visual>
    <collision><origin xyz="0 0 0.4" rpy="0 0 0"/><geometry><cylinder radius="0.12" length="0.8"/></geometry></collision>
  </link>
  <joint name="lift" type="prismatic">
    <parent link="base"/><child link="carriage"/>
    <origin xyz="0 0 0.3"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="0.6" velocity="0.5" effort="800"/>
  </joint>
  <link name="carriage">
    <inertial><origin xyz="0 0 0.1"/><mass value="6"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.04"/></inertial>
    <visual><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></visual>
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="carriage"/><child link="shoulder"/>
    <origin xyz="0.15 0 0.1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" velocity="2.6" effort="120"/>
  </joint>
  <link name="shoulder">
    <inertial><origin xyz="0 0 0.05"/><mass value="3"/>
      <inertia ixx="0.006175" ixy="0" ixz="0" iyy="0.006175" iyz="0" izz="0.00735"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.1"/></geometry></collision>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="shoulder"/><child link="upper_arm"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.8" velocity="2.6" effort="120"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0.2 0 0"/><mass value="3.5"/>
      <inertia ixx="0.0037333" ixy="0" ixz="0" iyy="0.048533" iyz="0" izz="0.048533"/></inertial>
    <visual><origin xyz="0.2 0 0" rpy="0 0 0"/><geometry><box size="0.4 0.08 0.08"/></geometry></visual>
    <collision><origin xyz="0.2 0 0" rpy="0 0 0"/><geometry><box size="0.4 0.08 0.08"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="2.4" velocity="3.1" effort="60"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.15 0 0"/><mass value="2"/>
      <inertia ixx="0.0012" ixy="0" ixz="0" iyy="0.0156" iyz="0" izz="0.0156"/></inertial>
    <visual><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.06 0.06"/></geometry></visual>
    <collision><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.06 0.06"/></geometry></collision>
  </link>
  <joint name="wrist_roll" type="revolute">
    <parent link="forearm"/><child link="wrist"/>
    <origin xyz="0.3 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" velocity="4" effort="12"/>
  </joint>
  <link name="wrist">
    <inertial><origin xyz="0.04 0 0"/><mass value="0.8"/>
      <inertia ixx="0.00048" ixy="0" ixz="0" iyy="0.00066667" iyz="0" izz="0.00066667"/></inertial>
    <visual><origin xyz="0.04 0 0" rpy="0 0 0"/><geometry><box size="0.08 0.06 0.06"/></geometry></visual>
    <collision><origin xyz="0.04 0 0" rpy="0 0 0"/><geometry><box size="0.08 0.06 0.06"/></geometry></collision>
  </link>
  <joint name="wrist_pitch" type="revolute">
    <parent link="wrist"/><child link="hand"/>
    <origin xyz="0.08 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" velocity="4" effort="12"/>
  </joint>
  <link name="hand">
    <inertial><origin xyz="0.05 0 0"/><mass value="0.6"/>
      <inertia ixx="0.00026" ixy="0" ixz="0" iyy="0.00058" iyz="0" izz="0.00068"/></inertial>
    <visual><origin xyz="0.05 0 0" rpy="0 0 0"/><geometry><box size="0.1 0.06 0.04"/></geometry></visual>
    <collision><origin xyz="0.05 0 0" rpy="0 0 0"/><geometry><box size="0.1 0.06 0.04"/></geometry></collision>
  </link>
  <joint name="hand_tcp" type="fixed">
    <parent link="hand"/><child link="tcp"/>
    <origin xyz="0.12 0 0"/>
  </joint>
  <link name="tcp"/>
</robot>
