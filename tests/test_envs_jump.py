"""cubli_mj/CubliJumpUp-v0 (cubli_mj/envs/jump.py): Gymnasium's checker, the spaces, the brakes acting through the
action, and the shipped jump-up controller driving an episode exactly as it drives a run."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")  # the envs extra (CI installs it: tests/test_envs.py needs it too)

import cubli_mj  # noqa: E402
import cubli_mj.envs  # noqa: E402
from cubli_mj.envs.jump import JUMP_ENV_ID  # noqa: E402
from cubli_mj.params import ParamError  # noqa: E402
from cubli_mj.robots.cubli_contact import conventions  # noqa: E402


def test_check_env_and_spaces():
    assert JUMP_ENV_ID == cubli_mj.envs.JUMP_ENV_ID and JUMP_ENV_ID in gymnasium.registry
    assert JUMP_ENV_ID not in cubli_mj.envs.ENV_IDS  # no fleet (its dm_env form: tests/test_envs_dm.py)
    env = gymnasium.make(JUMP_ENV_ID)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")  # the unbounded entries (positions, rates)
        from gymnasium.utils.env_checker import check_env

        check_env(env.unwrapped, skip_render_check=True)  # rendering: tests/test_envs_render.py
    space = env.action_space
    assert space.shape == (6,) and space.low.tolist() == [-1, -1, -1, 0, 0, 0] and space.high.tolist() == [1] * 6
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and obs.shape == (19,)
    assert info["tilt_deg"] == pytest.approx(54.7356, abs=1e-3)  # lying on its face
    with pytest.raises(ParamError, match="torques, then brakes"):
        env.step(np.zeros(3))
    env.close()


def test_a_brake_stops_a_spinning_wheel_through_the_action():
    """Spin wheel 3 up at the motor's limit for 0.2 s, then apply brake 3: it stops within 20 ms (the 2 ms ramp,
    10 N m against the wheel's 1.25e-4 kg m^2 down to the 160 rad/s stick, then its 2 ms time constant), and the
    reaction lifts the cube off its face."""
    env = gymnasium.make(JUMP_ENV_ID)
    env.reset(seed=0)
    spin = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(spin)
    wheel = conventions.QVEL_LABELS.index("omega_3")
    # the balance tasks' reward with the diagonal's tilt against 90 deg, the torque (a = 1 on one of three motors)
    # and the wheel (omega / omega_nl on one of three)
    w = obs[10 + wheel]
    assert w < -200.0 and reward == pytest.approx(1 - (54.7356 / 90) ** 2 - 0.05 / 3 - 0.05 * (w / 702.67) ** 2 / 3,
                                                  abs=1e-4)
    brake = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    obs, *_, info = env.step(brake)
    assert info["brake_command"].tolist() == [0.0, 0.0, 1.0] and info["brake_torque"][2] > 1.0
    for _ in range(20):
        obs, *_, info = env.step(brake)
    assert abs(obs[10 + wheel]) < 1.0 and info["tilt_deg"] < 54.0
    env.close()


def test_the_jump_up_controller_drives_an_episode_as_it_drives_a_run():
    """The shipped jump-up's torques and brake commands as actions: the episode's states equal the run's (the same
    control callback, held torques and brakes), and it ends upright: success."""
    sim = cubli_mj.make("cubli-contact", controller="jump-up")
    run = sim.run(4.0)
    controller = sim.robot.make_controller("jump-up", sim.params)
    controller.reset()
    env = gymnasium.make(JUMP_ENV_ID)
    obs, info = env.reset(seed=0)
    limit = env.unwrapped.core.torque_limit
    while True:
        qpos, qvel = obs[:10], obs[10:]
        torque = controller(info["time"], qpos.tolist(), qvel.tolist())  # the simulated time, as a run's tick
        action = np.concatenate([np.asarray(torque) / limit, controller.brake])
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert truncated and not terminated and info["is_success"]
    assert np.abs(obs[:10] - run["qpos"][-1]).max() < 1e-9 and np.abs(obs[10:] - run["qvel"][-1]).max() < 1e-6
    assert controller.controller.phase == "balance corner"
    env.close()


def test_make_vec_steps_the_copies_one_after_the_other():
    envs = gymnasium.make_vec(JUMP_ENV_ID, num_envs=2)
    assert isinstance(envs, gymnasium.vector.SyncVectorEnv)
    obs, _ = envs.reset(seed=1)
    obs, reward, terminated, truncated, _ = envs.step(np.zeros((2, 6)))
    assert obs.shape == (2, 19) and not terminated.any()
    envs.close()
    from cubli_mj.envs.vector import FleetVectorEnv

    with pytest.raises(ParamError, match="brakes"):  # the fleet's threads cannot call the Python brakes
        FleetVectorEnv(2, JUMP_ENV_ID)


def test_only_the_jump_engine_runs_the_jump_up():
    """The plain engine (3 actions, no brakes, no face start) refuses the jump-up, the jump engine every other task."""
    from cubli_mj.envs.core import TaskRun
    from cubli_mj.envs.jump import JumpTaskRun

    with pytest.raises(ParamError, match="JumpTaskRun"):
        TaskRun(JUMP_ENV_ID)
    with pytest.raises(ParamError, match="jump-up's engine"):
        JumpTaskRun("CubliBalance")


def test_controller_policies_on_the_jump_up():
    """As baselines: jump-up's action carries its brake commands, a vertex controller's releases the brakes, and
    edge-lqr (its runs start on the edge) does not apply."""
    from cubli_mj.envs.baselines import ControllerPolicy

    env = gymnasium.make(JUMP_ENV_ID)
    obs, info = env.reset(seed=0)
    jump, vertex = ControllerPolicy(env, "jump-up"), ControllerPolicy(env, "nonlinear")
    jump.reset(info)
    vertex.reset(info)
    assert jump(obs, info).shape == vertex(obs, info).shape == (6,)
    assert jump.brake is jump.law.brake and vertex(obs, info)[3:].tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(ParamError, match="does not apply"):
        ControllerPolicy(env, "edge-lqr")
    env.close()


def test_the_docs_example_runs():
    import re
    from pathlib import Path

    docs = (Path(__file__).resolve().parents[1] / "docs" / "envs.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", docs, re.S) if "CubliJumpUp" in b]
    assert len(blocks) == 1
    namespace = {}
    exec(compile(blocks[0], "example", "exec"), namespace)
    assert namespace["info"]["brake_command"].tolist() == [0.0, 0.0, 1.0] and not namespace["terminated"]
