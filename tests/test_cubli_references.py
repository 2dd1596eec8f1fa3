"""Time-varying attitude references with feed-forward (controllers/cubli/references.py): the firmware's minimum-jerk
yaw turn and sinusoidal yaw reference (Bobrow parameters.h lines 124-134, 9.3), their exact derivatives, and
tracking them on the MuJoCo Cubli."""

import math

import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.controllers.cubli import make_gains, reference_quaternions, references
from cubli_mj.params import ParamError
from cubli_mj.robots.cubli import conventions, plant
from cubli_mj.robots.cubli.plant import CubliPlant


def _omega_from_q(ref, t, h=1e-5):
    """2 conj(q_r) o dq_r/dt by central differences (vector part), in the reference's body frame."""
    dq = (np.array(ref(t + h)[0]) - np.array(ref(t - h)[0])) / (2 * h)
    return 2.0 * quat.multiply(quat.conjugate(np.array(ref(t)[0])), dq)


@pytest.mark.parametrize("ref", [references.min_jerk_yaw(), references.sine_yaw(),
                                 references.sine_yaw(amplitude=0.7, period=3.0),
                                 references.min_jerk_yaw(q_base=conventions.q_tilted(0.2))])
def test_feedforward_is_the_exact_derivative(ref):
    times = np.concatenate([np.linspace(0.0, 26.0, 53), [5.001, 24.999, 0.013, 0.037]])
    worst_w = worst_a = 0.0
    for t in times:
        q, w, a = ref(t)
        assert math.isclose(sum(v * v for v in q), 1.0, rel_tol=1e-14)
        wq = _omega_from_q(ref, t)
        assert abs(wq[0]) < 1e-8  # the scalar part of 2 conj(q) q' vanishes for a unit quaternion
        scale = 1.0 + np.abs(w).max()
        worst_w = max(worst_w, np.abs(wq[1:] - w).max() / scale)
        h = 1e-5
        da = (np.array(ref(t + h)[1]) - np.array(ref(t - h)[1])) / (2 * h)
        worst_a = max(worst_a, np.abs(da - a).max() / (1.0 + np.abs(a).max()))
    assert worst_w < 1e-6  # measured 3e-10 (min-jerk), 2e-9 (sine): the finite differences' own error
    assert worst_a < 1e-6  # measured 5e-11 (min-jerk), 4e-8 (sine)
    # the axis is the world vertical in the body frame: the body diagonal at q_u
    assert np.allclose(references.min_jerk_yaw().axis, conventions.DIAGONAL, atol=1e-15)


def test_min_jerk_profile_ends_and_firmware_constants():
    prof = references.MinimumJerkProfile()  # pos_traj = 2 pi, t_rest = 5, t_traj = 20
    P, t0, T = 2 * math.pi, 5.0, 20.0
    assert prof(t0) == (0.0, 0.0, 0.0) and prof(0.0) == (0.0, 0.0, 0.0)
    assert prof(t0 + T) == (P, 0.0, 0.0)  # exactly 2 pi, at rest
    assert prof(t0 + T + 7.0) == (P, 0.0, 0.0)
    eps = 1e-9  # continuity at both ends: velocity and acceleration go to zero
    for t in (t0 + eps, t0 + T - eps):
        psi, v, a = prof(t)
        assert abs(v) < 1e-12 and abs(a) < 1e-8
    assert prof(t0 + T - eps)[0] == pytest.approx(P, abs=1e-12)
    assert prof(t0 + T / 2) == pytest.approx((P / 2, 1.875 * P / T, 0.0), abs=1e-15)  # peak rate 15/8 P/T
    # parameters.h lines 128-130 are the quintic's initial jerk, -initial snap and constant crackle
    k = prof.firmware_constants()
    d = prof.derivatives(t0 + 1e-12)
    assert k["jer_0"] == pytest.approx(60 * P / T**3, rel=1e-15) == pytest.approx(d[3], rel=1e-9)
    assert k["sna_0"] == pytest.approx(-d[4], rel=1e-9) and k["cra_0"] == pytest.approx(d[5], rel=1e-15)
    # integrating crackle -> position from (jer_0, -sna_0, cra_0) at rest, as the firmware presumably does at
    # 1 kHz, gives the same profile (Taylor: jer_0 s^3/6 - sna_0 s^4/24 + cra_0 s^5/120)
    dt, x = 1e-3, [0.0, 0.0, 0.0, k["jer_0"], -k["sna_0"]]  # pos, vel, acc, jerk, snap
    worst = 0.0
    for n in range(1, int(round(T / dt)) + 1):
        s = dt  # exact polynomial step of the chain (constant crackle)
        c = k["cra_0"]
        x = [x[0] + x[1] * s + x[2] * s**2 / 2 + x[3] * s**3 / 6 + x[4] * s**4 / 24 + c * s**5 / 120,
             x[1] + x[2] * s + x[3] * s**2 / 2 + x[4] * s**3 / 6 + c * s**4 / 24,
             x[2] + x[3] * s + x[4] * s**2 / 2 + c * s**3 / 6,
             x[3] + x[4] * s + c * s**2 / 2,
             x[4] + c * s]
        if n % 1000 == 0:
            worst = max(worst, abs(x[0] - prof(t0 + n * dt)[0]), abs(x[1] - prof(t0 + n * dt)[1]))
    assert worst < 1e-9
    assert x[0] == pytest.approx(P, abs=1e-9) and abs(x[1]) < 1e-9 and abs(x[2]) < 1e-9


def test_reference_ends_at_the_start_attitude_after_a_full_turn():
    ref = references.min_jerk_yaw()
    q_u = conventions.q_upright()
    assert quat.angle_between(np.array(ref(0.0)[0]), q_u) < 1e-12
    assert quat.angle_between(np.array(ref(25.0)[0]), q_u) < 1e-7  # q_z(2 pi) o q_u = -q_u: the same attitude
    assert quat.angle_between(np.array(ref(15.0)[0]), q_u) == pytest.approx(math.pi, abs=1e-9)  # half a turn
    assert conventions.tilt_of(ref(15.0)[0]) < 1e-7  # about the vertical: never tilted


def test_parameters_validate_with_one_line_errors(cubli_params):
    p = cubli_params
    assert (p.controller.min_jerk_yaw_angle, p.controller.min_jerk_yaw_rest, p.controller.min_jerk_yaw_duration) \
        == (2 * math.pi, 5.0, 20.0)
    assert (p.controller.sine_yaw_amplitude, p.controller.sine_yaw_period) == (math.pi / 36 / 100, 10 / 100)
    for key, value, expect in [("controller.reference", "spiral", "'min_jerk_yaw', 'sine_yaw'"),
                               ("controller.min_jerk_yaw_duration", 0.0, "> 0"),
                               ("controller.sine_yaw_period", -1.0, "> 0")]:
        with pytest.raises(ParamError) as info:
            plant.load(None, [f"{key}={value}"])
        assert key in str(info.value) and expect in str(info.value) and "\n" not in str(info.value)


def _track(cubli, params, controller, seconds, tilt_deg=0.0):
    sim = cubli.make_simulation(params, cubli.make_controller(controller, params))
    sim.set_state(*conventions.initial_state(tilt_deg))
    traj = sim.run(seconds)
    q_r = reference_quaternions(params, traj.t)
    err = np.degrees([quat.angle_between(q, r) for q, r in zip(traj.qpos[:, :4], q_r)])
    return traj, err


def test_nonlinear_tracks_the_min_jerk_turn_better_with_feedforward(cubli, cubli_params):
    """With omega_r, omega_r_dot fed forward the tracking error is what (6.28)'s wheel-velocity feedback leaves:
    to turn the body the wheels must spin the other way (H_z = 0), and at u = 0 the attitude term balances the
    wheel term, kp phi = kdw |omega_w| (phi the error angle about the diagonal): 0.14 deg at the peak wheel speed
    of 10.6 rad/s. Without feed-forward the reference runs ahead by the rate error's lag: ~5.6 deg."""
    p = cubli_params.with_overrides({"controller.reference": "min_jerk_yaw"})
    traj, err = _track(cubli, p, "nonlinear", 25.0)
    assert not traj.diverged
    g = make_gains(p, "velocity")
    predicted = math.degrees(g.kdw * np.linalg.norm(traj.qvel[:, 3:], axis=1).max() / g.kp)
    assert err.max() == pytest.approx(predicted, rel=0.03)  # measured 0.1435 vs 0.1435 deg
    assert err.max() < 0.2 and err[-1] < 0.02  # at the end of the turn (t = 25 s): measured 0.011 deg
    P = CubliPlant.from_params(p)  # the wheels hold the turn's momentum: peak wheel speed from H_z = 0
    peak_rate = 1.875 * p.controller.min_jerk_yaw_angle / p.controller.min_jerk_yaw_duration
    assert np.abs(traj.qvel[:, 3:]).max() == pytest.approx((P.I_spin + P.I_w) * peak_rate / (math.sqrt(3) * P.I_w),
                                                           rel=0.01)
    traj0, err0 = _track(cubli, p.with_overrides({"controller.reference_feedforward": False}), "nonlinear", 25.0)
    assert not traj0.diverged
    assert err0.max() > 20 * err.max()  # measured 5.64 deg


def test_sine_reference_keeps_the_wheel_speeds_bounded(cubli, cubli_params):
    """9.3 (Fig. 68) with wheel-angle feedback (6.37): from a 5 deg tilt the Cubli recovers and follows the 10 Hz,
    0.05 deg yaw sinusoid. Without friction the wheels oscillate about zero with the amplitude H_z = 0 asks for,
    (I_spin + I_w) A w / (sqrt(3) I_w) per wheel (0.986 rad/s; measured 0.996), their angles back at zero. With
    the wheel friction on, the 20 zero crossings a second of each wheel leave the Coulomb compensation (4.123)
    mismatched against MuJoCo's frictionloss: the wheels wander a little more (measured up to 2.2 rad/s after
    8 s, zero-mean to 0.4 rad/s) but stay bounded and do not grow."""
    p = cubli_params.with_overrides({"controller.reference": "sine_yaw"})
    c, P = p.controller, CubliPlant.from_params(p)
    w = 2 * math.pi / c.sine_yaw_period
    amp = (P.I_spin + P.I_w) * c.sine_yaw_amplitude * w / (math.sqrt(3) * P.I_w)
    traj, err = _track(cubli, p.with_overrides({"friction.enabled": False}), "nonlinear-angle", 14.0, tilt_deg=5.0)
    assert not traj.diverged
    late = traj.t > 12.0
    wheels = traj.qvel[late, 3:]
    assert np.abs(wheels).max() == pytest.approx(amp, rel=0.03)
    assert np.abs(wheels.mean(axis=0)).max() < 0.02 * amp  # zero-mean
    theta = traj.qpos[late, 4:]  # the wheel angles oscillate about zero with amplitude amp / w (0.016 rad)
    assert np.abs(theta).max() < 1.3 * amp / w and np.abs(theta.mean(axis=0)).max() < 0.3 * amp / w
    assert err[late].max() < 0.1 * math.degrees(c.sine_yaw_amplitude)  # it follows the 0.05 deg wiggle
    traj, _ = _track(cubli, p, "nonlinear-angle", 14.0, tilt_deg=5.0)
    assert not traj.diverged
    wheels = np.abs(traj.qvel[:, 3:]).max(axis=1)
    assert wheels[traj.t > 8.0].max() < 3.0 * amp
    assert wheels[traj.t > 11.0].max() < 1.2 * wheels[(traj.t > 8.0) & (traj.t < 11.0)].max()
