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

Written elementwise (``cubli_mj/elementwise.py``): only ``+ - * /`` on its inputs, so the same code runs on one
state of plain floats in the control callback and on a fleet's arrays of states (each variable an (N,) array).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from cubli_mj.robots.cubli.conventions import DIAGONAL
from cubli_mj.robots.cubli.plant import CubliPlant


@dataclass(frozen=True)
class BacksteppingGains:
    alpha: float = 15.0
    beta: float = 18.0
    gamma: float = 12.0
    delta: float = 1e-4

    def as_dict(self) -> dict:
        return asdict(self)


def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


class Backstepping:
    """T of (47)-(48) from MuJoCo's qpos/qvel; returns three plain floats (or three (N,) arrays for a fleet's
    transposed states).

    Written out in scalars (it runs in the 1 kHz control callback): with K1..K4 expanded, the three products with
    Theta_0-hat collect into one,

        T = (1 + beta gamma + delta) m x g + beta m x (g x w_h) + p_wh x w_h + gamma (p_wh - p_ww)
            + alpha Theta_0-hat (m x g + p_wh_perp x w_h + gamma p_wh_perp),

    since K3 p_wh = gamma (p_wh + alpha Theta_0-hat p_wh_perp) and skew(m) skew(g) w_h = m x (g x w_h).
    (tests/test_cubli_backstepping.py checks it against the matrix form K1..K4 of the seed.)
    """

    name = "backstepping"
    elementwise = True

    def __init__(self, plant: CubliPlant, gains: BacksteppingGains = BacksteppingGains()):
        self.plant = plant
        self.gains = gains
        theta = np.full((3, 3), plant.I_bar_xy) + np.eye(3) * (plant.I_bar_xx - plant.I_bar_xy)
        self._theta = [tuple(float(v) for v in row) for row in theta]
        self._theta_inv = [tuple(float(v) for v in row) for row in np.linalg.inv(theta)]
        self.I_w = float(plant.I_w)
        self.m = tuple(float(v) for v in plant.m_c * plant.r_c * DIAGONAL)
        self.g = float(plant.g)

    def reset(self) -> None:
        pass

    def state(self, qpos, qvel):
        """(g, p_wh, p_ww) from the Cubli's qpos/qvel, as tuples of floats (or of arrays)."""
        q0, q1, q2, q3 = qpos[0], qpos[1], qpos[2], qpos[3]
        n2 = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
        # third row of R(q) (body -> world) = the world vertical in the body frame; g points down
        k = -self.g / n2
        g = (k * 2.0 * (q1 * q3 - q0 * q2), k * 2.0 * (q2 * q3 + q0 * q1), k * (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3))
        w0, w1, w2 = qvel[0], qvel[1], qvel[2]
        iw = self.I_w
        p_ww = (iw * (w0 + qvel[3]), iw * (w1 + qvel[4]), iw * (w2 + qvel[5]))
        t = self._theta
        p_wh = tuple(t[i][0] * w0 + t[i][1] * w1 + t[i][2] * w2 + p_ww[i] for i in range(3))
        return g, p_wh, p_ww

    def torque(self, g, p_wh, p_ww):
        """T of (47)-(48) on the momentum state (see the class docstring), a tuple of floats (or of arrays)."""
        a, b, c, d = self.gains.alpha, self.gains.beta, self.gains.gamma, self.gains.delta
        ti = self._theta_inv
        e0, e1, e2 = p_wh[0] - p_ww[0], p_wh[1] - p_ww[1], p_wh[2] - p_ww[2]
        wh = [ti[i][0] * e0 + ti[i][1] * e1 + ti[i][2] * e2 for i in range(3)]
        g0, g1, g2 = g
        s = (p_wh[0] * g0 + p_wh[1] * g1 + p_wh[2] * g2) / (g0 * g0 + g1 * g1 + g2 * g2)
        pp = (p_wh[0] - s * g0, p_wh[1] - s * g1, p_wh[2] - s * g2)  # p_wh normal to gravity
        m0, m1, m2 = self.m
        mg = _cross(m0, m1, m2, g0, g1, g2)
        m_gw = _cross(m0, m1, m2, *_cross(g0, g1, g2, *wh))
        pw = _cross(*p_wh, *wh)
        ppw = _cross(*pp, *wh)
        v = [mg[i] + ppw[i] + c * pp[i] for i in range(3)]
        t = self._theta
        k1 = 1.0 + b * c + d
        return tuple(k1 * mg[i] + b * m_gw[i] + pw[i] + c * (p_wh[i] - p_ww[i])
                     + a * (t[i][0] * v[0] + t[i][1] * v[1] + t[i][2] * v[2]) for i in range(3))

    def __call__(self, t, qpos, qvel):
        return list(self.torque(*self.state(qpos, qvel)))
