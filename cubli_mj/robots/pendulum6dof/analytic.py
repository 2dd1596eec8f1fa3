"""Analytic models of the 6-DOF reaction-wheel pendulum (numpy only, no MuJoCo): the exact Newton-Euler model
and the paper's Euler-angle model (Bobrow & Pereira da Silva, ABCM 2015, (1)-(16)).

Both share only the numbers of :class:`~cubli_mj.robots.pendulum6dof.plant.PendulumPlant` (J_x about the pivot
O, docs/errata.md P1) with the MuJoCo model.

``newton_euler(plant)``
    The exact model, a :class:`cubli_mj.gyrostat.Gyrostat` in MuJoCo's coordinates and sign convention (state
    ``[q, theta_w, omega, omega_w]``, motor torques tau on the wheels)::

        J_bar w' + w x (J_bar w + J_r w_w) = tau_g(q) - tau          (body without the wheels' axial inertia)
        J_r (w' + w_w')                    = tau                     (each wheel, about its axis)

``EulerModel(plant)``
    The paper's (1) in the form (2), ``M(q) q'' + L(q, q') + K(q) = J(q) u``, q = (phi, theta, psi), u = (tau_x,
    tau_y, tau_z), all in the *paper's* convention (``conventions.py``: its angles are minus the right-handed
    intrinsic x-y-z angles, its body rates E q' are -omega, tau_paper = -tau_ours, its wheel angle alpha is minus
    the wheel's absolute angle). (1) is exactly the Lagrange equations of the rigid body of inertia
    J = diag(J_x, J_x, J_z) (wheels included) under gravity, with generalized force Q = -E^T tau_paper::

        M = E^T J E,   T = 1/2 q'^T M q',   V = m g z_G cos(phi) cos(theta),   J(q) = -E(q)^T

    (``tests/test_pendulum_crosscheck.py`` derives M, L, K from T and V independently of the transcription).

What (1) omits
--------------
In our convention (1) reads ``J w' + w x (J w) = tau_g - tau``, and its wheel rows J_r alpha'' = tau say
J_r (w' + w_w') = tau: the wheel equation is exact (alpha is the absolute wheel angle). Since J = J_bar + J_r 1
and w x (J_r w) = 0, the exact body equation can be written ``J w' + w x (J w) = tau_g - tau + dtau`` with

    dtau = J_r w'  -  J_r w x w_w      (``omitted_body_torque``)

1. ``J_r w'``: (1) counts the wheels' axial inertia twice, once in J as if the wheels turned with the body, and
   again in the reaction -tau = -J_r (w' + w_w') of the motors, which already contains their share J_r w' of
   the body's acceleration. (Equivalently, (1) is exact in this term if its tau is read as J_r w_w', J_r times
   the wheel's acceleration *relative* to the body, instead of the motor torque.) The term is linear and
   survives in the linearization (9): there the body rows carry 1/J instead of 1/J_bar (relative 4.7e-4 on
   x, y and 1.1e-2 on z for footnote 3's numbers).
2. ``-J_r w x w_w``: the gyroscopic torque of the spinning wheels. It is quadratic, so (9) does not see it, but
   it dominates the omission as soon as |w_w| >> |w'| / |w|.

In Euler accelerations the difference is ``q''_exact - q''_(1) = -M^-1 E^T dtau = -E^-1 J^-1 dtau``
(``omitted_euler_accelerations``); the cross-check verifies that identity against MuJoCo to rounding.

The printed explicit form (5)
-----------------------------
Solving (1) by hand (substitute psi'' of the third equation into the first: the tau_z sin(theta) and the
J_z phi'' sin^2(theta) terms cancel) gives (5) term by term, except that the theta'' row prints "I_y cos psi"
where (1) has tau_y cos psi (a typesetting slip; ``explicit_form_5`` reads it as tau_y). The rows also mix
"sen" and "sin". No other term of (5) differs from (1): ``tests/test_pendulum_crosscheck.py`` checks (5)
against the solution of (2) to rounding at random states.
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj.elementwise import sincos
from cubli_mj.gyrostat import Gyrostat
from cubli_mj.robots.pendulum6dof.conventions import euler_rate_matrix
from cubli_mj.robots.pendulum6dof.plant import PendulumPlant


def newton_euler(plant: PendulumPlant) -> Gyrostat:
    """The independent exact model: body inertia J_bar about O (the wheels' axial inertias removed), three
    wheels of axial inertia J_r, centre of mass (0, 0, z_G), no friction."""
    I_bar = np.diag([plant.J_bar_x, plant.J_bar_x, plant.J_bar_z])
    return Gyrostat(I_bar, plant.J_r, plant.m, np.array([0.0, 0.0, plant.z_G]), plant.g)


# --- the Euler-angle kinematics (paper's convention) -----------------------------------------------------------
def euler_rate_matrix_dot(angles, rates) -> np.ndarray:
    """dE/dt = dE/dtheta theta' + dE/dpsi psi' (E depends on theta and psi only)."""
    _, th, ps = angles
    _, thd, psd = rates
    ct, st, cp, sp = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
    dE_dth = np.array([[-st * cp, 0.0, 0.0], [-st * sp, 0.0, 0.0], [-ct, 0.0, 0.0]])
    dE_dps = np.array([[-ct * sp, -cp, 0.0], [ct * cp, -sp, 0.0], [0.0, 0.0, 0.0]])
    return dE_dth * thd + dE_dps * psd


def euler_accelerations_from_omega_dot(angles, rates, omega_dot) -> np.ndarray:
    """(phi'', theta'', psi'') from MuJoCo's body angular acceleration: d/dt of omega = -E(q) q' is
    omega' = -E q'' - E' q', so q'' = -E^-1 (omega' + E' q')."""
    rates = np.asarray(rates, dtype=float)
    E = euler_rate_matrix(*angles)
    return -np.linalg.solve(E, np.asarray(omega_dot, dtype=float) + euler_rate_matrix_dot(angles, rates) @ rates)


def omega_dot_from_euler_accelerations(angles, rates, accelerations) -> np.ndarray:
    """The inverse map: omega' = -E q'' - E' q'."""
    rates = np.asarray(rates, dtype=float)
    E = euler_rate_matrix(*angles)
    return -E @ np.asarray(accelerations, dtype=float) - euler_rate_matrix_dot(angles, rates) @ rates


class EulerModel:
    """The paper's x-y-z Euler-angle model (1)/(2) in its own sign convention (module docstring)."""

    def __init__(self, plant: PendulumPlant):
        self.plant = plant
        self.m, self.g, self.z_G = plant.m, plant.g, plant.z_G
        self.J_x, self.J_z, self.J_r = plant.J_x, plant.J_z, plant.J_r
        self.mgz = plant.m * plant.g * plant.z_G
        self.inertia = np.array([self.J_x, self.J_x, self.J_z])  # J of (1), body frame
        A, B = self.linearization()
        self.A_hat = A[3:6].copy()  # the q'' rows of (9), used by (13)
        self.B_hat = B[3:6].copy()

    # --- the terms of (2), read off (1) ------------------------------------------------------------------
    def M(self, q) -> np.ndarray:
        _, th, _ = q
        ct, st = math.cos(th), math.sin(th)
        Jx, Jz = self.J_x, self.J_z
        return np.array([[Jx * ct * ct + Jz * st * st, 0.0, -Jz * st], [0.0, Jx, 0.0], [-Jz * st, 0.0, Jz]])

    def L(self, q, qd) -> np.ndarray:
        """The velocity terms of (1) (Coriolis and centrifugal; no friction, footnote 2)."""
        _, th, _ = q
        phd, thd, psd = qd
        ct, st = math.cos(th), math.sin(th)
        Jx, Jz = self.J_x, self.J_z
        return np.array([
            (Jz - Jx) * phd * thd * 2.0 * st * ct - Jz * thd * psd * ct,
            Jx * phd * phd * st * ct + Jz * (psd - phd * st) * phd * ct,
            -Jz * phd * thd * ct,
        ])

    def K(self, q) -> np.ndarray:
        """The gravity terms of (1): dV/dq with V = m g z_G cos(phi) cos(theta)."""
        ph, th, _ = q
        return -self.mgz * np.array([math.sin(ph) * math.cos(th), math.cos(ph) * math.sin(th), 0.0])

    def J(self, q) -> np.ndarray:
        """Input coupling of (1): the right-hand sides are J(q) u = -E(q)^T u."""
        _, th, ps = q
        ct, st, cp, sp = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
        return np.array([[-ct * cp, -ct * sp, st], [sp, -cp, 0.0], [0.0, 0.0, -1.0]])

    # --- dynamics --------------------------------------------------------------------------------------------
    def accelerations(self, q, qd, u) -> np.ndarray:
        """q'' of (3): M^-1 (J u - L - K)."""
        return np.linalg.solve(self.M(q), self.J(q) @ np.asarray(u, dtype=float) - self.L(q, qd) - self.K(q))

    def wheel_accelerations(self, u) -> np.ndarray:
        """(alpha'', beta'', gamma'') of (1): J_r alpha'' = tau_x etc. (absolute wheel angles, paper's sign)."""
        return np.asarray(u, dtype=float) / self.J_r

    def explicit_form_5(self, q, qd, u) -> np.ndarray:
        """(5) as printed, with its "I_y" read as tau_y (the only slip; see the module docstring)."""
        ph, th, ps = q
        phd, thd, psd = qd
        tx, ty, tz = u
        ct, st, cp, sp = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
        r, a = self.J_z / self.J_x, self.mgz / self.J_x
        spin = psd - phd * st
        phdd = (2 * phd * thd * st / ct + r * thd * spin / ct + a * math.sin(ph) / ct
                - (tx * cp + ty * sp) / (self.J_x * ct))
        thdd = (-0.5 * phd * phd * math.sin(2 * th) - r * phd * ct * spin + a * math.cos(ph) * st
                + (tx * sp - ty * cp) / self.J_x)
        psdd = (-phd * thd * (ct * ct - 2) / ct + r * thd * st * spin / ct + a * math.sin(ph) * st / ct
                - st * (tx * cp + ty * sp) / (self.J_x * ct) - tz / self.J_z)
        return np.array([phdd, thdd, psdd])

    def derivative(self, x, u) -> np.ndarray:
        """x' = f(x) + g(x) u of (6)-(7) for x = [q, q']."""
        x = np.asarray(x, dtype=float)
        return np.concatenate([x[3:6], self.accelerations(x[0:3], x[3:6], u)])

    # --- linearizations ---------------------------------------------------------------------------------
    def linearization(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of (9) at the upright (8), from (1) by hand: at q = q' = u = 0, L is quadratic in q' (no first
        derivatives), J(q) u has no q-derivative at u = 0, and dK/dq = -m g z_G diag(1, 1, 0); M(0) =
        diag(J_x, J_x, J_z), J(0) = -1. So q'' = M(0)^-1 (m g z_G diag(1, 1, 0) q - u)."""
        A = np.zeros((6, 6))
        B = np.zeros((6, 3))
        A[0:3, 3:6] = np.eye(3)
        A[3, 0] = A[4, 1] = self.mgz / self.J_x
        B[3:6] = -np.diag(1.0 / self.inertia)
        return A, B

    def linearization_tangent(self) -> tuple[np.ndarray, np.ndarray]:
        """(9) plus the wheel rows J_r alpha'' = tau, mapped into MuJoCo's tangent coordinates at upright,
        x = [delta, theta_w, omega, omega_w], u = tau (ours) (the layout of ``Gyrostat.linearization_upright``).

        To first order at upright: delta = -q (the paper's angles are minus the body rotation vector), omega =
        -q'; the wheel's absolute angle is theta_w + delta and alpha is minus it, so theta_w = -alpha + q,
        omega_w = -alpha' + q'; and tau_paper = -tau. With x_mj = T x_p (x_p = [q, alpha, q', alpha']) this is
        A_mj = T A_p T^-1, B_mj = -T B_p.
        """
        A6, B6 = self.linearization()
        A_p = np.zeros((12, 12))
        B_p = np.zeros((12, 3))
        A_p[0:6, 6:12] = np.eye(6)
        A_p[6:9, 0:3], A_p[6:9, 6:9] = A6[3:6, 0:3], A6[3:6, 3:6]
        B_p[6:9] = B6[3:6]
        B_p[9:12] = np.eye(3) / self.J_r
        I3 = np.eye(3)
        T3 = np.block([[-I3, 0 * I3], [I3, -I3]])  # (q, alpha) -> (delta, theta_w)
        T = np.block([[T3, np.zeros((6, 6))], [np.zeros((6, 6)), T3]])
        T_inv = np.linalg.inv(T)
        return T @ A_p @ T_inv, -T @ B_p

    # --- the exact linearization (12)-(13) ---------------------------------------------------------------
    def exact_linearization(self, x, v) -> np.ndarray:
        """u = j(x) + k(x) v of (12)-(13): j = J^-1 [L + K + M A_hat x], k = J^-1 M B_hat, so that (2) becomes
        q'' = A_hat x + B_hat v exactly. Paper's convention (x = [q, q'], u = tau_paper). It is inverse dynamics
        with the desired q'' = y = A_hat x + B_hat v; written with plain floats (it runs in the control loop):
        A_hat x = (a phi, a theta, 0), B_hat v = -(v_x / J_x, v_y / J_x, v_z / J_z), a = m g z_G / J_x, and
        J^-1 = -E^-T. Singular at theta = +-90 deg (cos theta = 0), like (1). Elementwise
        (``cubli_mj/elementwise.py``): each entry of ``x`` and ``v`` may be an array of states."""
        st, ct = sincos(x[1])
        sp, cp = sincos(x[2])
        return np.array(self.exact_linearization_at(x, v, ct, st, cp, sp))

    def exact_linearization_at(self, x, v, ct, st, cp, sp) -> tuple:
        """:meth:`exact_linearization` as a tuple (u_x, u_y, u_z), given the cosines and sines of theta and psi
        (a controller has them from measuring x)."""
        ph, th, ps, phd, thd, psd = x
        vx, vy, vz = v
        Jx, Jz, mgz = self.J_x, self.J_z, self.mgz
        a = mgz / Jx
        y0, y1, y2 = a * ph - vx / Jx, a * th - vy / Jx, -vz / Jz
        sph, cph = sincos(ph)
        spin = psd - phd * st
        jz_st = Jz * st
        # h = M y + L + K
        h0 = ((Jx * ct * ct + jz_st * st) * y0 - jz_st * y2 + (Jz - Jx) * phd * thd * 2.0 * st * ct
              - Jz * thd * psd * ct - mgz * sph * ct)
        h1 = Jx * y1 + Jx * phd * phd * st * ct + Jz * spin * phd * ct - mgz * cph * st
        h2 = -jz_st * y0 + Jz * y2 - Jz * phd * thd * ct
        # u = -E^-T h, E^-T = [[cp/ct, -sp, tan(th) cp], [sp/ct, cp, tan(th) sp], [0, 0, 1]]
        tt = st / ct
        return (-(cp / ct * h0 - sp * h1 + tt * cp * h2),
                -(sp / ct * h0 + cp * h1 + tt * sp * h2),
                -h2)

    # --- what (1) omits ----------------------------------------------------------------------------------
    def omitted_body_torque(self, omega, omega_dot, omega_w) -> tuple[np.ndarray, np.ndarray]:
        """The two parts of dtau (module docstring), our convention, body frame: (J_r w', -J_r w x w_w)."""
        return (self.J_r * np.asarray(omega_dot, dtype=float),
                -self.J_r * np.cross(np.asarray(omega, dtype=float), np.asarray(omega_w, dtype=float)))

    def omitted_euler_accelerations(self, angles, dtau) -> np.ndarray:
        """q''_exact - q''_(1) = -E^-1 J^-1 dtau (= -M^-1 E^T dtau) for a torque dtau (ours) that (1) omits."""
        E = euler_rate_matrix(*angles)
        return -np.linalg.solve(E, np.asarray(dtau, dtype=float) / self.inertia)
