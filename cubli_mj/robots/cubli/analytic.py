"""Bobrow's Lagrangian model of the Cubli in quaternion form, numpy only, with its own fixed-step RK4.

This model is independent of MuJoCo: it shares only the parameter numbers (through :class:`CubliPlant`).
State ``x = [q (4), theta_w (3), omega (3), omega_w (3)]`` in the layout of ``conventions.py``. The dynamics are
those of the generic :class:`cubli_mj.gyrostat.Gyrostat` with the Cubli's constants.

Two forms, both from the Lagrangian (4.96):

``exact``
    The Lagrange equations of (4.96) without approximation (derivation in ``docs/cubli-model.md``)::

        I_bar w' = -w x (I_bar w + I_w w_w) + tau_g(q) - b P(q) w + tau_f(w_w) - tau
        w_w'     = I_w^-1 (tau - tau_f(w_w)) - w'

    The body equation is (4.122)/(4.124) exactly (w x I_w w = 0 because I_w = I_wxx 1 is isotropic); the wheel
    equation is the axial Euler equation I_w (w' + w_w') = tau - tau_f of a symmetric wheel.

``thesis``
    (4.124) as printed, whose wheel equation I_w w_w' = tau - tau_f comes from the approximations
    (4.120)-(4.121) and omits the structure's acceleration: it differs from ``exact`` by w' in w_w' and does
    not conserve angular momentum (a cross-check measures by how much).

In both, the gravity torque is the first-principles r_c x m_c g (``gravity_torque``), which equals
-(m_bar g l / 2) G(q) Gamma q: the thesis's (4.111)/(4.124)/(6.1) print twice that (docs/errata.md, E1); the
sign of the gravity term in (4.124) also differs from (4.122) (E2).
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj.gyrostat import Gyrostat, WheelFriction
from cubli_mj.robots.cubli.conventions import DIAGONAL
from cubli_mj.robots.cubli.plant import CubliPlant

#: Bobrow's Gamma (4.112)
GAMMA = np.array([[1, 1, -1, 0], [1, -1, 0, 1], [-1, 0, -1, 1], [0, 1, 1, 1]], dtype=float)
FORMS = ("exact", "thesis")


def lagrange_matrix(q) -> np.ndarray:
    """G(q) (4.38)/(4.66): omega = 2 G(q) q_dot."""
    q0, q1, q2, q3 = q
    return np.array([[-q1, q0, q3, -q2], [-q2, -q3, q0, q1], [-q3, q2, -q1, q0]])


class CubliAnalytic(Gyrostat):
    """The Cubli's equations of motion (see module docstring); ``form`` is ``"exact"`` or ``"thesis"``."""

    def __init__(self, plant: CubliPlant, form: str = "exact"):
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        p = plant
        I_bar = np.full((3, 3), p.I_bar_xy) + np.eye(3) * (p.I_bar_xx - p.I_bar_xy)  # (4.86)
        super().__init__(I_bar, p.I_w, p.m_c, p.r_c * DIAGONAL, p.g, WheelFriction(p.tau_c, p.b_w, p.c_d), p.b,
                         wheel_equation="exact" if form == "exact" else "absolute")
        self.plant = plant
        self.form = form

    def gravity_torque_thesis_expression(self, q) -> np.ndarray:
        """-m_bar g l G(q) Gamma q, the gravity term of (4.111)/(4.122) as printed (twice the true torque)."""
        p = self.plant
        return -p.m_bar * p.g * p.l * lagrange_matrix(q) @ GAMMA @ np.asarray(q, dtype=float)

    def momentum_diagonal(self, x) -> float:
        """H_z' (4.129) up to the factor sqrt(3): the momentum's projection on the body diagonal."""
        return float(self.momentum_body(x) @ DIAGONAL)


def thesis_open_loop_poles(plant: CubliPlant) -> dict:
    """The open-loop poles the thesis gives in (5.6)-(5.11), from its own formulas (5.7) and (5.11)."""
    w0 = math.sqrt(plant.m_bar * plant.g * plant.l * math.sqrt(3.0) / plant.I_tilt)  # (5.7)
    w1 = plant.b / plant.I_spin  # (5.7)
    w2 = plant.b_w / plant.I_w  # (5.11)
    return {"omega_n0": w0, "omega_n1": w1, "omega_n2": w2,
            "poles": sorted([w0, w0, -w0, -w0, 0.0, -w1, -w2, -w2, -w2, 0.0, 0.0, 0.0])}
