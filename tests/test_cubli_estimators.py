"""Bobrow's Cubli estimators (thesis Ch. 7, firmware App. B.1.2-B.1.3) on synthetic signals (no MuJoCo).

Wheel: observer (7.8), l_dw = 50 1/s at 1 kHz. Attitude: complementary filter (7.18)-(7.29), l_ds = 0.02
1/s, gyro bias from a 1 s rest average. Accelerometer: calibration (7.24)-(7.26).

Sensor noise (the thesis and the seeds give no noise figures for the LSM9DS1; these are assumed values typical
of this MEMS class, per 1 kHz sample, white): gyro sigma_g = 3.5e-3 rad/s (0.2 dps rms), accelerometer
sigma_a = 0.02 m/s^2 (2 mg rms) per axis; a constant gyro bias of ~1 dps (well inside the datasheet's
+-30 dps zero-rate level at 2000 dps full scale).
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.controllers.cubli.estimators import (
    DT,
    GYRO_BIAS_SECONDS,
    L_DS,
    L_DW,
    ComplementaryFilter,
    WheelObserver,
    wheel_friction,
)
from cubli_mj.controllers.cubli.imu_calibration import calibrate_accelerometer, symmetric_part_of_scale

# firmware parameters.h lines 43-45, 54
WHEEL = SimpleNamespace(I_w=1.25e-4, tau_c=2.46e-3, b_w=1.06e-5, c_d=1.70e-8)
G = 9.80665
SIGMA_G = 3.5e-3
SIGMA_A = 0.02
GYRO_BIAS = np.array([0.02, -0.015, 0.01])  # rad/s


# ---------------------------------------------------------------------------------------------------------------
# wheel observer
# ---------------------------------------------------------------------------------------------------------------

def wheel_truth(seconds, omega0=150.0, substeps=10):
    """True wheel (theta, omega) at the 1 kHz ticks and the torque held over each period, integrated with
    RK4 at dt/substeps (a finer model than the observer's one-step prediction)."""
    n = int(round(seconds / DT))
    t = np.arange(n) * DT
    tau = 0.04 * np.sin(2.0 * np.pi * 1.5 * t) + 0.01  # N m, keeps omega > 0 for omega0 = 150
    th, w = 0.0, omega0
    h = DT / substeps
    thetas, omegas = [th], [w]

    def acc(w, u):
        return (u - wheel_friction(WHEEL.tau_c, WHEEL.b_w, WHEEL.c_d, w)) / WHEEL.I_w

    for k in range(n):
        u = tau[k]
        for _ in range(substeps):
            k1w = acc(w, u)
            k2w = acc(w + 0.5 * h * k1w, u)
            k3w = acc(w + 0.5 * h * k2w, u)
            k4w = acc(w + h * k3w, u)
            th += h * (w + h / 6.0 * (k1w + k2w + k3w))
            w += h / 6.0 * (k1w + 2 * k2w + 2 * k3w + k4w)
        thetas.append(th)
        omegas.append(w)
    return tau, np.array(thetas), np.array(omegas)


def run_wheel(obs, tau, meas):
    est = np.empty((len(tau) + 1, 2))
    est[0] = obs.theta, obs.omega
    for k in range(len(tau)):
        est[k + 1] = obs.update(tau[k], meas[k + 1])
    return est


def test_wheel_velocity_observer_converges_at_the_designed_pole():
    """(a) noise off, velocity (hall) measurement as the thesis: speed error decays with the discrete pole
    p = 1 - l_dw dt = 0.95 (continuous equivalent 51.3 1/s; design value l_dw = 50), sped up by the friction
    slope; the angle, not fed back, keeps the offset e0 dt / (1 - p_eff) (pseudo-estimate, Sec. 7.1.2)."""
    tau, theta, omega = wheel_truth(1.0)
    obs = WheelObserver.from_plant(WHEEL, dt=DT, l_dw=L_DW, omega0=100.0)  # 50 rad/s wrong
    assert obs.error_poles() == pytest.approx((0.95,))
    est = run_wheel(obs, tau, omega)
    e = est[:, 1] - omega
    k = np.arange(1, 101)  # the first 0.1 s: |e| from 50 to 0.3 rad/s
    rate = -np.polyfit(k * DT, np.log(np.abs(e[k])), 1)[0]
    w_mean = float(np.mean(omega[:101]))
    slope = (WHEEL.b_w + 2.0 * WHEEL.c_d * w_mean) / WHEEL.I_w  # d tau_f / d omega / I_w
    p_eff = (1.0 - L_DW * DT) * (1.0 - slope * DT)
    predicted = -math.log(p_eff) / DT
    assert predicted == pytest.approx(51.41, abs=0.02)
    assert rate == pytest.approx(predicted, abs=0.05)  # measured 51.41
    assert rate == pytest.approx(L_DW, rel=0.03)  # the continuous design value
    # what is left is the one-step (Euler) prediction's truncation against the RK4 truth: per step
    # slope |omega_dot| dt^2 / 2, divided by l_dw dt: <= slope * 420 rad/s^2 * dt / (2 l_dw) = 5.5e-4 rad/s
    assert np.max(np.abs(e[500:])) < 6e-4  # measured 4.8e-4
    # angle: offset frozen at the integral of the speed error
    offset = e[0] * DT / (1.0 - p_eff)  # sum of e0 p^k dt: -0.998 rad
    d_theta = est[:, 0] - theta
    assert d_theta[500] == pytest.approx(offset, rel=0.01)
    assert abs(d_theta[-1] - d_theta[500]) < 6e-4 * 0.5


def test_wheel_angle_observer_converges_to_angle_and_rate():
    """(a) noise off, encoder-angle measurement (extension): both errors decay with the designed discrete
    double pole exp(-l_dw dt); the measured decay between 0.1 s and 0.2 s matches the frictionless linear
    error model A^k e0 and the angle converges too."""
    tau, theta, omega = wheel_truth(0.6)
    obs = WheelObserver.from_plant(WHEEL, measurement="angle", theta0=0.5, omega0=100.0)
    p = math.exp(-L_DW * DT)
    assert obs.error_poles() == pytest.approx((p, p), abs=1e-6)
    assert obs.l_theta == pytest.approx(95.16, abs=0.01) and obs.l_omega == pytest.approx(2378.6, abs=0.1)
    est = run_wheel(obs, tau, theta)
    e = est - np.column_stack([theta, omega])
    L = np.array([obs.l_theta, obs.l_omega]) * DT
    A = (np.eye(2) - np.outer(L, [1.0, 0.0])) @ np.array([[1.0, DT], [0.0, 1.0]])
    e0 = e[0]
    lin = [np.linalg.norm(np.linalg.matrix_power(A, k) @ e0) for k in (100, 200)]
    ratio_sim = np.linalg.norm(e[200]) / np.linalg.norm(e[100])
    assert ratio_sim == pytest.approx(lin[1] / lin[0], rel=0.1)  # 0.0118 vs 0.0127 (friction damps more)
    rate = -math.log(ratio_sim) / (100 * DT)  # envelope rate of t e^{-50 t}: 50 - ln(2)/0.1 = 43
    assert 40.0 < rate < 48.0
    # left: the one-step prediction's truncation against the RK4 truth, as in the velocity mode
    assert np.max(np.abs(e[500:, 0])) < 2e-5 and np.max(np.abs(e[500:, 1])) < 1e-3  # 7.2e-6 rad, 7.5e-4 rad/s


def test_wheel_speed_offset_calibration():
    """The firmware's 0.5 s (500-sample) hall-speed offset average at rest is removed from the measurement."""
    obs = WheelObserver.from_plant(WHEEL, calibration_samples=500)
    for _ in range(500):
        assert obs.update(0.0, 3.0) == (0.0, 0.0)
    assert obs.calibrated and obs.bias == pytest.approx(3.0)
    for _ in range(300):
        obs.update(0.0, 3.0)  # wheel still at rest: the estimate stays at 0
    assert abs(obs.omega) < 1e-12


# ---------------------------------------------------------------------------------------------------------------
# complementary filter
# ---------------------------------------------------------------------------------------------------------------

def body_rate(t):
    return np.column_stack([0.3 * np.sin(0.9 * t), 0.2 * np.cos(0.7 * t), 0.5 + 0.0 * t])


def attitude_truth(q0, omegas, dt=DT):
    """q_{k+1} = q_k o exp(omega_k dt / 2): the rate held over each period (as the gyro samples it)."""
    qs = np.empty((len(omegas) + 1, 4))
    qs[0] = q0
    for k, w in enumerate(omegas):
        n = np.linalg.norm(w)
        dq = quat.from_axis_angle(w, n * dt) if n > 0 else np.array([1.0, 0, 0, 0])
        q = quat.multiply(qs[k], dq)
        qs[k + 1] = q / np.linalg.norm(q)
    return qs


def specific_force(qs):
    """At rest / pure rotation about the IMU: R(q)^T (0, 0, +g), what an accelerometer reads."""
    R = np.array([quat.to_matrix(q) for q in qs])
    return G * R[:, 2, :]  # third row of R = R^T e_z


def tilt_angle(q_hat, q):
    u_hat = quat.to_matrix(q_hat)[2]
    u = quat.to_matrix(q)[2]
    return math.acos(max(-1.0, min(1.0, float(u_hat @ u))))


Q_START = quat.multiply(quat.from_axis_angle([0, 0, 1], 0.4), quat.from_axis_angle([1, 0.3, 0], 0.6))
_SECONDS = 20.0
_N = int(round(_SECONDS / DT))
_T = np.arange(_N) * DT
_OMEGA = body_rate(_T)
_Q_TRUE = attitude_truth(Q_START, _OMEGA)
_ACC = specific_force(_Q_TRUE)


@pytest.mark.parametrize("correction, tau_expected", [("geometric", 1.0 / L_DS), ("firmware", 0.5 / L_DS)])
def test_complementary_filter_converges_with_the_designed_time_constant(correction, tau_expected):
    """(b) noise off, exact gyro, the Cubli rotating: a 40 deg tilt error decays as sin(theta/2) ~ e^{-l t}
    (geometric, (7.15) design: tau = 1/l_ds = 50 s) or sin(theta) ~ e^{-2 l t} (firmware's double-angle
    error: tau = 25 s); the yaw part of the initial error is unobservable and stays."""
    err = quat.multiply(quat.from_axis_angle([0, 0, 1], math.radians(10)),
                        quat.from_axis_angle([1, -1, 0], math.radians(40)))
    f = ComplementaryFilter(correction=correction, calibration_samples=0, q0=quat.multiply(err, Q_START))
    tilt = [tilt_angle(f.q, _Q_TRUE[0])]
    for k in range(_N):
        f.update(_OMEGA[k], _ACC[k + 1])
        tilt.append(tilt_angle(f.q, _Q_TRUE[k + 1]))
    tilt = np.array(tilt)
    assert tilt[0] == pytest.approx(math.radians(40), abs=1e-9)
    y = np.log(np.sin(tilt / 2)) if correction == "geometric" else np.log(np.sin(tilt))
    t = np.arange(_N + 1) * DT
    tau_fit = -1.0 / np.polyfit(t, y, 1)[0]
    assert f.tilt_time_constant() == pytest.approx(tau_expected)
    assert tau_fit == pytest.approx(tau_expected, rel=1e-3)  # 50.00 s and 25.00 s
    # what is left at 20 s is yaw-free tilt plus the untouched 10 deg of heading error
    total = quat.angle_between(f.q, _Q_TRUE[-1])
    assert total > math.radians(9.0)


def test_gyro_bias_is_removed_by_the_rest_calibration():
    """(b) noise off, constant gyro bias (1.1 dps): the 1 s rest average (firmware) recovers it exactly and
    the filter then tracks the rotating Cubli to round-off; without it the estimate walks off (mostly in
    heading, which the accelerometer cannot correct)."""
    n_cal = int(round(GYRO_BIAS_SECONDS / DT))
    f = ComplementaryFilter(q0=Q_START)  # default: firmware's 1000-sample calibration
    raw = ComplementaryFilter(q0=Q_START, calibration_samples=0)
    for _ in range(n_cal):
        assert f.update(GYRO_BIAS, _ACC[0]) == (tuple(Q_START), (0.0, 0.0, 0.0))
    assert f.calibrated and np.allclose(f.bias, GYRO_BIAS, atol=1e-15)
    n = 10000
    for k in range(n):
        f.update(_OMEGA[k] + GYRO_BIAS, _ACC[k + 1])
        raw.update(_OMEGA[k] + GYRO_BIAS, _ACC[k + 1])
    assert quat.angle_between(f.q, _Q_TRUE[n]) < 1e-9
    assert np.allclose(f.omega_hat, _OMEGA[n - 1], atol=1e-12)
    assert quat.angle_between(raw.q, _Q_TRUE[n]) > 0.05  # 0.107 rad


def test_uncalibrated_bias_leaves_the_predicted_tilt_offset():
    """At rest, a horizontal bias b_perp left in the gyro is balanced by the correction when
    2 l_ds tan(theta/2) = |b_perp| (geometric), i.e. theta = 2 atan(|b_perp| / (2 l_ds)) = 5.7 deg for
    2 mrad/s: why the start-up calibration matters with such a small gain. (Run at 100 Hz to reach 8 tau.)"""
    dt = 0.01
    b = np.array([0.0012, -0.0016, 0.0])
    f = ComplementaryFilter(dt=dt, calibration_samples=0)
    up = (0.0, 0.0, G)
    for _ in range(int(400.0 / dt)):
        f.update(b, up)
    expected = 2.0 * math.atan(np.linalg.norm(b) / (2.0 * L_DS))
    assert tilt_angle(f.q, [1.0, 0, 0, 0]) == pytest.approx(expected, rel=1e-3)


def noisy_run(seed, correction="geometric", seconds=_SECONDS):
    """Calibrate 1 s at rest with noise and bias, then track the rotating Cubli for ``seconds``."""
    rng = np.random.default_rng(seed)
    n_cal = int(round(GYRO_BIAS_SECONDS / DT))
    n = int(round(seconds / DT))
    gyro_cal = GYRO_BIAS + SIGMA_G * rng.standard_normal((n_cal, 3))
    acc_cal = _ACC[0] + SIGMA_A * rng.standard_normal((n_cal, 3))
    gyro = _OMEGA[:n] + GYRO_BIAS + SIGMA_G * rng.standard_normal((n, 3))
    acc = _ACC[1:n + 1] + SIGMA_A * rng.standard_normal((n, 3))
    f = ComplementaryFilter(q0=Q_START, correction=correction)
    for k in range(n_cal):
        f.update(gyro_cal[k], acc_cal[k])
    qs = np.empty((n, 4))
    for k in range(n):
        qs[k] = f.update(gyro[k], acc[k])[0]
    return f, qs


@pytest.mark.parametrize("correction", ["geometric", "firmware"])
def test_tilt_error_with_noise_stays_within_the_derived_bound(correction):
    """(c) white noise at the stated levels. Small-angle tilt error per horizontal axis:
    theta_dot = -k theta + (gyro noise) + (residual bias), k = l_ds (geometric) or 2 l_ds (firmware). The
    calibration leaves a bias error b_e = mean of 1000 noise samples (~1.1e-4 rad/s per axis), whose tilt is at
    most |b_e| (1 - e^{-k t}) / k; the gyro random walk adds per axis a variance
    sigma_g^2 dt (1 - e^{-2 k t}) / (2 k); the accelerometer term (k dt / 2 (sigma_a / g)^2) is negligible.
    Bound: the realized bias term plus 5 sigma of the random walk (per-axis sigma 0.41 mrad at 20 s)."""
    f, qs = noisy_run(1, correction)
    k = L_DS if correction == "geometric" else 2 * L_DS
    b_e = np.linalg.norm(np.asarray(f.bias) - GYRO_BIAS)
    assert b_e < 5 * SIGMA_G / math.sqrt(1000)
    t = (np.arange(len(qs)) + 1) * DT
    tilt = np.array([tilt_angle(qs[i], _Q_TRUE[i + 1]) for i in range(0, len(qs), 50)])
    ts = t[::50]
    sigma_rw = SIGMA_G * np.sqrt(DT * (1 - np.exp(-2 * k * ts)) / (2 * k))
    bound = b_e * (1 - np.exp(-k * ts)) / k + 5 * sigma_rw
    assert np.all(tilt <= bound + 1e-6)
    assert math.degrees(bound[-1]) < 0.45  # 0.33 deg (geometric), 0.28 deg (firmware); max tilt 0.155, 0.131
    assert tilt.max() > 0.05 * bound[-1]  # the noise did enter


def test_noisy_runs_are_deterministic_for_a_seed():
    """(e) same seed, same estimates bit for bit; another seed differs."""
    _, a = noisy_run(7, seconds=2.0)
    _, b = noisy_run(7, seconds=2.0)
    _, c = noisy_run(8, seconds=2.0)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_align_on_calibration_sets_the_tilt_from_the_accelerometer():
    f = ComplementaryFilter(calibration_samples=10, align_on_calibration=True)
    for _ in range(10):
        f.update((0.0, 0.0, 0.0), _ACC[0])
    assert tilt_angle(f.q, Q_START) < 1e-7  # acos round-off near 0


# ---------------------------------------------------------------------------------------------------------------
# accelerometer calibration (7.24)-(7.26)
# ---------------------------------------------------------------------------------------------------------------

def random_rotations(rng, n):
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def readings(F, b, qs, rng=None, sigma=0.0):
    """Raw readings a with F (a - b) = the true specific force: a = F^{-1} f + b (+ noise of a pose mean)."""
    f = specific_force(qs)
    a = f @ np.linalg.inv(F).T + b
    if rng is not None:
        a = a + sigma * rng.standard_normal(a.shape)
    return a


F_TRUE = np.array([[1.02, 0.0175, -0.012],
                   [0.0175, 0.985, 0.009],
                   [-0.012, 0.009, 1.03]])  # +2 / -1.5 / +3 % scale, ~0.5-1 deg cross-axis
B_TRUE = np.array([0.08, -0.15, 0.30])  # m/s^2


def test_calibration_recovers_symmetric_F_and_b_from_12_noisy_poses():
    """(d) 12 random static poses, each the mean of 1000 samples (sigma 0.02 m/s^2 -> 6.3e-4 per pose mean):
    F_a to 1e-3 (measured 5.8e-4), b_a to 5 mm/s^2 (measured 2.2 mm/s^2); noise-free to 1e-10."""
    rng = np.random.default_rng(3)
    qs = random_rotations(rng, 12)
    exact = calibrate_accelerometer(readings(F_TRUE, B_TRUE, qs), g=G)
    assert np.allclose(exact.F_a, F_TRUE, atol=1e-10) and np.allclose(exact.b_a, B_TRUE, atol=1e-10)
    cal = calibrate_accelerometer(readings(F_TRUE, B_TRUE, qs, rng, SIGMA_A / math.sqrt(1000)), g=G)
    assert np.max(np.abs(cal.F_a - F_TRUE)) < 1e-3
    assert np.max(np.abs(cal.b_a - B_TRUE)) < 5e-3
    assert cal.residual_rms < 2e-3
    # corrected readings have the norm of gravity
    a = readings(F_TRUE, B_TRUE, random_rotations(rng, 5))
    assert np.allclose(np.linalg.norm(cal.apply(a), axis=1), G, rtol=1e-3)


def test_calibration_of_a_non_symmetric_F_returns_its_symmetric_polar_factor():
    """Only F^T F enters (7.26): a general F = R S (here R = 1 deg misalignment) gives back S."""
    R = quat.to_matrix(quat.from_axis_angle([0.3, -0.5, 1.0], math.radians(1.0)))
    F = R @ F_TRUE
    rng = np.random.default_rng(4)
    cal = calibrate_accelerometer(readings(F, B_TRUE, random_rotations(rng, 12)), g=G)
    assert np.allclose(cal.F_a, symmetric_part_of_scale(F), atol=1e-10)
    assert np.allclose(cal.F_a, F_TRUE, atol=1e-10)
    assert np.allclose(cal.b_a, B_TRUE, atol=1e-10)


def test_six_face_poses_determine_only_the_diagonal_model():
    """The six face-down poses (Cubli on each face) give 6 equations: enough for the firmware's diagonal
    F_a and b_a (recovered), not for the 9 coefficients of (7.25) (refused, and with fewer than 9 poses)."""
    faces = [quat.from_axis_angle(ax, ang) for ax, ang in
             [([1, 0, 0], 0.0), ([1, 0, 0], math.pi), ([1, 0, 0], math.pi / 2), ([1, 0, 0], -math.pi / 2),
              ([0, 1, 0], math.pi / 2), ([0, 1, 0], -math.pi / 2)]]
    F = np.diag([1.0065, 1.0086, 0.9925])  # the firmware's scales (parameters.h lines 24-26)
    b = np.array([-0.0664, 0.1602, 0.5595])  # and offsets (lines 21-23)
    rng = np.random.default_rng(5)
    a = readings(F, b, np.array(faces), rng, SIGMA_A / math.sqrt(1000))
    cal = calibrate_accelerometer(a, g=G, model="diagonal")
    assert np.max(np.abs(np.diag(cal.F_a) - np.diag(F))) < 2e-4
    assert np.max(np.abs(cal.b_a - b)) < 2e-3
    with pytest.raises(ValueError):
        calibrate_accelerometer(a, g=G, model="symmetric")
    # 9 poses clustered around one attitude: rank deficient
    near = [quat.multiply(faces[0], quat.from_axis_angle(rng.standard_normal(3), 1e-7)) for _ in range(9)]
    with pytest.raises(ValueError):
        calibrate_accelerometer(readings(F_TRUE, B_TRUE, np.array(near)), g=G)
