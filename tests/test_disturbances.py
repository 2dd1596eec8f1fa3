"""Disturbances as a scenario feature (issue 5, item 4): pushes change the angular momentum by exactly the
impulse, motor offsets add to the controller's request behind the limits, sensor offsets rotate what the
controller sees and nothing else, and bad input fails in one line."""

import math

import numpy as np
import pytest

from cubli_mj.cli import main
from cubli_mj.controllers.zero import ZeroTorque
from cubli_mj.disturbances import Disturbances, MotorOffset, Push, SensorOffset, parse_motor_offset, parse_push
from cubli_mj.params import ParamError
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.robot import ROBOT


class Recorder(ZeroTorque):
    """Zero torque, remembering what it was shown."""

    def __init__(self):
        super().__init__(3)
        self.seen = []

    def __call__(self, t, qpos, qvel):
        self.seen.append((t, list(qpos), list(qvel)))
        return super().__call__(t, qpos, qvel)


def _weightless(params):
    return params.with_overrides({"environment.gravity": 0.0, "friction.enabled": False})


def _world_momentum(sim, traj, k):
    """Total angular momentum about the pivot, world frame, at sample k (MuJoCo's subtree momentum)."""
    import mujoco

    m, d = sim.model, sim.data
    d.qpos[:], d.qvel[:] = traj.qpos[k], traj.qvel[k]
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    com, mass = d.subtree_com[1], m.body_subtreemass[1]
    v = d.subtree_linvel[1]
    return d.subtree_angmom[1] + mass * np.cross(com, v)  # about the pivot at the origin


def test_a_push_adds_exactly_its_impulse_to_the_angular_momentum(cubli_params):
    params = _weightless(cubli_params)
    sim = ROBOT.make_simulation(params, ZeroTorque(3))
    torque = (0.3, -0.2, 0.1)
    ROBOT.apply_disturbances(sim, Disturbances(pushes=(Push(0.1, 0.05, torque),)))
    sim.set_state(*conventions.initial_state(5.0))
    traj = sim.run(0.3)
    before, after = _world_momentum(sim, traj, 50), _world_momentum(sim, traj, 250)
    assert np.allclose(before, 0.0, atol=1e-12)
    # 50 physics steps of 1 ms carry the push: impulse = torque x 0.05 s
    assert np.allclose(after, 0.05 * np.array(torque), rtol=1e-9, atol=1e-12)


def test_pushes_on_one_body_add_up_and_each_acts_in_its_own_window(cubli_params):
    params = _weightless(cubli_params)
    sim = ROBOT.make_simulation(params, ZeroTorque(3))
    pushes = (Push(0.05, 0.05, (0.2, 0.0, 0.0)), Push(0.08, 0.05, (0.0, -0.1, 0.0)), Push(0.2, 0.02, (0.0, 0.0, 0.3)))
    ROBOT.apply_disturbances(sim, Disturbances(pushes=pushes))
    sim.set_state(*conventions.initial_state(5.0))
    traj = sim.run(0.3)
    expected = sum(p.duration * np.array(p.torque) for p in pushes)
    assert np.allclose(_world_momentum(sim, traj, 300), expected, rtol=1e-9, atol=1e-12)


def test_a_motor_offset_adds_to_the_request_within_its_window_and_the_limits(cubli_params):
    sim = ROBOT.make_simulation(cubli_params, ZeroTorque(3))
    ROBOT.apply_disturbances(sim, Disturbances(motor_offsets=(MotorOffset((0.2, 0.7, 0.0), 0.1, 0.2),)))
    sim.set_state(*conventions.initial_state(0.0))
    traj = sim.run(0.5)
    inside = (traj.t >= 0.1 - 1e-9) & (traj.t < 0.3 - 1e-9)
    assert np.allclose(traj.ctrl[inside, 0], 0.2) and np.allclose(traj.ctrl[~inside], 0.0)
    # 0.7 N m asked of motor 2: the speed-torque line from 0.5 N m at rest delivers 0.5 (1 - |w| / w_nl)
    w = traj.wheel_speed[inside, 1]
    assert w[0] == 0.0 and w[-1] > 100.0
    assert np.allclose(traj.ctrl[inside, 1], 0.5 * (1.0 - np.abs(w) / cubli_params.motor.no_load_speed), rtol=1e-12)
    assert np.allclose(traj.controller_ctrl, 0.0)  # the controller itself asked for nothing


def test_a_sensor_offset_rotates_what_the_controller_sees_only(cubli_params):
    offset = SensorOffset(rotation=(math.radians(2.0), 0.0, 0.0), rate_bias=(0.01, 0.0, -0.02))
    runs = {}
    for name, dist in (("true", Disturbances()), ("offset", Disturbances(sensor=offset))):
        rec = Recorder()
        sim = ROBOT.make_simulation(cubli_params, rec)
        ROBOT.apply_disturbances(sim, dist)
        sim.set_state(*conventions.initial_state(3.0))
        runs[name] = (rec, sim.run(0.05))
    (true_rec, true_traj), (off_rec, off_traj) = runs["true"], runs["offset"]
    assert np.array_equal(true_traj.qpos, off_traj.qpos)  # zero torque either way: the plant is unaffected
    from cubli_mj import quaternion as quat

    for (_, q_true, w_true), (_, q_seen, w_seen) in zip(true_rec.seen, off_rec.seen):
        expected = quat.multiply(np.array(q_true[:4]), np.array(offset.quaternion()))
        assert np.allclose(q_seen[:4], expected, atol=1e-15)
        assert math.degrees(quat.angle_between(np.array(q_seen[:4]), np.array(q_true[:4]))) == pytest.approx(2.0)
        R = quat.to_matrix(np.array(offset.quaternion()))
        assert np.allclose(w_seen[:3], R.T @ np.array(w_true[:3]) + offset.rate_bias, atol=1e-15)
        assert w_seen[3:] == w_true[3:] and q_seen[4:] == q_true[4:]


@pytest.mark.parametrize("text, needle", [
    ("1:0.05", "T_START:DURATION:TX,TY,TZ"), ("1:0:1,0,0", "duration = 0.0"), ("-1:1:1,0,0", "t_start"),
    ("1:1:1,0", "three finite numbers"), ("1:1:nan,0,0", "three finite numbers"),
])
def test_bad_pushes_are_one_line_errors(text, needle):
    with pytest.raises(ParamError, match=needle):
        parse_push(text)


def test_motor_offset_parsing_and_cli(tmp_path, capsys):
    assert parse_motor_offset("0.2,0.2,0@1:0.2") == MotorOffset((0.2, 0.2, 0.0), 1.0, 0.2)
    assert parse_motor_offset("0.01,0,0").duration == math.inf
    with pytest.raises(ParamError, match="T1,T2,T3"):
        parse_motor_offset("0.2,x,0")
    assert main(["simulate", "cubli", "--duration", "0.2", "--motor-offset", "0.1,0.1", "--out",
                 str(tmp_path), "--no-rerun", "--no-plot"]) == 2
    assert "one torque per motor (3)" in capsys.readouterr().err
    assert main(["simulate", "kugle", "--duration", "0.2", "--sensor-offset", "1,0,0", "--out", str(tmp_path)]) == 2
    assert "sensor offsets act on a ball-joint attitude" in capsys.readouterr().err
    assert main(["simulate", "cubli", "--duration", "0.3", "--push", "0.1:0.05:0.3,0,0", "--out", str(tmp_path),
                 "--no-rerun", "--no-plot"]) == 0
    import json

    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["disturbances"]["pushes"][0]["torque_Nm"] == [0.3, 0.0, 0.0]
