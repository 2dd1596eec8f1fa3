"""The Cubli as the shared machinery sees it (:class:`cubli_mj.robot.RobotSpec`): Bobrow's cube balancing on a
vertex, its model's passive forces, initial states and logs. Its controllers are in ``controllers/cubli/``.

The state layout (qpos, qvel, ctrl) is documented in ``conventions.py`` (and the README).
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj import sensors
from cubli_mj.controllers.cubli import reference_quaternion, reference_quaternions
from cubli_mj.params import Params
from cubli_mj.robot import PIVOT_AND_THREE_WHEELS, RobotSpec
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.plant import CubliPlant


class PivotFriction:
    """The pivot's viscous friction b of (4.124), which MJCF cannot express, written to ``qfrc_applied`` at every
    evaluation: -b (up . omega) up between structure and ground about the vertical, up the vertical in the body
    frame. (The wheels' friction (4.123) is in the model: ``builder.py``.) Elementwise: a fleet calls it with
    transposed arrays."""

    def __init__(self, plant: CubliPlant):
        self.b = plant.b

    def __call__(self, qpos, qvel, qfrc) -> None:
        q0, q1, q2, q3 = qpos[0], qpos[1], qpos[2], qpos[3]
        ux, uy, uz = 2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2)
        bw = self.b * (ux * qvel[0] + uy * qvel[1] + uz * qvel[2])
        qfrc[0], qfrc[1], qfrc[2] = -bw * ux, -bw * uy, -bw * uz


class CubliSpec(RobotSpec):
    name = "cubli"
    title = "the Cubli of Bobrow's thesis: a cube balancing on a vertex with three reaction wheels"
    package = "cubli_mj.robots.cubli"
    qpos_labels, qvel_labels = PIVOT_AND_THREE_WHEELS["qpos_labels"], PIVOT_AND_THREE_WHEELS["qvel_labels"]
    ctrl_labels = PIVOT_AND_THREE_WHEELS["ctrl_labels"]
    main_body = "cubli"
    attitude_is_pivot_ball = True
    default_duration_s = 5.0
    default_tilt_deg = 10.0
    tilt_meaning = "from upright about the horizontal axis e_u of (4.139), at rest"
    tilt_range_deg = 180.0  # one rotation angle

    def initial_state(self, params: Params, tilt_deg: float, rng: np.random.Generator):
        # Deterministic: the Cubli's runs have no random element but the sensor noise.
        return conventions.initial_state(tilt_deg)

    def tilt_rad(self, qpos) -> float:
        return conventions.tilt_of(qpos)

    def passive_forces(self, params: Params):
        plant = CubliPlant.from_params(params)
        return PivotFriction(plant) if plant.b else None

    def sensor_specs(self, params: Params):
        return sensors.specs_from_params(params, self.main_body, ("wheel_1", "wheel_2", "wheel_3"))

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
        tilt = np.degrees([conventions.tilt_of(qk) for qk in q])
        w, tau = trajectory.qvel, trajectory.ctrl
        return {
            "tilt [deg]": {"tilt": tilt},
            "q_e (vector part)": {f"q_e{k}": q_e[:, k] for k in (1, 2, 3)},
            "body rates [rad/s]": {name: w[:, k] for k, name in enumerate(("omega_x", "omega_y", "omega_z"))},
            "wheel speeds [rad/s]": {f"omega_{k + 1}": w[:, 3 + k] for k in range(3)},
            "motor torques [N m]": {f"tau_{k + 1}": tau[:, k] for k in range(3)},
        }


ROBOT = CubliSpec()
