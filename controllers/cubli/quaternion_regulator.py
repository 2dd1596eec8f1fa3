"""Bobrow's nonlinear Cubli controller: feedback linearization (6.1) around the quaternion state regulator of
Paielli and Bach (6.19), optionally with wheel-velocity (6.28) or wheel-angle (6.37) feedback.

Written in plain floats (no numpy) because it runs in the simulation's control callback at 1 kHz; elementwise
(``cubli_mj/elementwise.py``), so the fleet engine runs the same code on arrays of states.
"""

from __future__ import annotations

from cubli_mj.controllers.cubli.gains import Gains
from cubli_mj.elementwise import away_from_zero, sign, sqrt
from cubli_mj.robots.cubli.plant import CubliPlant

WHEEL_FEEDBACK = ("none", "velocity", "angle")


def rotate_by(e0, e1, e2, e3, vx, vy, vz):
    """e o v o e-bar for a unit quaternion e: a vector of the reference frame seen in the body frame when
    e = q_e (6.7); plain floats."""
    tx = 2.0 * (e2 * vz - e3 * vy)
    ty = 2.0 * (e3 * vx - e1 * vz)
    tz = 2.0 * (e1 * vy - e2 * vx)
    return (vx + e0 * tx + e2 * tz - e3 * ty,
            vy + e0 * ty + e3 * tx - e1 * tz,
            vz + e0 * tz + e1 * ty - e2 * tx)


class ConstantAttitude:
    """A fixed attitude reference q_r with omega_r = omega_r_dot = 0."""

    def __init__(self, q_r):
        w, x, y, z = (float(v) for v in q_r)
        n = (w * w + x * x + y * y + z * z) ** 0.5
        self._value = ((w / n, x / n, y / n, z / n), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def __call__(self, t: float):
        return self._value


def friction_torque(plant: CubliPlant, w: float) -> float:
    """tau_f(w) (4.123) for one wheel: sign(w) (tau_c + c_d w^2) + b_w w, zero at rest (summed in the order
    tau_c + b_w |w| + c_d w^2, times the sign)."""
    s = sign(w)
    return s * plant.tau_c + plant.b_w * w + s * plant.c_d * w * w


class QuaternionRegulator:
    elementwise = True

    """tau = feedback linearization (6.1) with u from (6.19) / (6.28) / (6.37).

    ``wheel_feedback``: ``"none"`` (6.19), ``"velocity"`` (6.28, adds -k_dw omega_w) or ``"angle"`` (6.37,
    adds -k_pw theta_w - k_dw omega_w). ``reference(t)`` returns (q_r, omega_r, omega_r_dot).
    ``compensate_friction`` adds tau_f(omega_w) of (4.123) as (6.1) does.
    """

    def __init__(self, name: str, plant: CubliPlant, gains: Gains, reference, wheel_feedback: str,
                 compensate_friction: bool = True):
        if wheel_feedback not in WHEEL_FEEDBACK:
            raise ValueError(f"wheel_feedback must be one of {WHEEL_FEEDBACK}")
        self.name = name
        self.plant = plant
        self.gains = gains
        self.reference = reference
        self.wheel_feedback = wheel_feedback
        self.compensate_friction = compensate_friction
        self.kpw = gains.kpw if wheel_feedback == "angle" else 0.0
        self.kdw = gains.kdw if wheel_feedback in ("velocity", "angle") else 0.0
        self._tau = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        self._tau[:] = [0.0, 0.0, 0.0]

    def __call__(self, t, qpos, qvel):
        p, kp, kd = self.plant, self.gains.kp, self.gains.kd
        q0, q1, q2, q3 = qpos[0], qpos[1], qpos[2], qpos[3]
        th1, th2, th3 = qpos[4], qpos[5], qpos[6]
        wx, wy, wz, w1, w2, w3 = qvel[0], qvel[1], qvel[2], qvel[3], qvel[4], qvel[5]
        (r0, r1, r2, r3), (wrx, wry, wrz), (arx, ary, arz) = self.reference(t)

        # q_e = q-bar o q_r (6.5), normalized
        e0 = q0 * r0 + q1 * r1 + q2 * r2 + q3 * r3
        e1 = q0 * r1 - q1 * r0 - q2 * r3 + q3 * r2
        e2 = q0 * r2 - q2 * r0 - q3 * r1 + q1 * r3
        e3 = q0 * r3 - q3 * r0 - q1 * r2 + q2 * r1
        n = sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
        e0, e1, e2, e3 = e0 / n, e1 / n, e2 / n, e3 / n

        if wrx or wry or wrz:
            wrx, wry, wrz = rotate_by(e0, e1, e2, e3, wrx, wry, wrz)
        if arx or ary or arz:
            arx, ary, arz = rotate_by(e0, e1, e2, e3, arx, ary, arz)
        ex, ey, ez = wrx - wx, wry - wy, wrz - wz  # omega_e (6.8)

        # state regulator (6.19) + wheel feedback (6.28)/(6.37)
        # the Gibbs vector q_e/q_e0 (6.16) is singular at a 180 deg error; keep its sign, bound its size
        e0 = away_from_zero(e0, 1e-9)
        k = 2.0 * (kp - 0.25 * (ex * ex + ey * ey + ez * ez)) / e0
        u1 = k * e1 + kd * ex + (ey * wz - ez * wy) + arx - self.kpw * th1 - self.kdw * w1
        u2 = k * e2 + kd * ey + (ez * wx - ex * wz) + ary - self.kpw * th2 - self.kdw * w2
        u3 = k * e3 + kd * ez + (ex * wy - ey * wx) + arz - self.kpw * th3 - self.kdw * w3

        # feedback linearization (6.1): cancel gyroscopic, gravity, pivot and wheel friction torques
        Ixx, Ixy, Iw = p.I_bar_xx, p.I_bar_xy, p.I_w
        s = wx + wy + wz
        # omega x (I_bar omega) = I_xy (omega_x + omega_y + omega_z) (omega x 1)
        g1 = -Ixy * s * (wy - wz) - Iw * (wy * w3 - wz * w2)
        g2 = -Ixy * s * (wz - wx) - Iw * (wz * w1 - wx * w3)
        g3 = -Ixy * s * (wx - wy) - Iw * (wx * w2 - wy * w1)
        # gravity torque r_c x m_c g (= -(m_bar g l / 2) G(q) Gamma q; parameters.h feedback_linearization)
        mgl = p.m_bar * p.g * p.l
        t1 = mgl * (0.5 - q0 * q0 + q0 * q1 - q3 * q3 + q2 * q3)
        t2 = mgl * (0.5 + q0 * q2 - q1 * q1 - q1 * q3 - q2 * q2)
        t3 = -mgl * (q0 * q1 + q0 * q2 - q1 * q3 + q2 * q3)
        if p.b:
            # up = world vertical in the body frame (= -G(q) Lambda q); pivot friction b (up up^T) omega
            ux, uy, uz = 2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2)
            bw = p.b * (ux * wx + uy * wy + uz * wz)
            t1, t2, t3 = t1 - bw * ux, t2 - bw * uy, t3 - bw * uz
        if self.compensate_friction:
            t1 += friction_torque(p, w1)
            t2 += friction_torque(p, w2)
            t3 += friction_torque(p, w3)
        tau = self._tau
        tau[0] = g1 + t1 - (Ixx * u1 + Ixy * (u2 + u3))
        tau[1] = g2 + t2 - (Ixx * u2 + Ixy * (u1 + u3))
        tau[2] = g3 + t3 - (Ixx * u3 + Ixy * (u1 + u2))
        return tau
