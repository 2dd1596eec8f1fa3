"""The Kugle's sliding-mode balance controller (Jespersen Ch. 8-10) on the analytic model (Ch. 5).

Closed loop as in Ch. 10: controller at 200 Hz with a zero-order hold (5 ms), plant integrated with RK4 at 1 ms,
controller and plant both Table 2.1 (COM aligned, zero friction). Measured (nominal, aggressive gains (10.1)):

* from (roll, pitch, yaw) = (10, -10, 10) deg, zero reference (§10.3): S_0 enters its epsilon-tube at 0.27 s,
  S_1 at 0.505 s (the thesis: about 0.3 s and 0.5 s), and the torque leaves saturation at 0.505 s (the thesis:
  "after around 0.5 s"); S_2 enters at 2.11 s, after which all three stay inside. Roll and pitch are within
  0.5 deg from 0.76 s and within 0.1 deg from 0.91 s; yaw overshoots to 103.6 deg (the thesis: "more than 90
  deg") and is within 1 deg from 2.57 s.
* 0.5 Hz, 3 deg roll sine with the matching omega_ref (§10.4): roll error 0.156 deg peak (0.110 deg rms) after
  the start-up transient, larger than the thesis's "< 0.1 deg". The law neglects the reference acceleration
  (§9.1), and inside the tube that is a matched disturbance vee(qdd_ref) ~ phi_ref''/2 on the linear loop
  (s + K)(s + eta/eps): its steady amplitude is exactly the measured error (test below), so the thesis's
  figure is not reproduced by its own law and gains. With ``feedforward=True`` (ours) the error is 0.003 deg.
* the (8.15) surface (gains x2, §8.3) stabilizes with the non-aggressive set from (10, -10, 10) deg and with the
  aggressive set from (5, -5, 5) deg. With the aggressive set from (10, -10, 10) or (10, -10, 0) deg it
  loses the yaw while the torque is saturated and falls over (without the 1.6 N m limit it settles): not tested,
  stated in the report.
"""

import math

import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.controllers.kugle import smc
from cubli_mj.controllers.kugle.smc import (
    AGGRESSIVE,
    NON_AGGRESSIVE,
    ConstantReference,
    SineReference,
    SlidingModeController,
    euler_from_quaternion,
    quaternion_from_euler,
)
from cubli_mj.robots.kugle import plant
from cubli_mj.robots.kugle.analytic import KugleAnalytic
from cubli_mj.robots.kugle.plant import KuglePlant

DT = 1e-3      # plant integration step [s]
HOLD = 5       # 200 Hz controller (Kugle §7.3): torque held over 5 plant steps
TAU_LIMIT = 1.6  # Kugle App. O.2


@pytest.fixture(scope="module")
def P():
    return KuglePlant.from_params(plant.load())


@pytest.fixture(scope="module")
def model(P):
    return KugleAnalytic(P)


def closed_loop(model, ctrl, x0, duration):
    """RK4 at DT with the controller sampled every HOLD steps (zero-order hold). Returns t, X and, per control
    sample, its time, S and torque."""
    assert math.isclose(1.0 / (HOLD * DT), ctrl.rate_hz)
    log_t, log_S, log_tau = [], [], []
    held = {"k": 0, "tau": None}

    def torque(t, x):
        if held["k"] % HOLD == 0:
            held["tau"] = np.array(ctrl(t, x))
            log_t.append(t)
            log_S.append(ctrl.S.copy())
            log_tau.append(held["tau"].copy())
        held["k"] += 1
        return held["tau"]

    steps = int(round(duration / DT))
    X = model.simulate(x0, DT, steps, torque)
    return np.arange(steps + 1) * DT, X, np.array(log_t), np.array(log_S), np.array(log_tau)


def last_time_above(t, values, bound):
    """The last time any |value| exceeds ``bound`` (0 if never); ``values`` (N,) or (N, k)."""
    v = np.abs(values).reshape(len(t), -1)
    bad = np.where(np.any(v > bound, axis=1))[0]
    return 0.0 if len(bad) == 0 else float(t[bad[-1]])


# --- the law itself ---------------------------------------------------------------------------------------------


def test_gain_sets_are_the_thesis():
    assert AGGRESSIVE.K == (15, 15, 6) and AGGRESSIVE.eta == (6, 6, 3) and AGGRESSIVE.epsilon == (0.5, 0.5, 0.2)
    assert NON_AGGRESSIVE.K == (6, 6, 6) and NON_AGGRESSIVE.eta == (5, 5, 6)
    assert NON_AGGRESSIVE.epsilon == (0.8, 0.8, 0.8)
    assert smc.GAIN_SETS["aggressive"].as_dict()["source"].startswith("Kugle (10.1)")


def test_from_params_and_interface(P):
    c = SlidingModeController.from_params(plant.load())
    assert c.surface == "quaternion_derivative" and c.gains is AGGRESSIVE and c.rate_hz == 200.0
    assert c.tau_limit == TAU_LIMIT
    omega = SlidingModeController(P, gains="non_aggressive", surface="angular_velocity")
    assert omega.gains.K == (12, 12, 12)  # x2 for (8.15), §8.3
    with pytest.raises(ValueError):
        SlidingModeController(P, surface="sideways")
    with pytest.raises(ValueError):
        SlidingModeController(P, gains="gentle")
    x = KugleAnalytic.state(q=quaternion_from_euler(0.01, 0.0, 0.0))
    tau = np.array(c(0.0, x))
    assert np.all(np.isfinite(tau)) and np.any(c.S != 0.0)
    c.reset()
    assert not np.any(c.S) and not np.any(c.tau)
    # q and -q are the same attitude: the shortest-rotation flip (8.12) gives the same torque
    x_neg = x.copy()
    x_neg[2:6] *= -1.0
    x_neg[8:12] *= -1.0
    np.testing.assert_allclose(c(0.0, x_neg), tau, atol=1e-12)


def sliding_variable(ctrl, t, x):
    ctrl(t, x)
    return ctrl.S.copy()


@pytest.mark.parametrize("surface", smc.SURFACES)
@pytest.mark.parametrize("moving", [False, True])
def test_inside_the_tube_S_decays_at_eta_over_epsilon(P, model, surface, moving):
    """With the torque unsaturated, the nominal model and (with a moving reference) the reference-acceleration
    feed-forward, the law makes S' = -eta sat(S/eps) exactly, i.e. S' = -(eta/eps) S inside the tube: this
    checks the equivalent control (9.12)/(9.19) and the switching law (9.27) together."""
    reference = SineReference() if moving else ConstantReference(quaternion_from_euler(0.004, -0.002, 0.3))
    ctrl = SlidingModeController(P, surface=surface, reference=reference, feedforward=moving)
    rng = np.random.default_rng(1)
    for _ in range(3):
        t = rng.uniform(0.0, 2.0)
        q_ref, omega_ref = reference(t)
        q = quat.multiply(q_ref, quaternion_from_euler(*rng.normal(size=3) * 0.005))
        x = model.state(rng.normal(size=2) * 0.1, q, rng.normal(size=2) * 0.1,
                        np.array(omega_ref) + rng.normal(size=3) * 0.01)
        tau = np.array(ctrl(t, x))
        S = ctrl.S.copy()
        assert np.all(np.abs(tau) < TAU_LIMIT)
        xdot = model.derivative(x, tau)
        h = 1e-6
        S_dot = (sliding_variable(ctrl, t + h, x + h * xdot) - sliding_variable(ctrl, t - h, x - h * xdot)) / (2 * h)
        eta, eps = np.array(ctrl.gains.eta), np.array(ctrl.gains.epsilon)
        np.testing.assert_allclose(S_dot, -eta * np.clip(S / eps, -1, 1), rtol=1e-5, atol=1e-7)


# --- Chapter 10 closed loops --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def zero_reference_run(P, model):
    """§10.3: zero reference from (roll, pitch, yaw) = (10, -10, 10) deg, aggressive gains, surface (8.20)."""
    ctrl = SlidingModeController(P)
    x0 = model.state(q=quaternion_from_euler(*np.radians([10.0, -10.0, 10.0])))
    return ctrl, closed_loop(model, ctrl, x0, 5.0)


def test_zero_reference_reaches_the_tube_and_settles(zero_reference_run):
    ctrl, (t, X, ts, S, tau) = zero_reference_run
    eps = np.array(ctrl.gains.epsilon)
    inside = np.abs(S) < eps
    first_in = [float(ts[np.argmax(inside[:, i])]) for i in range(3)]
    # the thesis: S_0 reaches the tube at about 0.3 s, S_1 at about 0.5 s (§10.3); we get 0.27 s and 0.505 s
    assert 0.2 <= first_in[0] <= 0.35
    assert 0.4 <= first_in[1] <= 0.6
    # all three inside and staying there (measured from 2.11 s)
    assert last_time_above(ts, S / eps, 1.0) < 2.5
    # the torque leaves saturation when S_1 enters (thesis: "after around 0.5 s"); measured 0.505 s
    saturated = np.where(np.any(np.abs(tau) >= TAU_LIMIT - 1e-9, axis=1))[0]
    assert 0.4 <= ts[saturated[-1]] <= 0.6
    rpy = np.degrees(euler_from_quaternion(X[:, 2:6]))
    # roll and pitch: within 0.5 deg from 0.76 s, 0.1 deg from 0.91 s (measured)
    assert last_time_above(t, rpy[:, :2], 0.5) < 1.0
    assert last_time_above(t, rpy[:, :2], 0.1) < 1.2
    # yaw: the large overshoot of §10.3 (measured 103.6 deg), then within 1 deg from 2.57 s
    assert 90.0 < np.abs(rpy[:, 2]).max() < 120.0
    assert last_time_above(t, rpy[:, 2], 1.0) < 3.5
    assert np.abs(rpy[-1]).max() < 1e-3
    assert np.all(np.isfinite(X))


def test_torque_limit_holds(zero_reference_run):
    ctrl, (t, X, ts, S, tau) = zero_reference_run
    assert np.abs(tau).max() <= TAU_LIMIT + 1e-12
    assert np.abs(tau).max() == pytest.approx(TAU_LIMIT)  # it does saturate in the reaching phase


def sine_tracking(model, ctrl, ref, duration=8.0, after=2.0):
    t, X, ts, S, tau = closed_loop(model, ctrl, model.state(), duration)
    rpy = np.degrees(euler_from_quaternion(X[:, 2:6]))
    roll_ref = np.degrees([ref.angle(tt) for tt in t])
    m = t >= after
    return np.abs(rpy[m, 0] - roll_ref[m]).max(), np.abs(rpy[m, 1:]).max(), S[ts >= after], tau


def test_sine_is_tracked_with_the_error_the_neglected_reference_acceleration_predicts(P, model):
    """§10.4, 0.5 Hz 3 deg roll sine with the matching omega_ref: peak roll error 0.156 deg after 2 s."""
    ref = SineReference(math.radians(3.0), 0.5)
    ctrl = SlidingModeController(P, reference=ref)
    err, off_axis, S_late, tau = sine_tracking(model, ctrl, ref)
    # inside the tube: (d/dt + K)(d/dt + eta/eps) vee(q_e) = -vee(qdd_ref), |vee(qdd_ref)| ~ A w^2 / 2
    w = 2 * math.pi * ref.frequency
    K, pole = ctrl.gains.K[0], ctrl.gains.eta[0] / ctrl.gains.epsilon[0]
    predicted = math.degrees(2 * 0.5 * ref.amplitude * w**2 / (math.hypot(K, w) * math.hypot(pole, w)))
    assert predicted == pytest.approx(0.156, abs=1e-3)
    assert err == pytest.approx(predicted, rel=0.05)
    assert err < 0.17  # the thesis says < 0.1 deg; see the module docstring
    assert off_axis < 1e-3
    assert np.all(np.abs(S_late) < np.array(ctrl.gains.epsilon))
    assert np.abs(tau).max() <= TAU_LIMIT + 1e-12


def test_sine_with_reference_feedforward(P, model):
    ref = SineReference(math.radians(3.0), 0.5)
    ctrl = SlidingModeController(P, reference=ref, feedforward=True)
    err, off_axis, S_late, tau = sine_tracking(model, ctrl, ref)
    assert err < 0.01  # measured 0.003 deg
    assert np.abs(tau).max() <= TAU_LIMIT + 1e-12


@pytest.mark.parametrize("gains, tilt_deg", [("non_aggressive", (10.0, -10.0, 10.0)),
                                             ("aggressive", (5.0, -5.0, 5.0))])
def test_angular_velocity_surface_also_stabilizes(P, model, gains, tilt_deg):
    ctrl = SlidingModeController(P, gains=gains, surface="angular_velocity")
    x0 = model.state(q=quaternion_from_euler(*np.radians(tilt_deg)))
    t, X, ts, S, tau = closed_loop(model, ctrl, x0, 4.0)
    rpy = np.degrees(euler_from_quaternion(X[:, 2:6]))
    assert np.abs(tau).max() <= TAU_LIMIT + 1e-12
    assert last_time_above(t, rpy[:, :2], 0.5) < 2.5
    assert np.abs(rpy[-1]).max() < 0.1
    assert last_time_above(ts, S / np.array(ctrl.gains.epsilon), 1.0) < 3.5
