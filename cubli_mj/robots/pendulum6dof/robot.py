"""The 6-DOF reaction-wheel pendulum as the shared machinery sees it.

The state layout (qpos, qvel, ctrl) is documented in ``conventions.py`` (and the README).
"""

from __future__ import annotations

import numpy as np

from cubli_mj.params import Params
from cubli_mj.robot import PIVOT_AND_THREE_WHEELS, RobotSpec
from cubli_mj.robots.pendulum6dof import conventions


class PendulumSpec(RobotSpec):
    name = "pendulum6dof"
    title = ("the 6-DOF reaction-wheel pendulum of Bobrow & Pereira da Silva: a pendulum on a ball joint with "
             "three wheels at its top")
    package = "cubli_mj.robots.pendulum6dof"
    qpos_labels, qvel_labels = PIVOT_AND_THREE_WHEELS["qpos_labels"], PIVOT_AND_THREE_WHEELS["qvel_labels"]
    ctrl_labels = PIVOT_AND_THREE_WHEELS["ctrl_labels"]
    main_body = "pendulum"
    attitude_is_pivot_ball = True
    default_duration_s = 5.0
    default_tilt_deg = 5.0  # Fig. 7: phi = theta = psi = 5 deg
    tilt_meaning = "phi = theta = psi = DEG (the paper's Euler angles, Fig. 7), at rest"

    def initial_state(self, params: Params, tilt_deg: float, rng: np.random.Generator):
        """--tilt DEG sets phi = theta = psi = DEG, at rest (Fig. 7 uses 5 deg); deterministic."""
        return conventions.initial_state((tilt_deg, tilt_deg, tilt_deg))

    def tilt_rad(self, qpos) -> float:
        return conventions.tilt_of(qpos)

    def summary_details(self, params: Params, trajectory) -> dict:
        angles = np.degrees(conventions.euler_from_quaternion(trajectory.qpos[-1, :4]))
        return {
            "final_euler_deg": {"phi": float(angles[0]), "theta": float(angles[1]), "psi": float(angles[2])},
            "phi_sensor_offset_deg": params.controller.phi_sensor_offset_deg,
            "wheel_gain_fraction": params.controller.wheel_gain_fraction,
        }

    def log_series(self, params: Params, trajectory) -> dict:
        x = np.array([conventions.paper_state(qp, qv) for qp, qv in zip(trajectory.qpos, trajectory.qvel)])
        tilt = np.degrees([conventions.tilt_of(q) for q in trajectory.qpos[:, :4]])
        w, tau = trajectory.qvel, trajectory.ctrl
        return {
            "tilt [deg]": {"tilt": tilt},
            "Euler angles [deg]": {n: np.degrees(x[:, k]) for k, n in enumerate(("phi", "theta", "psi"))},
            "Euler rates [rad/s]": {n: x[:, 3 + k] for k, n in enumerate(("phi_dot", "theta_dot", "psi_dot"))},
            "wheel speeds [rad/s]": {f"omega_{k + 1}": w[:, 3 + k] for k in range(3)},
            "motor torques [N m]": {f"tau_{k + 1}": tau[:, k] for k in range(3)},
        }


ROBOT = PendulumSpec()
