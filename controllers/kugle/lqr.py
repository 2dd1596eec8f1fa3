"""Jespersen's balance LQR (thesis App. P) and the cascaded velocity LQR (Ch. 14, App. Q, App. R) for the Kugle.

Both read the analytic model's state (5.97) ``x = [x, y, q0..q3, xd, yd, qd0..qd3]``
(:mod:`cubli_mj.robots.kugle.analytic`) and return the motor torques tau_0..2 [N m], clipped to the plant's
``tau_limit`` (1.6 N m, App. O.2), like :class:`controllers.kugle.smc.SlidingModeController`. The gains are
computed here, by :func:`controllers.linear_quadratic.lqr_gain` (the continuous CARE (P.31)-(P.32); the thesis
does not discretize for the 200 Hz loop), from the numerical linearization of :class:`KugleAnalytic`.

Balance LQR (App. P)
--------------------
Error state (P.3), body frame:  x_e = [vee(q_e), omega_e],  q_e = q_ref* o q (sign flipped for the shortest
rotation as in §8.1.1), omega_e = 2 vee(q* o qd) - omega_ref (P.2).
Model (P.24)/(P.25) at q_ref = [1, 0, 0, 0], omega_ref = 0 (P.11), from the open-loop linearization (J.7)/(J.8)
(``KugleAnalytic.linearize()`` rows qdd = A_qq q + A_qqd qd + B_qtau tau):
    A_e = [[0_3, 1/2 I_3], [2 vee A_qq wedge, vee A_qqd wedge]],   B_e = [[0_3], [2 vee B_qtau]]
(vee . wedge keeps the vector rows and columns 1..3.) Weights (P.33): Q = diag(1000, 1000, 1, 0.1, 0.1, 0.01),
R = 0.05 I_3. Law: tau = tau_ss - K x_e (the printed (P.30) has no minus sign; with the printed positive gains
the law must be -K x_e, digest §10 item 11). tau_ss is the steady-state torque (P.10),
    tau_ss = -(vee Phi(q_ref)^T g_q)^-1 vee Phi(q_ref)^T f_q   at (q_ref, qd_ref, xd, yd),
zero upright at rest with the aligned centre of mass (``steady_state_torque=False`` drops it).
(P.34) is reproduced to every printed digit with J_bx = 4.161, J_by = 4.173 (the Kugle-MATLAB labelling that
(J.7) needs, digest §10 item 1); Table 2.1's labelling moves the omega_x/omega_y columns (7.946, 6.873 instead of
7.936, 6.881), see ``tests/test_kugle_lqr.py``.

Velocity LQR (App. Q), cascaded over the sliding-mode balance controller
------------------------------------------------------------------------
Augmented state (Q.9), heading frame {H}:
    x_ve = [x_e, y_e, q1, q2, xd_e, yd_e, qd1, qd2, q_ref1, q_ref2]
(x_e = ^H x - ^H x_ref, xd_e = ^H xd - ^H xd_ref; q, qd the heading-frame inclination quaternion and its
derivative; q_ref the heading-frame inclination reference). Input (Q.12) u = [omega_ref_x, omega_ref_y] (body).
Model (Q.11)/(Q.15): the closed loop of the plant with the balance controller (the non-aggressive SMC (O.2),
inside its boundary layer, where it is smooth), q_ref' = 1/2 q_ref o [0, omega_ref], linearized numerically at
zero by central differences (``velocity_model``; the thesis's ClosedLoopLinearization_SlidingMode_WithOmegaRef.m).
Weights (Q.21): Q = diag(20, 20, 0.01, 0.01, 10, 10, 0.1, 0.1, 0.01, 0.01), R = 20 I_2; law u = -K x_ve.
The controller integrates q_ref with the commanded omega_ref at every sample (§14.1) and hands
(q_H o q_ref, [omega_ref_x, omega_ref_y, 0]) to the balance controller.

Heading independence (App. R, small-angle form (R.10)-(R.11)): the heading psi is the ZYX yaw of q (H.77),
q_H = [cos psi/2, 0, 0, sin psi/2] (R.2); the body inclination in {H} is q_H* o q, its derivative
q_H* o qd~ with qd~ = Gamma(q) diag(0, 1, 1, 0) Gamma(q)^T qd (R.11, the inertial yaw rate removed); the
position and velocity errors are rotated into {H} (Q.8); the attitude reference is q_H o q_ref, so the balance
controller never corrects heading (it only damps the yaw rate).

Modes (§14.1.1): with a zero velocity reference the position error is active (station keeping); the position
reference is latched where the ball is when the velocity reference returns to zero (and at the first call after
``reset()``). With a non-zero velocity reference the position reference floats with the ball (x_e = y_e = 0).
Not implemented (the thesis's hardware additions): the low-pass filter on omega_ref, the "integral only after
power-up" rule; the omega_ref and tilt-reference saturations are optional (``omega_ref_limit``,
``tilt_ref_limit``, off by default).
"""

from __future__ import annotations

import math
from copy import copy
from dataclasses import dataclass, field

import numpy as np

from cubli_mj.controllers.kugle.smc import ConstantReference, SlidingModeController, shortest_rotation, solve3
from cubli_mj.controllers.linear_quadratic import lqr_gain
from cubli_mj.elementwise import atan2, away_from_zero, clip, cos, sin, sqrt, where
from cubli_mj.robots.kugle.analytic import (
    KugleAnalytic,
    conjugate_product_vector,
    phi,
    pure_product,
    quaternion_product,
)
from cubli_mj.robots.kugle.plant import KuglePlant

#: (P.33)
BALANCE_Q = (1000.0, 1000.0, 1.0, 0.1, 0.1, 0.01)
BALANCE_R = 0.05
#: (P.34), rows tau_0..2, columns (q_e1, q_e2, q_e3, omega_ex, omega_ey, omega_ez), as printed.
P34 = np.array([[129.6, 0.0, -2.582, 7.936, 0.0, -0.359],
                [-64.80, 112.2, -2.582, -3.968, 6.881, -0.359],
                [-64.80, -112.2, -2.582, -3.968, -6.881, -0.359]])
#: (Q.21), in the (Q.9) order
VELOCITY_Q = (20.0, 20.0, 0.01, 0.01, 10.0, 10.0, 0.1, 0.1, 0.01, 0.01)
VELOCITY_R = 20.0
#: (Q.22), rows omega_ref_x, omega_ref_y, as printed.
Q22 = np.array([[0.00, -1.00, 9.29, 0.00, 0.00, -1.56, 3.51, 0.00, 4.78, 0.00],
                [1.00, 0.00, 0.00, 9.29, 1.56, 0.00, 0.00, 3.51, 0.00, 4.78]])
VELOCITY_STATE_NAMES = ("x_e", "y_e", "q1", "q2", "xd_e", "yd_e", "qd1", "qd2", "q_ref1", "q_ref2")


@dataclass(frozen=True, eq=False)
class LQRGains:
    """A computed LQR design: weights, gain K (u = -K x), the linear model it came from and its source."""

    name: str
    Q: np.ndarray
    R: np.ndarray
    K: np.ndarray
    A: np.ndarray
    B: np.ndarray
    source: str
    state_names: tuple = field(default=())

    def as_dict(self) -> dict:
        return {"name": self.name, "Q_diag": np.diag(self.Q).tolist(), "R_diag": np.diag(self.R).tolist(),
                "K": self.K.tolist(), "state": list(self.state_names),
                "closed_loop_poles": [complex(v) for v in self.closed_loop_poles()], "source": self.source}

    def closed_loop_poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A - self.B @ self.K)


# --- the balance LQR (App. P) ------------------------------------------------------------------------------


def balance_model(plant: KuglePlant) -> tuple[np.ndarray, np.ndarray]:
    """(A_e, B_e) of (P.24)/(P.25) from the linearization of (5.99) at upright (J.1)."""
    A, B = KugleAnalytic(plant).linearize()
    A_qq, A_qqd, B_qt = A[8:12, 2:6], A[8:12, 8:12], B[8:12]
    A_e = np.zeros((6, 6))
    B_e = np.zeros((6, 3))
    A_e[:3, 3:] = 0.5 * np.eye(3)
    A_e[3:, :3] = 2.0 * A_qq[1:, 1:]
    A_e[3:, 3:] = A_qqd[1:, 1:]
    B_e[3:] = 2.0 * B_qt[1:]
    return A_e, B_e


def balance_gains(plant: KuglePlant, Q=BALANCE_Q, R=BALANCE_R) -> LQRGains:
    """The balance LQR of App. P for ``plant`` (weights (P.33) by default)."""
    A_e, B_e = balance_model(plant)
    Qm = np.diag(np.asarray(Q, dtype=float))
    Rm = np.eye(3) * float(R) if np.ndim(R) == 0 else np.diag(np.asarray(R, dtype=float))
    K = lqr_gain(A_e, B_e, Qm, Rm)
    return LQRGains("balance_lqr", Qm, Rm, K, A_e, B_e, "Kugle App. P (P.24)-(P.34)",
                    ("q_e1", "q_e2", "q_e3", "omega_ex", "omega_ey", "omega_ez"))


class BalanceLQR:
    """tau = sat(tau_ss - K x_e) of App. P on the analytic state (5.97) (module docstring), elementwise as the SMC.

    ``plant``: the controller's nominal model (the gains are computed from it unless ``gains`` is given).
    ``reference(t)`` returns (q_ref, omega_ref) (default upright, as for the SMC). After each call ``x_e``,
    ``tau_steady`` and ``tau`` (returned as a list of its entries) hold the last sample as arrays.
    """

    elementwise = True

    def __init__(self, plant: KuglePlant, gains: LQRGains | None = None, reference=None, rate_hz: float = 200.0,
                 steady_state_torque: bool = True, name: str = "lqr"):
        self.name = name
        self.plant = plant
        self.model = KugleAnalytic(plant)
        self.gains = gains if gains is not None else balance_gains(plant)
        if self.gains.K.shape != (3, 6):
            raise ValueError(f"balance LQR gain must be 3 x 6, got {self.gains.K.shape}")
        self.reference = reference if reference is not None else ConstantReference()
        self.rate_hz = float(rate_hz)
        self.steady_state_torque = bool(steady_state_torque)
        self.tau_limit = float(plant.tau_limit)
        self._K = self.gains.K.tolist()
        self.reset()

    def reset(self) -> None:
        self.x_e = np.zeros(6)
        self.tau_steady = np.zeros(3)
        self.tau = np.zeros(3)

    def error_state(self, state, q_ref, omega_ref) -> list:
        """x_e (P.3) = [vee(q_ref* o q), 2 vee(q* o qd) - omega_ref]."""
        q = (state[2], state[3], state[4], state[5])
        qd = (state[8], state[9], state[10], state[11])
        qe = conjugate_product_vector(shortest_rotation(q_ref, q), q)  # (8.12)
        half_omega = conjugate_product_vector(q, qd)  # omega = 2 vee(q* o qd) (H.51)
        return [*qe, *(2.0 * w - w_ref for w, w_ref in zip(half_omega, omega_ref))]

    def steady_torque(self, state, q_ref, omega_ref) -> list:
        """tau_ss of (P.10) at (q_ref, qd_ref = 1/2 q_ref o [0, omega_ref]) and the measured ball velocity."""
        n = sqrt(q_ref[0] * q_ref[0] + q_ref[1] * q_ref[1] + q_ref[2] * q_ref[2] + q_ref[3] * q_ref[3])
        r = tuple(v / n for v in q_ref)
        steady = [state[0], state[1], *r, state[6], state[7], *(0.5 * v for v in pure_product(r, omega_ref))]
        f, g = self.model.control_affine_terms(steady)
        columns = [conjugate_product_vector(r, (g[2][j], g[3][j], g[4][j], g[5][j])) for j in range(3)]
        (tau,) = solve3([[column[i] for column in columns] for i in range(3)], [conjugate_product_vector(r, f[2:6])])
        return [-v for v in tau]

    def __call__(self, t: float, state) -> list:
        q_ref, omega_ref = self.reference(t)
        x_e = self.error_state(state, q_ref, omega_ref)
        steady = self.steady_torque(state, q_ref, omega_ref) if self.steady_state_torque else [0.0] * 3
        tau = [clip(ss - (k[0] * x_e[0] + k[1] * x_e[1] + k[2] * x_e[2] + k[3] * x_e[3] + k[4] * x_e[4]
                          + k[5] * x_e[5]), -self.tau_limit, self.tau_limit) for ss, k in zip(steady, self._K)]
        self.x_e, self.tau_steady, self.tau = np.array(x_e), np.array(steady), np.array(tau)
        return tau


# --- the velocity LQR (App. Q) -----------------------------------------------------------------------------


class HeldReference:
    """A settable (q_ref, omega_ref) for an inner balance controller (omega_dot = 0); its entries may be floats or
    arrays (one per run)."""

    def __init__(self):
        self.q = (1.0, 0.0, 0.0, 0.0)
        self.omega = (0.0, 0.0, 0.0)

    def set(self, q, omega) -> None:
        self.q = tuple(q)
        self.omega = tuple(omega)

    def __call__(self, t: float):
        return self.q, self.omega

    def omega_dot(self, t: float):
        return (0.0, 0.0, 0.0)


def _unit_from_vector(v1, v2) -> tuple:
    """[sqrt(1 - v1^2 - v2^2), v1, v2, 0]: a heading-free inclination quaternion from its x, y parts (Q.10);
    elementwise."""
    return (sqrt(clip(1.0 - v1 * v1 - v2 * v2, 0.0, math.inf)), v1, v2, 0.0)


def velocity_model(plant: KuglePlant, inner: SlidingModeController | None = None,
                   h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """(A_ve, B_ve) of (Q.15): the plant closed by ``inner`` (default the non-aggressive SMC on ``plant``),
    with q_ref' = 1/2 q_ref o [0, omega_ref], linearized at x_ve = 0, omega_ref = 0 by central differences,
    state (Q.9), input (Q.12) (zero heading, so {H} = {I})."""
    model = KugleAnalytic(plant)
    ref = HeldReference()
    if inner is None:
        inner = SlidingModeController(plant, gains="non_aggressive", reference=ref)
    else:
        inner.reference = ref

    def f(z, u):
        q = _unit_from_vector(z[2], z[3])
        qd = np.array([-(q[1] * z[6] + q[2] * z[7]) / q[0], z[6], z[7], 0.0])  # keeps q . qd = 0
        x = np.concatenate([z[0:2], q, z[4:6], qd])
        r = _unit_from_vector(z[8], z[9])
        w = np.array([u[0], u[1], 0.0])
        ref.set(r, w)
        tau = inner(0.0, x)
        acc = model.accelerations(x, tau)
        rd = 0.5 * phi(r) @ np.concatenate([[0.0], w])
        return np.concatenate([z[4:8], acc[0:2], acc[3:5], rd[1:3]])

    z0, u0 = np.zeros(10), np.zeros(2)
    A = np.empty((10, 10))
    B = np.empty((10, 2))
    for j in range(10):
        d = np.zeros(10)
        d[j] = h
        A[:, j] = (f(z0 + d, u0) - f(z0 - d, u0)) / (2.0 * h)
    for j in range(2):
        d = np.zeros(2)
        d[j] = h
        B[:, j] = (f(z0, u0 + d) - f(z0, u0 - d)) / (2.0 * h)
    inner.reset()
    return A, B


def velocity_gains(plant: KuglePlant, inner: SlidingModeController | None = None, Q=VELOCITY_Q,
                   R=VELOCITY_R) -> LQRGains:
    """The velocity LQR of App. Q over ``inner`` (weights (Q.21) by default)."""
    A, B = velocity_model(plant, inner)
    Qm = np.diag(np.asarray(Q, dtype=float))
    Rm = np.eye(2) * float(R) if np.ndim(R) == 0 else np.diag(np.asarray(R, dtype=float))
    return LQRGains("velocity_lqr", Qm, Rm, lqr_gain(A, B, Qm, Rm), A, B, "Kugle App. Q (Q.9)-(Q.22)",
                    VELOCITY_STATE_NAMES)


def heading(q):
    """The ZYX yaw of q (H.77) [rad]; elementwise."""
    q0, q1, q2, q3 = q
    return atan2(2.0 * (q0 * q3 + q1 * q2), q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3)


def heading_frame_tilt(q, qd) -> tuple[tuple, tuple, object]:
    """(q_H* o q, q_H* o qd~, psi) of App. R: the inclination in the heading frame, its derivative with the
    inertial yaw rate removed (R.11), and the heading; elementwise."""
    psi = heading(q)
    qH_conj = (cos(0.5 * psi), 0.0, 0.0, -sin(0.5 * psi))
    # Gamma(q) p = p o q (H.16), so Gamma(q)^T qd = qd o q* = 1/2 [0, omega_inertial]; keep its x, y
    _, wx, wy, _ = quaternion_product(qd, (q[0], -q[1], -q[2], -q[3]))
    qd_t = quaternion_product((0.0, wx, wy, 0.0), q)
    return quaternion_product(qH_conj, q), quaternion_product(qH_conj, qd_t), psi


def rotated_by_rate(q, omega, dt: float) -> list:
    """q o exp(1/2 [0, omega] dt), normalized: ``q`` turned at the body rate ``omega`` held over ``dt`` (§14.1);
    elementwise (no turn where omega = 0)."""
    n = sqrt(omega[0] * omega[0] + omega[1] * omega[1] + omega[2] * omega[2])
    a = 0.5 * n * dt
    s = sin(a) / away_from_zero(n, 1e-300)
    r = quaternion_product(q, (cos(a), s * omega[0], s * omega[1], s * omega[2]))
    norm = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3])
    return [v / norm for v in r]


class VelocityLQR:
    """The velocity LQR of App. Q over a balance controller (default: the non-aggressive SMC), heading
    independent (App. R), on the analytic state (5.97) (module docstring); elementwise as the SMC, with its state
    (the inclination reference, the last omega_ref, the latched position) one entry per run.

    ``velocity_reference``: a constant (2,) or a callable ``t -> (2,)``, the ball velocity in the heading frame
    [m/s]. ``omega_ref_limit`` [rad/s] and ``tilt_ref_limit`` [rad] optionally saturate the outer loop's output
    and the integrated inclination reference. Calls must come once per sample in increasing ``t``: the
    inclination reference is integrated over t - t_previous with the omega_ref of the previous sample.
    After each call ``x_ve``, ``omega_ref``, ``q_ref`` (full, for the inner loop) and ``tau`` hold the sample, as
    lists of entries (floats, or one (N,) array per entry where they differ run by run).
    """

    elementwise = True

    def __init__(self, plant: KuglePlant, gains: LQRGains | None = None, inner=None, velocity_reference=(0.0, 0.0),
                 rate_hz: float = 200.0, omega_ref_limit: float | None = None,
                 tilt_ref_limit: float | None = None, name: str = "velocity-lqr"):
        self.name = name
        self.plant = plant
        self._ref = HeldReference()
        if inner is None:
            inner = SlidingModeController(plant, gains="non_aggressive", reference=self._ref, rate_hz=rate_hz)
        else:
            inner.reference = self._ref
        self.inner = inner
        self.gains = gains if gains is not None else velocity_gains(plant)
        if self.gains.K.shape != (2, 10):
            raise ValueError(f"velocity LQR gain must be 2 x 10, got {self.gains.K.shape}")
        self._K = self.gains.K.tolist()
        self.velocity_reference = velocity_reference
        self.rate_hz = float(rate_hz)
        self.omega_ref_limit = omega_ref_limit
        self.tilt_ref_limit = tilt_ref_limit
        self.tau_limit = float(plant.tau_limit)
        self.reset()

    def reset(self) -> None:
        self.inner.reset()
        self.q_tilt_ref = [1.0, 0.0, 0.0, 0.0]  # heading-frame inclination reference
        self.omega_ref = [0.0, 0.0, 0.0]
        self.position_ref = None
        self._t_last = None
        self.x_ve = [0.0] * 10
        self.q_ref = [1.0, 0.0, 0.0, 0.0]
        self.tau = [0.0, 0.0, 0.0]

    def _velocity_ref(self, t) -> tuple[float, float]:
        v = self.velocity_reference(t) if callable(self.velocity_reference) else self.velocity_reference
        return float(v[0]), float(v[1])

    def __call__(self, t: float, state) -> list:
        # integrate the inclination reference over the last hold with the last omega_ref (§14.1)
        if self._t_last is not None and t > self._t_last:
            self.q_tilt_ref = rotated_by_rate(self.q_tilt_ref, self.omega_ref, t - self._t_last)
        self._t_last = t
        if self.tilt_ref_limit is not None:
            v1, v2 = self.q_tilt_ref[1], self.q_tilt_ref[2]
            s = math.sin(0.5 * self.tilt_ref_limit)
            n = sqrt(v1 * v1 + v2 * v2)
            scale = s / clip(n, s, math.inf)  # s / n where n > s (and finite where it is not used)
            limited = _unit_from_vector(v1 * scale, v2 * scale)
            self.q_tilt_ref = [where(n > s, a, b) for a, b in zip(limited, self.q_tilt_ref)]

        q_t, qd_t, psi = heading_frame_tilt(state[2:6], state[8:12])
        c, s = cos(psi), sin(psi)  # R_HI = [[c, s], [-s, c]]: inertial -> heading
        v_ref = self._velocity_ref(t)
        if v_ref != (0.0, 0.0) or self.position_ref is None:
            # floating while moving, latched when the command returns to zero (copies: a fleet's entries are views)
            self.position_ref = [copy(state[0]), copy(state[1])]
        dx, dy = state[0] - self.position_ref[0], state[1] - self.position_ref[1]
        xd, yd = state[6], state[7]
        x_ve = self.x_ve = [c * dx + s * dy, c * dy - s * dx, q_t[1], q_t[2], c * xd + s * yd - v_ref[0],
                            c * yd - s * xd - v_ref[1], qd_t[1], qd_t[2], self.q_tilt_ref[1], self.q_tilt_ref[2]]
        u = [-(k[0] * x_ve[0] + k[1] * x_ve[1] + k[2] * x_ve[2] + k[3] * x_ve[3] + k[4] * x_ve[4] + k[5] * x_ve[5]
               + k[6] * x_ve[6] + k[7] * x_ve[7] + k[8] * x_ve[8] + k[9] * x_ve[9]) for k in self._K]
        if self.omega_ref_limit is not None:
            u = [clip(v, -self.omega_ref_limit, self.omega_ref_limit) for v in u]
        self.omega_ref = [u[0], u[1], 0.0]
        self.q_ref = list(quaternion_product((cos(0.5 * psi), 0.0, 0.0, sin(0.5 * psi)), self.q_tilt_ref))
        self._ref.set(self.q_ref, self.omega_ref)
        self.tau = [clip(v, -self.tau_limit, self.tau_limit) for v in self.inner(t, state)]
        return self.tau
