<mujoco model="kugle_thesis">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" noslip_tolerance="1e-12" gravity="0 0 -9.82" integrator="RK4" cone="elliptic" noslip_iterations="50"/>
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
    <geom name="floor" class="/" type="plane" condim="4" size="5 5 0.05" material="floor" friction="2 0.2 0" solref="0.005 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <body name="ball" pos="0 0 0.128999975452455">
      <freejoint name="ball"/>
      <inertial pos="0 0 0" mass="1.478" diaginertia="0.0154 0.0154 0.0154"/>
      <geom name="ball" class="/" type="sphere" condim="4" size="0.129" friction="2 0.2 0" density="0" solref="0.005 1" solimp="0.9999 0.9999 0.001 0.5 2" rgba="0.8 0.25 0.2 1"/>
      <geom name="ball_band_x" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.129258 0.004" density="0" zaxis="1 0 0" rgba="0.95 0.95 0.95 1"/>
      <geom name="ball_band_y" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.129258 0.004" density="0" zaxis="0 1 0" rgba="0.95 0.95 0.95 1"/>
      <body name="body">
        <joint name="body" class="/" type="ball" armature="0" damping="0"/>
        <inertial pos="0 0 0.4213" mass="16.154" fullinertia="4.173 4.161 0.1004 0 0 0"/>
        <geom name="body_column" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.09" density="0" fromto="0 0 0.179 0 0 0.8426" rgba="0.85 0.85 0.88 0.6"/>
        <geom name="com" class="/" type="sphere" contype="0" conaffinity="0" group="1" size="0.015" density="0" pos="0 0 0.4213" rgba="0.1 0.1 0.9 1"/>
        <geom name="wheel_1" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.05 0.012" density="0" pos="0.126572113832392 0 0.126572113832392" zaxis="0.7071067811865476 0 -0.7071067811865475" rgba="0.15 0.15 0.15 1"/>
        <geom name="shaft_1" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.02" density="0" fromto="0.126572113832392 0 0.126572113832392 0.1689985207035848 0 0.08414570696119916" rgba="0.6 0.6 0.6 1"/>
        <geom name="wheel_2" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.05 0.012" density="0" pos="-0.06328605691619596 0.1096146659895472 0.126572113832392" zaxis="-0.3535533905932736 0.6123724356957946 -0.7071067811865475" rgba="0.15 0.15 0.15 1"/>
        <geom name="shaft_2" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.02" density="0" fromto="-0.06328605691619596 0.1096146659895472 0.126572113832392 -0.08449926035179238 0.1463570121312949 0.08414570696119916" rgba="0.6 0.6 0.6 1"/>
        <geom name="wheel_3" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.05 0.012" density="0" pos="-0.06328605691619606 -0.1096146659895472 0.126572113832392" zaxis="-0.3535533905932741 -0.6123724356957944 -0.7071067811865475" rgba="0.15 0.15 0.15 1"/>
        <geom name="shaft_3" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.02" density="0" fromto="-0.06328605691619606 -0.1096146659895472 0.126572113832392 -0.0844992603517925 -0.1463570121312948 0.08414570696119916" rgba="0.6 0.6 0.6 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor_1" class="/" ctrlrange="-1.6 1.6" ctrllimited="true" gear="1.824335495461293 0 -1.824335495461292 0 0 0" joint="body"/>
    <motor name="motor_2" class="/" ctrlrange="-1.6 1.6" ctrllimited="true" gear="-0.912167747730646 1.57992088409515 -1.824335495461292 0 0 0" joint="body"/>
    <motor name="motor_3" class="/" ctrlrange="-1.6 1.6" ctrllimited="true" gear="-0.9121677477306472 -1.57992088409515 -1.824335495461292 0 0 0" joint="body"/>
  </actuator>
  <custom>
    <numeric name="body_armature" size="3" data="0.01594862346 0.01594862346 0.03189724691999999"/>
  </custom>
  <keyframe>
    <key name="upright" qpos="0 0 0.128999975452455 1 0 0 0 1 0 0 0"/>
  </keyframe>
</mujoco>
