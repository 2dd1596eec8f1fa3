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

:meth:`KugleAnalytic.accelerations` solves (5.90) as printed (LAPACK). The controllers' evaluation,
:func:`control_affine_terms` (f and g of (5.98), as :meth:`KugleAnalytic.control_affine` returns them), solves the
same equations in plain arithmetic on the entries, elementwise (``cubli_mj/elementwise.py``), so that a fleet
evaluates it for all its runs at once: with E = Phi(q)[:, 1:], whose columns are orthogonal to q, every quaternion
acceleration is qdd = q rho / |q|^2 + E w, and rho = q.qdd is the row (5.88); the rows H~ M chidd = H~ (Q tau - h)
(H~ = blkdiag(I_2, E^T), (5.79)) become N u = T^T (Q tau - h - M c) in u = [xdd, ydd, w], with
T = blkdiag(I_2, E), c = [0, 0, q rho / |q|^2] and N = T^T M T. N is symmetric positive definite (the kinetic
energy on the velocities that keep |q| constant), so its LDL^T factorization needs no pivoting.
"""

from __future__ import annotations

import math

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


def upright_state(dx=None) -> np.ndarray:
    """The upright rest state (J.1) plus ``dx`` (12,) in the tangent coordinates x, y, q1..q3, xd, yd, qd1..qd3,
    kept on the unit sphere: q0 = sqrt(1 - |q_vec|^2), qd0 = -q_vec . qd_vec / q0 (so that q.qd = 0); dx's q0 and
    qd0 entries are overwritten. The points of the finite-difference linearizations of the MuJoCo models."""
    x = np.zeros(12)
    x[2] = 1.0
    if dx is not None:
        x += dx
        x[2] = math.sqrt(1.0 - float(x[3:6] @ x[3:6]))
        x[8] = -float(x[3:6] @ x[9:12]) / x[2]
    return x


def phi(q) -> np.ndarray:
    """Phi(q) (H.15): q o p = Phi(q) p."""
    q0, q1, q2, q3 = q
    return np.array([[q0, -q1, -q2, -q3], [q1, q0, -q3, q2], [q2, q3, q0, -q1], [q3, -q2, q1, q0]])


def quaternion_product(a, b) -> tuple:
    """a o b = Phi(a) b (H.15), elementwise: each entry of ``a`` and ``b`` a float or an array."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 + a2 * b0 + a3 * b1 - a1 * b3, a0 * b3 + a3 * b0 + a1 * b2 - a2 * b1)


def pure_product(q, v) -> tuple:
    """q o [0, v] = Phi(q) [0; v] (H.15) for a 3-vector v, elementwise."""
    q0, q1, q2, q3 = q
    v1, v2, v3 = v
    return (-q1 * v1 - q2 * v2 - q3 * v3, q0 * v1 + q2 * v3 - q3 * v2,
            q0 * v2 + q3 * v1 - q1 * v3, q0 * v3 + q1 * v2 - q2 * v1)


def conjugate_product_vector(a, b) -> tuple:
    """vee(a* o b) = [0 I_3] Phi(a)^T b (H.15), the vector part, elementwise."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0 * b1 - a1 * b0 - a2 * b3 + a3 * b2, a0 * b2 - a2 * b0 - a3 * b1 + a1 * b3,
            a0 * b3 - a3 * b0 - a1 * b2 + a2 * b1)


def solve_positive_definite(A, columns) -> list:
    """The solutions x of A x = b for each b of ``columns``, A symmetric positive definite and given by its lower
    triangle (row i holds A[i][0..i]), factorized A = L D L^T without pivoting; elementwise (each entry a float or
    an array)."""
    n = len(A)
    L = [[] for _ in range(n)]  # the strict lower triangle of L, row by row
    d = []
    for i in range(n):
        for j in range(i + 1):
            s = A[i][j]
            for k in range(j):
                s = s - L[i][k] * d[k] * L[j][k]
            if j < i:
                L[i].append(s / d[j])
            else:
                d.append(s)
    solutions = []
    for b in columns:
        y = list(b)
        for i in range(n):
            for k in range(i):
                y[i] = y[i] - L[i][k] * y[k]
        y = [y[i] / d[i] for i in range(n)]
        for i in reversed(range(n)):
            for k in range(i + 1, n):
                y[i] = y[i] - L[k][i] * y[k]
        solutions.append(y)
    return solutions


def control_affine_terms(chi, dchi, p, beta: float = 0.0, equations=None) -> tuple[list, list]:
    """(f, g) with chidd = f + g tau (5.98) at (chi, chid) for the constants ``p``: f as 6 entries, g as 6 rows of
    3; elementwise, so each entry of ``chi`` and ``dchi`` may be a float or an (N,) array of states (then so is
    each entry of f and g). The reduced system (5.90) solved in the tangent coordinates of the module docstring.
    ``equations(chi, dchi, p) -> (M, h, Q)``: the unconstrained terms (default the thesis's generated ones;
    exact_analytic.py passes its own)."""
    q0, q1, q2, q3 = q = chi[2:6]
    dq = dchi[2:6]
    M, h, Q = (gen.equations_of_motion if equations is None else equations)(chi, dchi, p)
    E = ((-q1, q0, q3, -q2), (-q2, -q3, q0, q1), (-q3, q2, -q1, q0))  # the columns of Phi(q)[:, 1:] (H.15)

    def tangent(v):  # E^T v
        return [e[0] * v[0] + e[1] * v[1] + e[2] * v[2] + e[3] * v[3] for e in E]

    qq = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
    rho = -(dq[0] * dq[0] + dq[1] * dq[1] + dq[2] * dq[2] + dq[3] * dq[3]) \
        - beta * (q0 * dq[0] + q1 * dq[1] + q2 * dq[2] + q3 * dq[3]) - 0.5 * beta * beta * (qq - 1.0)  # (5.88)
    c = [rho * v / qq for v in q]  # the quaternion part of c
    ME = [tangent(row[2:6]) for row in M]  # (M T)'s last three columns, by rows
    EME = [tangent((ME[2][k], ME[3][k], ME[4][k], ME[5][k])) for k in range(3)]  # E^T M_qq E, by columns
    N = [[M[0][0]], [M[1][0], M[1][1]], *([ME[0][k], ME[1][k], *EME[k][:k + 1]] for k in range(3))]  # lower triangle
    # the right-hand sides -h - M c (for f) and the columns of Q (for g), projected by T^T
    free = [-h[i] - (row[2] * c[0] + row[3] * c[1] + row[4] * c[2] + row[5] * c[3]) for i, row in enumerate(M)]
    columns = [free, *([row[j] for row in Q] for j in range(3))]
    u_f, *u_g = solve_positive_definite(N, [[b[0], b[1], *tangent(b[2:6])] for b in columns])

    def quaternion_part(u):  # E w
        return [E[0][j] * u[2] + E[1][j] * u[3] + E[2][j] * u[4] for j in range(4)]

    f = [u_f[0], u_f[1], *(e + v for e, v in zip(quaternion_part(u_f), c))]
    g_columns = [[u[0], u[1], *quaternion_part(u)] for u in u_g]
    return f, [[column[i] for column in g_columns] for i in range(6)]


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

    #: the generated module of the unconstrained terms (5.69): a subclass with other equations (exact_analytic.py)
    #: names its own and inherits the constraint, the solves and the integration
    generated = gen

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
        M, h, Q = (np.asarray(a, dtype=float) for a in self.generated.equations_of_motion(chi, dchi, self.p))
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
        """(f, g) with chidd = f + g tau (5.98): f (6,), g (6 x 3), from :meth:`control_affine_terms`."""
        f, g = self.control_affine_terms(np.asarray(x, dtype=float).tolist())
        return np.array(f), np.array(g)

    def control_affine_terms(self, x) -> tuple[list, list]:
        """:func:`control_affine_terms` at the state ``x`` (5.97), a sequence of its 12 entries (floats, or (N,)
        arrays for N states: elementwise)."""
        return control_affine_terms(x[0:6], x[6:12], self.p, self.beta,
                                    equations=self.generated.equations_of_motion)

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
