"""The Cubli in a fleet: the backstepping law on arrays (Elementwise) equals it on floats and K fleet runs equal K
single runs; the batched sensors (cubli_mj.sensors.BatchedSensors) and the firmware estimator's N-run form
(cubli_mj.fleet_estimation.FleetEstimation) reproduce the single path's readings and estimates bit for bit, run by
run with each run's own seed."""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import mujoco.batch
import numpy as np
import pytest
from fleet_checks import own_laws_run_as_one

import cubli_mj
from cubli_mj import fleet_estimation
from cubli_mj.fleet import Elementwise, Fleet
from cubli_mj.fleet_estimation import FleetEstimation
from cubli_mj.robots import get_robot
from cubli_mj.sensors import BatchedSensors, NoiseStreams, Sensors


def random_states(n: int, seed: int):
    """Random Cubli states: unit quaternions, wheel angles [rad], body rates [rad/s], wheel rates up to the
    no-load speed (10 wheels at rest)."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    qpos = np.hstack([q, rng.uniform(-50.0, 50.0, (n, 3))])
    qvel = np.hstack([rng.normal(0.0, 3.0, (n, 3)), rng.uniform(-700.0, 700.0, (n, 3))])
    qvel[:10, 3:] = 0.0
    return qpos, qvel


def test_backstepping_on_arrays_equals_it_on_floats():
    """At 1,000 random states the law on the transposed arrays equals the law on floats to 1e-12 relative to the
    torque's size (measured: bit for bit; it is + - * / only)."""
    law = get_robot("cubli").make_controller("backstepping", cubli_mj.load_params("cubli"))
    assert law.elementwise
    qpos, qvel = random_states(1000, seed=7)
    scalar = np.array([law(0.0, q.tolist(), v.tolist()) for q, v in zip(qpos, qvel)])
    together = Elementwise(law)(0.0, qpos, qvel, np.arange(len(qpos)))
    assert together.shape == (1000, 3)
    assert np.abs(together - scalar).max() <= 1e-12 * np.abs(scalar).max()


def test_a_backstepping_fleet_equals_the_same_runs_one_by_one():
    """K = 4 runs through the fleet (the law batched as it is) over 5 s: qpos at every control tick equals Sim.run's
    to 1e-9. Starts: 10, 4 and 20 deg, and 12 deg turned 90 deg about the vertical with a wheel spinning."""
    fleet = Fleet("cubli", 4, controller="backstepping", nthread=2)
    assert isinstance(fleet.law, Elementwise)
    qpos, qvel = fleet.initial_states([10.0, 4.0, 20.0, 12.0])
    qpos[3] = fleet.robot.turn_about_vertical(qpos[3], np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]))
    qvel[3, 4] = 150.0
    result = fleet.run(5.0, states=(qpos, qvel), record=True)
    for k in range(4):
        single = cubli_mj.make("cubli", controller="backstepping").run(5.0, state=(qpos[k], qvel[k]))
        assert not single.summary["diverged"] and not result.diverged[k]
        at_ticks = single["qpos"][::fleet.steps_per_tick]
        assert len(at_ticks) == result.trajectory_qpos.shape[1]
        assert np.abs(result.trajectory_qpos[k] - at_ticks).max() < 1e-9


def test_backstepping_laws_of_each_runs_own_parameters_run_as_one():
    """controller_params: run i's backstepping law from its own gains or nominal model (alpha = 12, the seed's, a
    structure 10 % heavier), stacked into one law over the fleet: each run equals Sim.run with its own law, bit for
    bit."""
    base = cubli_mj.load_params("cubli")
    own = [base.with_overrides(c) for c in ({"controller.backstepping_alpha": 12.0}, {}, {"structure.mass": 0.44})]
    result = own_laws_run_as_one("cubli", "backstepping", own, base, 2.0, 8.0)
    assert len({float(x) for x in result.qpos[:, 4]}) == 3  # the three laws differ


def test_noise_streams_are_the_seeds_own():
    """Draws of any sizes, across the buffer's refills and beyond its length, are each seed's own stream."""
    streams = NoiseStreams([5, 7, 9], block=16)
    drawn = [[], [], []]
    rng = np.random.default_rng(0)
    for _ in range(60):
        runs = np.flatnonzero(rng.random(3) < 0.7)
        count = int(rng.choice([1, 3, 6, 9, 40]))
        out = streams.draw(runs, count)
        for i, r in enumerate(runs):
            drawn[r].extend(out[i])
    for r, seed in enumerate([5, 7, 9]):
        assert np.array_equal(drawn[r], np.random.default_rng(seed).standard_normal(len(drawn[r])))


@pytest.mark.parametrize("overrides", [(), ("sensors.gyro_misalignment_deg=[0.5, -0.3, 0.2]",
                                            "sensors.accel_scale=[0.01, -0.02, 0.005]",
                                            "sensors.accel_bias=[0.03, 0.0, -0.01]")])
def test_batched_sensors_read_what_single_sensors_read(overrides):
    """Three runs, seeds 4, 0, 9, on random sensordata rows every 1 ms for 0.3 s (the IMU samples at 119 Hz, the hall
    sensors every tick): readings and static readings equal a single Sensors' with the same seed, bit for bit. The
    nominal IMU (a diagonal error matrix) and a misaligned, scaled one."""
    sim = cubli_mj.make("cubli", estimator="complementary", overrides=overrides)
    model, single = sim.model, sim.simulation.sensors
    seeds = [4, 0, 9]
    batched = BatchedSensors(model, single.imu, single.wheels, seeds, single.gravity)
    rng = np.random.default_rng(1)
    R = np.array([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in seeds])
    everyone = np.arange(3)
    static = batched.static_readings(everyone, R, 5)
    rows = rng.normal(0.0, 5.0, (300, 3, model.nsensordata))
    times = np.cumsum(np.full(300, 1e-3)) - 1e-3
    got = [batched.read(everyone, np.full(3, t), rows[k]) for k, t in enumerate(times)]
    for r, seed in enumerate(seeds):
        sensors = Sensors(model, single.imu, single.wheels, seed, single.gravity)
        for j in range(5):
            reading = sensors.static_reading(R[r])
            assert [reading.gyro, reading.accel, reading.wheels] == [s[r, j].tolist() for s in static]
        for k, t in enumerate(times):
            reading = sensors.read(SimpleNamespace(time=float(t), sensordata=rows[k, r]))
            assert [reading.gyro, reading.accel, reading.wheels] == [g[r].tolist() for g in got[k]]


def test_fleet_estimation_reproduces_the_single_path(monkeypatch):
    """The firmware estimator (complementary filter (7.18)-(7.29), wheel observers (7.8)) with the default sensor
    noise, 3 runs with seeds 3, 11, 42 from 10, 6 and 14 deg, 2 s under the nonlinear law: a Batch replaying each
    single run's torques tick by tick (stepped with stage=mjSTAGE_VEL), with FleetEstimation at every tick, gives the
    single path's estimates bit for bit (the contract: 1e-9) and its states. Calibrated two runs at a time here, so
    that the start's grouping is exercised."""
    monkeypatch.setattr(fleet_estimation, "CALIBRATION_GROUP", 2)
    seeds, tilts = [3, 11, 42], [10.0, 6.0, 14.0]
    sim = cubli_mj.make("cubli", controller="nonlinear", estimator="complementary")
    assert sim.params.sensors.noise
    runs = [sim.run(2.0, tilt_deg=a, seed=s).trajectory for a, s in zip(tilts, seeds)]
    m, limit = sim.model, sim.params.motor.torque_limit
    steps_per_tick = round(1.0 / (sim.params.controller.rate_hz * m.opt.timestep))
    assert steps_per_tick == 1 and sim.params.simulation.record_rate_hz == sim.params.controller.rate_hz
    batch = mujoco.batch.Batch(m, 3, 1, True)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    qpos0 = np.array([r.qpos[0] for r in runs])
    batch.bind("qpos")[:], batch.bind("qvel")[:] = qpos0, np.array([r.qvel[0] for r in runs])
    batch.bind("ctrl")[:] = 0.0
    estimation = FleetEstimation(sim, 3, seeds)
    estimation.start(batch, qpos0)
    ticks, everyone = len(runs[0].t) - 1, np.arange(3)
    commanded = np.zeros((3, 3))
    est_qpos, est_qvel = np.empty((3, ticks, 7)), np.empty((3, ticks, 6))
    for k in range(ticks):
        est_qpos[:, k], est_qvel[:, k] = estimation.estimate(k * 1e-3, batch, everyone, commanded)
        batch.bind("ctrl")[:] = [r.ctrl[k] for r in runs]
        commanded = np.clip([r.controller_ctrl[k] for r in runs], -limit, limit)
        batch.step(nstep=steps_per_tick, stage=mujoco.mjtStage.mjSTAGE_VEL)
    for r, single in enumerate(runs):
        assert np.array_equal(est_qpos[r], single.estimated_qpos[:ticks])
        assert np.array_equal(est_qvel[r], single.estimated_qvel[:ticks])
        assert np.array_equal(batch.bind("qpos")[r], single.qpos[ticks])
    assert not np.array_equal(est_qvel[0], est_qvel[1])  # each run's own noise


def test_which_estimators_have_a_batched_form():
    """The Cubli's firmware estimator has one; a sim without an estimator, and the Kugle's estimator, have none
    (FleetEstimation refuses them)."""
    assert FleetEstimation.batched_form(cubli_mj.make("cubli", estimator="complementary")) is not None
    assert FleetEstimation.batched_form(cubli_mj.make("cubli")) is None
    kugle = cubli_mj.make("kugle", estimator=cubli_mj.list_estimators("kugle")[0])
    assert FleetEstimation.batched_form(kugle) is None
    with pytest.raises(cubli_mj.ParamError, match="no batched form"):
        FleetEstimation(kugle, 2, [0, 1])
