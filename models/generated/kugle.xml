<!-- The Kugle ballbot, variant 'exact' (cubli_mj/robots/kugle/exact.py). The omniwheels' no-slip constraint is a force that cubli_mj computes at every evaluation of the dynamics (exact_constraint.c, installed as MuJoCo's control callback by cubli_mj). Plain MuJoCo loads this file but simulates the wheels without that constraint: they slip freely. -->
<mujoco model="kugle_exact">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" gravity="0 0 -9.82" integrator="RK4">
    <flag contact="disable"/>
  </option>
  <visual>
    <headlight ambient="0.4 0.4 0.4"/>
  </visual>
  <default>
    <default class="/"/>
  </default>
  <asset>
    <texture name="grid" class="/" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75" width="256" height="256"/>
    <material name="floor" class="/" texture="grid" texrepeat="16 16"/>
  </asset>
  <worldbody>
    <light name="sun" class="/" pos="0.5 -0.5 2" dir="-0.25 0.25 -1"/>
    <geom name="floor" class="/" type="plane" contype="0" conaffinity="0" size="5 5 0.05" material="floor" density="0"/>
    <body name="ball" pos="0 0 0.129">
      <joint name="ball_x" class="/" type="slide" axis="1 0 0" armature="0.925425154738297"/>
      <joint name="ball_y" class="/" type="slide" axis="0 1 0" armature="0.925425154738297"/>
      <inertial pos="0 0 0" mass="1.478" diaginertia="0.0154 0.0154 0.0154"/>
      <geom name="ball" class="/" type="sphere" contype="0" conaffinity="0" group="1" size="0.129" density="0" rgba="0.8 0.25 0.2 1"/>
      <body name="body">
        <joint name="body" class="/" type="ball"/>
        <inertial pos="5.708580610691086e-20 -8.562870916036629e-19 0.439921743498809" mass="15.194" fullinertia="4.074504780976334 4.062504780976333 0.08256704000000001 2.331034670843835e-18 1.934391606919211e-18 -4.079224136621562e-18"/>
        <geom name="body_column" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.09" density="0" fromto="0 0 0.179 0 0 0.8426" rgba="0.85 0.85 0.88 0.6"/>
        <geom name="com" class="/" type="sphere" contype="0" conaffinity="0" group="1" size="0.015" density="0" pos="0 0 0.4213" rgba="0.1 0.1 0.9 1"/>
        <body name="wheel_1" pos="0.126572113832392 0 0.126572113832392">
          <joint name="wheel_1" class="/" type="hinge" axis="0.7071067811865476 0 -0.7071067811865475"/>
          <inertial pos="0 0 0" mass="0.27" fullinertia="0.00072 0.00054 0.0007199999999999999 0 -0.00018 0"/>
          <geom name="wheel_1" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.05 0.012" density="0" zaxis="0.7071067811865476 0 -0.7071067811865475" rgba="0.15 0.15 0.15 1"/>
          <geom name="spoke_1" class="/" type="box" contype="0" conaffinity="0" group="1" size="0.04500000000000001 0.006 0.013" density="0" zaxis="0.7071067811865476 0 -0.7071067811865475" rgba="0.9 0.9 0.2 1"/>
        </body>
        <geom name="shaft_1" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.02" density="0" fromto="0.126572113832392 0 0.126572113832392 0.1689985207035848 0 0.08414570696119916" rgba="0.6 0.6 0.6 1"/>
        <body name="wheel_2" pos="-0.06328605691619596 0.1096146659895472 0.126572113832392">
          <joint name="wheel_2" class="/" type="hinge" axis="-0.3535533905932736 0.6123724356957946 -0.7071067811865475"/>
          <inertial pos="0 0 0" mass="0.27" fullinertia="0.000585 0.000675 0.0007199999999999999 -7.794228634059943e-05 8.999999999999994e-05 -0.0001558845726811989"/>
          <geom name="wheel_2" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.05 0.012" density="0" zaxis="-0.3535533905932736 0.6123724356957946 -0.7071067811865475" rgba="0.15 0.15 0.15 1"/>
          <geom name="spoke_2" class="/" type="box" contype="0" conaffinity="0" group="1" size="0.04500000000000001 0.006 0.013" density="0" zaxis="-0.3535533905932736 0.6123724356957946 -0.7071067811865475" rgba="0.9 0.9 0.2 1"/>
        </body>
        <geom name="shaft_2" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.02" density="0" fromto="-0.06328605691619596 0.1096146659895472 0.126572113832392 -0.08449926035179238 0.1463570121312949 0.08414570696119916" rgba="0.6 0.6 0.6 1"/>
        <body name="wheel_3" pos="-0.06328605691619606 -0.1096146659895472 0.126572113832392">
          <joint name="wheel_3" class="/" type="hinge" axis="-0.3535533905932741 -0.6123724356957944 -0.7071067811865475"/>
          <inertial pos="0 0 0" mass="0.27" fullinertia="0.0005850000000000001 0.0006749999999999999 0.0007199999999999999 7.794228634059954e-05 9.000000000000007e-05 0.0001558845726811989"/>
          <geom name="wheel_3" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.05 0.012" density="0" zaxis="-0.3535533905932741 -0.6123724356957944 -0.7071067811865475" rgba="0.15 0.15 0.15 1"/>
          <geom name="spoke_3" class="/" type="box" contype="0" conaffinity="0" group="1" size="0.04500000000000001 0.006 0.013" density="0" zaxis="-0.3535533905932741 -0.6123724356957944 -0.7071067811865475" rgba="0.9 0.9 0.2 1"/>
        </body>
        <geom name="shaft_3" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.02" density="0" fromto="-0.06328605691619606 -0.1096146659895472 0.126572113832392 -0.0844992603517925 -0.1463570121312948 0.08414570696119916" rgba="0.6 0.6 0.6 1"/>
        <body name="rotor_1" pos="0.126572113832392 0 0.126572113832392">
          <joint name="rotor_1" class="/" type="hinge" axis="0.7071067811865476 0 -0.7071067811865475"/>
          <inertial pos="0 0 0" mass="0.05" fullinertia="9.776e-05 7.332e-05 9.775999999999999e-05 0 -2.444e-05 0"/>
        </body>
        <body name="rotor_2" pos="-0.06328605691619596 0.1096146659895472 0.126572113832392">
          <joint name="rotor_2" class="/" type="hinge" axis="-0.3535533905932736 0.6123724356957946 -0.7071067811865475"/>
          <inertial pos="0 0 0" mass="0.05" fullinertia="7.942999999999999e-05 9.165000000000001e-05 9.775999999999999e-05 -1.058283043424584e-05 1.221999999999999e-05 -2.116566086849168e-05"/>
        </body>
        <body name="rotor_3" pos="-0.06328605691619606 -0.1096146659895472 0.126572113832392">
          <joint name="rotor_3" class="/" type="hinge" axis="-0.3535533905932741 -0.6123724356957944 -0.7071067811865475"/>
          <inertial pos="0 0 0" mass="0.05" fullinertia="7.943000000000002e-05 9.164999999999998e-05 9.775999999999999e-05 1.058283043424585e-05 1.222000000000001e-05 2.116566086849167e-05"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor_1" class="/" ctrlrange="-1.6 1.6" ctrllimited="true" gear="1" joint="wheel_1"/>
    <motor name="motor_2" class="/" ctrlrange="-1.6 1.6" ctrllimited="true" gear="1" joint="wheel_2"/>
    <motor name="motor_3" class="/" ctrlrange="-1.6 1.6" ctrllimited="true" gear="1" joint="wheel_3"/>
  </actuator>
  <custom>
    <numeric name="kugle_exact_constraint" size="4" data="2.58 7.751937984496124 50 4.333333333333333"/>
  </custom>
  <keyframe>
    <key name="upright" qpos="0 0 1 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
