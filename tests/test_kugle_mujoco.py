"""The Kugle's thesis MuJoCo model under the sliding-mode controller in the control callback (issue 4, first
closed loop): the Ch. 10 start (roll, pitch, yaw) = (10, -10, 10) deg at 200 Hz behind the 1.6 N m limit."""

import math

import numpy as np
import pytest

from cubli_mj.controllers.kugle.smc import euler_from_quaternion
from cubli_mj.robots import get_robot
from cubli_mj.robots.kugle.conventions import body_quaternion


@pytest.fixture(scope="module")
def run():
    robot = get_robot("kugle")
    params = robot.load_params(overrides=["model.variant=thesis"])
    sim = robot.make_simulation(params, robot.make_controller("smc", params))
    sim.set_state(*robot.initial_state(params, 10.0, None))
    traj = sim.run(4.0)
    rpy = np.degrees([euler_from_quaternion(body_quaternion(q)) for q in traj.qpos])
    return params, traj, rpy


def test_smc_balances_the_thesis_model_from_the_chapter_10_start(run):
    """Roll and pitch within 0.1 deg after about 0.9 s, as on the analytic model (tests/test_kugle_smc.py: 0.91 s);
    yaw overshoots past 80 deg (the thesis: "more than 90 deg") and returns; the torque stays within 1.6 N m."""
    params, traj, rpy = run
    assert not traj.diverged
    assert np.allclose(rpy[0], [10.0, -10.0, 10.0], atol=1e-9)
    settled = traj.t[np.nonzero(np.abs(rpy[:, :2]).max(axis=1) > 0.1)[0][-1]]
    assert 0.7 < settled < 1.2
    assert rpy[:, 2].max() > 80.0 and abs(rpy[-1, 2]) < 1.0
    assert np.abs(traj.ctrl).max() <= params.motor.torque_limit + 1e-12
    assert math.isclose(np.abs(traj.ctrl).max(), params.motor.torque_limit)  # it saturates at first, as in Ch. 10


def test_the_ball_rolls_away_at_constant_speed_once_balanced(run):
    """Balance control does not hold position (that is the velocity LQR's job, Ch. 14): the ball keeps the
    velocity it had when the body settled."""
    _, traj, _ = run
    late = traj.t > 3.0
    v = traj.qvel[late, :2]
    assert np.linalg.norm(v, axis=1).min() > 0.1
    assert np.abs(v - v[0]).max() < 1e-2


def _run(controller, x0, seconds):
    from cubli_mj.robots.kugle import builder
    from cubli_mj.robots.kugle.plant import KuglePlant

    robot = get_robot("kugle")
    params = robot.load_params(overrides=["model.variant=thesis"])
    sim = robot.make_simulation(params, robot.make_controller(controller, params))
    sim.set_state(*builder.mujoco_state(KuglePlant.from_params(params), x0))
    return sim.run(seconds)


def test_balance_lqr_on_the_thesis_model():
    """App. P's LQR from (5, -5, 5) deg at 200 Hz: roll and pitch within 0.1 deg after about 0.65 s (as on the
    analytic model, tests/test_kugle_lqr.py), the ball rolling away as for the SMC."""
    from cubli_mj.controllers.kugle.smc import quaternion_from_euler
    from cubli_mj.robots.kugle.analytic import KugleAnalytic

    a = math.radians(5.0)
    traj = _run("lqr", KugleAnalytic.state(q=quaternion_from_euler(a, -a, a)), 3.0)
    rpy = np.degrees([euler_from_quaternion(body_quaternion(q)) for q in traj.qpos])
    settled = traj.t[np.nonzero(np.abs(rpy[:, :2]).max(axis=1) > 0.1)[0][-1]]
    assert not traj.diverged and 0.4 < settled < 1.0


def test_velocity_lqr_keeps_station_after_a_push():
    """App. Q's velocity LQR over the non-aggressive SMC, zero velocity command: pushed to (0.3, -0.2) m/s, the
    ball comes back to where it was. Measured on the analytic model: 0.229 m at most, 3.2 mm off after 4 s."""
    from cubli_mj.robots.kugle.analytic import KugleAnalytic

    traj = _run("velocity-lqr", KugleAnalytic.state(velocity=(0.3, -0.2)), 8.0)
    offset = np.linalg.norm(traj.qpos[:, :2], axis=1)
    assert not traj.diverged
    assert 0.05 < offset.max() < 0.3
    assert offset[traj.t >= 6.0].max() < 5e-3


def test_velocity_lqr_follows_a_velocity_reference():
    """Ch. 14: a 0.2 m/s forward command (heading frame, App. R) from rest on the thesis MuJoCo model: the ball
    reaches it (the step is not filtered, so it first backs off: non-minimum phase) and holds it."""
    from cubli_mj.controllers.kugle.lqr import VelocityLQR
    from cubli_mj.robots.kugle import builder
    from cubli_mj.robots.kugle.analytic import KugleAnalytic
    from cubli_mj.robots.kugle.conventions import OnThesisState
    from cubli_mj.robots.kugle.plant import KuglePlant

    robot = get_robot("kugle")
    params = robot.load_params(overrides=["model.variant=thesis"])
    plant = KuglePlant.from_params(params)
    controller = OnThesisState(VelocityLQR(plant, velocity_reference=(0.2, 0.0), rate_hz=params.controller.rate_hz))
    sim = robot.make_simulation(params, controller)
    sim.set_state(*builder.mujoco_state(plant, KugleAnalytic.state()))
    traj = sim.run(8.0)
    v = traj.qvel[:, :2]
    assert not traj.diverged
    assert v[:, 0].min() < -0.02  # the non-minimum-phase start
    late = traj.t > 6.0
    assert np.abs(v[late, 0] - 0.2).max() < 5e-3 and np.abs(v[late, 1]).max() < 5e-3
