"""The Kugle's ideal MuJoCo model under the sliding-mode controller in the control callback (issue 4, first
closed loop): the Ch. 10 start (roll, pitch, yaw) = (10, -10, 10) deg at 200 Hz behind the 1.6 N m limit."""

import math

import numpy as np
import pytest

from controllers.kugle.smc import euler_from_quaternion
from cubli_mj.robots import get_robot
from cubli_mj.robots.kugle.robot import body_quaternion


@pytest.fixture(scope="module")
def run():
    robot = get_robot("kugle")
    params = robot.load_params()
    sim = robot.make_simulation(params, robot.make_controller("smc", params))
    sim.set_state(*robot.initial_state(params, 10.0, None))
    traj = sim.run(4.0)
    rpy = np.degrees([euler_from_quaternion(body_quaternion(q)) for q in traj.qpos])
    return params, traj, rpy


def test_smc_balances_the_ideal_model_from_the_chapter_10_start(run):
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
