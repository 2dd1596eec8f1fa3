"""The ETH momentum-form model of the Cubli (Muehlebach and D'Andrea, as restated by Mirante et al., seed 001,
(6)-(10) and (46)), numpy only: a second analytic model, independent of Bobrow's Lagrange equations.

State ``x = (g, p_wh, p_ww)`` (9 numbers), all in the body frame {B}:

``g``     gravity in the body frame. Sign convention of the Lagrangian (6), L = ... + m' g: the potential is
          V = -m' g, so ``g`` points *down* (|g| = 9.81, g = (0, 0, -g) when the body frame is aligned with the
          world, the seed's g_0 of 4.5.1). In our quaternion (body -> world) g = -g R(q)' e_z.
``p_wh``  = Theta_0 w_h + Theta_w w_w, the total angular momentum about the pivot (8).
``p_ww``  = Theta_w (w_h + w_w), the wheels' axial angular momentum (8).

with Theta_0 = I_bar + I_w 1 the total inertia about the pivot (Bobrow's I_c-bar (4.86) plus the wheels' axial
inertia), Theta_w = I_w 1, Theta_0-hat = Theta_0 - Theta_w = I_bar, m = m_c r_c (mass times the centre of mass,
body frame), w_h the body rate and w_w the wheel rates *relative to the body* (our ``qvel[3:6]``).

Equations of motion (9)::

    w_h    = Theta_0-hat^-1 (p_wh - p_ww)
    g'     = -w_h x g
    p_wh'  = -w_h x p_wh + m x g
    p_ww'  = T

``T`` is the torque the motors apply to the wheels, i.e. exactly our ``ctrl`` (torque on wheel i about body
axis i; the reaction acts on the structure): no sign change. (Seed (46) prints ``-w_h x g`` in the p_wh line;
its MATLAB code and (9) have ``-w_h x p_wh``, used here.) Frictionless, as in the seed.
"""

from __future__ import annotations

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.integrate import rk4_step
from cubli_mj.robots.cubli.conventions import DIAGONAL
from cubli_mj.robots.cubli.plant import CubliPlant


class CubliETH:
    """The momentum-form model (9) with the Cubli's constants from :class:`CubliPlant`."""

    def __init__(self, plant: CubliPlant):
        p = plant
        self.plant = plant
        self.Theta_hat = np.full((3, 3), p.I_bar_xy) + np.eye(3) * (p.I_bar_xx - p.I_bar_xy)  # I_bar (4.86)
        self.Theta_hat_inv = np.linalg.inv(self.Theta_hat)
        self.I_w = float(p.I_w)
        self.Theta_w = self.I_w * np.eye(3)
        self.Theta_0 = self.Theta_hat + self.Theta_w
        self.m = p.m_c * p.r_c * DIAGONAL  # m_c r_c, body frame
        self.g = float(p.g)

    # --- conversions -------------------------------------------------------------------------------------
    def gravity_body(self, q) -> np.ndarray:
        """g in the body frame for a quaternion (body -> world): -g R(q)' e_z."""
        return -self.g * (quat.to_matrix(q).T @ np.array([0.0, 0.0, 1.0]))

    def from_bobrow(self, q, omega, omega_w) -> np.ndarray:
        """(g, p_wh, p_ww) from Bobrow's (q, omega, omega_w) (wheel rates relative to the body)."""
        omega = np.asarray(omega, dtype=float)
        omega_w = np.asarray(omega_w, dtype=float)
        g = self.gravity_body(q)
        p_wh = self.Theta_0 @ omega + self.I_w * omega_w
        p_ww = self.I_w * (omega + omega_w)
        return np.concatenate([g, p_wh, p_ww])

    def body_rate(self, x) -> np.ndarray:
        """w_h = Theta_0-hat^-1 (p_wh - p_ww)."""
        x = np.asarray(x, dtype=float)
        return self.Theta_hat_inv @ (x[3:6] - x[6:9])

    def to_bobrow(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(omega, omega_w) from (g, p_wh, p_ww). The attitude is not in the state (g fixes it up to a yaw
        about the vertical), so only the rates come back; :meth:`tilt_quaternion` gives one attitude with g."""
        w = self.body_rate(x)
        return w, np.asarray(x[6:9], dtype=float) / self.I_w - w

    def tilt_quaternion(self, x) -> np.ndarray:
        """The attitude of zero yaw (smallest rotation from the identity) whose gravity is x[0:3]."""
        up = -np.asarray(x[0:3], dtype=float)
        up = up / np.linalg.norm(up)
        # R(q)' e_z = up  <=>  R(q) up = e_z: rotate the body vector ``up`` onto e_z
        z = np.array([0.0, 0.0, 1.0])
        axis = np.cross(up, z)
        s, c = np.linalg.norm(axis), float(up @ z)
        if s < 1e-15:
            return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
        return quat.from_axis_angle(axis / s, float(np.arctan2(s, c)))

    # --- dynamics --------------------------------------------------------------------------------------
    def derivative(self, x, T) -> np.ndarray:
        """x' of (9) for motor torques ``T`` on the wheels."""
        x = np.asarray(x, dtype=float)
        g, p_wh = x[0:3], x[3:6]
        w = self.body_rate(x)
        return np.concatenate([-np.cross(w, g), -np.cross(w, p_wh) + np.cross(self.m, g),
                               np.asarray(T, dtype=float)])

    def accelerations(self, q, omega, omega_w, tau) -> tuple[np.ndarray, np.ndarray]:
        """(omega_dot, omega_w_dot) implied by (9), comparable with :meth:`CubliAnalytic.accelerations`:
        omega_dot = Theta_0-hat^-1 (p_wh' - p_ww') + ... differentiated through the conversions."""
        x = self.from_bobrow(q, omega, omega_w)
        dx = self.derivative(x, tau)
        omega_dot = self.Theta_hat_inv @ (dx[3:6] - dx[6:9])
        omega_w_dot = dx[6:9] / self.I_w - omega_dot
        return omega_dot, omega_w_dot

    def simulate(self, x0, dt: float, steps: int, torque=None) -> np.ndarray:
        """Fixed-step RK4 of (9); ``torque(t, x)`` held over each step. Returns (steps+1, 9)."""
        out = np.empty((steps + 1, 9))
        x = np.array(x0, dtype=float)
        out[0] = x
        for k in range(steps):
            T = np.zeros(3) if torque is None else np.asarray(torque(k * dt, x), dtype=float)
            x = rk4_step(self.derivative, x, T, dt)
            out[k + 1] = x
        return out

    def conserved_vertical_momentum(self, x) -> float:
        """p_wh' g (11): conserved whatever T."""
        return float(np.asarray(x[3:6]) @ np.asarray(x[0:3]))
