"""Balancing the Cubli on an edge with wheel 3 (issue 14, item 3): an LQR on the edge reduction's state
x = (phi, phi_dot, theta_dot_3) (``cubli_mj/robots/cubli_contact/analytic.py``), tau_3 = -K x, wheels 1 and 2 idle.

It reads the pivot model's layout as every Cubli controller does (``qpos = [q_w, q_x, q_y, q_z, theta_1..3]``,
``qvel = [omega_x, omega_y, omega_z, omega_1..3]``): phi from where gravity points in the body frame
(:func:`~cubli_mj.robots.cubli_contact.analytic.phi_of`), phi_dot = omega_z (the body rate about the edge, e_3),
theta_dot_3 = omega_3.

Weights by Bryson's rule (each state's and the input's largest acceptable value on the diagonal, squared and
inverted), from what the edge start and the hardware allow:

* phi: 5 deg, the start this controller is run from (``cubli-mj simulate cubli-contact --controller edge-lqr``);
* phi_dot: 1 rad/s, about what a release from 5 deg reaches at the pole's rate (8.55 rad/s x 0.087 rad = 0.75 rad/s);
* theta_dot_3: 300 rad/s, under half the motor's 703 rad/s no-load speed (its torque falls to zero there);
* tau_3: 0.5 N m, the motor's torque limit (``[motor] torque_limit``).

Gains and the closed loop's poles are in docs/cubli-contact.md.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from cubli_mj.controllers.linear_quadratic import lqr_gain
from cubli_mj.robots.cubli_contact.analytic import EdgeModel, phi_of

#: Bryson's rule's largest acceptable values (module docstring): phi [rad], phi_dot [rad/s], theta_dot_3 [rad/s]
STATE_SCALES = (math.radians(5.0), 1.0, 300.0)
#: and of tau_3 [N m]
TORQUE_SCALE = 0.5


def edge_weights() -> tuple[np.ndarray, np.ndarray]:
    """(Q, R) of Bryson's rule (module docstring)."""
    Q = np.diag([1.0 / s ** 2 for s in STATE_SCALES])
    R = np.array([[1.0 / TORQUE_SCALE ** 2]])
    return Q, R


def edge_gain(model: EdgeModel, Q=None, R=None) -> np.ndarray:
    """K (3,) of the continuous LQR on the edge's linearization (``EdgeModel.linearization``), the friction left
    out (the motor's torque overcomes it)."""
    Q0, R0 = edge_weights()
    A, B = model.linearization()
    return lqr_gain(A, B, Q0 if Q is None else Q, R0 if R is None else R)[0]


def closed_loop_poles(model: EdgeModel, K) -> np.ndarray:
    """The eigenvalues of A - B K."""
    A, B = model.linearization()
    return np.linalg.eigvals(A - B @ np.reshape(K, (1, 3)))


@dataclass(frozen=True)
class EdgeGains:
    """K = (k_phi [N m/rad], k_phi_dot [N m s/rad], k_wheel [N m s/rad]) of tau_3 = -K x."""

    k_phi: float
    k_phi_dot: float
    k_wheel: float

    def as_dict(self) -> dict:
        return asdict(self)


class EdgeLQR:
    """tau = (0, 0, -K (phi, phi_dot, theta_dot_3)); plain floats, one state at a time."""

    elementwise = False

    def __init__(self, model: EdgeModel, K=None):
        self.name = "edge-lqr"
        self.model = model
        self.K = tuple(float(k) for k in (edge_gain(model) if K is None else K))
        self.gains = EdgeGains(*self.K)
        self._tau = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        self._tau[:] = [0.0, 0.0, 0.0]

    def __call__(self, t, qpos, qvel):
        k1, k2, k3 = self.K
        tau = self._tau
        tau[2] = -(k1 * phi_of(qpos) + k2 * qvel[2] + k3 * qvel[5])
        return tau
