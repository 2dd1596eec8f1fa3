"""Controllers of Jespersen's Kugle ballbot (thesis Ch. 7-9, App. O).

So far: the sliding-mode balance controller (:mod:`controllers.kugle.smc`). It reads the analytic model's state
(5.97), ``x = [x, y, q0, q1, q2, q3, xd, yd, qd0, qd1, qd2, qd3]`` (``cubli_mj.robots.kugle.analytic``), and
returns the output-shaft torques tau_0..2 of motors 1..3 [N m]. The mapping from the MuJoCo model's
``qpos``/``qvel`` to that state is not written yet.
"""
