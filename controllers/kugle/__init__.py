"""Controllers and estimators of Jespersen's Kugle ballbot (thesis Ch. 7-9, 13-14, App. M-O), with their factory.

They read the analytic model's state (5.97), ``x = [x, y, q0, q1, q2, q3, xd, yd, qd0, qd1, qd2, qd3]``
(``cubli_mj.robots.kugle.analytic``), and return the output-shaft torques tau_0..2 of motors 1..3 [N m];
``cubli_mj.robots.kugle.conventions.OnThesisState`` feeds them from a MuJoCo model's state.
"""

from __future__ import annotations

from cubli_mj.params import Params

#: the controller names, the default first: the sliding-mode balance controller (Ch. 8), the balance LQR and the
#: velocity LQR (Ch. 13-14, station keeping at zero velocity); zero torque
CONTROLLERS = ("smc", "lqr", "velocity-lqr", "none")

#: the estimator names (besides "none"): the QEKF (App. M) alone, and with the VEKF (App. N)
ESTIMATORS = ("qekf", "qekf+vekf")


def make_controller(name: str, params: Params):
    """The controller ``name`` (one of :data:`CONTROLLERS`) on the thesis's state, built from ``params``."""
    from cubli_mj.controllers.kugle.lqr import BalanceLQR, VelocityLQR
    from cubli_mj.controllers.kugle.smc import ConstantReference, SlidingModeController
    from cubli_mj.controllers.zero import ZeroTorque
    from cubli_mj.robots.kugle.plant import KuglePlant

    if name == "none":
        return ZeroTorque(3)
    rate = params.controller.rate_hz
    if name == "lqr":
        return BalanceLQR(KuglePlant.from_params(params), rate_hz=rate)
    if name == "velocity-lqr":  # station keeping: zero velocity command, position latched
        return VelocityLQR(KuglePlant.from_params(params), rate_hz=rate)
    return SlidingModeController.from_params(params, reference=ConstantReference())
