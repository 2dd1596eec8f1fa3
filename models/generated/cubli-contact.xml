<mujoco model="cubli_contact">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" gravity="0 0 -9.806649999999999" integrator="RK4" cone="elliptic" solver="Newton" iterations="100" noslip_iterations="0"/>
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
    <light name="sun" class="/" pos="0.3 -0.3 1" dir="-0.3 0.3 -1"/>
    <geom name="floor" class="/" type="plane" contype="0" conaffinity="0" size="0.6 0.6 0.01" material="floor"/>
    <body name="cubli">
      <freejoint name="free"/>
      <inertial pos="0.075 0.075 0.075" mass="0.4" diaginertia="0.001955 0.001955 0.001955"/>
      <geom name="structure" class="/" type="box" contype="0" conaffinity="0" group="1" size="0.075 0.075 0.075" density="0" pos="0.075 0.075 0.075" rgba="0.55 0.5600000000000001 0.6 0.3"/>
      <geom name="pivot_vertex" class="/" type="sphere" contype="0" conaffinity="0" group="1" size="0.006" density="0" rgba="0.1 0.1 0.1 1"/>
      <body name="wheel_1" pos="0 0.075 0.075">
        <joint name="wheel_1" class="/" type="hinge" axis="1 0 0" damping="1.06e-05 1.7e-08" frictionloss="0.00246"/>
        <inertial pos="0 0 0" mass="0.15" diaginertia="0.000125 6.25e-05 6.25e-05"/>
        <geom name="wheel_1_disc" class="/" type="cylinder" contype="0" conaffinity="0" size="0.055 0.0025" density="0" pos="0.0125 0 0" zaxis="1 0 0" rgba="0.2 0.65 0.3 1"/>
        <geom name="wheel_1_spoke" class="/" type="box" contype="0" conaffinity="0" size="0.004 0.0495 0.004" density="0" pos="0.0175 0 0" rgba="0.95 0.95 0.95 1"/>
      </body>
      <body name="wheel_2" pos="0.075 0 0.075">
        <joint name="wheel_2" class="/" type="hinge" axis="0 1 0" damping="1.06e-05 1.7e-08" frictionloss="0.00246"/>
        <inertial pos="0 0 0" mass="0.15" diaginertia="6.25e-05 0.000125 6.25e-05"/>
        <geom name="wheel_2_disc" class="/" type="cylinder" contype="0" conaffinity="0" size="0.055 0.0025" density="0" pos="0 0.0125 0" zaxis="0 1 0" rgba="0.2 0.65 0.3 1"/>
        <geom name="wheel_2_spoke" class="/" type="box" contype="0" conaffinity="0" size="0.004 0.004 0.0495" density="0" pos="0 0.0175 0" rgba="0.95 0.95 0.95 1"/>
      </body>
      <body name="wheel_3" pos="0.075 0.075 0">
        <joint name="wheel_3" class="/" type="hinge" axis="0 0 1" damping="1.06e-05 1.7e-08" frictionloss="0.00246"/>
        <inertial pos="0 0 0" mass="0.15" diaginertia="6.25e-05 6.25e-05 0.000125"/>
        <geom name="wheel_3_disc" class="/" type="cylinder" contype="0" conaffinity="0" size="0.055 0.0025" density="0" pos="0 0 0.0125" zaxis="0 0 1" rgba="0.2 0.65 0.3 1"/>
        <geom name="wheel_3_spoke" class="/" type="box" contype="0" conaffinity="0" size="0.0495 0.004 0.004" density="0" pos="0 0 0.0175" rgba="0.95 0.95 0.95 1"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <pair name="cube_floor" class="/" geom1="floor" geom2="structure" condim="3" friction="0.8 0.8 0 0 0" solref="0.002 1" solimp="0.99 0.99 0.001 0.5 2"/>
  </contact>
  <actuator>
    <motor name="motor_1" class="/" ctrlrange="-0.5 0.5" ctrllimited="true" gear="1" joint="wheel_1"/>
    <motor name="motor_2" class="/" ctrlrange="-0.5 0.5" ctrllimited="true" gear="1" joint="wheel_2"/>
    <motor name="motor_3" class="/" ctrlrange="-0.5 0.5" ctrllimited="true" gear="1" joint="wheel_3"/>
  </actuator>
  <keyframe>
    <key name="upright" qpos="0 0 -4.274425228168166e-07 0.8880738339771153 0.3250575836718682 -0.3250575836718682 0 0 0 0"/>
  </keyframe>
</mujoco>
