"""Controllers and estimators of Bobrow's Cubli (thesis Ch. 6-7, App. B) and the ETH backstepping law of
Mirante et al., with their factories: the one place that knows which controller names exist and how each is
built from a parameter set.

They read the Cubli's state layout (``cubli_mj.robots.cubli.conventions``): ``qpos = [q_w, q_x, q_y, q_z,
theta_1..3]``, ``qvel = [omega_x, omega_y, omega_z, omega_1..3]``, and return the motor torques tau_1..3 on the
wheels.
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj.params import ParamError, Params
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.plant import CubliPlant

#: the controller names, the default first: the quaternion law (6.28) with wheel-velocity feedback (6.28)/(6.36),
#: with wheel-angle feedback (6.37)/(6.43), attitude only (6.27); the firmware's linear regulator; the ETH
#: backstepping law, Mirante et al. (47)-(48); zero torque
CONTROLLERS = ("nonlinear", "nonlinear-angle", "nonlinear-attitude", "linear", "backstepping", "none")

#: the estimator names (besides "none"): the complementary filter (7.18)-(7.29) with the wheel observer (7.8)
ESTIMATORS = ("complementary",)

#: controller name -> wheel feedback of its state regulator
CONTROLLER_WHEEL_FEEDBACK = {"nonlinear": "velocity", "nonlinear-angle": "angle", "nonlinear-attitude": "none",
                             "linear": "velocity"}


def make_reference(params: Params):
    """The reference object ``ref(t) -> (q_r, omega_r, omega_r_dot)`` of ``[controller] reference``: q_u (4.135),
    q_ne (4.139), or the firmware's time-varying yaw references about q_u (``references.py``)."""
    from cubli_mj.controllers.cubli import references
    from cubli_mj.controllers.cubli.quaternion_regulator import ConstantAttitude

    c = params.controller
    if c.reference == "min_jerk_yaw":
        return references.min_jerk_yaw(c.min_jerk_yaw_angle, c.min_jerk_yaw_rest, c.min_jerk_yaw_duration,
                                       conventions.q_upright(), c.reference_feedforward)
    if c.reference == "sine_yaw":
        return references.sine_yaw(c.sine_yaw_amplitude, c.sine_yaw_period, conventions.q_upright(),
                                   c.reference_feedforward)
    if c.reference == "q_ne":
        return ConstantAttitude(conventions.q_tilted(math.radians(c.reference_tilt_deg)))
    return ConstantAttitude(conventions.q_upright())


def reference_quaternion(params: Params, t: float = 0.0) -> np.ndarray:
    """The attitude reference q_r of ``[controller] reference`` at time ``t`` [s]."""
    return np.array(make_reference(params)(t)[0])


def reference_quaternions(params: Params, t) -> np.ndarray:
    """q_r at each time of ``t`` (N,) -> (N, 4)."""
    ref = make_reference(params)
    return np.array([ref(float(tk))[0] for tk in t]).reshape(-1, 4)


def make_gains(params: Params, wheel_feedback: str):
    """Gains of (6.27)/(6.36)/(6.43) under ``[controller] gain_model`` with omega_n = ratio * omega_n0."""
    from cubli_mj.controllers.cubli.gains import PlantConstants, attitude_gains, wheel_angle_gains, wheel_velocity_gains

    c = params.controller
    plant = CubliPlant.from_params(params)
    if plant.gravity_stiffness <= 0:
        raise ParamError("the controllers' gains are placed relative to the gravity stiffness: they need "
                         "environment.gravity > 0")
    consts = PlantConstants.of(plant, c.gain_model)
    omega_n = c.omega_n_ratio * consts.omega_n0
    if wheel_feedback == "none":
        gains = attitude_gains(omega_n, c.zeta)
    elif wheel_feedback == "velocity":
        gains = wheel_velocity_gains(consts, omega_n, c.zeta, c.alpha)
    else:
        gains = wheel_angle_gains(consts, omega_n, c.zeta, c.alpha)
    if not all(math.isfinite(v) for v in gains.as_dict().values()):
        raise ParamError(f"controller gains are not finite for omega_n = {omega_n:g} rad/s "
                         f"(controller.omega_n_ratio = {c.omega_n_ratio:g})")
    return gains


def make_controller(name: str, params: Params):
    """The controller ``name`` (one of :data:`CONTROLLERS`) built from ``params``."""
    from cubli_mj.controllers.cubli.backstepping import Backstepping, BacksteppingGains
    from cubli_mj.controllers.cubli.linear import LinearRegulator
    from cubli_mj.controllers.cubli.quaternion_regulator import QuaternionRegulator
    from cubli_mj.controllers.zero import ZeroTorque

    if name == "none":
        return ZeroTorque(3)
    plant = CubliPlant.from_params(params)
    c = params.controller
    if name == "backstepping":
        if c.reference != "q_u":
            raise ParamError(f"controller.reference = {c.reference!r}: the backstepping controller regulates "
                             "to upright only; allowed with it: 'q_u'")
        return Backstepping(plant, BacksteppingGains(c.backstepping_alpha, c.backstepping_beta,
                                                     c.backstepping_gamma, c.backstepping_delta))
    reference = make_reference(params)
    feedback = CONTROLLER_WHEEL_FEEDBACK[name]
    gains = make_gains(params, feedback)
    if name == "linear":
        return LinearRegulator(plant, gains, reference, feedback)
    return QuaternionRegulator(name, plant, gains, reference, feedback)


def make_estimator(name: str, params: Params):
    """``complementary``: Bobrow's complementary filter (7.18)-(7.29) on the IMU and the wheel observer (7.8) on
    the hall speeds, at the control rate (``estimators.py``)."""
    from cubli_mj.controllers.cubli.estimators import FirmwareEstimator

    e, dt = params.estimator, 1.0 / params.controller.rate_hz
    return FirmwareEstimator(CubliPlant.from_params(params), dt, e.l_ds, e.l_dw, e.correction,
                             max(1, round(e.calibration_s / dt)))
