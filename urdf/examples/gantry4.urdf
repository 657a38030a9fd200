<?xml version="1.0"?>
<!-- A Cartesian gantry written for cl-planner's "any URDF" check (docs/robots.md): three
     prismatic axes (a heavy x carriage carrying the y bridge and the z quill) and a
     continuous tool yaw whose axis passes through the tool point. The portal itself is
     the fixed base. -->
<robot name="gantry4">
  <link name="base">
    <inertial><origin xyz="0.5 0.3 0.5"/><mass value="60"/>
      <inertia ixx="5" ixy="0" ixz="0" iyy="5" iyz="0" izz="5"/></inertial>
    <visual><origin xyz="0.5 0.3 0.9"/><geometry><box size="1.2 0.8 0.05"/></geometry></visual>
  </link>
  <joint name="x_axis" type="prismatic">
    <parent link="base"/><child link="carriage"/>
    <origin xyz="0 0 0.9"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.0" velocity="1.5" effort="400"/>
  </joint>
  <link name="carriage">
    <inertial><origin xyz="0 0.3 0"/><mass value="15"/>
      <inertia ixx="0.6" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.6"/></inertial>
    <visual><origin xyz="0 0.3 0"/><geometry><box size="0.1 0.8 0.08"/></geometry></visual>
  </link>
  <joint name="y_axis" type="prismatic">
    <parent link="carriage"/><child link="slide"/>
    <origin xyz="0.08 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.6" velocity="1.5" effort="200"/>
  </joint>
  <link name="slide">
    <inertial><mass value="8"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/></inertial>
    <visual><geometry><box size="0.12 0.12 0.15"/></geometry></visual>
  </link>
  <joint name="z_axis" type="prismatic">
    <parent link="slide"/><child link="quill"/>
    <origin xyz="0 0 -0.1"/><axis xyz="0 0 1"/>
    <limit lower="-0.4" upper="0" velocity="0.8" effort="200"/>
  </joint>
  <link name="quill">
    <inertial><origin xyz="0 0 -0.1"/><mass value="3"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 -0.1"/><geometry><box size="0.05 0.05 0.3"/></geometry></visual>
  </link>
  <joint name="yaw" type="continuous">
    <parent link="quill"/><child link="head"/>
    <origin xyz="0 0 -0.25"/><axis xyz="0 0 1"/>
    <limit velocity="6" effort="5"/>
  </joint>
  <link name="head">
    <inertial><origin xyz="0 0 -0.03"/><mass value="0.5"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0008" iyz="0" izz="0.0008"/></inertial>
    <visual><origin xyz="0 0 -0.03"/><geometry><box size="0.1 0.04 0.06"/></geometry></visual>
  </link>
  <joint name="head_tool" type="fixed">
    <parent link="head"/><child link="tool"/><origin xyz="0 0 -0.08"/>
  </joint>
  <link name="tool"/>
</robot>
