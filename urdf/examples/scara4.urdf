<?xml version="1.0"?>
<!-- A table-top SCARA arm written for cl-planner's "any URDF" check (docs/robots.md):
     two revolute joints about the vertical, a prismatic quill and a continuous tool roll.
     Dimensions, masses and limits are of the order of a 6 kg-payload SCARA. -->
<robot name="scara4">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/>
  </joint>
  <link name="base">
    <inertial><origin xyz="0 0 0.2"/><mass value="8"/>
      <inertia ixx="0.12" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.05"/></inertial>
    <visual><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.08" length="0.4"/></geometry></visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="arm1"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" velocity="7.3" effort="40"/>
  </joint>
  <link name="arm1">
    <inertial><origin xyz="0.125 0 0.03"/><mass value="4"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.023" iyz="0" izz="0.023"/></inertial>
    <visual><origin xyz="0.125 0 0.03"/><geometry><box size="0.3 0.08 0.06"/></geometry></visual>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="arm1"/><child link="arm2"/>
    <origin xyz="0.25 0 0.06"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" velocity="12" effort="20"/>
  </joint>
  <link name="arm2">
    <inertial><origin xyz="0.1 0 0.03"/><mass value="2.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0.1 0 0.03"/><geometry><box size="0.25 0.07 0.05"/></geometry></visual>
  </link>
  <joint name="quill" type="prismatic">
    <parent link="arm2"/><child link="spline"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.2" upper="0" velocity="1.1" effort="150"/>
  </joint>
  <link name="spline">
    <inertial><origin xyz="0 0 0"/><mass value="0.8"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.0001"/></inertial>
    <visual><geometry><cylinder radius="0.01" length="0.3"/></geometry></visual>
  </link>
  <joint name="roll" type="continuous">
    <parent link="spline"/><child link="flange"/>
    <origin xyz="0 0 -0.15"/><axis xyz="0 0 1"/>
    <limit velocity="30" effort="2"/>
  </joint>
  <link name="flange">
    <inertial><origin xyz="0 0 -0.02"/><mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0003"/></inertial>
    <visual><origin xyz="0 0 -0.02"/><geometry><cylinder radius="0.04" length="0.02"/></geometry></visual>
  </link>
  <joint name="flange_tool" type="fixed">
    <parent link="flange"/><child link="tool"/><origin xyz="0 0 -0.05"/>
  </joint>
  <link name="tool"/>
</robot>
