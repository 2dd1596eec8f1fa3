"""Acceptance of the pendulum's LQR controllers (issue 3; Bobrow & Pereira da Silva, ABCM 2015, sections 3-4):
the gains against (20), the Routh-Hurwitz bound (24), and Figs. 7, 8 and 11 on the MuJoCo plant with the
controllers in the control callback at 1 kHz behind the motor limits.

Everything is compared in the paper's convention (``conventions.py``): x = [phi, theta, psi, phi', theta', psi'],
tau_paper = -tau_ours, alpha' = -(omega_i + omega_wi). MuJoCo's ``ctrl`` is tau_ours.
"""

import math

import numpy as np
import pytest

from cubli_mj.controllers.pendulum6dof import lqr
from cubli_mj.robots.pendulum6dof import conventions
from cubli_mj.robots.pendulum6dof import experiments as pe
from cubli_mj.robots.pendulum6dof.lqr_report import channel_k_dot, lqr_report
from cubli_mj.robots.pendulum6dof.plant import PendulumPlant
from cubli_mj.robots.pendulum6dof.robot import ROBOT

OFFSET = pe.PHI_OFFSET_PARAMETER  # Figs. 8 and 11: the controller's own 1 deg offset on phi
NO_SPEED_LIMIT = pe.NO_SPEED_LIMIT  # the paper models no motors


@pytest.fixture(scope="module")
def params():
    return ROBOT.load_params()


@pytest.fixture(scope="module")
def gains(params):
    return lqr.design(params)


@pytest.fixture(scope="module")
def plant(params):
    return PendulumPlant.from_params(params)


def simulate(params, controller, seconds, tilt_deg=pe.START_DEG, overrides=()):
    """pe.trajectory with the parameter ``overrides`` applied; returns (trajectory, true paper state x (N, 6))."""
    p = ROBOT.load_params(None, overrides) if overrides else params
    traj = pe.trajectory(p, controller, seconds, tilt_deg)
    return traj, pe.paper_series(traj)[0]


def routh_first_column(coefficients):
    """First column of the Routh array (no zero pivots expected)."""
    c = [float(v) for v in coefficients]
    rows = [c[0::2], c[1::2]]
    while len(rows) < len(c):
        a, b = rows[-2], rows[-1] + [0.0] * (len(rows[-2]) - len(rows[-1]))
        rows.append([(b[0] * a[i + 1] - a[0] * b[i + 1]) / b[0] for i in range(len(a) - 1)] or [0.0])
    return [r[0] for r in rows]


# --- the design --------------------------------------------------------------------------------------------------
def test_controller_registry(params):
    for name in lqr.CONTROLLERS:
        c = ROBOT.make_controller(name, params)
        assert c.name == name
        assert set(c.gains.as_dict()) >= {"K", "wheel_gains", "channels"}
        c.reset()
        assert len(c(0.0, [1.0, 0, 0, 0, 0, 0, 0], [0.0] * 6)) == 3


def test_K_against_paper_20(params, gains, plant):
    """(20) is reproduced to its printed precision in k_phi = k_theta = 3.636 (= m g z_G + sqrt((m g z_G)^2 + 1),
    independent of J_x), k_psi = 1.000 and k_psi_dot = 0.0678 (= sqrt(2 J_z)). It is not in
    k_phi_dot = k_theta_dot = sqrt(2 k_phi J_x): we compute 0.6266 with J_x about O = J_x,G + m z_G^2 = 5.398e-2
    (docs/errata.md P1); (20) prints 0.49, which needs J_x = 3.30e-2 (3.23e-2 .. 3.37e-2 to the printed
    precision). No reading of footnote 3 gives that: J_x = 2.28e-2 taken about O gives 0.407, a point mass at G
    (m z_G^2 = 3.118e-2, the least inertia about O there is) 0.476. Pinned here: docs/errata.md P2."""
    K, paper = gains.K, lqr.PAPER_K
    assert np.allclose(K[paper == 0.0], 0.0, atol=1e-12)
    for i, j in [(0, 0), (1, 1), (2, 2), (2, 5)]:
        assert abs(K[i, j] - paper[i, j]) <= lqr.PAPER_K_PRECISION, (i, j)
    mgz = plant.gravity_stiffness
    k = mgz + math.sqrt(mgz**2 + 1.0)
    assert K[0, 0] == pytest.approx(-k, rel=1e-10) and K[1, 1] == pytest.approx(-k, rel=1e-10)
    assert K[0, 0] == pytest.approx(-3.6362, abs=1e-4)
    assert K[2, 2] == pytest.approx(-1.0, rel=1e-10)
    assert K[2, 5] == pytest.approx(-math.sqrt(2 * plant.J_z), rel=1e-10)
    # the erratum: pinned to our value, and shown not to be the paper's
    for i in (0, 1):
        assert K[i, 3 + i] == pytest.approx(-math.sqrt(2 * k * plant.J_x), rel=1e-10)
        assert K[i, 3 + i] == pytest.approx(-0.62655, abs=1e-5)
        assert abs(K[i, 3 + i] - paper[i, 3 + i]) > 0.13
    J_paper = lqr.inertia_reproducing_k_dot(k, 0.49)
    assert J_paper == pytest.approx(3.3015e-2, rel=1e-4)
    assert channel_k_dot(mgz, J_paper) == pytest.approx(0.49, rel=1e-9)  # the closed form, by Riccati
    assert channel_k_dot(mgz, 2.28e-2) == pytest.approx(0.4072, abs=1e-4)
    assert channel_k_dot(mgz, plant.m * plant.z_G**2) == pytest.approx(0.4762, abs=1e-4)
    report = lqr_report(params)
    assert [e["reproduced"] for e in report["K_entries"]] == [True, False, True, False, True, True]
    lo, hi = report["k_phi_dot_erratum"]["J_x_interval_reproducing_paper_to_print_precision"]
    assert lo < J_paper < hi and not any(lo <= J <= hi for J in (2.28e-2, plant.m * plant.z_G**2, plant.J_x))


def test_channels_21_22_and_closed_loop(gains, plant):
    """a = m g z_G / J_x, b = 1/J_x for phi, theta; a = 0, b = 1/J_z for psi (21); b_alpha = 1/J_r (23). Without
    wheel feedback the phi, theta poles are -5.80 +- 1.60j (zeta = 0.964), psi's -14.74 +- 14.74j (zeta = 0.707)."""
    phi, theta, psi = gains.channels
    for c in (phi, theta):
        assert c.a == pytest.approx(plant.gravity_stiffness / plant.J_x, rel=1e-12)
        assert c.b == pytest.approx(1.0 / plant.J_x, rel=1e-12)
    assert psi.a == 0.0 and psi.b == pytest.approx(1.0 / plant.J_z, rel=1e-12)
    assert phi.b_alpha == pytest.approx(1.0 / plant.J_r, rel=1e-12)
    eig = gains.closed_loop_eigenvalues(wheels=False)
    assert eig.real.max() < -5.8
    assert np.allclose(sorted(np.abs(eig.imag)), [1.596, 1.596, 1.596, 1.596, 14.744, 14.744], atol=1e-3)


def test_routh_hurwitz_bound_24(gains, params):
    """(24) derived for phi'' = a phi - b v, alpha'' = b_alpha v, v = k phi + k_dot phi' + k_w alpha':
    0 < k_w < k_dot (b k - a) / (b_alpha k) = 1.586e-4 N m s for phi and theta. Checked by the Routh array of
    the channel's cubic and by the eigenvalues of the 9-state linear loop (x and the three wheel rates): stable
    for 0 < k_w < bound, a pair on the imaginary axis at the bound, unstable above, and unstable for every
    k_w < 0 (the wheel term entering v with a minus sign). The printed (24), with (a + b k), is 4.31e-4: 2.72
    times the bound, so half of it (the "good margin") would already be unstable. psi (a = 0): s = 0 is a root
    for every k_w; the other two are stable below k_psi_dot J_r / J_z = 7.49e-4."""
    phi = gains.channels[0]
    bound = phi.bound
    assert bound == pytest.approx(1.5856e-4, rel=1e-4)
    printed = phi.as_dict()["wheel_gain_bound_24_printed_with_22_signs"]
    assert printed / bound == pytest.approx((phi.a + phi.b * phi.k) / (phi.b * phi.k - phi.a), rel=1e-12)
    assert printed / bound == pytest.approx(2.719, abs=1e-3)
    assert phi.as_dict()["wheel_gain_bound_24_printed_with_20_signs"] == pytest.approx(-bound, rel=1e-12)
    A, B, K_aug = gains.augmented(wheels=True)

    def loop_eigs(k_w):
        K = K_aug.copy()
        K[0, 6] = -k_w  # phi channel only
        return np.linalg.eigvals(A - B @ K)

    for f in (0.02, 0.3, 0.5, 0.9, 0.99):
        coeffs = lqr.channel_polynomial(phi.a, phi.b, phi.k, phi.k_dot, phi.b_alpha, f * bound)
        assert min(routh_first_column(coeffs)) > 0, f
        assert phi.poles(f * bound).real.max() < 0, f
        eig = loop_eigs(f * bound)
        assert np.sort(eig.real)[-1] == pytest.approx(0.0, abs=1e-9)  # the psi wheel's conserved momentum
        assert np.sort(eig.real)[-2] < 0, f
    for f in (1.01, 1.5, printed / bound / 2, -0.01, -0.5):
        coeffs = lqr.channel_polynomial(phi.a, phi.b, phi.k, phi.k_dot, phi.b_alpha, f * bound)
        assert min(routh_first_column(coeffs)) < 0, f
        assert phi.poles(f * bound).real.max() > 0, f
        assert loop_eigs(f * bound).real.max() > 1e-6, f
    at_bound = phi.poles(bound)
    assert np.abs(at_bound.real).min() < 1e-9 * np.abs(at_bound).max() and np.abs(at_bound.imag).max() > 1.0
    # the chosen gains
    assert gains.wheel_gains == pytest.approx((0.5 * bound, 0.5 * bound, 0.0))
    assert params.controller.wheel_gain_fraction == 0.5
    # psi
    psi = gains.channels[2]
    assert psi.bound == pytest.approx(psi.k_dot * psi.b / psi.b_alpha, rel=1e-12)
    assert psi.bound == pytest.approx(7.490e-4, rel=1e-3)
    for f, stable in ((0.0, True), (0.5, True), (0.99, True), (1.01, False), (2.0, False)):
        poles = sorted(psi.poles(f * psi.bound), key=lambda z: abs(z))
        assert abs(poles[0]) < 1e-9
        assert (max(p.real for p in poles[1:]) < 0) == stable, f


def test_exact_linearization_15_16_and_controller_boundary(gains, params):
    """u(x, v) of (12)-(13): du/dx = 0 and du/dv = I at the origin (15)-(16), and it makes (2) linear (14).
    The controller's MuJoCo -> paper conversion equals conventions.paper_state (plus the phi offset), and its
    output is tau_ours = -u_paper."""
    model = lqr.euler_model(params)
    h = 1e-6
    du_dx = np.column_stack([(model.exact_linearization(h * e, np.zeros(3))
                              - model.exact_linearization(-h * e, np.zeros(3))) / (2 * h) for e in np.eye(6)])
    du_dv = np.column_stack([(model.exact_linearization(np.zeros(6), h * e)
                              - model.exact_linearization(np.zeros(6), -h * e)) / (2 * h) for e in np.eye(3)])
    assert np.abs(du_dx).max() < 1e-8 and np.allclose(du_dv, np.eye(3), atol=1e-8)
    rng = np.random.default_rng(3)
    p = params.with_overrides({"controller.phi_sensor_offset_deg": 1.0})
    c = ROBOT.make_controller("lqr-exact-wheels", p)
    for _ in range(10):
        x = np.concatenate([rng.uniform(-0.7, 0.7, 3), rng.normal(size=3)])
        v = rng.normal(size=3)
        u = model.exact_linearization(x, v)
        assert np.allclose(model.accelerations(x[:3], x[3:], u), gains.A_hat @ x + gains.B_hat @ v, atol=1e-10)
        qpos, qvel = conventions.initial_state(np.degrees(x[:3]), x[3:], rng.normal(scale=100.0, size=3))
        xm = np.array(c.paper_state(list(qpos), list(qvel)))
        assert np.allclose(xm, conventions.paper_state(qpos, qvel) + [math.radians(1.0), 0, 0, 0, 0, 0], atol=1e-10)
        alpha_dot = -(qvel[:3] + qvel[3:])
        v = -gains.K @ xm + np.array(gains.wheel_gains) * alpha_dot
        assert np.allclose(c(0.0, list(qpos), list(qvel)), -model.exact_linearization(xm, v), atol=1e-12)


# --- Figs. 7, 8, 11 ----------------------------------------------------------------------------------------------
def test_fig7_lqr_exact_settles_from_5_degrees(params, gains):
    """Fig. 7: phi = theta = psi = 5 deg at rest, lqr-exact. Settling times (2 % band, 0.1 deg): phi 0.91 s,
    theta 0.89 s, psi 0.27 s (the linear design's: 0.91, 0.91, 0.29 s); peak torques |tau_1..3| = 0.288, 0.343,
    0.087 N m. The response follows the linear closed loop exp((A - B K) t) x0 to within 0.11 deg: the exact
    linearization cancels (1)'s nonlinearity, not what (1) omits (the wheels' gyroscopic torque J_r w x w_w,
    analytic.py), which is what is left. The x and y wheels end at -1887 and -1799 rad/s (momentum
    m g z_G * integral of phi), 94 % of the assumed 2000 rad/s no-load speed: 5 deg is near the limit of what
    the assumed motors can recover from (test_recovery_limits)."""
    traj, x = simulate(params, "lqr-exact", 3.0)
    assert not traj.diverged
    times = pe.settling_times(traj, x)  # 0.1 deg band
    assert times[0] == pytest.approx(0.91, abs=0.05) and times[1] == pytest.approx(0.89, abs=0.05)
    assert times[2] == pytest.approx(0.27, abs=0.03)
    assert np.abs(x[traj.t > 2.0, :3]).max() < math.radians(1e-3)
    peaks = np.abs(traj.ctrl).max(axis=0)
    assert peaks == pytest.approx([0.288, 0.343, 0.087], abs=0.01)
    lin = pe.linear_response(gains, x[0], traj.t)
    assert np.abs(lin[:, :3] - x[:, :3]).max() < math.radians(0.15)
    assert np.abs(traj.qvel[-1, 3:5]).max() < params.motor.no_load_speed


def test_fig8_phi_offset_holds_a_wrong_angle_and_the_wheel_runs_away(params, gains, plant):
    """Fig. 8: a 1 deg additive error on the phi measurement, lqr-exact, no wheel feedback, the speed limit
    lifted (the paper models no motors). phi settles (by 3 s) at phi_ss = -k delta / (k - m g z_G) = -1.8594 deg
    in the linear channel, -1.85912 deg from the nonlinear balance (pe.fig8_steady_state; MuJoCo: -1.85912), tau_x
    stays at m g z_G sin(phi_ss) = 0.05453 N m (ours: tau_1 = +0.05453), and the x wheel accelerates at
    tau_1 / J_r = 2147 rad/s^2 for ever (measured 2146.6 over 3-5 s)."""
    traj, x = simulate(params, "lqr-exact", 5.0, overrides=OFFSET + NO_SPEED_LIMIT)
    assert not traj.diverged
    mgz, delta = plant.gravity_stiffness, math.radians(1.0)
    k = gains.channels[0].k
    phi_lin = -k * delta / (k - mgz)
    phi_ss = pe.fig8_steady_state(k, mgz, delta)
    assert math.degrees(phi_lin) == pytest.approx(-1.8594, abs=1e-4)
    assert math.degrees(phi_ss) == pytest.approx(-1.85912, abs=1e-5)
    late = traj.t >= 3.0
    assert x[late, 0] == pytest.approx(phi_ss, abs=math.radians(1e-5))
    assert np.abs(x[late, 1:3]).max() < math.radians(1e-3)
    tau = -mgz * math.sin(phi_ss)  # ours
    assert tau == pytest.approx(0.05453, abs=1e-5)
    assert traj.ctrl[late, 0] == pytest.approx(tau, rel=2e-3)
    assert np.abs(traj.ctrl[late, 1:]).max() < 1e-6
    slope = np.polyfit(traj.t[late], traj.qvel[late, 3], 1)[0]
    assert slope == pytest.approx(tau / plant.J_r, rel=1e-3)  # 2147 rad/s^2
    assert traj.qvel[-1, 3] > 6000.0


def test_fig8_behind_the_assumed_motors_the_pendulum_falls(params, plant):
    """With the parameter file's motors the runaway wheel reaches, after about 2.1 s, the speed where the
    speed-torque line can no longer give tau_1 (w = w_nl (1 - tau_1 / tau_max) = 1945 rad/s), and the pendulum
    falls (60 deg) within a second."""
    free, _ = simulate(params, "lqr-exact", 4.0, overrides=OFFSET + NO_SPEED_LIMIT)
    traj, _ = simulate(params, "lqr-exact", 4.0, overrides=OFFSET)
    tau = free.ctrl[-1, 0]
    assert tau > 0 and free.qvel[-1, 3] > 0  # ours: the x wheel runs away forwards
    _, t_lost = pe.torque_lost_time(free, params, tau)
    assert 1.8 < t_lost < 2.4
    assert traj.diverged and t_lost < traj.t[-1] < t_lost + 1.0


def test_fig11_wheel_feedback_finds_the_true_upright(params, gains, plant):
    """Fig. 11: the Fig. 8 case with wheel-speed feedback (lqr-exact-wheels, k_w = 0.5 x bound (24) on phi and
    theta), the parameter file's motors. phi returns to the true upright (not the measured one), tau_x decays to
    zero and the x wheel settles where v = 0: k delta + k_w alpha' = m g z_G (delta - sin delta), i.e.
    omega_w1 = -alpha' = 800.49 rad/s. Settling (0.1 deg band): phi 2.51 s, theta 2.47 s, psi 1.20 s. The slower,
    less damped poles -1.68 +- 4.02j (zeta = 0.39, against 0.96 without wheel feedback) swing phi to -3.78 deg
    (0.61 s) and back over zero to +0.94 deg (1.41 s), theta to -2.47 and +0.64 deg: more than the paper's "small
    overshoot" (a smaller fraction damps it: 0.25 of the bound gives -2.76 and +0.006 deg, settling in 2.04 s,
    but leaves the wheel at 1601 rad/s; the assumed 2000 rad/s motors need a fraction above 0.2 at a 1 deg
    offset)."""
    traj, x = simulate(params, "lqr-exact-wheels", 10.0, overrides=OFFSET)
    assert not traj.diverged
    times = pe.settling_times(traj, x)  # 0.1 deg band
    assert times == pytest.approx([2.51, 2.47, 1.20], abs=0.1)
    late = traj.t >= 8.0
    assert np.abs(x[late, :3]).max() < math.radians(1e-4)
    peak = np.abs(traj.ctrl[:, 0]).max()
    assert np.abs(traj.ctrl[late, :]).max() < 1e-5 * peak
    mgz, delta = plant.gravity_stiffness, math.radians(1.0)
    phi = gains.channels[0]
    w_ss = -pe.fig11_wheel_speed(phi.k, phi.k_w, mgz, delta)  # ours: minus the paper's alpha'
    assert w_ss == pytest.approx(800.49, abs=0.01)
    assert traj.qvel[-1, 3] == pytest.approx(w_ss, rel=1e-5)
    assert np.abs(traj.qvel[late, 3] - w_ss).max() < 1e-3 * w_ss
    assert np.abs(traj.qvel[-1, 4:]).max() < 1e-3
    assert np.degrees(x[:, 0].min()) == pytest.approx(-3.78, abs=0.05)
    assert np.degrees(x[traj.t > 1.0, 0].max()) == pytest.approx(0.94, abs=0.05)


# --- standard vs exact linearization -----------------------------------------------------------------------------
def test_lqr_and_lqr_exact_agree_near_the_equilibrium(params):
    """(15)-(16): u_exact - u_lqr is second order in x, so the two closed loops differ by a fraction of the
    tilt that grows linearly with it: from 1 deg the angles differ by at most 0.40 % of the tilt (0.004 deg) and
    the torques by 1.8 % of the peak; from 2 deg by 0.80 % and 3.6 %; from 5 deg by 2.0 % and 9.3 %."""
    rel = {}
    for tilt in (1.0, 2.0):
        a, xa = simulate(params, "lqr", 3.0, tilt)
        b, xb = simulate(params, "lqr-exact", 3.0, tilt)
        angles = np.abs(xa[:, :3] - xb[:, :3]).max() / math.radians(tilt)
        torques = np.abs(a.ctrl - b.ctrl).max() / np.abs(a.ctrl).max()
        rel[tilt] = (angles, torques)
    assert rel[1.0][0] < 0.005 and rel[1.0][1] < 0.02
    assert rel[2.0][0] / rel[1.0][0] == pytest.approx(2.0, rel=0.05)
    assert rel[2.0][1] / rel[1.0][1] == pytest.approx(2.0, rel=0.05)


def test_recovery_limits(params):
    """The largest phi = theta = psi = X (at rest, 10 s) each law recovers from, by bisection.

    Behind the parameter file's motors (2 N m, 2000 rad/s no-load) the wheels' momentum capacity
    J_r w_nl = 0.0508 N m s binds: the linear loop needs m g z_G (2 zeta / omega_n) X of it per tilt axis, so
    X < 5.41 deg. lqr recovers up to 5.415 deg (fails at 5.418), lqr-exact only up to 5.280 deg (fails at 5.283):
    its inverse dynamics spend more momentum on the x wheel (1887 vs 1836 rad/s at 5 deg).

    With only the torque limit (speed limit lifted, divergence check at 89.9 deg; bracketed here,
    the experiment pendulum-recovery-limit bisects): lqr recovers up to 83.8 deg, lqr-exact only up to 59.2 deg,
    where its J(q)^-1 ~ 1/cos(theta) asks for more than 2 N m."""
    predicted = pe.momentum_capacity_limit_deg(params)
    assert predicted == pytest.approx(5.41, abs=0.01)
    limits = {}
    for controller in ("lqr", "lqr-exact"):
        # recovers from 5.0 (else ValueError), not from 5.6 (hi None otherwise); 6 steps: 0.01 deg
        lo, hi = pe.largest_recovered_tilt(params, controller, 5.0, 5.6, steps=6, duration=10.0)
        assert hi is not None
        limits[controller] = lo
    assert limits["lqr"] == pytest.approx(5.415, abs=0.015)
    assert limits["lqr-exact"] == pytest.approx(5.280, abs=0.015)
    assert limits["lqr"] - limits["lqr-exact"] > 0.1
    assert limits["lqr"] == pytest.approx(predicted, rel=0.01)
    torque_only = ROBOT.load_params(None, pe.RECOVERY_LIMITS["torque only"][0])
    assert torque_only.motor.no_load_speed == 1e9 and torque_only.simulation.divergence_tilt_deg == 89.9
    # the nonlinearity is what separates them far from upright: bracket both limits from above and below
    assert pe.recovers(torque_only, "lqr", 83.5) and not pe.recovers(torque_only, "lqr", 84.5)
    assert pe.recovers(torque_only, "lqr-exact", 57.0) and not pe.recovers(torque_only, "lqr-exact", 62.0)
