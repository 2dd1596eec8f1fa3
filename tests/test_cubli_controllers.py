"""Acceptance of the Cubli's controllers (issue 2): Bobrow's Ch. 8 simulations, run on the MuJoCo plant with
the controllers in the control callback at 1 kHz behind the motor limits."""

import math

import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.controllers.cubli import CONTROLLER_WHEEL_FEEDBACK, make_gains
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.experiments import ch8
from cubli_mj.robots.cubli.plant import CubliPlant


def simulate(controller, seconds, overrides=(), tilt_deg=ch8.START_TILT_DEG, omega=(0.0, 0.0, 0.0)):
    """ch8.run from rest at ``tilt_deg`` (q_ne (4.139)); returns (run, trajectory, tilt [deg])."""
    r = ch8.run(controller, controller, seconds, overrides, tilt=tilt_deg, omega=omega)
    return r, r.trajectory, ch8.tilt_deg(r.trajectory)


def last_time_above(t, x, level):
    above = np.nonzero(x > level)[0]
    return 0.0 if len(above) == 0 else float(t[above[-1]])


def test_controller_registry(cubli, cubli_params):
    assert cubli.controllers == ("nonlinear", "nonlinear-angle", "nonlinear-attitude", "linear", "backstepping",
                                 "none")
    for name in cubli.controllers:
        assert cubli.make_controller(name, cubli_params).name == name


def test_gains_follow_the_thesis_formulas_under_the_thesis_model(cubli_params):
    """gain_model = thesis reproduces the firmware's parameters.h lines 63-85 from Table 1."""
    p = cubli_params.with_overrides({"controller.gain_model": "thesis"})
    P = CubliPlant.from_params(p)
    mgl = P.m_bar * P.g * P.l
    w = math.sqrt(mgl * math.sqrt(3) / (P.I_bar_xx - P.I_bar_xy))  # omega_n_0, line 67
    delta, gamma = mgl * math.sqrt(3) / P.I_w, (P.I_bar_xx - P.I_bar_xy) / P.I_w  # lines 70-71
    a, z = 0.2, math.sqrt(2) / 2
    g = make_gains(p, "angle")
    assert g.kpw == pytest.approx(a**2 * z**2 * w**4 / delta, rel=1e-14)  # line 82
    assert g.kdw == pytest.approx(2 * a * z * w**3 * (1 + a * z**2) / delta, rel=1e-14)  # line 83
    assert g.kp == pytest.approx(w**2 * (1 + a * z**2 * (4 + a)) + gamma * g.kpw, rel=1e-14)  # line 84
    assert g.kd == pytest.approx(2 * z * w * (1 + a) + gamma * g.kdw, rel=1e-14)  # line 85
    assert w == pytest.approx(11.691, abs=1e-3)


def test_nonlinear_from_10_degrees(cubli_params):
    """Tilt under 1 deg within 1 s and under 0.1 deg by 5 s; the wheels decay with the designed real pole
    alpha zeta omega_n (alpha = 0.2: five times slower than the tilt poles' zeta omega_n)."""
    r, traj, tilt = simulate("nonlinear", 5.0)
    g = make_gains(r.params, CONTROLLER_WHEEL_FEEDBACK["nonlinear"])  # the law's own gains
    assert not traj.diverged
    assert last_time_above(traj.t, tilt, 1.0) < 1.0
    assert last_time_above(traj.t, tilt, 0.1) < 5.0 and tilt[-1] < 0.1
    assert np.abs(traj.ctrl).max() <= cubli_params.motor.torque_limit
    wheel = ch8.wheel_norm(traj)
    window = (traj.t >= 2.0) & (traj.t <= 5.0)
    rate = -np.polyfit(traj.t[window], np.log(wheel[window]), 1)[0]
    designed = g.alpha * g.zeta * g.omega_n
    assert rate == pytest.approx(designed, rel=0.03)  # measured 1.168 vs 1.169 1/s: time constant 0.856 s
    assert wheel[-1] < 0.01 * wheel.max()


def test_nonlinear_attitude_holds_q_ne_until_the_wheels_reach_their_speed_limit():
    """Fig. 63b: started at the reference q_ne (4.139), the attitude-only law holds the wrong attitude while
    the wheels absorb the gravity torque m_c g |r_c| sin(10 deg) at a constant rate, until the motors' speed
    envelope can no longer deliver it; then the Cubli falls."""
    r, traj, tilt = simulate("nonlinear-attitude", 5.0, ch8.Q_NE, tilt_deg=10.0)
    p = r.params
    assert p.controller.reference == "q_ne" and p.controller.reference_tilt_deg == 10.0
    err = ch8.attitude_error_deg(traj, conventions.q_tilted(math.radians(10.0)))
    P = CubliPlant.from_params(p)
    # m_c g |r_c| sin(10 deg) / sqrt(2) about e_u on wheels 1, 2; the envelope leaves tau_max (1 - w/w_nl): it can
    # no longer hold once w > w_nl (1 - tau/tau_max), reached at the constant acceleration tau / I_w
    per_wheel_torque, t_lost = ch8.hold_lost_time(p)
    held = traj.t < 0.9 * t_lost
    assert err[held].max() < 0.05
    accel = np.polyfit(traj.t[held], traj.qvel[held, 4], 1)[0]
    assert accel == pytest.approx(per_wheel_torque / P.I_w, rel=0.02)  # ~876 rad/s^2 on wheel 2 (and -876 on 1)
    # once the torque is lost, falling from 10 to 45 deg takes a few tenths of a second
    assert traj.diverged and t_lost < traj.t[-1] < t_lost + 0.6


def test_nonlinear_finds_the_true_equilibrium_with_wheels_at_constant_speed():
    """Fig. 64 at the 4 deg misalignment of 9.1: with wheel-velocity feedback the Cubli settles at the true
    upright, the wheels at the constant speed where the regulator's attitude term and wheel term balance:
    2 k_p tan(phi/2) = k_dw |omega_w| (u = 0 in (6.28))."""
    offset = 4.0
    r, traj, tilt = simulate("nonlinear", 15.0, ch8.Q_NE + (f"controller.reference_tilt_deg={offset:g}",),
                             tilt_deg=offset)
    assert not traj.diverged
    assert tilt[-1] < 0.01  # at the true equilibrium, not at the 4 deg reference
    w_ss = ch8.steady_wheel_speed(r.params, offset)
    wheels = ch8.wheel_norm(traj)
    assert wheels[-1] == pytest.approx(w_ss, rel=2e-3)  # 511 rad/s
    assert abs(wheels[-1] - wheels[-2001]) < 1e-3 * w_ss  # constant over the last 2 s


def test_at_the_full_10_degree_offset_the_wheel_speed_needed_exceeds_the_motors():
    """With q_ne at 10 deg the balance above needs 1281 rad/s of wheel speed, more than the 703 rad/s no-load
    speed: behind the real motor limits the Cubli falls; with the speed limit lifted it settles (Fig. 64)."""
    r, traj, _ = simulate("nonlinear", 5.0, ch8.Q_NE, tilt_deg=10.0)
    w_ss = ch8.steady_wheel_speed(r.params, 10.0)
    assert w_ss / math.sqrt(2) > r.params.motor.no_load_speed  # per wheel (wheels 1 and 2)
    assert traj.diverged
    r, traj, tilt = simulate("nonlinear", 20.0, ch8.Q_NE + ch8.NO_SPEED_LIMIT, tilt_deg=10.0)
    assert r.params.motor.no_load_speed == 1e6
    assert not traj.diverged and tilt[-1] < 0.01
    assert ch8.wheel_norm(traj)[-1] == pytest.approx(w_ss, rel=2e-3)


def test_nonlinear_angle_over_60_s_converges_when_nothing_excites_yaw():
    """Fig. 65b shows the wheels converging and then drifting. From a pure tilt the vertical angular momentum
    H_z is zero and stays zero (b = 0, parameters.h), and in the closed loop (6.41) the yaw factor is
    s (s^3 + ... - eps k_pw) with eps = b / I_w = 0: nothing drives the marginal yaw mode, so the wheels
    converge and stay: the simulation shows no drift (with friction off they reach exactly zero)."""
    r, traj, tilt = simulate("nonlinear-angle", 60.0, ch8.NO_FRICTION)
    assert not r.params.friction.enabled
    wheels = ch8.wheel_norm(traj)
    assert not traj.diverged
    assert wheels[traj.t >= 20].max() < 1e-3 * wheels.max()
    assert np.abs(traj.qpos[-1, 4:]).max() < 1e-3
    # with the wheel friction on, the Coulomb term leaves a small bounded limit cycle, not a drift
    _, traj, _ = simulate("nonlinear-angle", 60.0)
    wheels = ch8.wheel_norm(traj)
    late = wheels[traj.t >= 20]
    assert late.max() < 0.02 * wheels.max() and late[-5000:].max() < 1.5 * late[:5000].max()


def test_nonlinear_angle_drifts_with_the_yaw_angle_once_yaw_momentum_exists():
    """The drift of Fig. 65b appears as soon as H_z != 0 (a yaw push, here an initial yaw rate): (6.41)'s yaw
    factor has a double root at 0 (eps = 0), so the yaw angle and the wheel angles ramp. Setting u = 0 on the
    yaw axis with H_z = (I_spin + I_w) psi_dot + I_w omega_wd conserved gives the ramp rates
    psi_dot = H_z / (I_spin + I_w - I_w k_p / k_pw) and omega_wd = -k_p psi_dot / k_pw."""
    assert ch8.YAW_RATE == 0.05
    r, traj, _ = simulate("nonlinear-angle", 60.0, ch8.NO_FRICTION, omega=ch8.YAW_RATE * conventions.DIAGONAL)
    _, yaw_rate, wheel_rate = ch8.yaw_momentum_rates(r.params, r)
    late = traj.t >= 30
    yaw = np.radians(ch8.yaw_deg(traj)[late])
    wheel_angle = traj.qpos[late, 4:] @ conventions.DIAGONAL
    assert np.polyfit(traj.t[late], yaw, 1)[0] == pytest.approx(yaw_rate, rel=0.01)
    assert np.polyfit(traj.t[late], wheel_angle, 1)[0] == pytest.approx(wheel_rate, rel=0.01)
    assert abs(traj.qpos[-1, 4:] @ conventions.DIAGONAL) > 40.0  # the wheel angles keep growing (~90 rad)


def test_linear_stabilizes_from_10_degrees_more_slowly():
    """The firmware's linear regulator (no feedback linearization) with the same gains also recovers from 10 deg;
    without gravity compensation only k_p - omega_n0^2 = 0.2 omega_n0^2 of stiffness is left, so it is slow."""
    _, lin, lin_tilt = simulate("linear", 20.0)
    _, non, non_tilt = simulate("nonlinear", 20.0)
    # measured: 0.96 deg at 6 s, 0.11 deg at 10 s, 0.009 deg at 20 s (nonlinear: under 0.1 deg from 2.7 s)
    assert not lin.diverged and lin_tilt[lin.t > 15.0].max() < 0.1 and lin_tilt[-1] < 0.03
    assert last_time_above(lin.t, lin_tilt, 1.0) > 2 * last_time_above(non.t, non_tilt, 1.0)
    assert np.abs(lin.ctrl).max() < np.abs(non.ctrl).max()


def test_zero_torque_falls(cubli_params):
    _, traj, tilt = simulate("none", 2.0)
    assert traj.diverged and tilt[-1] > cubli_params.simulation.divergence_tilt_deg


def test_nonlinear_tracks_a_rotating_reference(cubli_params):
    """The feed-forward terms of (6.28): a reference spinning about the vertical at omega_r (given in the
    reference frame, rotated into the body frame by q_e (6.7)) is tracked at its rate with no tilt. With
    H_z = 0 the wheels must counter-spin, and the wheel-velocity term then holds a constant yaw lag phi with
    2 k_p tan(phi/2) = k_dw |omega_w| (u = 0 on the yaw axis)."""
    from cubli_mj.controllers.cubli.quaternion_regulator import QuaternionRegulator

    rate = 0.5  # rad/s about the vertical (the body diagonal at upright)
    q_u = conventions.q_upright()

    def spinning(t):
        q_r = quat.multiply(q_u, quat.from_axis_angle(conventions.DIAGONAL, rate * t))
        return tuple(q_r), tuple(rate * conventions.DIAGONAL), (0.0, 0.0, 0.0)

    p = cubli_params.with_overrides({"friction.enabled": False})
    gains = make_gains(p, "velocity")
    c = QuaternionRegulator("nonlinear", CubliPlant.from_params(p), gains, spinning, "velocity")
    traj = ch8.run("spinning reference", None, 6.0, tilt=0.0, params=p, controller_object=c).trajectory
    late = traj.t > 4.0
    err = np.array([quat.angle_between(q, spinning(t)[0]) for t, q in zip(traj.t[late], traj.qpos[late, :4])])
    wheel_speed = ch8.wheel_norm(traj)[late]
    lag = 2 * np.arctan(gains.kdw * wheel_speed / (2 * gains.kp))
    assert np.allclose(err, lag, rtol=1e-3)  # 0.12 deg with the wheels at 15.6 rad/s
    assert np.allclose(traj.qvel[late, :3] @ conventions.DIAGONAL, rate, atol=1e-4)
    assert np.radians(ch8.tilt_deg(traj)).max() < 1e-4
