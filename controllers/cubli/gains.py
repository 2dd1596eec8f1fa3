"""Controller gains of Bobrow's Ch. 6, computed from the plant by pole placement.

The closed loops (6.25), (6.34) and (6.41) depend on the plant through the constants of (6.33):

* beta  = yaw inertia / I_w,  gamma = tilt inertia / I_w  (how much the wheels must spin to turn the body),
* delta = gravity stiffness / I_w,
* omega_n0 = the open-loop roll/pitch pole (5.7).

``gain_model="thesis"`` takes them as printed (and as the firmware, parameters.h lines 63-85, computes them):
beta = (I_xx + 2 I_xy)/I_w, gamma = (I_xx - I_xy)/I_w with I = I_c-bar, delta = m_bar g l sqrt(3)/I_w,
omega_n0 = sqrt(m_bar g l sqrt(3)/(I_xx - I_xy)).

``gain_model="exact"`` derives them from the exact plant: with the exact wheel equation (see
``cubli_mj.robots.cubli.analytic``) the wheels react to the structure's *total* inertia I_c-bar + I_w, so
beta and gamma grow by 1; and the true gravity stiffness is m_c g |r_c| = m_bar g l sqrt(3)/2, half of the
thesis's (docs/errata.md, E1), so delta and omega_n0^2 halve. With these the closed-loop poles of the
simulated Cubli are exactly those of (6.26), (6.35) and (6.42) (a test checks it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cubli_mj.robots.cubli.plant import CubliPlant

GAIN_MODELS = ("exact", "thesis")


@dataclass(frozen=True)
class PlantConstants:
    """beta, gamma, delta, epsilon (6.33) and omega_n0 (5.7) under one gain model."""

    beta: float
    gamma: float
    delta: float
    epsilon: float
    omega_n0: float

    @classmethod
    def of(cls, plant: CubliPlant, gain_model: str) -> "PlantConstants":
        if gain_model not in GAIN_MODELS:
            raise ValueError(f"gain_model must be one of {GAIN_MODELS}, got {gain_model!r}")
        p = plant
        if gain_model == "thesis":
            stiffness, extra = p.m_bar * p.g * p.l * math.sqrt(3.0), 0.0  # (5.7), (6.33)
        else:
            stiffness, extra = p.gravity_stiffness, p.I_w
        return cls(
            beta=(p.I_spin + extra) / p.I_w,
            gamma=(p.I_tilt + extra) / p.I_w,
            delta=stiffness / p.I_w,
            epsilon=p.b / p.I_w,
            omega_n0=math.sqrt(stiffness / p.I_tilt),
        )


@dataclass(frozen=True)
class Gains:
    """k_p, k_d (attitude) and k_pw, k_dw (wheel angle, wheel velocity) of (6.19)/(6.28)/(6.37)."""

    kp: float
    kd: float
    kpw: float = 0.0
    kdw: float = 0.0
    omega_n: float = 0.0
    zeta: float = 0.0
    alpha: float = 0.0

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("kp", "kd", "kpw", "kdw", "omega_n", "zeta", "alpha")}


def attitude_gains(omega_n: float, zeta: float) -> Gains:
    """(6.27): (s^2 + k_d s + k_p)^3 = (s^2 + 2 zeta omega_n s + omega_n^2)^3."""
    return Gains(kp=omega_n**2, kd=2.0 * zeta * omega_n, omega_n=omega_n, zeta=zeta)


def wheel_velocity_gains(c: PlantConstants, omega_n: float, zeta: float, alpha: float) -> Gains:
    """(6.36): roll/pitch (6.34) s^3 + (k_d - gamma k_dw) s^2 + k_p s + delta k_dw placed at (6.35)."""
    kdw = alpha * zeta * omega_n**3 / c.delta
    return Gains(
        kp=omega_n**2 * (1.0 + 2.0 * alpha * zeta**2),
        kd=zeta * omega_n * (2.0 + alpha) + c.gamma * kdw,
        kdw=kdw, omega_n=omega_n, zeta=zeta, alpha=alpha,
    )


def wheel_angle_gains(c: PlantConstants, omega_n: float, zeta: float, alpha: float) -> Gains:
    """(6.43): roll/pitch (6.41) placed at (6.42) = (s^2 + 2 zeta w s + w^2)(s + alpha zeta w)^2."""
    kpw = alpha**2 * zeta**2 * omega_n**4 / c.delta
    kdw = 2.0 * alpha * zeta * omega_n**3 * (1.0 + alpha * zeta**2) / c.delta
    return Gains(
        kp=omega_n**2 * (1.0 + alpha * zeta**2 * (4.0 + alpha)) + c.gamma * kpw,
        kd=2.0 * zeta * omega_n * (1.0 + alpha) + c.gamma * kdw,
        kpw=kpw, kdw=kdw, omega_n=omega_n, zeta=zeta, alpha=alpha,
    )


def designed_tilt_poles(omega_n: float, zeta: float, alpha: float, wheel_feedback: str) -> list[complex]:
    """The roll/pitch closed-loop poles the gains are designed for, for one tilt axis (roll and pitch each
    have this set): the roots of (6.26), (6.35) or (6.42)."""
    pair = [complex(r) for r in np.roots([1.0, 2.0 * zeta * omega_n, omega_n**2])]
    real = complex(-alpha * zeta * omega_n, 0.0)
    return pair + {"none": [], "velocity": [real], "angle": [real, real]}[wheel_feedback]
