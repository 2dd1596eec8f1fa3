"""The Chapter 10 scenarios of issue 4 on the ``thesis`` MuJoCo Kugle, the sliding-mode controller (aggressive gains
(10.1), surface (8.20), 200 Hz zero-order hold, 1.6 N m) in the control callback and built from the NOMINAL
parameters (models/kugle.toml) while the simulated plant may differ, as in §10.2.

Measured (no friction anywhere: the thesis builder has none; the thesis's plant had 0.001, §10.2):

* §10.4, 0.5 Hz 3 deg roll sine, nominal plant: peak roll error 0.1558 deg (rms 0.1102 deg) from 1 s on, the
  same as on the analytic model (tests/test_kugle_smc.py: 0.156 deg) and as the linear in-tube loop predicts
  (0.1557 deg). The thesis's "< 0.1 deg" is not reached by its own law and gains: the law neglects the reference
  acceleration (§9.1), see tests/test_kugle_smc.py.
* the same sine on the changed plant (M_b + 2 kg, J_bx, J_by, J_bz x 2) under the nominal controller: tracked,
  bounded and periodic, but with a peak roll error of 0.3266 deg (rms 0.2310 deg), 2.1 x the nominal one, not
  "almost indistinguishable" (§10.4). The linear in-tube loop explains it to 0.01 %: on the changed plant the
  nominal equivalent control delivers only rho = 0.541 of the commanded roll acceleration and the gravity term
  is 8.39 instead of 14.02 1/s^2 (``roll_sine_error_prediction`` in cubli_mj/robots/kugle/experiments.py),
  giving 0.3266 deg. (On a 3 deg plot, 0.16 and 0.33 deg errors may well look alike.)
* §10.6, Table 2.1's centre of mass in the plant:
  - with the COM also in the controller's nominal model (the thesis's §10.6 set-up): the body is held upright
    (to 1e-8 deg) and the ball accelerates at [-3.449e-4, -0.05536] m/s^2, i.e. (10.5) to 0.02 %
    ([-3.449e-4, -0.05537] with the printed p_COM; the thesis's own simulation gave -0.0563, which it attributes
    to friction);
  - with the aligned nominal controller (the controller does not know the offset): the SMC sits off-centre in its
    epsilon-tube, S = (eps/eta) Delta with Delta = a_n delta / 2 the unmodelled gravity term in q-dd units, so the
    body leans by phi_b = eps a_n / (eta K) delta = 0.0779 delta (0.0340 deg roll for delta = 0.437 deg) *towards*
    the offset, and the drift is 7.8 % larger: [-3.719e-4, -0.05967] m/s^2 measured, predicted by
    c (1 + eps a_n / (eta K)) delta to 0.03 %.
  - the coefficient c = 7.265 m/s^2/rad of (10.5) (= c_q / 2 of (S.10)) is first-principles physics: at constant
    tilt theta and ball acceleration a, the planar model (K.46)-(K.51) gives a = M_b g l theta / (M_b l + r_k (M_k
    + J_k/r_k^2 + M_b)) (the wheel-inertia terms cancel) = 7.265 theta. The naive "body on a pivot" estimate
    a = g theta = 9.82 theta (0.0748 m/s^2 here) is 35 % too high: it forgets that the same wheel torque must also
    accelerate the ball and the body's mass at the ball centre.
  - (10.5)'s x component is printed +0.0357e-2 m/s^2: the sign is wrong (p_x < 0, digest §10 item 14), and with
    Table 2.1's printed p_x = -0.02 mm the value is -3.45e-4, not -3.57e-4; -3.57e-4 follows from the unrounded
    CAD p_x = -0.02069 mm (Kugle-MATLAB). The y component is right: -0.0553.

The scenarios (references, start states, the changed plant, the controllers, the measurements) are set up in
cubli_mj/robots/kugle/experiments.py and shared with the experiments kugle-ch10-sine and kugle-ch10-com-misalignment.
"""

import math

import numpy as np
import pytest

from cubli_mj.controllers.kugle.smc import SlidingModeController
from cubli_mj.robots import get_robot
from cubli_mj.robots.kugle.experiments import (
    DRIFT_DURATION,
    DRIFT_FIT,
    SINE_DURATION,
    TRANSIENT,
    changed_plant,
    measured_com,
    off_axis,
    offset_angles,
    predicted_drift,
    roll_error,
    roll_sine_error_prediction,
    scenario,
    steady_acceleration,
    tilt_gain_and_input_map,
    tilt_to_acceleration,
)

ROBOT = get_robot("kugle")


# --- helpers: the scenarios live in cubli_mj/robots/kugle/experiments.py (shared with the experiments) ------------


def unpack(run):
    """(trajectory, roll/pitch/yaw [deg], control-sample times, S) of an experiments.ScenarioRun."""
    return run.traj, run.rpy, run.ts, run.S


@pytest.fixture(scope="module")
def nominal():
    return ROBOT.load_params()


def sine_error(run, after=TRANSIENT, before=None):
    """Peak roll tracking error and peak |pitch|, |yaw| [deg] over after <= t < before."""
    return roll_error(run, after, before), off_axis(run, after)


# --- §10.4: the 0.5 Hz, 3 deg roll sine ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sine_nominal():
    return scenario("smc", "sine", 0.0, SINE_DURATION)


@pytest.fixture(scope="module")
def sine_changed():
    return scenario("smc", "sine", 0.0, SINE_DURATION, "changed")


def check_tracking_run(nominal, traj, ts, S):
    assert not traj.diverged, traj.divergence_reason
    limit = nominal.motor.torque_limit
    assert np.abs(traj.ctrl).max() <= limit + 1e-12
    late = traj.t >= TRANSIENT
    assert np.abs(traj.ctrl[late]).max() < limit  # saturated only in the start-up transient
    eps = np.array(SlidingModeController.from_params(nominal).gains.epsilon)
    assert np.all(np.abs(S[ts >= TRANSIENT]) < eps)  # inside the epsilon-tube after the transient


def test_sine_is_tracked_on_mujoco_with_the_analytic_error(nominal, sine_nominal):
    """Peak roll error 0.1558 deg after 2 s (analytic model 0.156, linear loop 0.1557). Margin 2 %: the thesis
    model reproduces the analytic one to solver precision; what is left is the linear loop's neglect of the
    quaternion kinematics at 3 deg (~(A/2)^2, 0.07 %) and the 1 ms sampling of the recorded peak (< 1e-4)."""
    ref, (traj, _, ts, S) = sine_nominal.reference, unpack(sine_nominal)
    check_tracking_run(nominal, traj, ts, S)
    err, off = sine_error(sine_nominal)
    gains = SlidingModeController.from_params(nominal).gains
    predicted, rho, a_n, a_p = roll_sine_error_prediction(nominal, nominal, gains, ref)
    assert rho == pytest.approx(1.0) and a_p == pytest.approx(a_n)
    assert predicted == pytest.approx(0.156, abs=1e-3)
    assert err == pytest.approx(predicted, rel=0.02)
    assert err == pytest.approx(0.156, abs=2e-3)   # tests/test_kugle_smc.py on the analytic model
    assert err > 0.1   # the thesis's "< 0.1 deg" is not reproduced by its law and gains (module docstring)
    assert off < 1e-3


def test_changed_plant_under_the_nominal_controller_keeps_tracking_the_sine(nominal, sine_changed):
    """M_b + 2 kg, J_b x 2: bounded, periodic tracking with a peak roll error of 0.3266 deg (2.1 x nominal),
    which the linear in-tube loop with the plant/nominal mismatch predicts (0.3266 deg, rho = 0.541)."""
    ref, (traj, _, ts, S) = sine_changed.reference, unpack(sine_changed)
    check_tracking_run(nominal, traj, ts, S)
    err, off = sine_error(sine_changed)
    gains = SlidingModeController.from_params(nominal).gains
    predicted, rho, a_n, a_p = roll_sine_error_prediction(nominal, changed_plant(nominal), gains, ref)
    assert rho == pytest.approx(0.541, abs=2e-3) and a_p == pytest.approx(8.39, abs=0.01)
    assert err == pytest.approx(predicted, rel=0.02)
    assert 0.3 < err < 0.35
    assert off < 1e-3
    # bounded and not growing: the error's peak is the same in consecutive periods
    e1, _ = sine_error(sine_changed, 4.0, 6.0)
    e2, _ = sine_error(sine_changed, 6.0, 8.0)
    assert e2 == pytest.approx(e1, rel=1e-3)


# --- §10.6: the misaligned centre of mass ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def measured(nominal):
    return measured_com(nominal)


def test_tilt_to_acceleration_coefficient_is_the_thesis_c_q(nominal):
    c = tilt_to_acceleration(nominal)
    assert c == pytest.approx(14.53 / 2, abs=5e-3)   # (S.10) c_q = 14.53, (10.5) 7.265
    assert c < 0.75 * nominal.environment.gravity    # not g: the ball is accelerated too


def test_misaligned_com_in_plant_and_nominal_model_drifts_as_10_5_predicts(measured):
    """§10.6 as the thesis ran it: the COM of Table 2.1 in the plant and in the controller's model. The body is
    held upright and the ball accelerates at (10.5)'s [-3.45e-4, -0.0553] m/s^2 (measured [-3.449e-4, -0.05536])."""
    run = scenario("smc", "zero", 0.0, DRIFT_DURATION, "com", "com")
    traj, rpy, ts, S = unpack(run)
    assert not traj.diverged, traj.divergence_reason
    assert np.abs(rpy[traj.t >= 1.0]).max() < 1e-6
    acc = steady_acceleration(run)
    predicted = predicted_drift(tilt_to_acceleration(measured), offset_angles(measured))
    np.testing.assert_allclose(acc, predicted, rtol=0.01)
    assert acc[1] == pytest.approx(-0.0553, abs=5e-4)   # (10.5) as printed (y)
    assert acc[0] == pytest.approx(-3.45e-4, rel=0.01)  # (10.5) prints +0.0357e-2: sign and rounding, docstring
    assert np.linalg.norm(traj.qvel[-1, :2]) > 0.3      # it runs away: 0.33 m/s after 6 s


def test_misaligned_com_under_the_aligned_nominal_controller_leans_and_drifts_faster(nominal, measured):
    """The plant has Table 2.1's COM, the controller the aligned one: the unmodelled gravity term Delta holds S at
    (eps/eta) Delta inside the tube, the body leans eps a_n/(eta K) = 7.8 % of the offset further towards it, and
    the ball accelerates 7.8 % faster than (10.5): measured [-3.719e-4, -0.05967] m/s^2, roll 0.0340 deg."""
    run = scenario("smc", "zero", 0.0, DRIFT_DURATION, "com")
    traj, rpy, ts, S = unpack(run)
    assert not traj.diverged, traj.divergence_reason
    gains = SlidingModeController.from_params(nominal).gains
    delta = offset_angles(measured)
    factor = np.array([gains.epsilon[i] * tilt_gain_and_input_map(nominal, i)[0] / (gains.eta[i] * gains.K[i])
                       for i in range(2)])
    assert factor == pytest.approx([0.0779, 0.0781], abs=5e-4)
    late = traj.t >= DRIFT_FIT[0]
    lean = np.radians(rpy[late, :2].mean(axis=0))
    np.testing.assert_allclose(lean, factor * delta, rtol=0.01)
    assert math.degrees(lean[0]) == pytest.approx(0.0340, abs=5e-4)
    acc = steady_acceleration(run)
    c = tilt_to_acceleration(nominal)
    np.testing.assert_allclose(acc, predicted_drift(c, delta * (1 + factor)), rtol=0.01)
    assert acc / predicted_drift(c, delta) == pytest.approx([1.078, 1.078], abs=2e-3)
    assert np.all(np.abs(S[ts >= DRIFT_FIT[0]]) < np.array(gains.epsilon))
