"""Sensors and estimators in the loop (issue 6): the MuJoCo IMU sees its site's specific force, the estimators
converge from a wrong start with the noise off, the robots balance on their estimates with the noise on (within
the bounds derived below), the accelerometer calibration recovers F_a and b_a, and runs are deterministic."""

import math

import mujoco
import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.cli import main
from cubli_mj.robots import get_robot
from cubli_mj.robots.cubli import conventions
from cubli_mj.run import estimation_errors
from cubli_mj.sensors import AxisErrors, ImuSpec, Sensors, add_sensors, rotation_matrix
from cubli_mj.sim import make

CUBLI, KUGLE = get_robot("cubli"), get_robot("kugle")


def _run(robot, controller, seconds, tilt, overrides=(), estimator="complementary", seed=0, sim=None):
    params = robot.load_params(None, overrides)
    if sim is None:
        return make(robot.name, controller=controller, estimator=estimator, params=params).run(
            seconds, tilt_deg=tilt, seed=seed).trajectory
    qpos, qvel = robot.initial_state(params, tilt, np.random.default_rng(seed))
    sim.set_state(qpos, qvel)
    return sim.run(seconds)


def _spoiled_start(robot, controller: str, estimator: str, spoil):
    """A noise-free estimated simulation whose estimator is put wrong by ``spoil(estimator)`` right after its
    start-up calibration."""
    params = robot.load_params(None, ["sensors.noise=false"])
    sim = robot.make_simulation(params, robot.make_controller(controller, params), estimator, seed=0)
    est, calibrate = sim.estimator, sim.estimator.reset

    def reset(held, qpos0):
        calibrate(held, qpos0)
        spoil(est)

    est.reset = reset
    return sim


def test_the_accelerometer_sees_its_sites_centripetal_and_tangential_acceleration(cubli_params):
    """MuJoCo's accelerometer at the IMU site = R^T (a_site - g) with a_site = w' x r + w x (w x r) about the
    fixed pivot (body frame), at a spinning, falling state with torques."""
    r = np.array([0.075, 0.075, 0.075])
    xml = add_sensors(CUBLI.mjcf_xml(cubli_params), ImuSpec("cubli", tuple(r), 1000.0), None)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[:4] = conventions.q_tilted(math.radians(25.0))
    d.qvel[:] = [1.5, -2.0, 0.7, 100.0, -50.0, 30.0]
    d.ctrl[:] = [0.3, -0.2, 0.1]
    mujoco.mj_forward(m, d)
    w, wdot = d.qvel[:3], d.qacc[:3]
    centripetal = np.cross(w, np.cross(w, r))
    assert np.linalg.norm(centripetal) > 0.3  # a term a gravity-only model would miss
    R = quat.to_matrix(d.qpos[:4])
    expected = np.cross(wdot, r) + centripetal + R.T @ np.array([0.0, 0.0, cubli_params.environment.gravity])
    assert np.allclose(d.sensordata[3:6], expected, atol=1e-9)
    assert np.allclose(d.sensordata[0:3], w, atol=1e-12)  # the gyro


def test_the_error_model_scale_misalignment_bias_and_noise(cubli_params):
    errors = AxisErrors(noise_std=0.01, bias=(0.1, -0.2, 0.3), scale=(0.02, -0.01, 0.03),
                        misalignment=(math.radians(1.0), 0.0, math.radians(-2.0)))
    imu = ImuSpec("cubli", (0.0, 0.0, 0.0), 100.0, AxisErrors(), errors)
    m = mujoco.MjModel.from_xml_string(add_sensors(CUBLI.mjcf_xml(cubli_params), imu, None))
    sensors = Sensors(m, imu, None, seed=3, gravity=9.81)
    R = quat.to_matrix(conventions.q_tilted(0.2))
    samples = np.array([sensors.static_reading(R).accel for _ in range(4000)])
    ideal = R.T @ np.array([0.0, 0.0, 9.81])
    mean = np.diag([1.02, 0.99, 1.03]) @ rotation_matrix(errors.misalignment).T @ ideal + errors.bias
    assert np.allclose(samples.mean(axis=0), mean, atol=5 * 0.01 / math.sqrt(4000))
    assert np.allclose(samples.std(axis=0), 0.01, rtol=0.05)


def test_a_90_degree_misalignment_about_z_by_hand(cubli_params):
    """Axes turned +90 deg about z: the actual x axis is the nominal y, so a reading of the nominal x direction
    (1, 0, 0) is (0, -1, 0); a +10 % scale on the actual y axis makes it (0, -1.1, 0)."""
    e = AxisErrors(scale=(0.0, 0.1, 0.0), misalignment=(0.0, 0.0, math.pi / 2))
    assert np.allclose(e.matrix() @ np.array([1.0, 0.0, 0.0]), [0.0, -1.1, 0.0], atol=1e-15)


def test_sample_and_hold_quantization_and_the_integrated_encoder(cubli_params):
    """Sensors.read on scripted data: a 119 Hz IMU read at 1 kHz takes a new sample at the first tick at or after
    each 1/119 s; a speed sensor rounds to its ADC step; an actuator-based encoder integrates a linearly rising
    rate exactly (trapezoid) and rounds to its ticks, half away from zero (N.1)."""
    from types import SimpleNamespace

    from cubli_mj.sensors import WheelSensorSpec

    imu = ImuSpec("cubli", (0.0, 0.0, 0.0), 119.0)
    hall = WheelSensorSpec(("wheel_1", "wheel_2", "wheel_3"), "speed", 0.5, 1000.0)
    m = mujoco.MjModel.from_xml_string(add_sensors(CUBLI.mjcf_xml(cubli_params), imu, hall))
    sensors = Sensors(m, imu, hall, seed=0, gravity=9.81)
    data = SimpleNamespace(time=0.0, sensordata=np.zeros(m.nsensordata))
    new_samples = []
    for k in range(1000):
        data.time = k * 1e-3
        data.sensordata[0] = float(k)  # the gyro's x reading: the tick number, to see which tick was sampled
        data.sensordata[6:9] = [0.74, -0.76, 0.26]
        r = sensors.read(data)
        if r.gyro[0] == k:
            new_samples.append(k)
    expected = [math.ceil(j * 1000 / 119 - 1e-6) for j in range(119)]
    assert new_samples == expected  # ticks 0, 9, 17, 26, ...
    assert r.wheels == [0.5, -1.0, 0.5]

    # the Kugle's encoders: motor rates through actuatorvel, the angle integrated between reads
    params = KUGLE.load_params(None, ["sensors.noise=false"])
    imu_k, enc = KUGLE.sensor_specs(params)
    mk = mujoco.MjModel.from_xml_string(add_sensors(KUGLE.mjcf_xml(params), imu_k, enc))
    sensors = Sensors(mk, imu_k, enc, seed=0, gravity=9.81)
    data = SimpleNamespace(time=0.0, sensordata=np.zeros(mk.nsensordata))
    tick = 2.0 * math.pi / enc.resolution
    for k in range(201):  # rate = 3 t rad/s on wheel 1, -2 t on wheel 2, for 1 s at 200 Hz
        data.time = k * 5e-3
        data.sensordata[6:9] = [3.0 * data.time, -2.0 * data.time, 0.0]
        r = sensors.read(data)
    assert abs(r.wheels[0] - 1.5) <= tick / 2 + 1e-12 and abs(r.wheels[1] + 1.0) <= tick / 2 + 1e-12
    assert r.wheels[2] == 0.0
    assert r.wheels[0] / tick == pytest.approx(round(r.wheels[0] / tick), abs=1e-9)  # on the tick grid


def test_cubli_wheel_observer_converges_from_a_wrong_start_in_the_loop():
    """Noise off; the observers start 30 rad/s off. Each is a first-order loop with pole 1 - l_dw dt per 1 ms
    step (50 1/s); the body's rotation, which (7.7) leaves out of the wheel equation, is the residue."""
    def spoil(est):
        for observer in est.wheels:
            observer.omega += 30.0

    traj = _run(CUBLI, "nonlinear", 1.0, 2.0, sim=_spoiled_start(CUBLI, "nonlinear", "complementary", spoil))
    err = np.abs(traj.estimated_qvel[:, 3:] - traj.qvel[:, 3:]).max(axis=1)
    assert err[1] > 25.0
    k = np.searchsorted(traj.t, 0.1)
    rate = math.log(err[1] / err[k]) / (traj.t[k] - traj.t[1])
    assert rate == pytest.approx(-math.log(1 - 50e-3) * 1e3, rel=0.1)  # 51.3 1/s; measured ~51
    assert err[-200:].max() < 0.4  # the hall ADC step is 0.34 rad/s


def test_cubli_complementary_filter_converges_from_a_wrong_tilt_at_its_design_rate():
    """Noise off, the filter's attitude is turned 1 deg about a horizontal axis after its start-up calibration: the
    Cubli balances on the estimate (the wheel feedback finds the true equilibrium) while the tilt error decays as
    sin(theta/2) ~ exp(-l_ds t): 1/50 s."""
    def spoil(est):
        f = est.filter
        tilt_off = quat.from_axis_angle(np.array([1.0, -1.0, 0.0]) / math.sqrt(2), math.radians(1.0))
        f.q0, f.q1, f.q2, f.q3 = quat.multiply(np.array(f.q), tilt_off)

    traj = _run(CUBLI, "nonlinear", 20.0, 0.0, sim=_spoiled_start(CUBLI, "nonlinear", "complementary", spoil))
    assert not traj.diverged
    attitude = estimation_errors(CUBLI, traj)["tilt_error"]
    i5, i20 = np.searchsorted(traj.t, 5.0), len(traj.t) - 1
    assert attitude[0] == pytest.approx(1.0, abs=0.01)
    rate = math.log(attitude[i5] / attitude[i20]) / (traj.t[i20] - traj.t[i5])
    assert rate == pytest.approx(CUBLI.load_params().estimator.l_ds, rel=0.1)  # measured ~0.020


def test_cubli_balances_on_its_estimates_with_noise_within_the_stated_bound():
    """Default sensors (119 Hz IMU with noise and a turn-on gyro bias, 12-bit hall speeds), from 10 deg, 10 s.
    Bound on |tilt_hat - tilt|: the 119 Hz sample-and-hold lags by up to 8.4 ms at the 0.55 rad/s peak rate of the
    recovery (0.27 deg), plus the gyro's random walk and the calibration's residual bias integrated over 10 s
    (0.06 + 0.06 deg, 1 sigma each): 0.4 deg during the run, 0.15 deg after the first second. Three seeds."""
    for seed in (0, 1, 2):
        traj = _run(CUBLI, "nonlinear", 10.0, 10.0, seed=seed)
        assert not traj.diverged
        e = estimation_errors(CUBLI, traj)
        assert e["tilt"][-1] < 0.3
        err = e["tilt_error"]
        assert err.max() < 0.4
        assert err[traj.t > 1.0].max() < 0.15


def test_kugle_qekf_converges_from_a_wrong_start_noise_off():
    """The QEKF starts 3 deg off in roll (its start-up tilt rotated), noise off, the velocity LQR holding the ball
    on the QEKF+VEKF estimate: the tilt error falls to 0.26 deg in 3 s, 0.006 deg at 5 s and, after a bump while
    the ball is brought back, 0.001 deg at 20 s. (Under the SMC, which does not hold the ball, the error falls to
    0.1 deg at 10 s and then grows again to ~0.9 deg: the ball accelerates, which the gravity-only accelerometer
    model (M.8) cannot tell from a tilt.)"""
    def spoil(est):
        q = quat.multiply(est.qekf.q, quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), math.radians(3.0)))
        est.qekf.reset(q0=q, bias0=est.qekf.bias)

    traj = _run(KUGLE, "velocity-lqr", 20.0, 0.0, sim=_spoiled_start(KUGLE, "velocity-lqr", "qekf+vekf", spoil))
    assert not traj.diverged
    err = estimation_errors(KUGLE, traj)["tilt_error"]
    assert err[0] == pytest.approx(3.0, abs=0.05)
    assert err[np.searchsorted(traj.t, 5.0)] < 0.05
    assert err[-1] < 0.01


def test_estimated_runs_are_deterministic_for_a_seed():
    a = _run(CUBLI, "nonlinear", 0.5, 5.0, seed=7)
    b = _run(CUBLI, "nonlinear", 0.5, 5.0, seed=7)
    c = _run(CUBLI, "nonlinear", 0.5, 5.0, seed=8)
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.estimated_qpos, b.estimated_qpos)
    assert not np.array_equal(a.estimated_qpos, c.estimated_qpos)


def test_accelerometer_calibration_recovers_F_a_and_b_a_from_simulated_static_poses(cubli_params):
    """(7.24)-(7.26): twelve static poses of the simulated IMU (errors: scale +2/-1.5/+3 %, a 1 deg misalignment,
    a bias of 0.08/-0.15/0.30 m/s^2, the default noise), 1000 readings each. The fit recovers the symmetric
    F_a (the identifiable part, see the calibration's docstring) to 1e-3 and b_a to 5e-3 m/s^2."""
    from cubli_mj.controllers.cubli.imu_calibration import calibrate_accelerometer, symmetric_part_of_scale

    errors = AxisErrors(0.02, (0.08, -0.15, 0.30), (0.02, -0.015, 0.03), (0.0, math.radians(1.0), 0.0))
    imu = ImuSpec("cubli", (0.075, 0.075, 0.075), 119.0, AxisErrors(), errors)
    m = mujoco.MjModel.from_xml_string(add_sensors(CUBLI.mjcf_xml(cubli_params), imu, None))
    sensors = Sensors(m, imu, None, seed=11, gravity=cubli_params.environment.gravity)
    rng = np.random.default_rng(5)
    poses = [quat.to_matrix(q / np.linalg.norm(q)) for q in rng.normal(size=(12, 4))]
    means = np.array([np.mean([sensors.static_reading(R).accel for _ in range(1000)], axis=0) for R in poses])
    cal = calibrate_accelerometer(means, g=cubli_params.environment.gravity)
    F_true = np.linalg.inv(errors.matrix())  # maps readings (bias removed) back onto the ideal vector
    assert np.abs(cal.F_a - symmetric_part_of_scale(F_true)).max() < 1e-3
    assert np.abs(cal.b_a - np.array(errors.bias)).max() < 5e-3


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "pendulum6dof", "--estimator", "complementary"], "has no estimator"),
    (["simulate", "cubli", "--estimator", "qekf"], "unknown estimator 'qekf' for the cubli; allowed: complementary"),
    (["simulate", "kugle", "--estimator", "kalman"], "allowed: qekf, qekf+vekf, none"),
])
def test_bad_estimator_names_are_one_line_errors(argv, needle, capsys, tmp_path):
    assert main(argv + ["--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def test_the_cli_logs_true_and_estimated_state(tmp_path, capsys):
    import json

    assert main(["simulate", "cubli", "--estimator", "complementary", "--duration", "1", "--out", str(tmp_path),
                 "--no-rerun"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["estimator"] == "complementary" and summary["max_tilt_estimation_error_deg"] < 0.4
    npz = np.load(tmp_path / "trajectory.npz")
    assert npz["estimated_qpos"].shape == npz["qpos"].shape


def test_imu_misalignment_experiment(tmp_path):
    """bobrow-9.1-imu-misalignment: a 4 deg accelerometer misalignment; on the estimators, wheel-angle feedback
    balances truly upright (0.03 deg) while the robot reads ~4.1 deg, and velocity feedback alone falls."""
    from cubli_mj import experiments as ex

    summary, written = ex.run_experiment("bobrow-9.1-imu-misalignment", tmp_path)
    assert set(written) == {"fig66-imu-misalignment.png", "run.rrd", "summary.json"}
    d = summary["details"]
    assert d["true_tilt_deg"] < 0.1
    assert d["estimated_tilt_deg"] == pytest.approx(4.13, abs=0.1)
    assert d["velocity_feedback_diverged"] is True
    assert d["final_wheel_speed_norm_rad_s"] < 5.0


def test_runs_do_not_depend_on_the_interpreters_hash_seed(tmp_path):
    """The same --seed in two fresh interpreters with different PYTHONHASHSEED gives the same trajectory and
    estimate (no dependence on set or dict order anywhere in the loop)."""
    import os
    import subprocess
    import sys

    for hash_seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed)
        subprocess.run([sys.executable, "-m", "cubli_mj.cli", "simulate", "kugle", "--estimator", "qekf+vekf",
                        "--duration", "0.3", "--seed", "3", "--out", str(tmp_path / hash_seed), "--no-rerun",
                        "--no-plot"], check=True, env=env, capture_output=True)
    a, b = (np.load(tmp_path / h / "trajectory.npz") for h in ("1", "2"))
    for key in ("qpos", "qvel", "estimated_qpos", "estimated_qvel", "ctrl"):
        assert np.array_equal(a[key], b[key]), key


def test_kugle_vekf_converges_from_a_wrong_start_in_the_loop():
    """Noise off, the VEKF starts 0.2 m/s off on both axes: the encoder rows correct the velocity in its first
    sample (App. N: the encoders carry the velocity, P0 = 0.1 on it (N.37) against Sigma_enc = 1/9 tick^2): from the
    first recorded estimate on (after the first control tick) the run is within 2 mm/s of the same run started
    right, and the estimate within 15 mm/s of the truth (the half-sample lag of K7 in the recovery)."""
    def spoil(est):
        est.vekf.x[:2] += 0.2

    traj = _run(KUGLE, "velocity-lqr", 2.0, 1.0, sim=_spoiled_start(KUGLE, "velocity-lqr", "qekf+vekf", spoil))
    right = _run(KUGLE, "velocity-lqr", 2.0, 1.0, sim=_spoiled_start(KUGLE, "velocity-lqr", "qekf+vekf",
                                                                      lambda est: None))
    assert not traj.diverged
    assert np.abs(traj.estimated_qvel[:, :2] - right.estimated_qvel[:, :2]).max() < 2e-3
    err = np.abs(traj.estimated_qvel[:, :2] - traj.qvel[:, :2]).max(axis=1)
    assert err.max() < 0.015 and err[traj.t > 0.5].max() < 0.003


def test_kugle_estimated_runs_are_deterministic_for_a_seed():
    a = _run(KUGLE, "smc", 0.5, 2.0, estimator="qekf+vekf", seed=4)
    b = _run(KUGLE, "smc", 0.5, 2.0, estimator="qekf+vekf", seed=4)
    c = _run(KUGLE, "smc", 0.5, 2.0, estimator="qekf+vekf", seed=5)
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.estimated_qvel, b.estimated_qvel)
    assert not np.array_equal(a.estimated_qpos, c.estimated_qpos)


def test_kugle_estimators_experiment(tmp_path):
    """kugle-estimators (App. M.9, N.8): the tilt error within 0.5 deg after the first second for both loops
    (measured ~0.25 deg), the VEKF's velocity error far below the thesis's 0.2 m/s (~0.002 m/s)."""
    from cubli_mj import experiments as ex

    summary, written = ex.run_experiment("kugle-estimators", tmp_path)
    assert set(written) == {"figM-13.png", "run.rrd", "summary.json"}
    d = summary["details"]
    assert max(d["max_tilt_estimation_error_deg"][k] for k in ("SMC on the QEKF",
                                                               "velocity LQR on the QEKF and VEKF")) < 0.4
    assert d["max_velocity_estimation_error_m_s"] < 0.01
    assert 1.0 < d["max_tilt_estimation_error_deg"]["SMC on the QEKF from 10 deg"] < 4.0
