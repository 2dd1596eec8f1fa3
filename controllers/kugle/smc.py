"""Jespersen's sliding-mode balance controller for the Kugle ballbot (thesis Ch. 8-9, gains App. O, Ch. 10).

It tracks an attitude reference ^K_B q_ref and a body angular-velocity reference ^B~ omega_ref (the reference
body frame B~, §7.1) and returns the three motor torques. Equations as implemented (kugle-digest §4 repairs the
conversion's garbled (9.17)-(9.19); numbers in brackets are the thesis's):

Error and surfaces (§8.1-8.2)
    q_e = q_ref* o q = Phi(q_ref)^T q                                   body-frame error (8.3)
    if q_e0 < 0: q_ref <- -q_ref (hence q_e <- -q_e)                    shortest rotation (§8.1.1, (8.12))
    qd_ref = 1/2 q_ref o [0, omega_ref] = 1/2 Phi(q_ref) [0; omega_ref]  (8.24)
    qd_e = Phi(qd_ref)^T q + Phi(q_ref)^T qd                             (8.23)-(8.25)
    "quaternion_derivative" (default, the thesis's choice §8.3):  S = vee(qd_e) + K vee(q_e)          (8.20)/(8.26)
    "angular_velocity":  S = omega - omega_ref + K vee(q_e),  omega = 2 vee(Phi(q)^T qd)   (8.15)-(8.17), (H.51)

Model (9.2)-(9.3): only the quaternion rows of the control-affine model (5.98) chidd = f(x) + g(x) tau,
    qdd = f_q + g_q tau,   f_q = f[2:6],  g_q = g[2:6, :]  (4 x 3),
evaluated at the measured state (so the ball velocity enters f_q; the translational rows are dropped, i.e.
translation is a disturbance, §9.4). f and g come from :meth:`KugleAnalytic.control_affine_terms` on the
controller's *nominal* plant (the Ch. 10 runs give the controller Table 2.1 with zero friction, §10.2), not the
simulated one.

Equivalent control, tau_eq = g~^{-1} r  (9.6)-(9.19), reference accelerations neglected (§9.1, "slowly varying"):
    (8.20): g~ = vee(Phi(q_ref)^T g_q)                                                        (9.17)/(9.18)*
            r  = -vee(Phi(q_ref)^T f_q) - 2 vee(Phi(qd_ref)^T qd) - K vee(qd_e)                 (9.19)
    (8.15): g~ = 2 vee(Phi(q)^T g_q)                                                           (9.11)
            r  = -2 vee(Phi(q)^T f_q) - K vee(qd_e)                                             (9.12)
  (* the printed (9.18) has qd_ref in g~, a typo, digest §10 item 8. In (9.12) the thesis writes the K term as
  +1/2 K vee(Phi(omega~_ref) Phi(q_ref)^T q) - K vee(Phi(q_ref)^T qd), which is -K vee(qd_e) since
  Phi(qd_ref)^T q = -1/2 omega~_ref o q_e; (9.12) also uses vee(qd* o qd) = 0.)
  With ``feedforward=True`` (ours, not the thesis's) the neglected reference acceleration is put back:
  (8.20) r -= vee(Phi(qdd_ref)^T q), qdd_ref = 1/2 Phi(qd_ref)[0; omega_ref] + 1/2 Phi(q_ref)[0; omegad_ref];
  (8.15) r += omegad_ref. It needs the reference's ``omega_dot(t)``.

Switching law (9.27)-(9.28), boundary layer (epsilon-tube) of half-width epsilon:
    tau_sw = -g~^{-1} diag(eta) sat(S / epsilon),   sat(x) = x for |x| <= 1, sgn(x) otherwise (elementwise)
Inside the tube the nominal closed loop is linear, S_i' = -(eta_i/epsilon_i) S_i (digest §4.4 [N]).

Output: tau = clip(tau_eq + tau_sw, -tau_limit, +tau_limit), tau_limit = 1.6 N m ([motor] torque_limit, App. O.2).
The thesis runs it at 200 Hz with a zero-order hold (§7.3); the hold is the caller's (the simulation runner
latches the output at ``rate_hz``), this object computes one sample per call.

Gain sets (K, eta, epsilon), diagonal, see :data:`GAIN_SETS`. For the (8.15) surface the set is multiplied by 2
by default (``scale_angular_velocity_gains``): near upright omega_e ~ 2 vee(qd_e), so (2K, 2 eta, 2 epsilon) on
(8.15) gives the same sliding dynamics, reaching rate and tube as (K, eta, epsilon) on (8.20); §8.3 compares
the surfaces in the same way ("the gains used in the angular velocity sliding surface simulation is scaled with
a factor of 2").

Not implemented: the hardware modifications of App. O.2 (omega_x, omega_y removed from the equivalent control,
reference filtering, slip and lift detection, torque ramp-up); the thesis's simulations of Ch. 10 run without
them.

State expected by ``__call__(t, state)``: the analytic model's (5.97) ``[x, y, q0..q3, xd, yd, qd0..qd3]``
(``cubli_mj.robots.kugle.analytic``), q = ^K_B q scalar first, qd its time derivative, as any sequence of its 12
entries. The law is written elementwise (``cubli_mj/elementwise.py``): plain arithmetic on the entries, the model
evaluation :func:`~cubli_mj.robots.kugle.analytic.control_affine_terms` too, and the 3 x 3 solves by Cramer's rule,
so that one run passes floats and a fleet passes one (N,) array per entry, with the same bits per run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cubli_mj.elementwise import clip
from cubli_mj.robots.kugle.analytic import KugleAnalytic, conjugate_product_vector, pure_product
from cubli_mj.robots.kugle.plant import KuglePlant

SURFACES = ("quaternion_derivative", "angular_velocity")


@dataclass(frozen=True)
class SMCGains:
    """Diagonal gains of one set: sliding-surface K [1/s], switching gain eta [1/s^2], tube half-width epsilon
    [1/s] (units of S on the (8.20) surface)."""

    name: str
    K: tuple[float, float, float]
    eta: tuple[float, float, float]
    epsilon: tuple[float, float, float]
    source: str

    def as_dict(self) -> dict:
        return {"name": self.name, "K": list(self.K), "eta": list(self.eta), "epsilon": list(self.epsilon),
                "source": self.source}

    def scaled(self, factor: float) -> "SMCGains":
        f = float(factor)
        return SMCGains(f"{self.name} x{f:g}", tuple(f * k for k in self.K), tuple(f * e for e in self.eta),
                        tuple(f * e for e in self.epsilon), f"{self.source}; x{f:g} for the (8.15) surface (§8.3)")


#: (10.1) = (12.1) = (O.1): used in all of Ch. 10, the reference, sine and chirp tests.
AGGRESSIVE = SMCGains("aggressive", K=(15.0, 15.0, 6.0), eta=(6.0, 6.0, 3.0), epsilon=(0.5, 0.5, 0.2),
                      source="Kugle (10.1)/(12.1)/(O.1)")
#: (12.2) = (O.2): the step test and under the velocity LQR. Kugle-MATLAB Parameters_Controllers.m has
#: epsilon_z = 0.3; the thesis's 0.8 is used (digest §10 item 12), consistent with the poles of (Q.19).
NON_AGGRESSIVE = SMCGains("non_aggressive", K=(6.0, 6.0, 6.0), eta=(5.0, 5.0, 6.0), epsilon=(0.8, 0.8, 0.8),
                          source="Kugle (12.2)/(O.2)")
GAIN_SETS = {"aggressive": AGGRESSIVE, "non_aggressive": NON_AGGRESSIVE}


# --- references -----------------------------------------------------------------------------------------------


class ConstantReference:
    """A fixed attitude q_ref (normalized) with omega_ref = 0 (Ch. 10 §10.3: the unit quaternion)."""

    def __init__(self, q_ref=(1.0, 0.0, 0.0, 0.0)):
        q = np.asarray(q_ref, dtype=float)
        q = q / np.linalg.norm(q)
        self._value = (tuple(float(v) for v in q), (0.0, 0.0, 0.0))

    def __call__(self, t: float):
        """(q_ref, omega_ref) at time t [s]."""
        return self._value

    def omega_dot(self, t: float):
        return (0.0, 0.0, 0.0)


class SineReference:
    """A sine rotation about a fixed body axis with the matching angular-velocity reference (§10.4: roll,
    0.5 Hz, 3 deg):  angle(t) = A sin(2 pi f t),  q_ref = [cos(angle/2), axis sin(angle/2)],
    omega_ref = axis angle'(t) (the axis is fixed in both frames, so body and inertial rates agree)."""

    def __init__(self, amplitude: float = math.radians(3.0), frequency: float = 0.5, axis=(1.0, 0.0, 0.0)):
        a = np.asarray(axis, dtype=float)
        a = a / np.linalg.norm(a)
        self.axis = tuple(float(v) for v in a)
        self.amplitude = float(amplitude)
        self.frequency = float(frequency)

    def angle(self, t: float) -> float:
        return self.amplitude * math.sin(2.0 * math.pi * self.frequency * t)

    def __call__(self, t: float):
        w = 2.0 * math.pi * self.frequency
        ang = self.amplitude * math.sin(w * t)
        rate = self.amplitude * w * math.cos(w * t)
        c, s = math.cos(0.5 * ang), math.sin(0.5 * ang)
        ax, ay, az = self.axis
        return (c, s * ax, s * ay, s * az), (rate * ax, rate * ay, rate * az)

    def omega_dot(self, t: float):
        w = 2.0 * math.pi * self.frequency
        acc = -self.amplitude * w * w * math.sin(w * t)
        ax, ay, az = self.axis
        return (acc * ax, acc * ay, acc * az)


# --- quaternion helpers (Euler ZYX of (H.74)-(H.78)) --------------------------------------------------------------


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """q = q_Z(yaw) o q_Y(pitch) o q_X(roll) (H.78) [rad]."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return np.array([cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
                     cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr])


def euler_from_quaternion(q) -> np.ndarray:
    """(roll, pitch, yaw) [rad] of (H.77); ``q`` may be (..., 4)."""
    q = np.asarray(q, dtype=float)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    roll = np.arctan2(2.0 * (q0 * q1 + q2 * q3), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3)
    pitch = np.arcsin(np.clip(2.0 * (q0 * q2 - q1 * q3), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (q0 * q3 + q1 * q2), q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3)
    return np.stack([roll, pitch, yaw], axis=-1)


def solve3(G, columns) -> list:
    """The solutions x of G x = b for each 3-vector b of ``columns`` (G 3 x 3 as rows), by Cramer's rule (the
    adjugate over the determinant); elementwise."""
    (a, b, c), (d, e, f), (g, h, i) = G
    adjugate = ((e * i - f * h, c * h - b * i, b * f - c * e),
                (f * g - d * i, a * i - c * g, c * d - a * f),
                (d * h - e * g, b * g - a * h, a * e - b * d))
    det = a * adjugate[0][0] + b * adjugate[1][0] + c * adjugate[2][0]
    return [[(row[0] * v[0] + row[1] * v[1] + row[2] * v[2]) / det for row in adjugate] for v in columns]


def shortest_rotation(q_ref, q) -> tuple:
    """q_ref, or -q_ref where q_ref . q < 0, so that q_e0 >= 0 (8.12); elementwise."""
    sign = 1.0 - 2.0 * (q_ref[0] * q[0] + q_ref[1] * q[1] + q_ref[2] * q[2] + q_ref[3] * q[3] < 0.0)
    return tuple(sign * v for v in q_ref)


# --- the controller --------------------------------------------------------------------------------------------


class SlidingModeController:
    """tau = sat_{tau_limit}(tau_eq + tau_sw) of Ch. 9 (module docstring) on the analytic state (5.97).

    ``plant``: the controller's nominal model (Table 2.1; the simulated plant may differ). ``gains``: a name in
    :data:`GAIN_SETS` or an :class:`SMCGains`. ``surface``: one of :data:`SURFACES`. ``reference(t)`` returns
    (q_ref, omega_ref) (default: upright, :class:`ConstantReference`). ``rate_hz`` is recorded for the runner
    (200 Hz, §7.3); the controller itself holds no timing state.

    After each call ``S`` (the sliding variable), ``tau_equivalent``, ``tau_switching`` (before the limit) and
    ``tau`` (the output, returned as a list of its entries) hold the last sample as arrays, (3,) or (3, N).
    """

    elementwise = True

    def __init__(self, plant: KuglePlant, gains="aggressive", surface: str = "quaternion_derivative",
                 reference=None, rate_hz: float = 200.0, feedforward: bool = False,
                 scale_angular_velocity_gains: bool = True, name: str = "smc"):
        if surface not in SURFACES:
            raise ValueError(f"surface must be one of {SURFACES}, got {surface!r}")
        if isinstance(gains, str):
            if gains not in GAIN_SETS:
                raise ValueError(f"gains must be one of {tuple(GAIN_SETS)} or an SMCGains, got {gains!r}")
            gains = GAIN_SETS[gains]
        if surface == "angular_velocity" and scale_angular_velocity_gains:
            gains = gains.scaled(2.0)
        if min(gains.K + gains.eta + gains.epsilon) <= 0.0:
            raise ValueError(f"K, eta and epsilon must be positive, got {gains.as_dict()}")
        self.name = name
        self.plant = plant
        self.model = KugleAnalytic(plant)
        self.gains = gains
        self.surface = surface
        self.reference = reference if reference is not None else ConstantReference()
        self.rate_hz = float(rate_hz)
        self.feedforward = bool(feedforward)
        if self.feedforward and not hasattr(self.reference, "omega_dot"):
            raise ValueError("feedforward=True needs a reference with omega_dot(t)")
        self.tau_limit = float(plant.tau_limit)  # 1.6 N m, Kugle App. O.2
        self._K = tuple(float(k) for k in gains.K)
        self._eta = tuple(float(e) for e in gains.eta)
        self._inv_eps = tuple(1.0 / float(e) for e in gains.epsilon)
        self._derivative_surface = surface == "quaternion_derivative"
        self.reset()

    @classmethod
    def from_params(cls, params, reference=None, **kwargs) -> "SlidingModeController":
        """The controller the parameter file's [controller] section asks for (smc_surface, smc_gains, rate_hz)."""
        c = params.controller
        return cls(KuglePlant.from_params(params), gains=c.smc_gains, surface=c.smc_surface, reference=reference,
                   rate_hz=c.rate_hz, **kwargs)

    def reset(self) -> None:
        self.S = np.zeros(3)
        self.tau_equivalent = np.zeros(3)
        self.tau_switching = np.zeros(3)
        self.tau = np.zeros(3)

    def __call__(self, t: float, state) -> list:
        q = (state[2], state[3], state[4], state[5])
        qd = (state[8], state[9], state[10], state[11])
        q_ref, omega_ref = self.reference(t)
        r = shortest_rotation(q_ref, q)                      # (8.12)
        dr = tuple(0.5 * v for v in pure_product(r, omega_ref))  # qd_ref (8.24)
        qe = conjugate_product_vector(r, q)                  # vee(q_e) (8.3)
        qde = tuple(a + b for a, b in zip(conjugate_product_vector(dr, q), conjugate_product_vector(r, qd)))  # (8.25)
        K = self._K

        f, g = self.model.control_affine_terms(state)       # (5.98)
        fq = f[2:6]                                          # (9.2)
        gq = [[g[2][j], g[3][j], g[4][j], g[5][j]] for j in range(3)]  # the columns of g_q (9.3)
        if self._derivative_surface:
            S = [a + k * b for a, k, b in zip(qde, K, qe)]   # (8.20)
            g_columns = [conjugate_product_vector(r, column) for column in gq]  # (9.17)
            r_f, r_dq = conjugate_product_vector(r, fq), conjugate_product_vector(dr, qd)
            rhs = [-a - 2.0 * b - k * c for a, b, k, c in zip(r_f, r_dq, K, qde)]  # (9.19)
            if self.feedforward:  # qdd_ref = 1/2 qd_ref o [0, omega_ref] + 1/2 q_ref o [0, omegad_ref]
                ddr = [0.5 * (a + b) for a, b in zip(pure_product(dr, omega_ref),
                                                     pure_product(r, self.reference.omega_dot(t)))]
                rhs = [a - b for a, b in zip(rhs, conjugate_product_vector(ddr, q))]
        else:
            half_omega = conjugate_product_vector(q, qd)     # omega = 2 vee(q* o qd) (H.51)
            S = [2.0 * w - w_ref + k * e for w, w_ref, k, e in zip(half_omega, omega_ref, K, qe)]  # (8.15)
            g_columns = [[2.0 * v for v in conjugate_product_vector(q, column)] for column in gq]  # (9.11)
            rhs = [-2.0 * a - k * b for a, k, b in zip(conjugate_product_vector(q, fq), K, qde)]  # (9.12)
            if self.feedforward:
                rhs = [a + b for a, b in zip(rhs, self.reference.omega_dot(t))]
        g_tilde = [[column[i] for column in g_columns] for i in range(3)]
        switching = [-eta * clip(s * inv_eps, -1.0, 1.0)     # (9.27)-(9.28)
                     for eta, s, inv_eps in zip(self._eta, S, self._inv_eps)]
        tau_eq, tau_sw = solve3(g_tilde, (rhs, switching))
        tau = [clip(a + b, -self.tau_limit, self.tau_limit) for a, b in zip(tau_eq, tau_sw)]
        self.S, self.tau_equivalent, self.tau_switching, self.tau = (np.array(v) for v in (S, tau_eq, tau_sw, tau))
        return tau
