"""Jespersen's quaternion model of the Kugle ballbot (thesis Ch. 5), numpy only, with a fixed-step RK4.

The unconstrained Euler-Lagrange terms M, c, G, D, Q of (5.69) are generated from the energies by
``scripts/derive_kugle_model.py`` into :mod:`cubli_mj.robots.kugle.model_generated` (never edit that file;
regenerate it). This module adds what the thesis does by hand: the quaternion's unit-norm constraint (5.70)-(5.90)
and the integration. It shares only the parameter numbers (through :class:`KuglePlant`) with the MuJoCo model.

State and input (5.97)
----------------------
``x = [x, y, q0, q1, q2, q3, xd, yd, qd0, qd1, qd2, qd3]`` (12,), i.e. ``x = [chi, chid]`` with
``chi = [x, y, q]`` (5.14):

=========  ======  ====================================================================================
index      symbol  meaning
=========  ======  ====================================================================================
0, 1       x, y    ball centre in the inertial frame {I} [m] (the ball rolls without slip or yaw (4.5)/(4.6))
2..5       q       ^K_B q, the body's attitude, scalar first, rotating body vectors into {K} = {I} axes
6, 7       xd, yd  ball centre velocity [m/s]
8..11      qd      ^K_B qd, the quaternion's time derivative [1/s]; ^B omega_{B<-I} = 2 vee(q* o qd) (H.51)
=========  ======  ====================================================================================

``tau = [tau_0, tau_1, tau_2]``: the output-shaft torques of motors i = 0, 1, 2 (``wheel_1..3``, ``motor_1..3``)
[N m], positive along the shaft axes a_i of :mod:`~cubli_mj.robots.kugle.plant` (the reaction acts on the
body). :meth:`KugleAnalytic.state` builds a state from a body angular velocity, which keeps q.qd = 0.

The constraint
--------------
The six equations M chidd + h = Q tau (h = c + G + D) hold with an unknown multiplier on the quaternion rows,
-H_q^T lambda, H_q^T = [0, 0, 2 q] (5.73)/(5.74). Pre-multiplying by H~ = blkdiag(I_2, [0 I_3] Phi(q)^T) (5.79)
keeps the vector part of q* o (quaternion rows), which annihilates 2 q, and the sixth row is the regularized
second derivative of h_q = q.q - 1 (5.87)/(5.88)::

    [ H~ M ]          [ H~ (Q tau - h)                                          ]
    [ q^T  ]  chidd = [ -qd.qd - beta q.qd - 1/2 beta^2 (q.q - 1)                ]      (5.90)-(5.96)

(the q^T row acts on the quaternion part of chidd). ``beta = 0`` (the default, as in the thesis's controllers
and its linearization) keeps q.q - 1 and q.qd constant up to the integrator's error; ``beta > 0`` makes them
decay (Baumgarte). The thesis gives no value of beta.
"""

from __future__ import annotations

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.integrate import rk4_step
from cubli_mj.robots.kugle import model_generated as gen
from cubli_mj.robots.kugle.plant import KuglePlant

#: Indices into the state (5.97).
POS = slice(0, 2)
QUAT = slice(2, 6)
CHI = slice(0, 6)
VEL = slice(6, 8)
DQUAT = slice(8, 12)
DCHI = slice(6, 12)
STATE_NAMES = ("x", "y", "q0", "q1", "q2", "q3", "xd", "yd", "qd0", "qd1", "qd2", "qd3")


def phi(q) -> np.ndarray:
    """Phi(q) (H.15): q o p = Phi(q) p."""
    q0, q1, q2, q3 = q
    return np.array([[q0, -q1, -q2, -q3], [q1, q0, -q3, q2], [q2, q3, q0, -q1], [q3, -q2, q1, q0]])


def projection(q) -> np.ndarray:
    """H~(q) (5.79), 5 x 6: rows x, y unchanged, then the vector part of q* o (quaternion rows)."""
    H = np.zeros((5, 6))
    H[0, 0] = H[1, 1] = 1.0
    H[2:, 2:] = phi(q).T[1:]
    return H


def parameter_tuple(plant: KuglePlant) -> tuple:
    """The constants in the order of :data:`model_generated.PARAMETERS`."""
    J, p, W = plant.J_b, plant.p_COM, plant.W
    values = {
        "g": plant.g, "r_k": plant.r_k, "M_k": plant.M_k, "J_k": plant.J_k, "M_b": plant.M_b,
        "p_x": p[0], "p_y": p[1], "p_z": p[2],
        "J_xx": J[0, 0], "J_yy": J[1, 1], "J_zz": J[2, 2], "J_xy": J[0, 1], "J_xz": J[0, 2], "J_yz": J[1, 2],
        "J_w": plant.J_w,
        **{f"W_{i}{j}": W[i, j] for i in range(3) for j in range(3)},
        "B_vk": plant.B_vk, "B_vm": plant.B_vm, "B_vb": plant.B_vb,
    }
    return tuple(float(values[name]) for name in gen.PARAMETERS)


class KugleAnalytic:
    """The thesis's equations of motion (5.91)-(5.99) for a :class:`KuglePlant` (module docstring).

    ``beta``: the Baumgarte gain of (5.87)/(5.88) [1/s]. Friction is the plant's B_vk, B_vm, B_vb (5.61)-(5.68).
    """

    def __init__(self, plant: KuglePlant, beta: float = 0.0):
        if not beta >= 0.0:
            raise ValueError(f"beta must be >= 0, got {beta!r}")
        self.plant = plant
        self.beta = float(beta)
        self.p = parameter_tuple(plant)

    # --- states -------------------------------------------------------------------------------------------

    @staticmethod
    def state(position=(0.0, 0.0), q=(1.0, 0.0, 0.0, 0.0), velocity=(0.0, 0.0), omega=(0.0, 0.0, 0.0)) -> np.ndarray:
        """A state (5.97) from the ball position and velocity, the attitude (normalized here) and the body's
        angular velocity ^B omega in the body frame: qd = 1/2 q o [0, omega] (H.49)."""
        q = np.asarray(q, dtype=float)
        q = q / np.linalg.norm(q)
        qd = 0.5 * quat.multiply(q, np.concatenate([[0.0], np.asarray(omega, dtype=float)]))
        return np.concatenate([np.asarray(position, dtype=float), q, np.asarray(velocity, dtype=float), qd])

    @staticmethod
    def body_angular_velocity(x) -> np.ndarray:
        """^B omega_{B<-I} = 2 vee(q* o qd) (H.51) [rad/s]."""
        return 2.0 * (phi(x[QUAT]).T @ x[DQUAT])[1:]

    # --- the unconstrained terms (generated) ---------------------------------------------------------------

    def mass_matrix(self, chi) -> np.ndarray:
        """M(chi) of (5.46), 6 x 6, symmetric, before the constraint."""
        return gen.mass_matrix(chi, self.p)

    def reduced_mass_matrix(self, chi) -> np.ndarray:
        """M~(chi) = [H~ M; [0, 0, q^T]] (5.92), 6 x 6."""
        q = np.asarray(chi[2:6], dtype=float)
        return np.vstack([projection(q) @ gen.mass_matrix(chi, self.p), np.concatenate([[0.0, 0.0], q])])

    def input_matrix(self, chi) -> np.ndarray:
        """Q(chi) = J_tau^T (5.56)/(5.57), 6 x 3."""
        return gen.input_matrix(chi, self.p)

    def wheel_rates(self, x) -> np.ndarray:
        """theta_dot (4.35), the wheels' rates relative to the body [rad/s]."""
        return gen.wheel_rates(x[CHI], x[DCHI], self.p)

    # --- dynamics ------------------------------------------------------------------------------------------

    def _reduced(self, x):
        chi, dchi = x[CHI], x[DCHI]
        q, dq = chi[2:6], dchi[2:6]
        M, h, Q = gen.equations_of_motion(chi, dchi, self.p)
        H = projection(q)
        M_t = np.empty((6, 6))
        M_t[:5] = H @ M
        M_t[5, :2] = 0.0
        M_t[5, 2:] = q
        b = self.beta
        row = -(dq @ dq) - b * (q @ dq) - 0.5 * b * b * (q @ q - 1.0)  # (5.88)
        return M_t, H @ h, H @ Q, row

    def accelerations(self, x, tau=None) -> np.ndarray:
        """chidd (5.98) at the state ``x`` under the motor torques ``tau`` (default zero)."""
        M_t, h_t, Q_t, row = self._reduced(np.asarray(x, dtype=float))
        rhs = np.empty(6)
        rhs[:5] = -h_t if tau is None else Q_t @ np.asarray(tau, dtype=float) - h_t
        rhs[5] = row
        return np.linalg.solve(M_t, rhs)

    def control_affine(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(f, g) with chidd = f + g tau (5.98): f (6,), g (6 x 3)."""
        M_t, h_t, Q_t, row = self._reduced(np.asarray(x, dtype=float))
        rhs = np.zeros((6, 4))
        rhs[:5, 0] = -h_t
        rhs[5, 0] = row
        rhs[:5, 1:] = Q_t
        sol = np.linalg.solve(M_t, rhs)
        return sol[:, 0], sol[:, 1:]

    def derivative(self, x, tau=None) -> np.ndarray:
        """x_dot = [chid; chidd] (5.99)."""
        x = np.asarray(x, dtype=float)
        return np.concatenate([x[DCHI], self.accelerations(x, tau)])

    def simulate(self, x0, dt: float, steps: int, torque=None) -> np.ndarray:
        """Fixed-step RK4 from ``x0``; ``torque(t, x)`` (default zero) is held over each step (a zero-order hold).
        The quaternion is NOT renormalized: the constraint row (5.88) keeps it on the unit sphere. Returns
        (steps + 1, 12)."""
        out = np.empty((steps + 1, 12))
        x = np.array(x0, dtype=float)
        out[0] = x
        for k in range(steps):
            tau = None if torque is None else np.asarray(torque(k * dt, x), dtype=float)
            x = rk4_step(self.derivative, x, tau, dt)
            out[k + 1] = x
        return out

    # --- invariants and linearization -----------------------------------------------------------------------

    def kinetic_energy(self, x) -> float:
        return float(gen.kinetic_energy(x[CHI], x[DCHI], self.p))

    def potential_energy(self, x) -> float:
        return float(gen.potential_energy(x[CHI], self.p))

    def energy(self, x) -> float:
        """E = T + V (5.43), conserved without input and friction."""
        return self.kinetic_energy(x) + self.potential_energy(x)

    def linearize(self, x0=None, tau0=None, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of x_dot = f(x) + g(x) tau at (x0, tau0) by central differences in each state element and
        input, as the thesis's (J.2)-(J.5) does (its perturbations leave the unit sphere, as these do). Defaults:
        upright at rest, zero torque (J.1)."""
        x0 = self.state() if x0 is None else np.asarray(x0, dtype=float)
        tau0 = np.zeros(3) if tau0 is None else np.asarray(tau0, dtype=float)
        A = np.empty((12, 12))
        B = np.empty((12, 3))
        for j in range(12):
            d = np.zeros(12)
            d[j] = h
            A[:, j] = (self.derivative(x0 + d, tau0) - self.derivative(x0 - d, tau0)) / (2.0 * h)
        for j in range(3):
            d = np.zeros(3)
            d[j] = h
            B[:, j] = (self.derivative(x0, tau0 + d) - self.derivative(x0, tau0 - d)) / (2.0 * h)
        return A, B
