"""Controllers of the 6-DOF reaction-wheel pendulum (Bobrow & Pereira da Silva, ABCM 2015).

They read the pendulum's MuJoCo layout (``cubli_mj.robots.pendulum6dof.robot``): ``qpos = [q_w, q_x, q_y, q_z,
theta_1..3]``, ``qvel = [omega_x, omega_y, omega_z, omega_1..3]``, and return the motor torques tau_1..3 on the
wheels. Inside, they work in the paper's (mirrored) convention of ``cubli_mj.robots.pendulum6dof.scenarios``
and convert at the boundary.
"""
