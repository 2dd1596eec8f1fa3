<mujoco model="pendulum6dof">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="RK4"/>
  <visual>
    <headlight ambient="0.4 0.4 0.4"/>
  </visual>
  <default>
    <default class="/"/>
  </default>
  <asset>
    <texture name="grid" class="/" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75" width="256" height="256"/>
    <material name="floor" class="/" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light name="sun" class="/" pos="0.5 -0.5 1.5" dir="-0.3 0.3 -1"/>
    <geom name="floor" class="/" type="plane" contype="0" conaffinity="0" size="0.8 0.8 0.01" material="floor"/>
    <body name="pendulum">
      <joint name="pivot" class="/" type="ball" damping="0"/>
      <inertial pos="0 0 0.1596317452293694" mass="0.7913" diaginertia="0.02026468189055983 0.02026468189055983 0.0022492"/>
      <geom name="rod" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.01 0.15" density="0" pos="0 0 0.15" rgba="0.55 0.5600000000000001 0.6 1"/>
      <geom name="ball_joint" class="/" type="sphere" contype="0" conaffinity="0" group="1" size="0.02" density="0" rgba="0.1 0.1 0.1 1"/>
      <geom name="hub" class="/" type="sphere" contype="0" conaffinity="0" group="1" size="0.015" density="0" pos="0 0 0.3" rgba="0.55 0.5600000000000001 0.6 1"/>
      <geom name="mount_1" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.006 0.02" density="0" pos="0.02 0 0.3" zaxis="1 0 0" rgba="0.55 0.5600000000000001 0.6 1"/>
      <body name="wheel_1" pos="0 0 0.3">
        <joint name="wheel_1" class="/" type="hinge" axis="1 0 0" damping="0" frictionloss="0"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="2.54e-05 1.27e-05 1.27e-05"/>
        <geom name="wheel_1_disc" class="/" type="cylinder" contype="0" conaffinity="0" size="0.035 0.002" density="0" pos="0.042 0 0" zaxis="1 0 0" rgba="0.85 0.45 0.1 1"/>
        <geom name="wheel_1_spoke" class="/" type="box" contype="0" conaffinity="0" size="0.004 0.03150000000000001 0.004" density="0" pos="0.046 0 0" rgba="0.95 0.95 0.95 1"/>
      </body>
      <geom name="mount_2" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.006 0.02" density="0" pos="0 0.02 0.3" zaxis="0 1 0" rgba="0.55 0.5600000000000001 0.6 1"/>
      <body name="wheel_2" pos="0 0 0.3">
        <joint name="wheel_2" class="/" type="hinge" axis="0 1 0" damping="0" frictionloss="0"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.27e-05 2.54e-05 1.27e-05"/>
        <geom name="wheel_2_disc" class="/" type="cylinder" contype="0" conaffinity="0" size="0.035 0.002" density="0" pos="0 0.042 0" zaxis="0 1 0" rgba="0.85 0.45 0.1 1"/>
        <geom name="wheel_2_spoke" class="/" type="box" contype="0" conaffinity="0" size="0.004 0.004 0.03150000000000001" density="0" pos="0 0.046 0" rgba="0.95 0.95 0.95 1"/>
      </body>
      <geom name="mount_3" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.006 0.02" density="0" pos="0 0 0.32" zaxis="0 0 1" rgba="0.55 0.5600000000000001 0.6 1"/>
      <body name="wheel_3" pos="0 0 0.3">
        <joint name="wheel_3" class="/" type="hinge" axis="0 0 1" damping="0" frictionloss="0"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.27e-05 1.27e-05 2.54e-05"/>
        <geom name="wheel_3_disc" class="/" type="cylinder" contype="0" conaffinity="0" size="0.035 0.002" density="0" pos="0 0 0.042" zaxis="0 0 1" rgba="0.85 0.45 0.1 1"/>
        <geom name="wheel_3_spoke" class="/" type="box" contype="0" conaffinity="0" size="0.03150000000000001 0.004 0.004" density="0" pos="0 0 0.046" rgba="0.95 0.95 0.95 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor_1" class="/" ctrlrange="-2 2" ctrllimited="true" gear="1" joint="wheel_1"/>
    <motor name="motor_2" class="/" ctrlrange="-2 2" ctrllimited="true" gear="1" joint="wheel_2"/>
    <motor name="motor_3" class="/" ctrlrange="-2 2" ctrllimited="true" gear="1" joint="wheel_3"/>
  </actuator>
  <keyframe>
    <key name="upright" qpos="1 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
