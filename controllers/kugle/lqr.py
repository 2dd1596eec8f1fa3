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
from dataclasses import dataclass, field

import numpy as np

from cubli_mj.controllers.kugle.smc import ConstantReference, SlidingModeController
from cubli_mj.controllers.linear_quadratic import lqr_gain
from cubli_mj.robots.kugle.analytic import KugleAnalytic, phi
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
    """tau = sat(tau_ss - K x_e) of App. P on the analytic state (5.97) (module docstring).

    ``plant``: the controller's nominal model (the gains are computed from it unless ``gains`` is given).
    ``reference(t)`` returns (q_ref, omega_ref) (default upright, as for the SMC). After each call ``x_e``,
    ``tau_steady`` and ``tau`` hold the last sample.
    """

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
        self._K = np.array(self.gains.K, dtype=float)
        self.reset()

    def reset(self) -> None:
        self.x_e = np.zeros(6)
        self.tau_steady = np.zeros(3)
        self.tau = np.zeros(3)

    def error_state(self, state, q_ref, omega_ref) -> np.ndarray:
        """x_e (P.3) = [vee(q_ref* o q), 2 vee(q* o qd) - omega_ref]."""
        x = np.asarray(state, dtype=float)
        q, qd = x[2:6], x[8:12]
        r = np.asarray(q_ref, dtype=float)
        if r @ q < 0.0:  # shortest rotation (8.12)
            r = -r
        qe = phi(r).T[1:] @ q
        omega = 2.0 * (phi(q).T[1:] @ qd)
        return np.concatenate([qe, omega - np.asarray(omega_ref, dtype=float)])

    def steady_torque(self, state, q_ref, omega_ref) -> np.ndarray:
        """tau_ss of (P.10) at (q_ref, qd_ref = 1/2 q_ref o [0, omega_ref]) and the measured ball velocity."""
        x = np.asarray(state, dtype=float)
        r = np.asarray(q_ref, dtype=float)
        r = r / np.linalg.norm(r)
        xs = x.copy()
        xs[2:6] = r
        xs[8:12] = 0.5 * phi(r) @ np.concatenate([[0.0], np.asarray(omega_ref, dtype=float)])
        f, g = self.model.control_affine(xs)
        P_ref = phi(r).T[1:]
        return -np.linalg.solve(P_ref @ g[2:6], P_ref @ f[2:6])

    def __call__(self, t: float, state) -> np.ndarray:
        q_ref, omega_ref = self.reference(t)
        self.x_e = self.error_state(state, q_ref, omega_ref)
        self.tau_steady = self.steady_torque(state, q_ref, omega_ref) if self.steady_state_torque else np.zeros(3)
        self.tau = np.clip(self.tau_steady - self._K @ self.x_e, -self.tau_limit, self.tau_limit)
        return self.tau


# --- the velocity LQR (App. Q) -----------------------------------------------------------------------------


class HeldReference:
    """A settable (q_ref, omega_ref) for an inner balance controller (omega_dot = 0)."""

    def __init__(self):
        self.q = (1.0, 0.0, 0.0, 0.0)
        self.omega = (0.0, 0.0, 0.0)

    def set(self, q, omega) -> None:
        self.q = tuple(float(v) for v in q)
        self.omega = tuple(float(v) for v in omega)

    def __call__(self, t: float):
        return self.q, self.omega

    def omega_dot(self, t: float):
        return (0.0, 0.0, 0.0)


def _unit_from_vector(v1: float, v2: float) -> np.ndarray:
    """[sqrt(1 - v1^2 - v2^2), v1, v2, 0]: a heading-free inclination quaternion from its x, y parts (Q.10)."""
    return np.array([math.sqrt(max(0.0, 1.0 - v1 * v1 - v2 * v2)), v1, v2, 0.0])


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


def heading(q) -> float:
    """The ZYX yaw of q (H.77) [rad]."""
    q0, q1, q2, q3 = q
    return math.atan2(2.0 * (q0 * q3 + q1 * q2), q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3)


def heading_frame_tilt(q, qd) -> tuple[np.ndarray, np.ndarray, float]:
    """(q_H* o q, q_H* o qd~, psi) of App. R: the inclination in the heading frame, its derivative with the
    inertial yaw rate removed (R.11), and the heading."""
    q = np.asarray(q, dtype=float)
    psi = heading(q)
    qH_conj = np.array([math.cos(0.5 * psi), 0.0, 0.0, -math.sin(0.5 * psi)])
    # Gamma(q) p = p o q; Gamma(q)^T qd = 1/2 [0, omega_inertial]
    q0, q1, q2, q3 = q
    Gam = np.array([[q0, -q1, -q2, -q3], [q1, q0, q3, -q2], [q2, -q3, q0, q1], [q3, q2, -q1, q0]])
    w = Gam.T @ np.asarray(qd, dtype=float)
    w[0] = 0.0
    w[3] = 0.0
    qd_t = Gam @ w
    P = phi(qH_conj)
    return P @ q, P @ qd_t, psi


class VelocityLQR:
    """The velocity LQR of App. Q over a balance controller (default: the non-aggressive SMC), heading
    independent (App. R), on the analytic state (5.97) (module docstring).

    ``velocity_reference``: a constant (2,) or a callable ``t -> (2,)``, the ball velocity in the heading frame
    [m/s]. ``omega_ref_limit`` [rad/s] and ``tilt_ref_limit`` [rad] optionally saturate the outer loop's output
    and the integrated inclination reference. Calls must come once per sample in increasing ``t``: the
    inclination reference is integrated over t - t_previous with the omega_ref of the previous sample.
    After each call ``x_ve``, ``omega_ref``, ``q_ref`` (full, for the inner loop) and ``tau`` hold the sample.
    """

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
        self._K = np.array(self.gains.K, dtype=float)
        self.velocity_reference = velocity_reference
        self.rate_hz = float(rate_hz)
        self.omega_ref_limit = omega_ref_limit
        self.tilt_ref_limit = tilt_ref_limit
        self.tau_limit = float(plant.tau_limit)
        self.reset()

    def reset(self) -> None:
        self.inner.reset()
        self.q_tilt_ref = np.array([1.0, 0.0, 0.0, 0.0])  # heading-frame inclination reference
        self.omega_ref = np.zeros(3)
        self.position_ref = None
        self._t_last = None
        self.x_ve = np.zeros(10)
        self.q_ref = np.array([1.0, 0.0, 0.0, 0.0])
        self.tau = np.zeros(3)

    def _velocity_ref(self, t):
        v = self.velocity_reference(t) if callable(self.velocity_reference) else self.velocity_reference
        return np.asarray(v, dtype=float)

    def __call__(self, t: float, state) -> np.ndarray:
        x = np.asarray(state, dtype=float)
        # integrate the inclination reference over the last hold with the last omega_ref (§14.1)
        if self._t_last is not None and t > self._t_last:
            w = self.omega_ref
            n = float(np.linalg.norm(w))
            if n > 0.0:
                a = 0.5 * n * (t - self._t_last)
                dq = np.concatenate([[math.cos(a)], math.sin(a) * w / n])
                r = phi(self.q_tilt_ref) @ dq
                self.q_tilt_ref = r / np.linalg.norm(r)
        self._t_last = t
        if self.tilt_ref_limit is not None:
            v = self.q_tilt_ref[1:3]
            s = math.sin(0.5 * self.tilt_ref_limit)
            n = float(np.linalg.norm(v))
            if n > s:
                self.q_tilt_ref = _unit_from_vector(*(v * s / n))

        q_t, qd_t, psi = heading_frame_tilt(x[2:6], x[8:12])
        c, s = math.cos(psi), math.sin(psi)
        R_HI = np.array([[c, s], [-s, c]])  # inertial -> heading
        v_ref = self._velocity_ref(t)
        pos = x[0:2]
        if np.any(v_ref != 0.0) or self.position_ref is None:
            self.position_ref = pos.copy()  # floating while moving, latched when the command returns to zero
        e_pos = R_HI @ (pos - self.position_ref)
        e_vel = R_HI @ x[6:8] - v_ref
        self.x_ve = np.array([e_pos[0], e_pos[1], q_t[1], q_t[2], e_vel[0], e_vel[1], qd_t[1], qd_t[2],
                              self.q_tilt_ref[1], self.q_tilt_ref[2]])
        u = -self._K @ self.x_ve
        if self.omega_ref_limit is not None:
            u = np.clip(u, -self.omega_ref_limit, self.omega_ref_limit)
        self.omega_ref = np.array([u[0], u[1], 0.0])
        qH = np.array([math.cos(0.5 * psi), 0.0, 0.0, math.sin(0.5 * psi)])
        self.q_ref = phi(qH) @ self.q_tilt_ref
        self._ref.set(self.q_ref, self.omega_ref)
        self.tau = np.clip(np.asarray(self.inner(t, x), dtype=float), -self.tau_limit, self.tau_limit)
        return self.tau
