"""The ETH backstepping controller of the Cubli (Muehlebach and D'Andrea; Mirante et al., seed 001, (36)-(37) and
(47)-(48)), on the momentum state (g, p_wh, p_ww) of :mod:`cubli_mj.robots.cubli.eth_model`::

    T  = K1 m~ g + K2 w_h + K3 p_wh - K4 p_ww
    K1 = (1 + beta gamma + delta) 1 + alpha Theta_0-hat
    K2 = alpha Theta_0-hat p~_wh_perp + beta m~ g~ + p~_wh
    K3 = gamma (1 + alpha Theta_0-hat (1 - g g' / |g|^2))
    K4 = gamma 1

with ~ the cross-product matrix, p_wh_perp = p_wh - (p_wh' g) g / |g|^2 the momentum normal to gravity,
w_h = Theta_0-hat^-1 (p_wh - p_ww), and g the gravity vector in the body frame pointing down (the Lagrangian
(6), V = -m' g). Theta_0-hat = Theta_0 - Theta_w is the seed MATLAB's ``teta_0_matrix`` (it is the matrix that
also gives w_h there), i.e. Bobrow's I_bar (4.86). T is the torque on the wheels (p_ww' = T), which is our ctrl
(torque on wheel i about body axis i) with the same sign.

The controller reads MuJoCo's Cubli layout (qpos = [q (body -> world, scalar first), theta_w], qvel = [omega
body frame, wheel rates relative to the body]) and converts it to (g, p_wh, p_ww) itself. The model constants
(m, Theta_0-hat, I_w) are the plant's, as in the seed ("the controller uses exactly the mass modelled").
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.robots.cubli.scenarios import DIAGONAL


@dataclass(frozen=True)
class BacksteppingGains:
    alpha: float = 15.0
    beta: float = 18.0
    gamma: float = 12.0
    delta: float = 1e-4

    def as_dict(self) -> dict:
        return asdict(self)


def skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class Backstepping:
    """T of (47)-(48) from MuJoCo's qpos/qvel; returns three plain floats."""

    name = "backstepping"

    def __init__(self, plant: CubliPlant, gains: BacksteppingGains = BacksteppingGains()):
        self.plant = plant
        self.gains = gains
        p = plant
        self.Theta_hat = np.full((3, 3), p.I_bar_xy) + np.eye(3) * (p.I_bar_xx - p.I_bar_xy)
        self.Theta_hat_inv = np.linalg.inv(self.Theta_hat)
        self.I_w = float(p.I_w)
        self.m = p.m_c * p.r_c * DIAGONAL
        self.m_skew = skew(self.m)
        self.g = float(p.g)
        a, b, c, d = gains.alpha, gains.beta, gains.gamma, gains.delta
        self.K1 = (1.0 + b * c + d) * np.eye(3) + a * self.Theta_hat

    def reset(self) -> None:
        pass

    def state(self, qpos, qvel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(g, p_wh, p_ww) from the Cubli's qpos/qvel."""
        q0, q1, q2, q3 = qpos[0], qpos[1], qpos[2], qpos[3]
        n2 = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
        # third row of R(q) (body -> world) = the world vertical in the body frame
        up = np.array([2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3]) / n2
        g = -self.g * up
        w = np.array(qvel[0:3], dtype=float)
        ww = np.array(qvel[3:6], dtype=float)
        p_ww = self.I_w * (w + ww)
        p_wh = self.Theta_hat @ w + p_ww
        return g, p_wh, p_ww

    def torque(self, g, p_wh, p_ww) -> np.ndarray:
        """T of (47)-(48) on the momentum state."""
        a, b, c = self.gains.alpha, self.gains.beta, self.gains.gamma
        w_h = self.Theta_hat_inv @ (p_wh - p_ww)
        gg = float(g @ g)
        p_perp = p_wh - (float(p_wh @ g) / gg) * g
        K2 = a * self.Theta_hat @ skew(p_perp) + b * self.m_skew @ skew(g) + skew(p_wh)
        K3 = c * (np.eye(3) + a * self.Theta_hat @ (np.eye(3) - np.outer(g, g) / gg))
        return self.K1 @ (self.m_skew @ g) + K2 @ w_h + K3 @ p_wh - c * p_ww

    def __call__(self, t, qpos, qvel):
        return self.torque(*self.state(qpos, qvel)).tolist()
