"""The Cubli as the shared machinery sees it: parameters, model, controllers, initial states, checks.

Layout (also in the README):

=========  ========================================================================================
``qpos``   ``[q_w, q_x, q_y, q_z, theta_1, theta_2, theta_3]``: the pivot's quaternion (body -> world), then
           the wheel angles relative to the structure [rad]
``qvel``   ``[omega_x, omega_y, omega_z, omega_1, omega_2, omega_3]``: the structure's angular velocity in the
           body frame, then the wheel rates relative to the structure [rad/s]
``ctrl``   ``[tau_1, tau_2, tau_3]``: motor torque on wheel i about body axis i [N m]; the reaction acts on
           the structure
=========  ========================================================================================
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj import sensors
from cubli_mj.params import ParamError, Params
from cubli_mj.robot import PIVOT_AND_THREE_WHEELS, RobotSpec
from cubli_mj.robots.cubli import scenarios
from cubli_mj.robots.cubli.plant import CubliPlant

CONTROLLERS = ("nonlinear", "nonlinear-angle", "nonlinear-attitude", "linear", "backstepping", "none")


def make_reference(params: Params):
    """The reference object ``ref(t) -> (q_r, omega_r, omega_r_dot)`` of ``[controller] reference``: q_u (4.135),
    q_ne (4.139), or the firmware's time-varying yaw references about q_u (``controllers/cubli/references.py``)."""
    from cubli_mj.controllers.cubli.quaternion_regulator import ConstantAttitude
    from cubli_mj.controllers.cubli import references

    c = params.controller
    if c.reference == "min_jerk_yaw":
        return references.min_jerk_yaw(c.min_jerk_yaw_angle, c.min_jerk_yaw_rest, c.min_jerk_yaw_duration,
                                       scenarios.q_upright(), c.reference_feedforward)
    if c.reference == "sine_yaw":
        return references.sine_yaw(c.sine_yaw_amplitude, c.sine_yaw_period, scenarios.q_upright(),
                                   c.reference_feedforward)
    if c.reference == "q_ne":
        return ConstantAttitude(scenarios.q_tilted(math.radians(c.reference_tilt_deg)))
    return ConstantAttitude(scenarios.q_upright())


def reference_quaternion(params: Params, t: float = 0.0) -> np.ndarray:
    """The attitude reference q_r of ``[controller] reference`` at time ``t`` [s]."""
    return np.array(make_reference(params)(t)[0])


def reference_quaternions(params: Params, t) -> np.ndarray:
    """q_r at each time of ``t`` (N,) -> (N, 4)."""
    ref = make_reference(params)
    return np.array([ref(float(tk))[0] for tk in t]).reshape(-1, 4)


def require_nominal_com(params: Params, what: str) -> None:
    """The cross-checks compare MuJoCo with the nominal analytic model: refuse a ``[structure] com_offset``."""
    if any(params.structure.com_offset):
        raise ParamError(f"{what} compares the MuJoCo model with the nominal analytic model: it needs "
                         f"structure.com_offset = [0, 0, 0] (got {list(params.structure.com_offset)})")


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


#: controller name -> wheel feedback of its state regulator
CONTROLLER_WHEEL_FEEDBACK = {"nonlinear": "velocity", "nonlinear-angle": "angle", "nonlinear-attitude": "none",
                  "linear": "velocity"}


class WheelDragAndPivotFriction:
    """Forces (4.123)/(4.124) that MJCF cannot express, written to ``qfrc_applied`` at every evaluation.

    The aerodynamic drag c_d w|w| acts between wheel and structure (a generalized force on the hinge is an
    internal torque pair), as tau_f does in (4.124); the pivot's viscous friction b acts between structure
    and ground about the vertical: -b (up . omega) up, up the vertical in the body frame.
    """

    def __init__(self, plant: CubliPlant):
        self.c_d = plant.c_d
        self.b = plant.b

    def __call__(self, qpos, qvel, qfrc) -> None:
        c = self.c_d
        w = qvel[3]
        qfrc[3] = -c * w * abs(w)
        w = qvel[4]
        qfrc[4] = -c * w * abs(w)
        w = qvel[5]
        qfrc[5] = -c * w * abs(w)
        if self.b:
            q0, q1, q2, q3 = qpos[0], qpos[1], qpos[2], qpos[3]
            ux, uy, uz = 2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2)
            bw = self.b * (ux * qvel[0] + uy * qvel[1] + uz * qvel[2])
            qfrc[0], qfrc[1], qfrc[2] = -bw * ux, -bw * uy, -bw * uz


class CubliSpec(RobotSpec):
    name = "cubli"
    package = "cubli_mj.robots.cubli"
    qpos_labels, qvel_labels = PIVOT_AND_THREE_WHEELS["qpos_labels"], PIVOT_AND_THREE_WHEELS["qvel_labels"]
    ctrl_labels = PIVOT_AND_THREE_WHEELS["ctrl_labels"]
    main_body = "cubli"
    attitude_is_pivot_ball = True
    controllers = CONTROLLERS
    default_duration_s = 5.0

    def make_controller(self, name: str, params: Params):
        from cubli_mj.controllers.cubli.linear import LinearRegulator
        from cubli_mj.controllers.cubli.quaternion_regulator import QuaternionRegulator
        from cubli_mj.controllers.zero import ZeroTorque

        self.check_controller(name)
        if name == "none":
            return ZeroTorque(3)
        plant = CubliPlant.from_params(params)
        if name == "backstepping":
            from cubli_mj.controllers.cubli.backstepping import Backstepping, BacksteppingGains

            c = params.controller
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

    def initial_state(self, params: Params, tilt_deg: float, rng: np.random.Generator):
        # Deterministic: the Cubli's runs have no random element until sensor noise is modelled.
        return scenarios.initial_state(tilt_deg)

    def tilt_rad(self, qpos) -> float:
        return scenarios.tilt_of(qpos)

    estimators = ("complementary",)

    def make_simulation(self, params: Params, controller, with_sensors: bool = False):
        import mujoco

        from cubli_mj.robots.cubli import builder
        from cubli_mj.simulation import MotorLimits, Simulation

        plant = CubliPlant.from_params(params)
        xml = builder.to_xml(params)
        if with_sensors:
            xml = sensors.add_sensors(xml, *self.sensor_specs(params))
        model = mujoco.MjModel.from_xml_string(xml)
        passive = WheelDragAndPivotFriction(plant) if (plant.c_d or plant.b) else None
        limits = MotorLimits(params.motor.torque_limit, params.motor.no_load_speed)
        return Simulation(
            model, controller, limits,
            control_rate_hz=params.controller.rate_hz,
            record_rate_hz=params.simulation.record_rate_hz,
            tilt_rad=scenarios.tilt_of,
            divergence_tilt_rad=math.radians(params.simulation.divergence_tilt_deg),
            passive=passive,
        )

    def sensor_specs(self, params: Params):
        return sensors.specs_from_params(params, self.main_body, ("wheel_1", "wheel_2", "wheel_3"))

    def make_estimator(self, name: str, params: Params):
        """``complementary``: Bobrow's complementary filter (7.18)-(7.29) on the IMU and the wheel observer (7.8)
        on the hall speeds, at the control rate (controllers/cubli/estimators.py)."""
        from cubli_mj.controllers.cubli.estimators import FirmwareEstimator

        self.check_estimator(name)
        e, dt = params.estimator, 1.0 / params.controller.rate_hz
        return FirmwareEstimator(CubliPlant.from_params(params), dt, e.l_ds, e.l_dw, e.correction,
                                 max(1, round(e.calibration_s / dt)))

    def crosscheck(self, params: Params) -> list:
        from cubli_mj.robots.cubli import crosscheck

        require_nominal_com(params, "crosscheck")
        return crosscheck.run_all(params)

    def linearize(self, params: Params) -> dict:
        from cubli_mj.robots.cubli import crosscheck

        require_nominal_com(params, "linearize")
        return crosscheck.linearization_report(params)

    def summary_details(self, params: Params, trajectory) -> dict:
        from cubli_mj.controllers.cubli.gains import PlantConstants

        c = params.controller
        consts = PlantConstants.of(CubliPlant.from_params(params), c.gain_model)
        q_r = reference_quaternion(params, float(trajectory.t[-1]))  # at the final time
        return {
            "reference": c.reference,
            "reference_quaternion": [float(v) for v in q_r],
            "gain_model": c.gain_model,
            "omega_n0_rad_s": consts.omega_n0,
            "final_attitude_error_deg": math.degrees(quat.angle_between(trajectory.qpos[-1, :4], q_r)),
            "friction": bool(params.friction.enabled),
        }

    def log_series(self, params: Params, trajectory) -> dict:
        q_r = reference_quaternions(params, trajectory.t)  # the reference at every sample
        q = trajectory.qpos[:, :4]
        q_e = quat.multiply(quat.conjugate(q), q_r)  # q_e = q-bar o q_r (6.5), every sample
        tilt = np.degrees([scenarios.tilt_of(qk) for qk in q])
        w, tau = trajectory.qvel, trajectory.ctrl
        return {
            "tilt [deg]": {"tilt": tilt},
            "q_e (vector part)": {f"q_e{k}": q_e[:, k] for k in (1, 2, 3)},
            "body rates [rad/s]": {name: w[:, k] for k, name in enumerate(("omega_x", "omega_y", "omega_z"))},
            "wheel speeds [rad/s]": {f"omega_{k + 1}": w[:, 3 + k] for k in range(3)},
            "motor torques [N m]": {f"tau_{k + 1}": tau[:, k] for k in range(3)},
        }


ROBOT = CubliSpec()
