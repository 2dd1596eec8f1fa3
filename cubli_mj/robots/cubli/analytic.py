"""Bobrow's Lagrangian model of the Cubli in quaternion form, numpy only, with its own fixed-step RK4.

This model is independent of MuJoCo: it shares only the parameter numbers (through :class:`CubliPlant`).
State ``x = [q (4), theta_w (3), omega (3), omega_w (3)]`` in the layout of ``scenarios.py``.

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

from cubli_mj import quaternion as quat
from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.robots.cubli.scenarios import DIAGONAL

#: Bobrow's Gamma (4.112)
GAMMA = np.array([[1, 1, -1, 0], [1, -1, 0, 1], [-1, 0, -1, 1], [0, 1, 1, 1]], dtype=float)
FORMS = ("exact", "thesis")


def lagrange_matrix(q) -> np.ndarray:
    """G(q) (4.38)/(4.66): omega = 2 G(q) q_dot."""
    q0, q1, q2, q3 = q
    return np.array([[-q1, q0, q3, -q2], [-q2, -q3, q0, q1], [-q3, q2, -q1, q0]])


def skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def wheel_friction(plant: CubliPlant, omega_w) -> np.ndarray:
    """tau_f (4.123) per wheel: sign(w)(tau_c + b_w |w| + c_d w^2)."""
    w = np.asarray(omega_w, dtype=float)
    return np.sign(w) * (plant.tau_c + plant.b_w * np.abs(w) + plant.c_d * w * w)


class CubliAnalytic:
    """The Cubli's equations of motion (see module docstring); ``form`` is ``"exact"`` or ``"thesis"``."""

    def __init__(self, plant: CubliPlant, form: str = "exact"):
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        self.plant = plant
        self.form = form
        p = plant
        self.I_bar = np.full((3, 3), p.I_bar_xy) + np.eye(3) * (p.I_bar_xx - p.I_bar_xy)  # (4.86)
        self.I_bar_inv = np.linalg.inv(self.I_bar)
        self.r_c = p.r_c * DIAGONAL  # (4.95), body frame

    # --- model terms ---------------------------------------------------------------------------------
    def mass_matrix(self) -> np.ndarray:
        """Generalized inertia in (omega, omega_w): the Hessian of T (4.82) = [[I_bar+I_w, I_w], [I_w, I_w]]."""
        Iw = self.plant.I_w * np.eye(3)
        return np.block([[self.I_bar + Iw, Iw], [Iw, Iw]])

    def up_in_body(self, q) -> np.ndarray:
        """The world's vertical in the body frame; equals -G(q) Lambda q of (4.125)."""
        return quat.to_matrix(q).T @ np.array([0.0, 0.0, 1.0])

    def gravity_torque(self, q) -> np.ndarray:
        """Gravity torque about the pivot, body frame: r_c x (m_c g), with g = -g z_world."""
        return np.cross(self.r_c, -self.plant.m_c * self.plant.g * self.up_in_body(q))

    def gravity_torque_thesis_expression(self, q) -> np.ndarray:
        """-m_bar g l G(q) Gamma q, the gravity term of (4.111)/(4.122) as printed (twice the true torque)."""
        p = self.plant
        return -p.m_bar * p.g * p.l * lagrange_matrix(q) @ GAMMA @ np.asarray(q, dtype=float)

    def accelerations(self, q, omega, omega_w, tau) -> tuple[np.ndarray, np.ndarray]:
        """(omega_dot, omega_w_dot) at a state and motor torques ``tau`` (torque on wheel i about axis i)."""
        p = self.plant
        omega = np.asarray(omega, dtype=float)
        omega_w = np.asarray(omega_w, dtype=float)
        tau = np.asarray(tau, dtype=float)
        tau_f = wheel_friction(p, omega_w)
        up = self.up_in_body(q)
        pivot = p.b * up * float(up @ omega)  # b (G Lambda q)(G Lambda q)^T omega (4.124)
        rhs = -np.cross(omega, self.I_bar @ omega + p.I_w * omega_w) + self.gravity_torque(q) - pivot + tau_f - tau
        omega_dot = self.I_bar_inv @ rhs
        omega_w_dot = (tau - tau_f) / p.I_w
        if self.form == "exact":
            omega_w_dot = omega_w_dot - omega_dot
        return omega_dot, omega_w_dot

    def derivative(self, x, tau) -> np.ndarray:
        """x_dot for x = [q, theta_w, omega, omega_w] (4.124): q_dot = 1/2 G(q)^T omega."""
        q, omega, omega_w = x[0:4], x[7:10], x[10:13]
        omega_dot, omega_w_dot = self.accelerations(q, omega, omega_w, tau)
        return np.concatenate([0.5 * lagrange_matrix(q).T @ omega, omega_w, omega_dot, omega_w_dot])

    # --- integration -----------------------------------------------------------------------------------
    def simulate(self, x0, dt: float, steps: int, torque=None) -> np.ndarray:
        """Fixed-step RK4 from ``x0``; ``torque(t, x)`` (default zero) is held over each step (zero-order hold,
        like a MuJoCo ``ctrl``). The quaternion is renormalized after each step. Returns (steps+1, 13)."""
        out = np.empty((steps + 1, 13))
        x = np.array(x0, dtype=float)
        out[0] = x
        for k in range(steps):
            tau = np.zeros(3) if torque is None else np.asarray(torque(k * dt, x), dtype=float)
            k1 = self.derivative(x, tau)
            k2 = self.derivative(x + 0.5 * dt * k1, tau)
            k3 = self.derivative(x + 0.5 * dt * k2, tau)
            k4 = self.derivative(x + dt * k3, tau)
            x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            x[0:4] /= np.linalg.norm(x[0:4])
            out[k + 1] = x
        return out

    # --- invariants (4.126)-(4.129) --------------------------------------------------------------------
    def energy(self, x) -> float:
        """E = T + V (4.126)."""
        q, omega, omega_w = x[0:4], x[7:10], x[10:13]
        T = 0.5 * omega @ self.I_bar @ omega + 0.5 * self.plant.I_w * np.sum((omega + omega_w) ** 2)
        V = self.plant.m_c * self.plant.g * float(self.up_in_body(q) @ self.r_c)
        return float(T + V)

    def momentum_body(self, x) -> np.ndarray:
        """Total angular momentum about the pivot in the body frame: dT/domega = I_bar w + I_w (w + w_w)."""
        omega, omega_w = x[7:10], x[10:13]
        return self.I_bar @ omega + self.plant.I_w * (omega + omega_w)

    def momentum_world(self, x) -> np.ndarray:
        return quat.to_matrix(x[0:4]) @ self.momentum_body(x)

    def momentum_vertical(self, x) -> float:
        """H_z (4.129): the momentum's projection on the vertical (conserved: gravity's torque is horizontal)."""
        return float(self.momentum_body(x) @ self.up_in_body(x[0:4]))

    def momentum_diagonal(self, x) -> float:
        """H_z' (4.129) up to the factor sqrt(3): the momentum's projection on the body diagonal."""
        return float(self.momentum_body(x) @ DIAGONAL)

    # --- linearization ---------------------------------------------------------------------------------
    def linearization_upright(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time (A, B) at rest at upright, derived by hand, in MuJoCo's tangent coordinates
        x = [delta (body rotation vector), theta_w, omega, omega_w], u = tau.

        Gravity: tau_g(q o exp(delta)) = m_c g |r_c| (1 - d d^T) delta + O(delta^2), d the diagonal. Coulomb
        friction has no derivative at rest and is left out; viscous wheel friction b_w and pivot friction
        b enter as in (5.8).
        """
        p = self.plant
        d = DIAGONAL
        K = p.gravity_stiffness * (np.eye(3) - np.outer(d, d))
        Bp = p.b * np.outer(d, d)
        A = np.zeros((12, 12))
        B = np.zeros((12, 3))
        A[0:3, 6:9] = np.eye(3)
        A[3:6, 9:12] = np.eye(3)
        A[6:9, 0:3] = self.I_bar_inv @ K
        A[6:9, 6:9] = -self.I_bar_inv @ Bp
        A[6:9, 9:12] = self.I_bar_inv * p.b_w
        B[6:9] = -self.I_bar_inv
        A[9:12, 9:12] = -np.eye(3) * p.b_w / p.I_w
        B[9:12] = np.eye(3) / p.I_w
        if self.form == "exact":
            A[9:12] -= A[6:9]
            B[9:12] -= B[6:9]
        return A, B


def thesis_open_loop_poles(plant: CubliPlant) -> dict:
    """The open-loop poles the thesis gives in (5.6)-(5.11), from its own formulas (5.7) and (5.11)."""
    w0 = math.sqrt(plant.m_bar * plant.g * plant.l * math.sqrt(3.0) / plant.I_tilt)  # (5.7)
    w1 = plant.b / plant.I_spin  # (5.7)
    w2 = plant.b_w / plant.I_w  # (5.11)
    return {"omega_n0": w0, "omega_n1": w1, "omega_n2": w2,
            "poles": sorted([w0, w0, -w0, -w0, 0.0, -w1, -w2, -w2, -w2, 0.0, 0.0, 0.0])}
