"""LQR of the 6-DOF reaction-wheel pendulum (Bobrow & Pereira da Silva, ABCM 2015, sections 3-4), computed from
the model in code, and the three controllers built on it.

Everything here is in the paper's convention (``cubli_mj.robots.pendulum6dof.conventions``: ours mirrored):
x = [phi, theta, psi, phi', theta', psi'] (7), u = [tau_x, tau_y, tau_z] the paper's torques (tau_paper =
-tau_ours), alpha' the paper's wheel rates (alpha'_i = -(omega_i + omega_wi), the wheels' absolute rates with
the paper's sign). The controllers convert at the boundary: they read MuJoCo's qpos/qvel and return
tau_ours = -u.

Design (:func:`design`)
    (A, B) the standard linearization (9) of the paper's Euler-angle model (``analytic.EulerModel``) at (8);
    Q = C^T C with C picking the three angles, R = I (19); K = R^-1 B^T P with P from the continuous algebraic
    Riccati equation (scipy.linalg.solve_continuous_are). The paper's (20) is :data:`PAPER_K`.

    Per channel (21)-(22), A and B being decoupled: phi'' = a phi - b v with a = A[3, 0], b = -B[3, 0] (and the
    same for theta, psi), K = -[[k, 0, 0, k_dot, 0, 0], ...]. In closed form (Q = diag(1, 0), R = 1):
    k = a/b + sqrt((a/b)^2 + 1) and k_dot = sqrt(2 k / b). For phi and theta a/b = m g z_G, so k_phi = 3.636 does
    not depend on J_x, but k_phi_dot = sqrt(2 k_phi J_x) does: 0.627 with J_x about O = 5.398e-2 (plant.py,
    docs/errata.md P1), where (20) prints 0.49 (docs/errata.md P2, :func:`inertia_reproducing_k_dot`).

Controllers (:class:`PendulumLQR`)
    ``lqr``               u = v = -K x: the LQR applied to the plant directly (the standard linearization (9));
    ``lqr-exact``         u = j(x) + k(x) v with v = -K x (12)-(13): j = J^-1 [L + K(q) + M A_hat x],
                          k = J^-1 M B_hat, A_hat, B_hat the lower three rows of A, B; the closed loop is then
                          q'' = A_hat x + B_hat v exactly (14);
    ``lqr-exact-wheels``  the same with v = -K x + k_w alpha' per channel (Fig. 10), k_w = [controller]
                          wheel_gain_fraction * the Routh-Hurwitz bound below.

    ``[controller] phi_sensor_offset_deg`` (Figs. 8, 11) is added to the measured phi before the controller uses
    it (everywhere: in v and in j(x), k(x), as a real controller only sees the measurement).

Wheel-speed feedback and the Routh-Hurwitz bound (24), derived here
    One channel (Fig. 10, u = v near the equilibrium (16), the wheel alpha'' = b_alpha v with b_alpha = 1/J_r
    (23)) with v = k phi + k_dot phi' + k_w alpha'::

        phi'' = a phi - b v,   alpha'' = b_alpha v
        => s^3 + (b k_dot - b_alpha k_w) s^2 + (b k - a) s + a b_alpha k_w = 0

    Hurwitz for a > 0: k_w > 0 and (b k_dot - b_alpha k_w)(b k - a) > a b_alpha k_w, i.e.

        0 < k_w < k_dot (b k - a) / (b_alpha k)                                   (24, derived)

    (the remaining condition b k_dot > b_alpha k_w is implied). The wheel term must *add* to v: with
    v = -K x - k_w alpha' and k_w > 0 the constant coefficient -a b_alpha k_w is negative and the loop has a
    real unstable pole for every k_w > 0. The printed (24), k_dot (a + b k) / (b_alpha k), is 2.7x the
    derived bound when k, k_dot are read as (22) defines them (positive, 3.64 and 0.49); read with the signed
    entries of (20) (k = -3.64, k_dot = -0.49) it is exactly minus the derived bound. Both readings are
    reported (:meth:`Channel.as_dict`); tests/test_pendulum_controllers.py checks the derived one against the
    eigenvalues.

    The psi channel has a = 0 (no gravity about the rod): the constant coefficient vanishes and s = 0 is a
    root for every k_w (the conserved yaw momentum J_z psi' + J_r gamma'); (24) then only bounds the other two
    poles, k_w < b k_dot / b_alpha = k_psi_dot J_r / J_z. Yaw wheel feedback cannot make that channel
    asymptotically stable, and it is not needed: with no gravity about z the yaw wheel's speed settles by
    itself, while feeding it back would turn any yaw momentum into a standing yaw error psi = -k_w gamma'/k.
    So the psi channel's wheel gain is 0 (its bound is still reported).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from cubli_mj.controllers.linear_quadratic import lqr_gain
from cubli_mj.elementwise import asin, atan2, clip, sincos
from cubli_mj.params import ParamError
from cubli_mj.robots.pendulum6dof.analytic import EulerModel
from cubli_mj.robots.pendulum6dof.plant import PendulumPlant

CONTROLLERS = ("lqr", "lqr-exact", "lqr-exact-wheels")
CHANNELS = ("phi", "theta", "psi")

#: Bobrow & Pereira da Silva (20): the LQR gain as printed, paper's convention, u = v = -K x.
PAPER_K = np.array([
    [-3.64, 0.0, 0.0, -0.49, 0.0, 0.0],
    [0.0, -3.64, 0.0, 0.0, -0.49, 0.0],
    [0.0, 0.0, -1.00, 0.0, 0.0, -0.07],
])
#: the precision (20) is printed to: half a unit of its last digit
PAPER_K_PRECISION = 0.005


def wheel_gain_bound(a: float, b: float, k: float, k_dot: float, b_alpha: float) -> float:
    """The derived Routh-Hurwitz bound (24) on k_w (module docstring): k_dot (b k - a) / (b_alpha k).

    For a = 0 it is the bound of the two nonzero poles (the third is 0 for every k_w)."""
    return k_dot * (b * k - a) / (b_alpha * k)


def wheel_gain_bound_printed(a: float, b: float, k: float, k_dot: float, b_alpha: float) -> float:
    """(24) as printed, k_dot (a + b k) / (b_alpha k), with whatever signs k, k_dot are given."""
    return k_dot * (a + b * k) / (b_alpha * k)


def channel_polynomial(a: float, b: float, k: float, k_dot: float, b_alpha: float, k_w: float) -> np.ndarray:
    """Coefficients (highest power first) of the characteristic polynomial of one channel with wheel feedback."""
    return np.array([1.0, b * k_dot - b_alpha * k_w, b * k - a, a * b_alpha * k_w])


def inertia_reproducing_k_dot(k: float, k_dot: float) -> float:
    """The J_x for which the closed-form LQR gives |k_phi_dot| = k_dot, given |k_phi| = k (= m g z_G +
    sqrt((m g z_G)^2 + 1), independent of J_x): J_x = k_dot^2 / (2 k)."""
    return k_dot**2 / (2.0 * k)


@dataclass(frozen=True)
class Channel:
    """One decoupled channel (21)-(24): phi'' = a phi - b v, alpha'' = b_alpha v, v = k phi + k_dot phi' +
    k_w alpha' (k, k_dot positive: K = -[k ... k_dot] (22))."""

    name: str
    a: float
    b: float
    b_alpha: float
    k: float
    k_dot: float
    k_w: float

    @property
    def bound(self) -> float:
        return wheel_gain_bound(self.a, self.b, self.k, self.k_dot, self.b_alpha)

    def poles(self, k_w: float | None = None) -> np.ndarray:
        """Roots of the channel's characteristic polynomial at k_w (default: the chosen gain)."""
        k_w = self.k_w if k_w is None else k_w
        return np.roots(channel_polynomial(self.a, self.b, self.k, self.k_dot, self.b_alpha, k_w))

    def as_dict(self) -> dict:
        return {
            "a": self.a, "b": self.b, "b_alpha": self.b_alpha, "k": self.k, "k_dot": self.k_dot,
            "wheel_gain_bound_24_derived": self.bound,
            "wheel_gain_bound_24_printed_with_22_signs": wheel_gain_bound_printed(
                self.a, self.b, self.k, self.k_dot, self.b_alpha),
            "wheel_gain_bound_24_printed_with_20_signs": wheel_gain_bound_printed(
                self.a, self.b, -self.k, -self.k_dot, self.b_alpha),
            "wheel_gain": self.k_w,
        }


@dataclass(frozen=True)
class LqrGains:
    """The LQR design of :func:`design` (paper's convention)."""

    A: np.ndarray  # (6, 6), standard linearization (9)
    B: np.ndarray  # (6, 3)
    K: np.ndarray  # (3, 6), u = v = -K x
    J_r: float
    channels: tuple[Channel, Channel, Channel]
    wheel_gain_fraction: float
    phi_sensor_offset: float  # [rad]

    @property
    def wheel_gains(self) -> tuple[float, float, float]:
        return tuple(c.k_w for c in self.channels)

    @property
    def A_hat(self) -> np.ndarray:
        return self.A[3:, :]

    @property
    def B_hat(self) -> np.ndarray:
        return self.B[3:, :]

    def augmented(self, wheels: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A_aug, B_aug, K_aug) of the linear model with the wheels' absolute rates (Fig. 10): z = [x, alpha'],
        z' = A_aug z + B_aug u, alpha'' = u / J_r (1), u = -K_aug z = -K x + diag(k_w) alpha'."""
        A = np.zeros((9, 9))
        A[:6, :6] = self.A
        B = np.vstack([self.B, np.eye(3) / self.J_r])
        kw = np.diag(self.wheel_gains) if wheels else np.zeros((3, 3))
        return A, B, np.hstack([self.K, -kw])

    def closed_loop_eigenvalues(self, wheels: bool) -> np.ndarray:
        """Eigenvalues of the linear closed loop: A - B K (6) without wheel feedback, the 9-state loop of
        :meth:`augmented` with it."""
        if not wheels:
            return np.linalg.eigvals(self.A - self.B @ self.K)
        A, B, K = self.augmented(True)
        return np.linalg.eigvals(A - B @ K)

    def as_dict(self) -> dict:
        return {
            "K": self.K.tolist(),
            "wheel_gains": list(self.wheel_gains),
            "wheel_gain_fraction": self.wheel_gain_fraction,
            "phi_sensor_offset_deg": math.degrees(self.phi_sensor_offset),
            "channels": {c.name: c.as_dict() for c in self.channels},
        }


def euler_model(params) -> EulerModel:
    """The paper's Euler-angle model (1) with the parameter file's numbers."""
    return EulerModel(PendulumPlant.from_params(params))


def design(params, model=None) -> LqrGains:
    """The LQR (17)-(20) and the wheel gains (24) from the parameters (module docstring)."""
    model = euler_model(params) if model is None else model
    plant = model.plant
    A, B = (np.asarray(m, dtype=float) for m in model.linearization())  # (9)
    ctrb = np.hstack([np.linalg.matrix_power(A, i) @ B for i in range(6)])  # (17)
    if np.linalg.matrix_rank(ctrb) < 6:
        raise ParamError("the pendulum's standard linearization (9) is not controllable (17)")
    C = np.hstack([np.eye(3), np.zeros((3, 3))])
    K = lqr_gain(A, B, C.T @ C, np.eye(3))  # (19)
    fraction = params.controller.wheel_gain_fraction
    if fraction >= 1.0:
        raise ParamError(f"controller.wheel_gain_fraction = {fraction:g}: the wheel-speed gain must stay below the "
                         "Routh-Hurwitz bound (24), so the fraction must be < 1")
    b_alpha = 1.0 / plant.J_r  # (23)
    channels = []
    for i, name in enumerate(CHANNELS):
        a, b = float(A[3 + i, i]), float(-B[3 + i, i])  # (21)
        k, k_dot = float(-K[i, i]), float(-K[i, 3 + i])  # (22)
        off = max(abs(A[3 + i, j]) for j in range(6) if j != i) + max(abs(B[3 + i, j]) for j in range(3) if j != i)
        if off > 1e-9 * max(abs(a), abs(b)):
            raise ValueError(f"the standard linearization is not decoupled in the {name} channel (21)")
        bound = wheel_gain_bound(a, b, k, k_dot, b_alpha)
        # no gravity about the channel's axis (psi, or g = 0): wheel feedback cannot help (module docstring)
        k_w = fraction * bound if a > 0.0 else 0.0
        channels.append(Channel(name, a, b, b_alpha, k, k_dot, k_w))
    return LqrGains(A=A, B=B, K=K, J_r=plant.J_r, channels=tuple(channels), wheel_gain_fraction=fraction,
                    phi_sensor_offset=math.radians(params.controller.phi_sensor_offset_deg))


class PendulumLQR:
    """``lqr``, ``lqr-exact`` and ``lqr-exact-wheels`` (module docstring), plain floats in the hot path; the
    exact linearization (12)-(13) is the EulerModel's own (``exact_linearization_at``, paper's convention), its
    A_hat, B_hat the lower rows of the same (9) the gains are designed from. Elementwise
    (``cubli_mj/elementwise.py``): a fleet runs it on arrays of states."""

    elementwise = True

    def __init__(self, name: str, gains: LqrGains, model):
        if name not in CONTROLLERS:
            raise ValueError(f"unknown pendulum LQR controller {name!r}; allowed: {', '.join(CONTROLLERS)}")
        self.name = name
        self.gains = gains
        self.model = model
        self._exact_linearization = model.exact_linearization_at
        self.exact = name != "lqr"
        self.wheels = name == "lqr-exact-wheels"
        self._K = [[float(v) for v in row] for row in gains.K]
        self._kw = list(gains.wheel_gains) if self.wheels else [0.0, 0.0, 0.0]
        self._offset = gains.phi_sensor_offset
        self._x = [0.0] * 6
        self._tau = [0.0, 0.0, 0.0]

    @functools.cached_property
    def _terms(self) -> tuple[list, list]:
        """The gains that are not exactly zero: for each row of K its (state index, gain) pairs, and the
        (channel, k_w) of the wheel terms. The LQR of decoupled channels (21) is zero off its channels, so v costs
        6 products instead of 18 (adding a zero product changes no bit). A gain that is an array (a fleet whose
        runs have their own gains, ``cubli_mj.fleet.stack``) is kept."""
        def nonzero(k):
            return not (isinstance(k, float) and k == 0.0)
        rows = [[(j, k) for j, k in enumerate(row) if nonzero(k)] for row in self._K]
        return rows, [(i, k) for i, k in enumerate(self._kw) if nonzero(k)]

    def reset(self) -> None:
        self._tau[:] = [0.0, 0.0, 0.0]

    def paper_state(self, qpos, qvel) -> list:
        """x of (7) as the controller measures it (phi offset included), plain floats; the same as
        ``conventions.paper_state`` plus the offset."""
        return self._measure(qpos, qvel)[0]

    def _measure(self, qpos, qvel) -> tuple[list, tuple]:
        """(x, (cos theta, sin theta, cos psi, sin psi)): :meth:`paper_state` and the trigonometry it took, which
        the exact linearization needs again."""
        w, qx, qy, qz = qpos[0], qpos[1], qpos[2], qpos[3]
        # R = Rx(-phi) Ry(-theta) Rz(-psi) (conventions.euler_from_quaternion)
        theta = -asin(clip(2.0 * (qx * qz + w * qy), -1.0, 1.0))
        phi = atan2(2.0 * (qy * qz - w * qx), 1.0 - 2.0 * (qx * qx + qy * qy))
        psi = atan2(2.0 * (qx * qy - w * qz), 1.0 - 2.0 * (qy * qy + qz * qz))
        # the paper's body rates E q' = -omega (conventions.euler_rates_from_omega)
        p1, p2, p3 = -qvel[0], -qvel[1], -qvel[2]
        st, ct = sincos(theta)
        sp, cp = sincos(psi)
        phid = (cp * p1 + sp * p2) / ct
        x = self._x
        x[0] = phi + self._offset
        x[1] = theta
        x[2] = psi
        x[3] = phid
        x[4] = cp * p2 - sp * p1
        x[5] = p3 + st * phid
        return x, (ct, st, cp, sp)

    def __call__(self, t, qpos, qvel):
        x, trig = self._measure(qpos, qvel)
        K_rows, wheel_terms = self._terms
        v = []
        for row in K_rows:  # v = -K x
            (j, k), *rest = row
            s = k * x[j]
            for j, k in rest:
                s = s + k * x[j]
            v.append(-s)
        for i, k_w in wheel_terms:  # the paper's absolute wheel rates alpha' = -(omega_i + omega_wi)
            v[i] = v[i] - k_w * (qvel[i] + qvel[3 + i])
        if self.exact:  # (12)-(13), the model's inverse dynamics (plain floats inside)
            u0, u1, u2 = self._exact_linearization(x, v, *trig)
        else:
            u0, u1, u2 = v
        tau = self._tau
        tau[0], tau[1], tau[2] = -u0, -u1, -u2  # tau_ours = -tau_paper
        return tau


def make_controller(name: str, params, model=None) -> PendulumLQR:
    """The controller ``name`` (one of :data:`CONTROLLERS`) with gains designed from ``params``."""
    model = euler_model(params) if model is None else model
    return PendulumLQR(name, design(params, model), model)
