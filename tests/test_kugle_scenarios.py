"""The Chapter 10 scenarios of issue 4 on the ``ideal`` MuJoCo Kugle, the sliding-mode controller (aggressive gains
(10.1), surface (8.20), 200 Hz zero-order hold, 1.6 N m) in the control callback and built from the NOMINAL
parameters (models/kugle.toml) while the simulated plant may differ, as in §10.2.

Measured (no friction anywhere: the ideal builder has none; the thesis's plant had 0.001, §10.2):

* §10.4, 0.5 Hz 3 deg roll sine, nominal plant: peak roll error 0.1558 deg (rms 0.1102 deg) from 1 s on, the
  same as on the analytic model (tests/test_kugle_smc.py: 0.156 deg) and as the linear in-tube loop predicts
  (0.1557 deg). The thesis's "< 0.1 deg" is not reached by its own law and gains: the law neglects the reference
  acceleration (§9.1), see tests/test_kugle_smc.py.
* the same sine on the changed plant (M_b + 2 kg, J_bx, J_by, J_bz x 2) under the nominal controller: tracked,
  bounded and periodic, but with a peak roll error of 0.3266 deg (rms 0.2310 deg), 2.1 x the nominal one, not
  "almost indistinguishable" (§10.4). The linear in-tube loop explains it to 0.01 %: on the changed plant the
  nominal equivalent control delivers only rho = 0.541 of the commanded roll acceleration and the gravity term
  is 8.39 instead of 14.02 1/s^2 (``roll_channel`` below), giving 0.3266 deg. (On a 3 deg plot, 0.16 and 0.33 deg
  errors may well look alike.)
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
"""

import math

import numpy as np
import pytest

from controllers.kugle.smc import ConstantReference, SineReference, SlidingModeController, euler_from_quaternion
from cubli_mj.robots import get_robot
from cubli_mj.robots.kugle import builder
from cubli_mj.robots.kugle.analytic import KugleAnalytic
from cubli_mj.robots.kugle.plant import KuglePlant
from cubli_mj.robots.kugle.robot import OnThesisState, body_quaternion

ROBOT = get_robot("kugle")
SINE = dict(amplitude=math.radians(3.0), frequency=0.5)  # §10.4
SINE_DURATION = 8.0   # s: four periods after the 2 s transient
TRANSIENT = 2.0       # s: the start-up transient (the reference starts with omega_ref = A w against a body at rest)
DRIFT_DURATION = 6.0  # s
DRIFT_FIT = (3.0, 6.0)  # s: the window of the acceleration fit (steady from about 1.5 s)


# --- helpers: a run with a given reference on a plant other than the controller's nominal one ---------------------


class LoggedSmc:
    """:class:`OnThesisState` that also keeps (t, S) of every control sample (the runner calls it at 200 Hz)."""

    def __init__(self, smc: SlidingModeController):
        self.inner = OnThesisState(smc)
        self.name, self.gains = self.inner.name, self.inner.gains
        self.t, self.S = [], []

    def reset(self) -> None:
        self.inner.reset()
        self.t, self.S = [], []

    def __call__(self, t, qpos, qvel):
        tau = self.inner(t, qpos, qvel)
        self.t.append(t)
        self.S.append(self.inner.controller.S.copy())
        return tau


def scenario(plant_params, nominal_params, reference, duration):
    """The ideal MuJoCo model of ``plant_params`` from rest upright, under the SMC built from ``nominal_params``
    tracking ``reference``. Returns the trajectory, roll/pitch/yaw [deg] per sample, control-sample times and S."""
    ctrl = LoggedSmc(SlidingModeController.from_params(nominal_params, reference=reference))
    sim = ROBOT.make_simulation(plant_params, ctrl)
    sim.set_state(*builder.mujoco_state(KuglePlant.from_params(plant_params), KugleAnalytic.state()))
    traj = sim.run(duration)
    rpy = np.degrees([euler_from_quaternion(body_quaternion(q)) for q in traj.qpos])
    return traj, rpy, np.array(ctrl.t), np.array(ctrl.S)


def changed_plant(params):
    """§10.3/§10.4's changed plant: M_b + 2 kg, J_bx, J_by, J_bz x 2 ([body] mass, inertia_x/y/z)."""
    b = params.body
    return params.with_overrides({"body.mass": b.mass + 2.0, "body.inertia_x": 2.0 * b.inertia_x,
                                  "body.inertia_y": 2.0 * b.inertia_y, "body.inertia_z": 2.0 * b.inertia_z})


def tilt_gain_and_input_map(params, axis):
    """Upright linearization of the analytic model's q-rows for body axis ``axis`` (0 roll, 1 pitch): the gravity
    term a = d(qdd_axis)/d(q_axis) [1/s^2] and the vee(qdd) rows of the input map g at upright (3 x 3)."""
    model = KugleAnalytic(KuglePlant.from_params(params))
    h = 1e-6
    q = np.array([math.cos(h / 2), 0.0, 0.0, 0.0])
    q[1 + axis] = math.sin(h / 2)
    f, _ = model.control_affine(model.state(q=q))
    f0, g0 = model.control_affine(model.state())
    return (f[3 + axis] - f0[3 + axis]) / math.sin(h / 2), g0[3:6]


def roll_sine_error_prediction(nominal_params, plant_params, gains, reference):
    """Peak roll error [deg] of the linear in-tube roll loop. With e = q1 - q1_ref, the nominal law makes the
    nominal model's qdd1 = -K e' - (eta/eps) S (reference acceleration neglected); the plant delivers a fraction
    rho = (g_plant g_nominal^-1)_00 of it on top of its own gravity term a_p q1, the law cancelling a_n q1 of the
    nominal model:  e'' + rho (K + p) e' + rho K p e - c e = c q1_ref - q1_ref'',  c = a_p - rho a_n, p = eta/eps.
    At rho = 1, a_p = a_n it is the (s + K)(s + p) loop of tests/test_kugle_smc.py."""
    a_n, g_n = tilt_gain_and_input_map(nominal_params, 0)
    a_p, g_p = tilt_gain_and_input_map(plant_params, 0)
    rho = (g_p @ np.linalg.inv(g_n))[0, 0]
    K, p = gains.K[0], gains.eta[0] / gains.epsilon[0]
    w = 2 * math.pi * reference.frequency
    Q = math.sin(reference.amplitude / 2)  # q1_ref amplitude
    c = a_p - rho * a_n
    E = abs((c + w * w) * Q) / abs(-w * w + 1j * w * rho * (K + p) + rho * K * p - c)
    return math.degrees(2 * E), rho, a_n, a_p


def tilt_to_acceleration(params) -> float:
    """Steady ball acceleration per radian of COM tilt [m/s^2/rad], from the planar model (K.46)-(K.51) at
    constant tilt: row 1 gives tau = r_w M_11 a, row 2 then a = M_b g l / (M_b l + r_k (M_k + J_k/r_k^2 + M_b))
    (the J_w terms cancel). The thesis's c_q / 2 of (S.10)/(10.5), 7.265."""
    b, k = params.body, params.ball
    l, g = b.com_height, params.environment.gravity
    return b.mass * g * l / (b.mass * l + k.radius * (k.mass + k.inertia / k.radius**2 + b.mass))


def steady_acceleration(traj, window=DRIFT_FIT):
    m = (traj.t >= window[0]) & (traj.t <= window[1])
    return np.array([np.polyfit(traj.t[m], traj.qvel[m, k], 1)[0] for k in range(2)])


@pytest.fixture(scope="module")
def nominal():
    return ROBOT.load_params()


def sine_error(traj, rpy, reference, after=TRANSIENT, before=None):
    m = traj.t >= after
    if before is not None:
        m &= traj.t < before
    roll_ref = np.degrees([reference.angle(t) for t in traj.t[m]])
    return np.abs(rpy[m, 0] - roll_ref).max(), np.abs(rpy[m, 1:]).max()


# --- §10.4: the 0.5 Hz, 3 deg roll sine ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sine_nominal(nominal):
    ref = SineReference(**SINE)
    return ref, scenario(nominal, nominal, ref, SINE_DURATION)


@pytest.fixture(scope="module")
def sine_changed(nominal):
    ref = SineReference(**SINE)
    return ref, scenario(changed_plant(nominal), nominal, ref, SINE_DURATION)


def check_tracking_run(nominal, traj, ts, S):
    assert not traj.diverged, traj.divergence_reason
    limit = nominal.motor.torque_limit
    assert np.abs(traj.ctrl).max() <= limit + 1e-12
    late = traj.t >= TRANSIENT
    assert np.abs(traj.ctrl[late]).max() < limit  # saturated only in the start-up transient
    eps = np.array(SlidingModeController.from_params(nominal).gains.epsilon)
    assert np.all(np.abs(S[ts >= TRANSIENT]) < eps)  # inside the epsilon-tube after the transient


def test_sine_is_tracked_on_mujoco_with_the_analytic_error(nominal, sine_nominal):
    """Peak roll error 0.1558 deg after 2 s (analytic model 0.156, linear loop 0.1557). Margin 2 %: the ideal
    model reproduces the analytic one to solver precision; what is left is the linear loop's neglect of the
    quaternion kinematics at 3 deg (~(A/2)^2, 0.07 %) and the 1 ms sampling of the recorded peak (< 1e-4)."""
    ref, (traj, rpy, ts, S) = sine_nominal
    check_tracking_run(nominal, traj, ts, S)
    err, off_axis = sine_error(traj, rpy, ref)
    gains = SlidingModeController.from_params(nominal).gains
    predicted, rho, a_n, a_p = roll_sine_error_prediction(nominal, nominal, gains, ref)
    assert rho == pytest.approx(1.0) and a_p == pytest.approx(a_n)
    assert predicted == pytest.approx(0.156, abs=1e-3)
    assert err == pytest.approx(predicted, rel=0.02)
    assert err == pytest.approx(0.156, abs=2e-3)   # tests/test_kugle_smc.py on the analytic model
    assert err > 0.1   # the thesis's "< 0.1 deg" is not reproduced by its law and gains (module docstring)
    assert off_axis < 1e-3


def test_changed_plant_under_the_nominal_controller_keeps_tracking_the_sine(nominal, sine_changed):
    """M_b + 2 kg, J_b x 2: bounded, periodic tracking with a peak roll error of 0.3266 deg (2.1 x nominal),
    which the linear in-tube loop with the plant/nominal mismatch predicts (0.3266 deg, rho = 0.541)."""
    ref, (traj, rpy, ts, S) = sine_changed
    check_tracking_run(nominal, traj, ts, S)
    err, off_axis = sine_error(traj, rpy, ref)
    gains = SlidingModeController.from_params(nominal).gains
    predicted, rho, a_n, a_p = roll_sine_error_prediction(nominal, changed_plant(nominal), gains, ref)
    assert rho == pytest.approx(0.541, abs=2e-3) and a_p == pytest.approx(8.39, abs=0.01)
    assert err == pytest.approx(predicted, rel=0.02)
    assert 0.3 < err < 0.35
    assert off_axis < 1e-3
    # bounded and not growing: the error's peak is the same in consecutive periods
    e1, _ = sine_error(traj, rpy, ref, 4.0, 6.0)
    e2, _ = sine_error(traj, rpy, ref, 6.0, 8.0)
    assert e2 == pytest.approx(e1, rel=1e-3)


# --- §10.6: the misaligned centre of mass ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def measured_com(nominal):
    return nominal.with_overrides({"body.com": "measured"})


def offset_angles(params):
    """The COM's equivalent (roll, pitch) [rad] of (10.4) (twice its quaternion components): asin(-p_y/l),
    asin(p_x/l), with l = |p_COM|."""
    b = params.body
    p = np.array([b.com_measured_x, b.com_measured_y, b.com_measured_z])
    l = np.linalg.norm(p)
    return np.array([math.asin(-p[1] / l), math.asin(p[0] / l)])


def predicted_drift(c, roll_pitch):
    """(10.5) with (S.10)'s signs, x'' = c_q q_2, y'' = -c_q q_1 (q_i = angle / 2): [c pitch, -c roll]."""
    return np.array([c * roll_pitch[1], -c * roll_pitch[0]])


def test_tilt_to_acceleration_coefficient_is_the_thesis_c_q(nominal):
    c = tilt_to_acceleration(nominal)
    assert c == pytest.approx(14.53 / 2, abs=5e-3)   # (S.10) c_q = 14.53, (10.5) 7.265
    assert c < 0.75 * nominal.environment.gravity    # not g: the ball is accelerated too


def test_misaligned_com_in_plant_and_nominal_model_drifts_as_10_5_predicts(measured_com):
    """§10.6 as the thesis ran it: the COM of Table 2.1 in the plant and in the controller's model. The body is
    held upright and the ball accelerates at (10.5)'s [-3.45e-4, -0.0553] m/s^2 (measured [-3.449e-4, -0.05536])."""
    traj, rpy, ts, S = scenario(measured_com, measured_com, ConstantReference(), DRIFT_DURATION)
    assert not traj.diverged, traj.divergence_reason
    assert np.abs(rpy[traj.t >= 1.0]).max() < 1e-6
    acc = steady_acceleration(traj)
    predicted = predicted_drift(tilt_to_acceleration(measured_com), offset_angles(measured_com))
    np.testing.assert_allclose(acc, predicted, rtol=0.01)
    assert acc[1] == pytest.approx(-0.0553, abs=5e-4)   # (10.5) as printed (y)
    assert acc[0] == pytest.approx(-3.45e-4, rel=0.01)  # (10.5) prints +0.0357e-2: sign and rounding, docstring
    assert np.linalg.norm(traj.qvel[-1, :2]) > 0.3      # it runs away: 0.33 m/s after 6 s


def test_misaligned_com_under_the_aligned_nominal_controller_leans_and_drifts_faster(nominal, measured_com):
    """The plant has Table 2.1's COM, the controller the aligned one: the unmodelled gravity term Delta holds S at
    (eps/eta) Delta inside the tube, the body leans eps a_n/(eta K) = 7.8 % of the offset further towards it, and
    the ball accelerates 7.8 % faster than (10.5): measured [-3.719e-4, -0.05967] m/s^2, roll 0.0340 deg."""
    traj, rpy, ts, S = scenario(measured_com, nominal, ConstantReference(), DRIFT_DURATION)
    assert not traj.diverged, traj.divergence_reason
    gains = SlidingModeController.from_params(nominal).gains
    delta = offset_angles(measured_com)
    factor = np.array([gains.epsilon[i] * tilt_gain_and_input_map(nominal, i)[0] / (gains.eta[i] * gains.K[i])
                       for i in range(2)])
    assert factor == pytest.approx([0.0779, 0.0781], abs=5e-4)
    late = traj.t >= DRIFT_FIT[0]
    lean = np.radians(rpy[late, :2].mean(axis=0))
    np.testing.assert_allclose(lean, factor * delta, rtol=0.01)
    assert math.degrees(lean[0]) == pytest.approx(0.0340, abs=5e-4)
    acc = steady_acceleration(traj)
    c = tilt_to_acceleration(nominal)
    np.testing.assert_allclose(acc, predicted_drift(c, delta * (1 + factor)), rtol=0.01)
    assert acc / predicted_drift(c, delta) == pytest.approx([1.078, 1.078], abs=2e-3)
    assert np.all(np.abs(S[ts >= DRIFT_FIT[0]]) < np.array(gains.epsilon))
