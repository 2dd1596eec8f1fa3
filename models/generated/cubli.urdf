<?xml version='1.0' encoding='UTF-8'?>
<!-- The Cubli balances on the pivot vertex O, a spherical joint, which URDF cannot express. The root link 'cubli' is therefore free: join it to the world with a spherical (ball) joint at its origin, the vertex O. Frame: origin at O, axes along the three cube edges meeting there, wheel i about axis i (Bobrow Figs. 8, 17-19). -->
<robot name="cubli">
  <link name="cubli">
    <inertial>
      <origin xyz="0.075 0.075 0.075" rpy="0.0 -0.0 0.0"/>
      <mass value="0.4"/>
      <inertia ixx="0.001955" ixy="0.0" ixz="0.0" iyy="0.001955" iyz="0.0" izz="0.001955"/>
    </inertial>
    <visual name="structure">
      <geometry>
        <box size="0.15 0.15 0.15"/>
      </geometry>
      <origin xyz="0.075 0.075 0.075" rpy="0.0 -0.0 0.0"/>
      <material name="structure">
        <color rgba="0.55 0.56 0.6 0.3"/>
      </material>
    </visual>
    <visual name="pivot_vertex">
      <geometry>
        <sphere radius="0.006"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="pivot_vertex">
        <color rgba="0.1 0.1 0.1 1.0"/>
      </material>
    </visual>
  </link>
  <link name="wheel_1">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.15"/>
      <inertia ixx="0.000125" ixy="0.0" ixz="0.0" iyy="6.25e-05" iyz="0.0" izz="6.25e-05"/>
    </inertial>
    <visual name="wheel_1_disc">
      <geometry>
        <cylinder radius="0.055" length="0.005"/>
      </geometry>
      <origin xyz="0.0125 0.0 0.0" rpy="-0.0 1.5707963267948963 0.0"/>
      <material name="wheel_1_disc">
        <color rgba="0.2 0.65 0.3 1.0"/>
      </material>
    </visual>
    <visual name="wheel_1_spoke">
      <geometry>
        <box size="0.008 0.099 0.008"/>
      </geometry>
      <origin xyz="0.0175 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="wheel_1_spoke">
        <color rgba="0.95 0.95 0.95 1.0"/>
      </material>
    </visual>
  </link>
  <link name="wheel_2">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.15"/>
      <inertia ixx="6.25e-05" ixy="0.0" ixz="0.0" iyy="0.000125" iyz="0.0" izz="6.25e-05"/>
    </inertial>
    <visual name="wheel_2_disc">
      <geometry>
        <cylinder radius="0.055" length="0.005"/>
      </geometry>
      <origin xyz="0.0 0.0125 0.0" rpy="-1.5707963267948963 0.0 0.0"/>
      <material name="wheel_2_disc">
        <color rgba="0.2 0.65 0.3 1.0"/>
      </material>
    </visual>
    <visual name="wheel_2_spoke">
      <geometry>
        <box size="0.008 0.008 0.099"/>
      </geometry>
      <origin xyz="0.0 0.0175 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="wheel_2_spoke">
        <color rgba="0.95 0.95 0.95 1.0"/>
      </material>
    </visual>
  </link>
  <link name="wheel_3">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.15"/>
      <inertia ixx="6.25e-05" ixy="0.0" ixz="0.0" iyy="6.25e-05" iyz="0.0" izz="0.000125"/>
    </inertial>
    <visual name="wheel_3_disc">
      <geometry>
        <cylinder radius="0.055" length="0.005"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0125" rpy="0.0 -0.0 0.0"/>
      <material name="wheel_3_disc">
        <color rgba="0.2 0.65 0.3 1.0"/>
      </material>
    </visual>
    <visual name="wheel_3_spoke">
      <geometry>
        <box size="0.099 0.008 0.008"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0175" rpy="0.0 -0.0 0.0"/>
      <material name="wheel_3_spoke">
        <color rgba="0.95 0.95 0.95 1.0"/>
      </material>
    </visual>
  </link>
  <joint name="wheel_1" type="continuous">
    <parent link="cubli"/>
    <child link="wheel_1"/>
    <origin xyz="0.0 0.075 0.075" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit effort="0.5" velocity="702.67"/>
    <dynamics damping="1.06e-05" friction="0.00246"/>
  </joint>
  <joint name="wheel_2" type="continuous">
    <parent link="cubli"/>
    <child link="wheel_2"/>
    <origin xyz="0.075 0.0 0.075" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="0.5" velocity="702.67"/>
    <dynamics damping="1.06e-05" friction="0.00246"/>
  </joint>
  <joint name="wheel_3" type="continuous">
    <parent link="cubli"/>
    <child link="wheel_3"/>
    <origin xyz="0.075 0.075 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="0.5" velocity="702.67"/>
    <dynamics damping="1.06e-05" friction="0.00246"/>
  </joint>
</robot>
