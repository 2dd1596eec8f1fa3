"""Controllers of Bobrow's Cubli (thesis Ch. 6 and App. B).

They read the Cubli's state layout (``cubli_mj.robots.cubli``): ``qpos = [q_w, q_x, q_y, q_z, theta_1..3]``,
``qvel = [omega_x, omega_y, omega_z, omega_1..3]``, and return the motor torques tau_1..3 on the wheels.
"""
