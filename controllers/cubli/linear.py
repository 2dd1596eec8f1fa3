"""The linear Euler-angle regulator (6.22), as the firmware's ``linear_regulator`` runs it (App. B.1.1):
no feedback linearization, angle errors 2 asin(q_e,i), and the torque tau = -I_c-bar u."""

from __future__ import annotations

from cubli_mj.controllers.cubli.gains import Gains
from cubli_mj.elementwise import asin, clip, sqrt
from cubli_mj.robots.cubli.plant import CubliPlant


class LinearRegulator:
    """u = k_p theta_e + k_d omega_e + omega_r_dot - k_pw theta_w - k_dw omega_w; tau = -I_c-bar u. Elementwise
    (``cubli_mj/elementwise.py``): it runs on a fleet's arrays of states as well."""

    elementwise = True

    def __init__(self, plant: CubliPlant, gains: Gains, reference, wheel_feedback: str):
        self.name = "linear"
        self.plant = plant
        self.gains = gains
        self.reference = reference
        self.kpw = gains.kpw if wheel_feedback == "angle" else 0.0
        self.kdw = gains.kdw if wheel_feedback in ("velocity", "angle") else 0.0
        self._tau = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        self._tau[:] = [0.0, 0.0, 0.0]

    def __call__(self, t, qpos, qvel):
        kp, kd = self.gains.kp, self.gains.kd
        q0, q1, q2, q3 = qpos[0], qpos[1], qpos[2], qpos[3]
        (r0, r1, r2, r3), (wrx, wry, wrz), (arx, ary, arz) = self.reference(t)
        e0 = q0 * r0 + q1 * r1 + q2 * r2 + q3 * r3
        e1 = q0 * r1 - q1 * r0 - q2 * r3 + q3 * r2
        e2 = q0 * r2 - q2 * r0 - q3 * r1 + q1 * r3
        e3 = q0 * r3 - q3 * r0 - q1 * r2 + q2 * r1
        n = sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
        # angle errors 2 asin(q_e,i) (firmware), the argument clamped against rounding past +-1
        e1, e2, e3 = (clip(e / n, -1.0, 1.0) for e in (e1, e2, e3))
        u1 = kp * 2.0 * asin(e1) + kd * (wrx - qvel[0]) + arx - self.kpw * qpos[4] - self.kdw * qvel[3]
        u2 = kp * 2.0 * asin(e2) + kd * (wry - qvel[1]) + ary - self.kpw * qpos[5] - self.kdw * qvel[4]
        u3 = kp * 2.0 * asin(e3) + kd * (wrz - qvel[2]) + arz - self.kpw * qpos[6] - self.kdw * qvel[5]
        Ixx, Ixy = self.plant.I_bar_xx, self.plant.I_bar_xy
        tau = self._tau
        tau[0] = -(Ixx * u1 + Ixy * (u2 + u3))
        tau[1] = -(Ixx * u2 + Ixy * (u1 + u3))
        tau[2] = -(Ixx * u3 + Ixy * (u1 + u2))
        return tau
