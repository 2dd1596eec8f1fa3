"""A rigid body on an ideal pivot carrying three identical axisymmetric reaction wheels on its body axes:
the exact equations of motion, numpy only, with a fixed-step RK4. Both the Cubli (Bobrow Ch. 4) and the
6-DOF reaction-wheel pendulum are such a gyrostat; each robot's analytic model builds one from its own
parameters and adds what its seed writes differently.

State ``x = [q (4), theta_w (3), omega (3), omega_w (3)]``: attitude (scalar first, body -> world), wheel
angles and rates relative to the body, body angular velocity in the body frame. Inputs: motor torques tau,
on wheel i about body axis i (the reaction acts on the body).

With I_bar the body's inertia about the pivot *without* the wheels' axial inertias and I_w the axial
inertia of one wheel (so that the total inertia about the pivot is I_bar + I_w 1), the Lagrangian
T - V = 1/2 w' I_bar w + 1/2 I_w |w + w_w|^2 - m g (R r_c)_z gives, exactly (derivation in
docs/cubli-model.md)::

    I_bar w' = -w x (I_bar w + I_w w_w) + tau_g(q) - b (up up') w + tau_f(w_w) - tau
    w_w'     = I_w^-1 (tau - tau_f(w_w)) - w'

(w x I_w w = 0 because I_w is isotropic.) ``wheel_equation="absolute"`` drops the -w' of the wheel equation,
as Bobrow's (4.124) does (it then gives the wheels' acceleration relative to an inertial frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.integrate import rk4_step

WHEEL_EQUATIONS = ("exact", "absolute")


@dataclass(frozen=True)
class WheelFriction:
    """tau_f(w) = sign(w) (tau_c + b_w |w| + c_d w^2) per wheel (Bobrow (4.123))."""

    tau_c: float = 0.0
    b_w: float = 0.0
    c_d: float = 0.0

    def __call__(self, omega_w) -> np.ndarray:
        w = np.asarray(omega_w, dtype=float)
        return np.sign(w) * (self.tau_c + self.b_w * np.abs(w) + self.c_d * w * w)


class Gyrostat:
    """Exact dynamics of the pivoted body with three wheels (module docstring).

    ``I_bar`` (3x3) and ``I_w`` as above; ``m`` the total mass, ``r_c`` the centre of mass in the body frame,
    ``g`` gravity (acting along -z_world), ``friction`` the wheels', ``b`` the pivot's viscous friction about
    the vertical.
    """

    def __init__(self, I_bar, I_w: float, m: float, r_c, g: float, friction: WheelFriction = WheelFriction(),
                 b: float = 0.0, wheel_equation: str = "exact"):
        if wheel_equation not in WHEEL_EQUATIONS:
            raise ValueError(f"wheel_equation must be one of {WHEEL_EQUATIONS}, got {wheel_equation!r}")
        self.I_bar = np.asarray(I_bar, dtype=float)
        self.I_bar_inv = np.linalg.inv(self.I_bar)
        self.I_w = float(I_w)
        self.m = float(m)
        self.r_c = np.asarray(r_c, dtype=float)
        self.g = float(g)
        self.friction = friction
        self.b = float(b)
        self.wheel_equation = wheel_equation

    # --- model terms ---------------------------------------------------------------------------------
    def mass_matrix(self) -> np.ndarray:
        """Generalized inertia in (omega, omega_w): the Hessian of T = [[I_bar + I_w, I_w], [I_w, I_w]]."""
        Iw = self.I_w * np.eye(3)
        return np.block([[self.I_bar + Iw, Iw], [Iw, Iw]])

    @staticmethod
    def up_in_body(q) -> np.ndarray:
        """The world's vertical in the body frame."""
        return quat.to_matrix(q).T @ np.array([0.0, 0.0, 1.0])

    def gravity_torque(self, q) -> np.ndarray:
        """Gravity torque about the pivot, body frame: r_c x (m g), with g = -g z_world."""
        return np.cross(self.r_c, -self.m * self.g * self.up_in_body(q))

    def accelerations(self, q, omega, omega_w, tau) -> tuple[np.ndarray, np.ndarray]:
        """(omega_dot, omega_w_dot) at a state and motor torques ``tau``."""
        omega = np.asarray(omega, dtype=float)
        omega_w = np.asarray(omega_w, dtype=float)
        tau = np.asarray(tau, dtype=float)
        tau_f = self.friction(omega_w)
        up = self.up_in_body(q)
        pivot = self.b * up * float(up @ omega)
        rhs = -np.cross(omega, self.I_bar @ omega + self.I_w * omega_w) + self.gravity_torque(q) - pivot + tau_f - tau
        omega_dot = self.I_bar_inv @ rhs
        omega_w_dot = (tau - tau_f) / self.I_w
        if self.wheel_equation == "exact":
            omega_w_dot = omega_w_dot - omega_dot
        return omega_dot, omega_w_dot

    def derivative(self, x, tau) -> np.ndarray:
        """x_dot for x = [q, theta_w, omega, omega_w]; q_dot = 1/2 q o (0, omega)."""
        q, omega, omega_w = x[0:4], x[7:10], x[10:13]
        omega_dot, omega_w_dot = self.accelerations(q, omega, omega_w, tau)
        q_dot = 0.5 * quat.multiply(q, np.concatenate([[0.0], omega]))
        return np.concatenate([q_dot, omega_w, omega_dot, omega_w_dot])

    def simulate(self, x0, dt: float, steps: int, torque=None) -> np.ndarray:
        """Fixed-step RK4 from ``x0``; ``torque(t, x)`` (default zero) is held over each step (a zero-order
        hold, like a MuJoCo ``ctrl``). The quaternion is renormalized after each step. Returns (steps+1, 13)."""
        out = np.empty((steps + 1, 13))
        x = np.array(x0, dtype=float)
        out[0] = x
        for k in range(steps):
            tau = np.zeros(3) if torque is None else np.asarray(torque(k * dt, x), dtype=float)
            x = rk4_step(self.derivative, x, tau, dt)
            x[0:4] /= np.linalg.norm(x[0:4])
            out[k + 1] = x
        return out

    # --- invariants --------------------------------------------------------------------------------------
    def energy(self, x) -> float:
        """E = T + V."""
        q, omega, omega_w = x[0:4], x[7:10], x[10:13]
        T = 0.5 * omega @ self.I_bar @ omega + 0.5 * self.I_w * np.sum((omega + omega_w) ** 2)
        V = self.m * self.g * float(self.up_in_body(q) @ self.r_c)
        return float(T + V)

    def momentum_body(self, x) -> np.ndarray:
        """Total angular momentum about the pivot in the body frame: dT/domega = I_bar w + I_w (w + w_w)."""
        omega, omega_w = x[7:10], x[10:13]
        return self.I_bar @ omega + self.I_w * (omega + omega_w)

    def momentum_world(self, x) -> np.ndarray:
        return quat.to_matrix(x[0:4]) @ self.momentum_body(x)

    def momentum_vertical(self, x) -> float:
        """The momentum's projection on the vertical (conserved: gravity's torque is horizontal)."""
        return float(self.momentum_body(x) @ self.up_in_body(x[0:4]))

    # --- linearization -----------------------------------------------------------------------------------
    def linearization_upright(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time (A, B) at rest with r_c straight up, in MuJoCo's tangent coordinates
        x = [delta (body rotation vector), theta_w, omega, omega_w], u = tau.

        Gravity: tau_g(q o exp(delta)) = m g |r_c| (1 - d d') delta + O(delta^2), d = r_c / |r_c|. The wheels'
        Coulomb friction has no derivative at rest and is left out; viscous b_w and pivot b stay.
        """
        d = self.r_c / np.linalg.norm(self.r_c)
        K = self.m * self.g * np.linalg.norm(self.r_c) * (np.eye(3) - np.outer(d, d))
        b_w = self.friction.b_w
        A = np.zeros((12, 12))
        B = np.zeros((12, 3))
        A[0:3, 6:9] = np.eye(3)
        A[3:6, 9:12] = np.eye(3)
        A[6:9, 0:3] = self.I_bar_inv @ K
        A[6:9, 6:9] = -self.I_bar_inv @ (self.b * np.outer(d, d))
        A[6:9, 9:12] = self.I_bar_inv * b_w
        B[6:9] = -self.I_bar_inv
        A[9:12, 9:12] = -np.eye(3) * b_w / self.I_w
        B[9:12] = np.eye(3) / self.I_w
        if self.wheel_equation == "exact":
            A[9:12] -= A[6:9]
            B[9:12] -= B[6:9]
        return A, B
