<?xml version='1.0' encoding='UTF-8'?>
<!-- The pendulum stands on a ball joint at O, a spherical joint, which URDF cannot express. The root link 'pendulum' is therefore free: join it to the world with a spherical (ball) joint at its origin, the point O. Frame: origin at O, z along the rod towards the wheels at P, wheel i about axis i (x, y, z). -->
<robot name="pendulum6dof">
  <link name="pendulum">
    <inertial>
      <origin xyz="0.0 0.0 0.1596317452293694" rpy="0.0 -0.0 0.0"/>
      <mass value="0.7913"/>
      <inertia ixx="0.020264681890559834" ixy="0.0" ixz="0.0" iyy="0.020264681890559834" iyz="0.0" izz="0.0022492"/>
    </inertial>
    <visual name="rod">
      <geometry>
        <cylinder radius="0.01" length="0.3"/>
      </geometry>
      <origin xyz="0.0 0.0 0.15" rpy="0.0 -0.0 0.0"/>
      <material name="rod">
        <color rgba="0.55 0.56 0.6 1.0"/>
      </material>
    </visual>
    <visual name="ball_joint">
      <geometry>
        <sphere radius="0.02"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="ball_joint">
        <color rgba="0.1 0.1 0.1 1.0"/>
      </material>
    </visual>
    <visual name="hub">
      <geometry>
        <sphere radius="0.015"/>
      </geometry>
      <origin xyz="0.0 0.0 0.3" rpy="0.0 -0.0 0.0"/>
      <material name="hub">
        <color rgba="0.55 0.56 0.6 1.0"/>
      </material>
    </visual>
    <visual name="mount_1">
      <geometry>
        <cylinder radius="0.006" length="0.04"/>
      </geometry>
      <origin xyz="0.02 0.0 0.3" rpy="-0.0 1.5707963267948963 0.0"/>
      <material name="mount_1">
        <color rgba="0.55 0.56 0.6 1.0"/>
      </material>
    </visual>
    <visual name="mount_2">
      <geometry>
        <cylinder radius="0.006" length="0.04"/>
      </geometry>
      <origin xyz="0.0 0.02 0.3" rpy="-1.5707963267948963 0.0 0.0"/>
      <material name="mount_2">
        <color rgba="0.55 0.56 0.6 1.0"/>
      </material>
    </visual>
    <visual name="mount_3">
      <geometry>
        <cylinder radius="0.006" length="0.04"/>
      </geometry>
      <origin xyz="0.0 0.0 0.32" rpy="0.0 -0.0 0.0"/>
      <material name="mount_3">
        <color rgba="0.55 0.56 0.6 1.0"/>
      </material>
    </visual>
  </link>
  <link name="wheel_1">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.05"/>
      <inertia ixx="2.54e-05" ixy="0.0" ixz="0.0" iyy="1.27e-05" iyz="0.0" izz="1.27e-05"/>
    </inertial>
    <visual name="wheel_1_disc">
      <geometry>
        <cylinder radius="0.035" length="0.004"/>
      </geometry>
      <origin xyz="0.042 0.0 0.0" rpy="-0.0 1.5707963267948963 0.0"/>
      <material name="wheel_1_disc">
        <color rgba="0.85 0.45 0.1 1.0"/>
      </material>
    </visual>
    <visual name="wheel_1_spoke">
      <geometry>
        <box size="0.008 0.06300000000000001 0.008"/>
      </geometry>
      <origin xyz="0.046 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="wheel_1_spoke">
        <color rgba="0.95 0.95 0.95 1.0"/>
      </material>
    </visual>
  </link>
  <link name="wheel_2">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.05"/>
      <inertia ixx="1.27e-05" ixy="0.0" ixz="0.0" iyy="2.54e-05" iyz="0.0" izz="1.27e-05"/>
    </inertial>
    <visual name="wheel_2_disc">
      <geometry>
        <cylinder radius="0.035" length="0.004"/>
      </geometry>
      <origin xyz="0.0 0.042 0.0" rpy="-1.5707963267948963 0.0 0.0"/>
      <material name="wheel_2_disc">
        <color rgba="0.85 0.45 0.1 1.0"/>
      </material>
    </visual>
    <visual name="wheel_2_spoke">
      <geometry>
        <box size="0.008 0.008 0.06300000000000001"/>
      </geometry>
      <origin xyz="0.0 0.046 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="wheel_2_spoke">
        <color rgba="0.95 0.95 0.95 1.0"/>
      </material>
    </visual>
  </link>
  <link name="wheel_3">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.05"/>
      <inertia ixx="1.27e-05" ixy="0.0" ixz="0.0" iyy="1.27e-05" iyz="0.0" izz="2.54e-05"/>
    </inertial>
    <visual name="wheel_3_disc">
      <geometry>
        <cylinder radius="0.035" length="0.004"/>
      </geometry>
      <origin xyz="0.0 0.0 0.042" rpy="0.0 -0.0 0.0"/>
      <material name="wheel_3_disc">
        <color rgba="0.85 0.45 0.1 1.0"/>
      </material>
    </visual>
    <visual name="wheel_3_spoke">
      <geometry>
        <box size="0.06300000000000001 0.008 0.008"/>
      </geometry>
      <origin xyz="0.0 0.0 0.046" rpy="0.0 -0.0 0.0"/>
      <material name="wheel_3_spoke">
        <color rgba="0.95 0.95 0.95 1.0"/>
      </material>
    </visual>
  </link>
  <joint name="wheel_1" type="continuous">
    <parent link="pendulum"/>
    <child link="wheel_1"/>
    <origin xyz="0.0 0.0 0.3" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit effort="2.0" velocity="2000.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="wheel_2" type="continuous">
    <parent link="pendulum"/>
    <child link="wheel_2"/>
    <origin xyz="0.0 0.0 0.3" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="2.0" velocity="2000.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="wheel_3" type="continuous">
    <parent link="pendulum"/>
    <child link="wheel_3"/>
    <origin xyz="0.0 0.0 0.3" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="2.0" velocity="2000.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
</robot>
