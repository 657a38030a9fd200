<?xml version="1.0"?>
<!-- A 6-DOF anthropomorphic arm with a parallel gripper, written for cl-planner's "any
     URDF" check (docs/robots.md): a continuous base joint, a spherical-type wrist
     (roll, pitch, roll) and two prismatic fingers, the second one a <mimic> of the first.
     The fingers do not move the tool point 'tcp' on the palm, so the planner locks them.
     Masses and limits are of the order of a 5 kg-payload arm. -->
<robot name="arm6_gripper">
  <link name="base">
    <inertial><origin xyz="0 0 0.05"/><mass value="4"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.08" length="0.1"/></geometry></visual>
  </link>
  <joint name="base_yaw" type="continuous">
    <parent link="base"/><child link="column"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit velocity="2.1" effort="150"/>
  </joint>
  <link name="column">
    <inertial><origin xyz="0 0 0.1"/><mass value="4"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.06" length="0.2"/></geometry></visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="column"/><child link="upper_arm"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="2.1" effort="150"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0.2 0 0"/><mass value="5"/>
      <inertia ixx="0.006" ixy="0" ixz="0" iyy="0.067" iyz="0" izz="0.067"/></inertial>
    <visual><origin xyz="0.2 0 0"/><geometry><box size="0.4 0.08 0.08"/></geometry></visual>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="elbow_housing"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" velocity="3.1" effort="80"/>
  </joint>
  <link name="elbow_housing">
    <inertial><origin xyz="0.05 0 0"/><mass value="2"/>
      <inertia ixx="0.003" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.003"/></inertial>
    <visual><origin xyz="0.05 0 0"/><geometry><box size="0.1 0.07 0.07"/></geometry></visual>
  </link>
  <joint name="forearm_roll" type="revolute">
    <parent link="elbow_housing"/><child link="forearm"/>
    <origin xyz="0.1 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3.0" upper="3.0" velocity="3.9" effort="28"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.011" iyz="0" izz="0.011"/></inertial>
    <visual><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.06 0.06"/></geometry></visual>
  </link>
  <joint name="wrist_pitch" type="revolute">
    <parent link="forearm"/><child link="wrist"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="3.9" effort="28"/>
  </joint>
  <link name="wrist">
    <inertial><origin xyz="0.03 0 0"/><mass value="0.8"/>
      <inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0006"/></inertial>
    <visual><origin xyz="0.03 0 0"/><geometry><box size="0.06 0.05 0.05"/></geometry></visual>
  </link>
  <joint name="wrist_roll" type="revolute">
    <parent link="wrist"/><child link="flange"/>
    <origin xyz="0.06 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3.0" upper="3.0" velocity="3.9" effort="28"/>
  </joint>
  <link name="flange">
    <inertial><origin xyz="0.02 0 0"/><mass value="0.4"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/></inertial>
    <visual><origin xyz="0.02 0 0"/><geometry><cylinder radius="0.04" length="0.04"/></geometry></visual>
  </link>
  <joint name="flange_palm" type="fixed">
    <parent link="flange"/><child link="palm"/><origin xyz="0.04 0 0"/>
  </joint>
  <link name="palm">
    <inertial><origin xyz="0.03 0 0"/><mass value="0.6"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0008"/></inertial>
    <visual><origin xyz="0.03 0 0"/><geometry><box size="0.06 0.12 0.05"/></geometry></visual>
  </link>
  <joint name="palm_tcp" type="fixed">
    <parent link="palm"/><child link="tcp"/><origin xyz="0.12 0 0"/>
  </joint>
  <link name="tcp"/>
  <joint name="finger_left" type="prismatic">
    <parent link="palm"/><child link="finger_left_link"/>
    <origin xyz="0.07 0.005 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" velocity="0.1" effort="40"/>
  </joint>
  <link name="finger_left_link">
    <inertial><origin xyz="0.03 0.005 0"/><mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><origin xyz="0.03 0.005 0"/><geometry><box size="0.06 0.01 0.02"/></geometry></visual>
  </link>
  <joint name="finger_right" type="prismatic">
    <parent link="palm"/><child link="finger_right_link"/>
    <origin xyz="0.07 -0.005 0"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" velocity="0.1" effort="40"/>
    <mimic joint="finger_left" multiplier="1" offset="0"/>
  </joint>
  <link name="finger_right_link">
    <inertial><origin xyz="0.03 -0.005 0"/><mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><origin xyz="0.03 -0.005 0"/><geometry><box size="0.06 0.01 0.02"/></geometry></visual>
  </link>
</robot>
