<?xml version="1.0"?>
<!-- krr-assistant differential-drive robot: a cylinder base (radius 0.2 m), two driven wheels
     (radius 0.05 m, 0.34 m apart) and two frictionless ball casters, front and back. The wheels
     collide as spheres (one clean contact point each, so turning in place is well behaved); they
     are drawn as cylinders. The casters are part of the base link (extra collision spheres), so
     the multibody has only three links to simulate. Link indices: 0 left wheel, 1 right wheel. -->
<robot name="krr_diffbot">
  <material name="body"><color rgba="0.15 0.35 0.8 1"/></material>
  <material name="wheel"><color rgba="0.1 0.1 0.1 1"/></material>
  <material name="lidar"><color rgba="0.9 0.5 0.1 1"/></material>
  <link name="base">
    <inertial><origin xyz="0 0 0"/><mass value="8.0"/>
      <inertia ixx="0.095" ixy="0" ixz="0" iyy="0.095" iyz="0" izz="0.16"/></inertial>
    <visual><geometry><cylinder radius="0.2" length="0.15"/></geometry><material name="body"/></visual>
    <visual><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.05"/></geometry>
      <material name="lidar"/></visual>
    <collision><geometry><cylinder radius="0.2" length="0.15"/></geometry></collision>
    <visual><origin xyz="0.15 0 -0.075"/><geometry><sphere radius="0.025"/></geometry>
      <material name="wheel"/></visual>
    <collision><origin xyz="0.15 0 -0.075"/><geometry><sphere radius="0.025"/></geometry></collision>
    <visual><origin xyz="-0.15 0 -0.075"/><geometry><sphere radius="0.025"/></geometry>
      <material name="wheel"/></visual>
    <collision><origin xyz="-0.15 0 -0.075"/><geometry><sphere radius="0.025"/></geometry></collision>
  </link>
  <link name="left_wheel">
    <inertial><mass value="0.5"/><inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0005"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.03"/></geometry>
      <material name="wheel"/></visual>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="right_wheel">
    <inertial><mass value="0.5"/><inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0005"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.03"/></geometry>
      <material name="wheel"/></visual>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base"/><child link="left_wheel"/>
    <origin xyz="0 0.17 -0.05"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base"/><child link="right_wheel"/>
    <origin xyz="0 -0.17 -0.05"/><axis xyz="0 1 0"/>
  </joint>
</robot>
