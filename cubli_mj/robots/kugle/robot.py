"""The Kugle ballbot (Jespersen 2019) as the shared machinery sees it (:class:`cubli_mj.robot.RobotSpec`), in two
MuJoCo variants (``[model] variant``): ``thesis`` (builder.py: the thesis's kinematics exactly, per-dof armature)
and ``rollers`` (rollers.py: omniwheels with passive rollers in frictional contact, the body on its own free
joint). Each variant is a :class:`Variant`: its model, its state conversions and what it supports. The
controllers (``controllers/kugle/``) work on the thesis's state (5.97) and are fed through the variant's
conversion (:class:`conventions.OnThesisState`).

The state layout (qpos, qvel, ctrl) is documented in ``conventions.py`` (and the README).
The rollers variant's qpos and qvel are longer; its runs write the joint names but not the labels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from cubli_mj.params import ParamError, Params
from cubli_mj.robot import RobotSpec
from cubli_mj.robots.kugle import builder, conventions, exact, rollers
from cubli_mj.robots.kugle.conventions import OnThesisState
from cubli_mj.robots.kugle.plant import KuglePlant
from cubli_mj.simulation import MotorLimits


@dataclass(frozen=True)
class Variant:
    """One MuJoCo model of the Kugle: how to build it, read it and start it."""

    to_xml: Callable  # (params) -> MJCF text
    compile_xml: Callable | None  # (xml) -> MjModel; None: MuJoCo's plain compile
    thesis_state: Callable  # (qpos, qvel) -> the 12 entries of the thesis's state (5.97), elementwise
    body_quaternion: Callable  # (qpos) -> the body's attitude in the world
    tilt_rad: Callable  # (qpos) -> the body's tilt [rad]
    rest_state: Callable  # (params, q_body) -> (qpos, qvel) at rest with the body at attitude q_body
    #: (params, x) -> (qpos, qvel) of a thesis state (5.97), for the estimators' output; None: no estimators
    from_thesis_state: Callable | None
    #: whether the variant has the sensor models (the estimators run on it)
    sensors: bool
    #: (params) -> its (qpos, qvel, ctrl) layout labels, or None where they are not given (rollers)
    labels: Callable
    #: (model) -> the (m, d) callback that enforces the model's constraints at every dynamics evaluation, or None
    constraint: Callable | None = None


def _thesis_rest_state(params: Params, q_body):
    from cubli_mj.robots.kugle.analytic import KugleAnalytic

    return builder.mujoco_state(KuglePlant.from_params(params), KugleAnalytic.state(q=q_body))


def _thesis_from_thesis_state(params: Params, x):
    return builder.mujoco_state(KuglePlant.from_params(params), x)


def _exact_from_thesis_state(params: Params, x):
    return exact.mujoco_state(KuglePlant.from_params(params), x, rotors=exact.drivetrain(params))


def _rollers_rest_state(params: Params, q_body):
    return rollers.initial_state(params, rollers.compile_rollers_model(params), q_body)


VARIANTS = {
    "exact": Variant(exact.to_xml, exact.compile_xml, exact.thesis_state_entries, exact.body_quaternion,
                     exact.body_tilt, exact.rest_state, _exact_from_thesis_state, sensors=True, labels=exact.labels,
                     constraint=exact.constraint_callback),
    "thesis": Variant(builder.to_xml, builder.model_from_xml, conventions.thesis_state_entries,
                      conventions.body_quaternion, conventions.body_tilt, _thesis_rest_state,
                      _thesis_from_thesis_state, sensors=True,
                      labels=lambda params: (conventions.QPOS_LABELS, conventions.QVEL_LABELS, conventions.CTRL_LABELS)),
    "rollers": Variant(rollers.to_xml, None, rollers.thesis_state_entries, rollers.body_quaternion,
                       rollers.body_tilt, _rollers_rest_state, None, sensors=False, labels=lambda params: None),
}


def variant(params: Params) -> Variant:
    return VARIANTS[params.model.variant]


class KugleSpec(RobotSpec):
    name = "kugle"
    title = "the Kugle ballbot of Jespersen's thesis: a body balancing on a ball through three omniwheels"
    package = "cubli_mj.robots.kugle"
    default_duration_s = 5.0
    default_tilt_deg = 10.0  # Ch. 10: (roll, pitch, yaw) = (10, -10, 10) deg
    tilt_meaning = "(roll, pitch, yaw) = (DEG, -DEG, DEG) as in Ch. 10, at rest"
    # The LQRs fall from Ch. 10's start behind the 1.6 N m motors (the balance LQR from 10 deg, the velocity LQR
    # from 6 deg; the same on the thesis's own equations); these starts are inside their regions with a margin.
    controller_start_tilt_deg = {"lqr": 5.0, "velocity-lqr": 3.0}
    formats = ("mjcf",)
    qpos_labels = conventions.QPOS_LABELS
    qvel_labels = conventions.QVEL_LABELS
    ctrl_labels = conventions.CTRL_LABELS
    main_body = "body"
    estimated_velocities = ("ball velocity", "m/s", slice(0, 2))

    def urdf_xml(self, params: Params) -> str:
        raise ParamError("the kugle has no URDF export: its ball-floor contact and omniwheel coupling have no URDF "
                         "form (use --format mjcf)")

    def mjcf_xml(self, params: Params) -> str:
        return variant(params).to_xml(params)

    def compile_xml(self, xml: str, params: Params):
        compile_xml = variant(params).compile_xml
        return compile_xml(xml) if compile_xml is not None else super().compile_xml(xml, params)

    def model_from_file(self, path):
        """A saved Kugle MJCF (e.g. models/generated/kugle.xml): the exact model as MuJoCo compiles it (its
        constraint runs in the callback), the thesis model with its per-dof armature applied."""
        from pathlib import Path

        xml = Path(path).read_text()
        return exact.compile_xml(xml) if exact.CONSTANTS_NUMERIC in xml else builder.model_from_xml(xml)

    def build_model(self, params: Params, with_sensors: bool = False):
        if with_sensors and not variant(params).sensors:
            raise ParamError(f"model.variant = {params.model.variant!r} has no sensor models (the estimators run on "
                             "'thesis')")
        return super().build_model(params, with_sensors)

    def motor_limits(self, params: Params) -> MotorLimits:
        plant = KuglePlant.from_params(params)
        return MotorLimits(plant.tau_limit, plant.omega_w_max)

    def tilt_function(self, params: Params):
        return variant(params).tilt_rad

    def constraint_callback(self, params: Params, model):
        make = variant(params).constraint
        return make(model) if make is not None else None

    def labels(self, params: Params):
        return variant(params).labels(params)

    def wheel_rates(self, params: Params):
        """None: the omniwheels' rates follow the ball's and the body's motion (the no-slip constraint), so no
        start can set them on their own (the exact model's omega_1..3 are states, but constrained ones)."""
        return None

    def make_controller(self, name: str, params: Params):
        return OnThesisState(super().make_controller(name, params), variant(params).thesis_state)

    def initial_state(self, params: Params, tilt_deg: float, rng: np.random.Generator):
        """At rest with (roll, pitch, yaw) = (DEG, -DEG, DEG) as in Ch. 10; deterministic."""
        from cubli_mj.controllers.kugle.smc import quaternion_from_euler

        a = math.radians(tilt_deg)
        return variant(params).rest_state(params, quaternion_from_euler(a, -a, a))

    # The variants' qpos have different lengths (thesis 11; exact 9, with the drivetrain 12; rollers 53, 56), so a
    # qpos alone tells which layout it is in: what the shared machinery calls without the parameters.

    @staticmethod
    def _is_exact(qpos) -> bool:
        return len(qpos) in (9, 12)

    def tilt_rad(self, qpos) -> float:
        """The body's tilt in a thesis or exact qpos (:meth:`tilt_function` gives each variant's)."""
        return exact.body_tilt(qpos) if self._is_exact(qpos) else conventions.body_tilt(qpos)

    def body_quaternion(self, qpos) -> np.ndarray:
        return np.array(exact.body_quaternion(qpos) if self._is_exact(qpos) else conventions.body_quaternion(qpos))

    def turn_about_vertical(self, qpos, turn) -> np.ndarray:
        """A thesis or exact start turned about the vertical: the exact model's body attitude (qpos[2:6]) turns;
        the thesis model's ball orientation qk (qpos[3:7]) turns, and with it the body's attitude qk o qr (the
        ball's centre stays where it is)."""
        from cubli_mj import quaternion as quat

        out = np.array(qpos, dtype=float)
        if self._is_exact(qpos):
            out[2:6] = quat.multiply(turn, out[2:6])
        elif len(qpos) == len(conventions.QPOS_LABELS):
            out[3:7] = quat.multiply(turn, out[3:7])
        else:
            raise ParamError("model.variant = 'rollers': a start turned about the vertical is given for 'exact' and "
                             "'thesis' only")
        return out

    def sensor_specs(self, params: Params):
        from cubli_mj import sensors

        return sensors.specs_from_params(params, self.main_body, ("motor_1", "motor_2", "motor_3"), "actuator")

    def make_estimator(self, name: str, params: Params):
        """``qekf`` / ``qekf+vekf`` (cubli_mj/robots/kugle/estimation.py), at the control rate."""
        from cubli_mj.robots.kugle.estimation import KugleEstimator

        self.check_estimator(name)
        if name == "qekf+vekf" and params.sensors.wheel_measures != "angle":
            raise ParamError(f"sensors.wheel_measures = {params.sensors.wheel_measures!r}: the VEKF reads encoder "
                             "angles ('angle')")
        dt = 1.0 / params.controller.rate_hz
        v = variant(params)
        return KugleEstimator(name, KuglePlant.from_params(params), dt,
                              max(1, round(params.estimator.calibration_s / dt)), params.sensors.wheel_resolution,
                              v.body_quaternion, lambda x: v.from_thesis_state(params, x))

    def summary_details(self, params: Params, trajectory) -> dict:
        from cubli_mj.controllers.kugle.smc import euler_from_quaternion

        rpy = np.degrees(euler_from_quaternion(variant(params).body_quaternion(trajectory.qpos[-1])))
        return {"final_roll_pitch_yaw_deg": [float(v) for v in rpy],
                "final_ball_position_m": [float(v) for v in trajectory.qpos[-1, :2]],
                "smc_surface": params.controller.smc_surface, "smc_gains": params.controller.smc_gains}

    def log_series(self, params: Params, trajectory) -> dict:
        from cubli_mj.controllers.kugle.smc import euler_from_quaternion

        v = variant(params)
        rpy = np.degrees([euler_from_quaternion(v.body_quaternion(q)) for q in trajectory.qpos])
        tilt = np.degrees([v.tilt_rad(q) for q in trajectory.qpos])
        return {
            "tilt [deg]": {"tilt": tilt},
            "roll, pitch, yaw [deg]": {n: rpy[:, k] for k, n in enumerate(("roll", "pitch", "yaw"))},
            "ball position [m]": {"x": trajectory.qpos[:, 0], "y": trajectory.qpos[:, 1]},
            "wheel speeds [rad/s]": {f"omega_{k + 1}": trajectory.wheel_speed[:, k] for k in range(3)},
            "motor torques [N m]": {f"tau_{k + 1}": trajectory.ctrl[:, k] for k in range(3)},
        }


ROBOT = KugleSpec()
