"""Controllers of the 6-DOF reaction-wheel pendulum (Bobrow & Pereira da Silva, ABCM 2015), with their factory.

They read the pendulum's MuJoCo layout (``cubli_mj.robots.pendulum6dof.conventions``): ``qpos = [q_w, q_x, q_y,
q_z, theta_1..3]``, ``qvel = [omega_x, omega_y, omega_z, omega_1..3]``, and return the motor torques tau_1..3 on
the wheels. Inside, they work in the paper's (mirrored) convention of ``cubli_mj.robots.pendulum6dof.conventions``
and convert at the boundary.
"""

from __future__ import annotations

from cubli_mj.params import Params

#: the controller names, the default first: the LQR of (20) on the exact linearization with the wheel-speed
#: feedback of (21)-(24), without it, the LQR on the paper's linearization (9); zero torque
CONTROLLERS = ("lqr-exact-wheels", "lqr-exact", "lqr", "none")

#: the pendulum has no estimator (it is simulated on its true state)
ESTIMATORS = ()


def make_controller(name: str, params: Params):
    """The controller ``name`` (one of :data:`CONTROLLERS`) with gains designed from ``params``."""
    from cubli_mj.controllers.pendulum6dof.lqr import make_controller as make_lqr
    from cubli_mj.controllers.zero import ZeroTorque

    if name == "none":
        return ZeroTorque(3)
    return make_lqr(name, params)
