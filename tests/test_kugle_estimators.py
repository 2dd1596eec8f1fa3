"""The Kugle's QEKF (App. M) and VEKF (App. N) against exact sensor readings (numpy only, 200 Hz, dt = 5 ms).

Truth: a prescribed attitude q(t) (roll 3 deg at 0.5 Hz, pitch 2 deg at 0.3 Hz, yaw rate 0.2 rad/s), with
gyro = ^B omega(t) (+ a constant bias) and accelerometer = q* o [0, a_IMU + (0, 0, g)] o q, the IMU site at the
ball centre, a_IMU = the ball's horizontal acceleration (exactly the thesis's models (M.8), (N.9)-(N.10)); the
ball moves on x = 0.3 sin(2 pi 0.4 t), y = 0.2 (1 - cos(2 pi 0.25 t)) [m]. The true wheel angles are the
integral (Simpson, 1 ms) of the analytic model's theta_dot (4.35) (``KugleAnalytic.wheel_rates``, generated
code independent of the VEKF's), quantized with (N.1)/(N.3).

Measured (see the assertions):
* QEKF, noise off, static attitude, 8 deg tilt error and gyro bias (0.01, -0.008, 0.005) rad/s: tilt error
  5.8 deg at 0.5 s, 0.97 deg at 5 s, 0.015 deg at 20 s, 6e-4 deg at 30 s; x/y bias to < 1e-5 rad/s at 30 s;
  the z bias stays unobservable upright (1e-4 rad/s, M.7.6) until a heading input (20 Hz) is given, then
  < 1e-4 rad/s error. Moving attitude, no bias: tilt error 0.38 deg max over 10-20 s, 0.14 deg over 20-30 s
  (the lag of the constant-omega state), omega error 2e-3 rad/s at 30 s.
* QEKF with the MTi-200 noise (M.19)/(M.20), moving attitude, started at the truth: max tilt error
  0.14-0.15 deg (rms 0.07 deg) over 5-30 s for seeds 11-13 (the thesis: < 0.5 deg with the controller
  running, Fig. M.13).
* QEKF with a sustained horizontal acceleration a: tilt converges to atan(a/g) (the neglected body
  acceleration of (M.8); 2.9 deg for 0.5 m/s^2).
* VEKF with true q, qdot, from a (0.3, -0.3) m/s wrong start: corrected within one sample (encoders); from
  0.1 s on the error to the mid-sample velocity v(t_k - dt/2) is 5.4e-4 m/s (no quantization) and 6.4e-4 m/s
  (quantized ticks + MTi accelerometer noise); to v(t_k) it is 4.9e-3 / 5.2e-3 m/s, the half-sample lag
  a dt/2 of the backward tick difference (N.45) (a_max = 1.9 m/s^2 here).
"""

import math

import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.controllers.kugle.qekf import (
    P0_DIAG,
    QEKF,
    SIGMA_ACC_MTI,
    SIGMA_GYRO_MTI,
    Gamma,
    Phi,
    heading,
    rotate_to_body,
)
from cubli_mj.controllers.kugle.vekf import VEKF, encoder_ticks, inverse_kinematics
from cubli_mj.robots.kugle import plant
from cubli_mj.robots.kugle.analytic import KugleAnalytic
from cubli_mj.robots.kugle.plant import KuglePlant

DT = 0.005
BIAS = np.array([0.01, -0.008, 0.005])


@pytest.fixture(scope="module")
def P():
    return KuglePlant.from_params(plant.load())


def q_of(t):
    roll = math.radians(3.0) * math.sin(2 * math.pi * 0.5 * t)
    pitch = math.radians(2.0) * math.cos(2 * math.pi * 0.3 * t)
    yaw = 0.2 * t
    return quat.multiply(quat.multiply(quat.from_axis_angle([0, 0, 1], yaw), quat.from_axis_angle([0, 1, 0], pitch)),
                         quat.from_axis_angle([1, 0, 0], roll))


def dq_of(t, h=1e-6):
    return (q_of(t + h) - q_of(t - h)) / (2 * h)


def ball(t):
    """Ball position, velocity, acceleration [m]."""
    w1, w2 = 2 * math.pi * 0.4, 2 * math.pi * 0.25
    p = np.array([0.3 * math.sin(w1 * t), 0.2 * (1 - math.cos(w2 * t))])
    v = np.array([0.3 * w1 * math.cos(w1 * t), 0.2 * w2 * math.sin(w2 * t)])
    a = np.array([-0.3 * w1**2 * math.sin(w1 * t), 0.2 * w2**2 * math.cos(w2 * t)])
    return p, v, a


@pytest.fixture(scope="module")
def truth(P):
    return make_truth(P)


def make_truth(P):
    """Samples at k dt, k = 0..6000 (30 s): q, qdot, omega, ball p/v/a, and the wheel angles theta."""
    model = KugleAnalytic(P)
    n = 6000
    t = np.arange(n + 1) * DT
    qs = np.array([q_of(s) for s in t])
    dqs = np.array([dq_of(s) for s in t])
    om = np.array([2 * quat.multiply(quat.conjugate(q), d)[1:] for q, d in zip(qs, dqs)])
    pva = [ball(s) for s in t]
    v = np.array([x[1] for x in pva])
    a = np.array([x[2] for x in pva])

    def rates(s):
        p_, v_, _ = ball(s)
        return model.wheel_rates(np.concatenate([p_, q_of(s), v_, dq_of(s)]))

    theta = np.zeros((n + 1, 3))       # Simpson's rule over each 5 ms sample
    r_prev = rates(0.0)
    for k in range(n):
        s0 = t[k]
        r_mid, r_end = rates(s0 + DT / 2), rates(s0 + DT)
        theta[k + 1] = theta[k] + DT / 6 * (r_prev + 4 * r_mid + r_end)
        r_prev = r_end
    v_mid = np.array([ball(s - DT / 2)[1] for s in t])
    return {"t": t, "q": qs, "dq": dqs, "omega": om, "v": v, "v_mid": v_mid, "a": a, "theta": theta}


def tilt_error_deg(q_est, q_true):
    """Angle between the estimated and true body z-axes [deg] (roll/pitch error, heading excluded)."""
    ze, zt = quat.to_matrix(q_est)[:, 2], quat.to_matrix(q_true)[:, 2]
    return math.degrees(math.acos(min(1.0, float(ze @ zt))))


def run_qekf(truth, g, steps, q_err_deg=8.0, bias=np.zeros(3), seed=None, moving=True):
    rng = None if seed is None else np.random.default_rng(seed)
    La, Lg = np.linalg.cholesky(SIGMA_ACC_MTI), np.linalg.cholesky(SIGMA_GYRO_MTI)
    f = QEKF(dt=DT)
    q_true0 = truth["q"][0] if moving else np.array([1.0, 0, 0, 0])
    f.reset(q0=quat.multiply(q_true0, quat.from_axis_angle([1, 1, 0], math.radians(q_err_deg))))
    err, biases, qs = [], [], []
    for k in range(1, steps + 1):
        qt = truth["q"][k] if moving else q_true0
        gyro = (truth["omega"][k] if moving else np.zeros(3)) + bias
        acc = rotate_to_body(qt, [0.0, 0.0, g])
        if rng is not None:
            gyro = gyro + Lg @ rng.standard_normal(3)
            acc = acc + La @ rng.standard_normal(3)
        f.update(gyro, acc)
        err.append(tilt_error_deg(f.q, qt))
        biases.append(f.bias)
        qs.append(f.q)
    return np.array(err), np.array(biases), np.array(qs), f


# --- models and Jacobians --------------------------------------------------------------------------------------

def test_operators_and_jacobians_match_finite_differences(P):
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=4), rng.normal(size=4)
    assert np.allclose(Phi(a) @ b, quat.multiply(a, b)) and np.allclose(Gamma(b) @ a, quat.multiply(a, b))
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    dq, vel, acc = rng.normal(size=4), np.array([0.4, -0.3]), np.array([0.5, -0.2])
    assert np.allclose(rotate_to_body(q, [1, 2, 3]), quat.to_matrix(q).T @ [1, 2, 3])
    h = 1e-7

    def fd(fun, x0):
        return np.column_stack([(fun(x0 + h * e) - fun(x0 - h * e)) / (2 * h) for e in np.eye(len(x0))])

    assert np.abs(fd(QEKF.accelerometer_model, q) - QEKF.accelerometer_jacobian(q)).max() < 1e-7   # (M.42)
    assert np.abs(fd(lambda x: np.array([heading(x)]), q) - QEKF.heading_jacobian(q)).max() < 1e-7  # (M.67)
    ve = VEKF.from_plant(P)
    # (4.35) as the VEKF writes it (N.21) equals the analytic model's generated theta_dot
    x = np.concatenate([[0.0, 0.0], q, vel, dq])
    assert np.allclose(inverse_kinematics(P.W_tilde, P.r_k, q, dq, vel), KugleAnalytic(P).wheel_rates(x), atol=1e-12)

    def z(qq, dd):
        return np.concatenate([ve.encoder_model(qq, dd, vel), ve.accelerometer_model(qq, acc, np.zeros(3))])

    T_q, T_dq = ve.noise_jacobians(q, dq, vel, acc)
    J_q = fd(lambda qq: z(qq, dq), q)
    assert np.abs(J_q - T_q).max() < 1e-6 * np.abs(J_q).max()                     # (N.53) repaired, (N.54)
    assert np.abs(fd(lambda dd: z(q, dd), dq) - T_dq).max() < 1e-5                # (N.55)
    # the printed (N.53), Gamma(q) I* instead of Gamma(qdot) I*, does not match
    c2 = ve.n_ticks / np.pi * ve.dt
    printed = c2 * ve.W_tilde @ (Phi(q).T @ Phi([0, -vel[1], vel[0], 0]) / ve.r_k - Gamma(q) @ np.diag([1, -1, -1, -1]))
    assert np.abs(printed - J_q[:3]).max() > 1e-2 * np.abs(J_q[:3]).max()
    H = ve.measurement_jacobian(q)
    x7 = np.concatenate([vel, acc, [0.01, 0.02, 0.03]])
    Jx = fd(lambda s: np.concatenate([ve.encoder_model(q, dq, s[:2]), ve.accelerometer_model(q, s[2:4], s[4:])]), x7)
    assert np.abs(Jx - H).max() < 1e-6 * np.abs(H).max()                          # (N.50)-(N.52)


def test_thesis_tuning_defaults():
    f = QEKF()
    assert f.dt == 0.005
    assert np.allclose(np.diag(f.Q), [0] * 4 + [3.16228e-7] * 3 + [1e-10] * 3)    # (M.76)-(M.80), (M.88)/(M.89)
    assert np.allclose(np.diag(f.P), P0_DIAG) and P0_DIAG[3] == 1e-9              # (M.50)
    assert f.sigma2_heading == pytest.approx((math.radians(1.0) / 3) ** 2, rel=1e-3)   # (M.90): 3 sigma = 1 deg
    assert encoder_ticks([2 * math.pi * 1.5 / 70997.33, -2 * math.pi * 1.5 / 70997.33], 70997.33).tolist() == [2, -2]


# --- QEKF ------------------------------------------------------------------------------------------------------

def test_qekf_converges_from_wrong_attitude_and_estimates_xy_bias(truth, P):
    err, biases, _, f = run_qekf(truth, P.g, 6000, q_err_deg=8.0, bias=BIAS, moving=False)
    assert err[0] > 7.0
    assert err[int(0.5 * 200) - 1] > 4.0                # the thesis's tuning is slow: tilt time constant ~3 s
    assert err[int(5 * 200) - 1] < 1.5
    assert err[int(20 * 200) - 1] < 0.05
    assert err[-1] < 2e-3
    assert np.abs(biases[-1][:2] - BIAS[:2]).max() < 1e-5
    # upright, the z-gyro bias is unobservable without a heading (M.7.6): it barely moves
    assert abs(biases[-1][2]) < 1e-3 and abs(biases[-1][2] - BIAS[2]) > 4e-3
    assert np.linalg.norm(f.q) == pytest.approx(1.0, abs=1e-12)                    # (M.74)


def test_qekf_heading_input_makes_z_bias_observable(P):
    q_true = quat.from_axis_angle([0, 0, 1], 0.3)
    f = QEKF()
    f.reset(q0=quat.multiply(q_true, quat.from_axis_angle([1, 1, 0], math.radians(8.0))))
    for k in range(6000):
        f.update(BIAS, rotate_to_body(q_true, [0, 0, P.g]), heading=heading(q_true) if k % 10 == 0 else None)  # 20 Hz
    assert np.abs(f.bias - BIAS).max() < 1e-4
    assert math.degrees(quat.angle_between(f.q, q_true)) < 0.01


def test_qekf_tracks_moving_attitude_noise_off(truth, P):
    err, _, qs, f = run_qekf(truth, P.g, 6000, q_err_deg=8.0)
    assert err[-2000:].max() < 0.2                        # 20-30 s: measured 0.14 deg (lag of the omega state)
    # omega and qdot estimates track the truth (the omega state is a low-pass, so a small lag remains)
    assert np.abs(f.omega - truth["omega"][6000]).max() < 4e-3     # measured 2.0e-3 rad/s
    assert np.abs(f.dq - truth["dq"][6000]).max() < 4e-3           # measured 1.8e-3 1/s


def test_qekf_with_thesis_noise_stays_within_half_degree(truth, P):
    err, _, _, _ = run_qekf(truth, P.g, 6000, q_err_deg=0.0, seed=11)
    assert err[1000:].max() < 0.5                         # App. M.9.5 (Fig. M.13): +-0.5 deg
    assert err[1000:].max() < 0.25                        # measured 0.15 deg
    assert np.sqrt(np.mean(err[1000:] ** 2)) < 0.12


def test_qekf_neglected_body_acceleration_biases_tilt(P):
    """(M.8) drops the IMU's acceleration: a sustained horizontal acceleration reads as a tilt atan(a/g)."""
    f = QEKF()
    a = 0.5
    for _ in range(4000):
        f.update(np.zeros(3), [a, 0.0, P.g])
    assert tilt_error_deg(f.q, [1, 0, 0, 0]) == pytest.approx(math.degrees(math.atan2(a, P.g)), abs=0.02)


# --- VEKF ------------------------------------------------------------------------------------------------------

def run_vekf(truth, P, steps, quantize, v0=(0.0, 0.0), seed=None):
    rng = None if seed is None else np.random.default_rng(seed)
    La = np.linalg.cholesky(SIGMA_ACC_MTI)
    f = VEKF.from_plant(P, dt=DT)
    c = P.n_ticks / (2 * math.pi)

    def ticks(k):
        return encoder_ticks(truth["theta"][k], P.n_ticks) if quantize else c * truth["theta"][k]

    f.reset(velocity=v0, ticks0=ticks(0))
    err, err_mid = [], []
    for k in range(1, steps + 1):
        q = truth["q"][k]
        acc = rotate_to_body(q, [truth["a"][k][0], truth["a"][k][1], P.g])
        if rng is not None:
            acc = acc + La @ rng.standard_normal(3)
        f.update(ticks(k), q, truth["dq"][k], acc)
        err.append(np.abs(f.velocity - truth["v"][k]).max())
        err_mid.append(np.abs(f.velocity - truth["v_mid"][k]).max())
    return np.array(err), f, np.array(err_mid)


def test_vekf_converges_from_wrong_velocity_noise_off(truth, P):
    v_true0 = truth["v"][0]
    err, f, err_mid = run_vekf(truth, P, 2000, quantize=False, v0=v_true0 + np.array([0.3, -0.3]))
    assert err_mid[0] < 2e-3                              # encoders correct 0.3 m/s within one sample
    # z_enc is a backward tick difference (N.45) but (N.5)/(N.21) model it with the rate at t_k: the estimate is
    # the mid-sample velocity v(t_k - dt/2); against v(t_k) the error is a dt/2 (a_max = 1.9 m/s^2 here)
    assert err_mid[20:].max() < 1e-3                      # measured 5.4e-4 m/s
    a_max = np.abs(truth["a"]).max()
    assert err[20:].max() < a_max * DT / 2 + 1e-3         # measured 4.9e-3 m/s
    assert np.abs(f.position - truth_position(10.0)).max() < 5e-3   # Euler-integrated position (not a VEKF state)


def truth_position(t):
    return ball(t)[0] - ball(0.0)[0]


def test_vekf_with_tick_quantization_stays_within_bound(truth, P):
    err, f, err_mid = run_vekf(truth, P, 6000, quantize=True, v0=truth["v"][0] + np.array([0.3, -0.3]), seed=5)
    assert err_mid[20:].max() < 1.5e-3                    # quantization (N.6)/(N.7) + MTi accel. noise: 6.4e-4
    assert err[20:].max() < np.abs(truth["a"]).max() * DT / 2 + 1.5e-3    # measured 5.2e-3 m/s
    assert np.abs(f.bias).max() < 1e-3                    # no accelerometer bias in the truth (2.4e-4)


# --- determinism -----------------------------------------------------------------------------------------------

def test_estimators_are_deterministic_for_a_seed(truth, P):
    a = run_qekf(truth, P.g, 400, q_err_deg=5.0, seed=7)[2]
    b = run_qekf(truth, P.g, 400, q_err_deg=5.0, seed=7)[2]
    c = run_qekf(truth, P.g, 400, q_err_deg=5.0, seed=8)[2]
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    ea, fa, _ = run_vekf(truth, P, 400, quantize=True, seed=7)
    eb, fb, _ = run_vekf(truth, P, 400, quantize=True, seed=7)
    assert np.array_equal(ea, eb) and np.array_equal(fa.x, fb.x) and np.array_equal(fa.P, fb.P)
