"""The Kugle ballbot (Jespersen 2019) as the shared machinery sees it: the ``ideal`` MuJoCo variant under the
sliding-mode controller, the balance LQR or the velocity LQR. (The ``rollers`` variant and the remaining
cross-checks and scenarios of issue 4 are still to come.)

Layout (also in the README):

=========  ========================================================================================
``qpos``   ``[x, y, z, qk_w, qk_x, qk_y, qk_z, qr_w, qr_x, qr_y, qr_z]``: the ball's free joint ``ball`` (centre
           position, orientation), then the body's ball joint ``body``: its rotation relative to the ball
``qvel``   ``[vx, vy, vz, wk_x, wk_y, wk_z, w_x, w_y, w_z]``: the ball's linear and (ball-frame) angular velocity,
           then the body's angular velocity relative to the ball, in the body frame
``ctrl``   ``[tau_1, tau_2, tau_3]``: output-shaft torques of the three omniwheel motors [N m] (thesis's tau_0..2)
=========  ========================================================================================

That is the ``ideal`` variant (``[model] variant``). The ``rollers`` variant (``rollers.py``) has the body on its own
free joint and the wheels and rollers as bodies on hinges, so its qpos and qvel are longer; its runs write the
joint names but not these labels.

The body's attitude in the world is qk o qr; ``builder.thesis_state`` converts to the thesis's state (5.97).
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj.params import ParamError, Params
from cubli_mj.robot import RobotSpec
from cubli_mj.robots.kugle.plant import KuglePlant

CONTROLLERS = ("smc", "lqr", "velocity-lqr", "none")


class OnThesisState:
    """A Kugle controller of ``controllers/kugle/`` (which work on the thesis's state (5.97)) fed from MuJoCo's
    state through a boundary conversion: ``builder.thesis_state`` for the ideal variant (the default),
    ``rollers.thesis_state`` for the rollers variant."""

    def __init__(self, controller, to_thesis_state=None):
        if to_thesis_state is None:
            from cubli_mj.robots.kugle.builder import thesis_state as to_thesis_state
        self.controller = controller
        self.to_thesis_state = to_thesis_state
        self.name = controller.name
        self.gains = controller.gains

    def reset(self) -> None:
        self.controller.reset()

    def __call__(self, t, qpos, qvel):
        return np.asarray(self.controller(t, self.to_thesis_state(qpos, qvel))).tolist()


IDEAL_NQ = 11  # the ideal variant's qpos length; the rollers variant's is longer (its body has a free joint)


def body_quaternion(qpos) -> tuple[float, float, float, float]:
    """The body's attitude in the world, in plain floats: qk o qr for the ideal variant, the body's free-joint
    quaternion for the rollers variant (told apart by the length of qpos)."""
    if len(qpos) != IDEAL_NQ:
        from cubli_mj.robots.kugle.rollers import body_quaternion as rollers_body_quaternion

        return rollers_body_quaternion(qpos)
    a0, a1, a2, a3 = qpos[3], qpos[4], qpos[5], qpos[6]
    b0, b1, b2, b3 = qpos[7], qpos[8], qpos[9], qpos[10]
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 + a2 * b0 + a3 * b1 - a1 * b3, a0 * b3 + a3 * b0 + a1 * b2 - a2 * b1)


def body_tilt(qpos) -> float:
    """Angle [rad] between the body's z axis and the world vertical."""
    _, x, y, _ = body_quaternion(qpos)
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))


class KugleSpec(RobotSpec):
    name = "kugle"
    package = "cubli_mj.robots.kugle"
    controllers = CONTROLLERS
    default_duration_s = 5.0
    default_tilt_deg = 10.0  # Ch. 10: (roll, pitch, yaw) = (10, -10, 10) deg
    formats = ("mjcf",)
    qpos_labels = ("x", "y", "z", "qk_w", "qk_x", "qk_y", "qk_z", "qr_w", "qr_x", "qr_y", "qr_z")
    qvel_labels = ("vx", "vy", "vz", "wk_x", "wk_y", "wk_z", "w_x", "w_y", "w_z")
    ctrl_labels = ("tau_1", "tau_2", "tau_3")
    main_body = "body"

    def urdf_xml(self, params: Params) -> str:
        raise ParamError("the kugle has no URDF export: its ball-floor contact and omniwheel coupling have no URDF "
                         "form (use --format mjcf)")

    def mjcf_xml(self, params: Params) -> str:
        if params.model.variant == "rollers":
            from cubli_mj.robots.kugle import rollers

            return rollers.to_xml(params)
        return super().mjcf_xml(params)

    def model_from_file(self, path):
        from cubli_mj.robots.kugle import builder

        return builder.model_from_path(path)

    def make_controller(self, name: str, params: Params):
        from cubli_mj.controllers.kugle.lqr import BalanceLQR, VelocityLQR
        from cubli_mj.controllers.kugle.smc import ConstantReference, SlidingModeController
        from cubli_mj.controllers.zero import ZeroTorque

        self.check_controller(name)
        if name == "none":
            return ZeroTorque(3)
        rate = params.controller.rate_hz
        if name == "lqr":
            controller = BalanceLQR(KuglePlant.from_params(params), rate_hz=rate)
        elif name == "velocity-lqr":  # station keeping: zero velocity command, position latched
            controller = VelocityLQR(KuglePlant.from_params(params), rate_hz=rate)
        else:
            controller = SlidingModeController.from_params(params, reference=ConstantReference())
        if params.model.variant == "rollers":
            from cubli_mj.robots.kugle.rollers import thesis_state

            return OnThesisState(controller, thesis_state)
        return OnThesisState(controller)

    def initial_state(self, params: Params, tilt_deg: float, rng: np.random.Generator):
        """At rest with (roll, pitch, yaw) = (DEG, -DEG, DEG) as in Ch. 10; deterministic."""
        from cubli_mj.controllers.kugle.smc import quaternion_from_euler
        from cubli_mj.robots.kugle import builder
        from cubli_mj.robots.kugle.analytic import KugleAnalytic

        a = math.radians(tilt_deg)
        q = quaternion_from_euler(a, -a, a)
        if params.model.variant == "rollers":
            from cubli_mj.robots.kugle import rollers

            return rollers.initial_state(params, rollers.compile_rollers_model(params), q)
        return builder.mujoco_state(KuglePlant.from_params(params), KugleAnalytic.state(q=q))

    def tilt_rad(self, qpos) -> float:
        return body_tilt(qpos)

    estimators = ("qekf", "qekf+vekf")
    estimated_velocities = ("ball velocity", "m/s", slice(0, 2))

    def body_quaternion(self, qpos) -> np.ndarray:
        return np.array(body_quaternion(qpos))

    def sensor_specs(self, params: Params):
        from cubli_mj import sensors

        return sensors.specs_from_params(params, self.main_body, ("motor_1", "motor_2", "motor_3"), "actuator")

    def make_estimator(self, name: str, params: Params):
        """``qekf`` / ``qekf+vekf`` (cubli_mj/robots/kugle/estimation.py), at the control rate."""
        from cubli_mj.robots.kugle.estimation import KugleEstimator

        self.check_estimator(name)
        if params.model.variant == "rollers":
            raise ParamError("model.variant = 'rollers': the estimators run on the ideal variant only (the rollers "
                             "variant's body has its own free joint)")
        if name == "qekf+vekf" and params.sensors.wheel_measures != "angle":
            raise ParamError(f"sensors.wheel_measures = {params.sensors.wheel_measures!r}: the VEKF reads encoder "
                             "angles ('angle')")
        dt = 1.0 / params.controller.rate_hz
        return KugleEstimator(name, KuglePlant.from_params(params), dt,
                              max(1, round(params.estimator.calibration_s / dt)), params.sensors.wheel_resolution)

    def make_simulation(self, params: Params, controller, with_sensors: bool = False):
        from cubli_mj.robots.kugle import builder
        from cubli_mj.simulation import MotorLimits, Simulation

        if params.model.variant == "rollers":
            from cubli_mj.robots.kugle import rollers

            if with_sensors:
                raise ParamError("model.variant = 'rollers' has no sensor models (the estimators run on 'ideal')")
            return rollers.make_simulation(params, controller)
        plant = KuglePlant.from_params(params)
        xml = builder.to_xml(params)
        if with_sensors:
            from cubli_mj import sensors

            xml = sensors.add_sensors(xml, *self.sensor_specs(params))
        return Simulation(
            builder.model_from_xml(xml), controller, MotorLimits(plant.tau_limit, plant.omega_w_max),
            control_rate_hz=params.controller.rate_hz,
            record_rate_hz=params.simulation.record_rate_hz,
            tilt_rad=body_tilt,
            divergence_tilt_rad=math.radians(params.simulation.divergence_tilt_deg),
        )

    def crosscheck(self, params: Params) -> list:
        from cubli_mj.robots.kugle import crosscheck

        return crosscheck.run_all(params)

    def linearize(self, params: Params) -> dict:
        from cubli_mj.robots.kugle import crosscheck

        return crosscheck.linearization_report(params)

    def summary_details(self, params: Params, trajectory) -> dict:
        from cubli_mj.controllers.kugle.smc import euler_from_quaternion

        rpy = np.degrees(euler_from_quaternion(body_quaternion(trajectory.qpos[-1])))
        return {"final_roll_pitch_yaw_deg": [float(v) for v in rpy],
                "final_ball_position_m": [float(v) for v in trajectory.qpos[-1, :2]],
                "smc_surface": params.controller.smc_surface, "smc_gains": params.controller.smc_gains}

    def log_series(self, params: Params, trajectory) -> dict:
        from cubli_mj.controllers.kugle.smc import euler_from_quaternion

        rpy = np.degrees([euler_from_quaternion(body_quaternion(q)) for q in trajectory.qpos])
        tilt = np.degrees([body_tilt(q) for q in trajectory.qpos])
        return {
            "tilt [deg]": {"tilt": tilt},
            "roll, pitch, yaw [deg]": {n: rpy[:, k] for k, n in enumerate(("roll", "pitch", "yaw"))},
            "ball position [m]": {"x": trajectory.qpos[:, 0], "y": trajectory.qpos[:, 1]},
            "wheel speeds [rad/s]": {f"omega_{k + 1}": trajectory.wheel_speed[:, k] for k in range(3)},
            "motor torques [N m]": {f"tau_{k + 1}": trajectory.ctrl[:, k] for k in range(3)},
        }


ROBOT = KugleSpec()
