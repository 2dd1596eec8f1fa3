"""The Gymnasium environments (cubli_mj/envs): the API checker on every one, deterministic seeding, an environment
driven by a shipped controller's torques stepping exactly what `cubli_mj.make(...).run(...)` steps (with and
without an estimator), the reset options, termination, truncation and the documented reward."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cubli_mj
import cubli_mj.envs
from cubli_mj.envs import tasks

IDS = cubli_mj.envs.ENV_IDS


def test_every_robot_has_an_environment_and_the_ids_are_registered():
    assert set(IDS) == {"cubli_mj/CubliBalance-v0", "cubli_mj/Pendulum6DofBalance-v0", "cubli_mj/KugleBalance-v0",
                        "cubli_mj/KugleVelocity-v0"}
    assert {t.robot for t in cubli_mj.envs.TASKS.values()} == {"cubli", "pendulum6dof", "kugle"}
    assert all(i in gymnasium.registry for i in IDS)
    # every registered id is in ALL_ENV_IDS, so it has its check_env: here (IDS) or in tests/test_envs_jump.py
    assert {i for i in gymnasium.registry if i.startswith("cubli_mj/")} == set(cubli_mj.envs.ALL_ENV_IDS) == \
        {*IDS, cubli_mj.envs.JUMP_ENV_ID}


@pytest.mark.parametrize("env_id", IDS)
def test_check_env(env_id):
    env = gymnasium.make(env_id)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")  # the unbounded entries (angles, rates) are
        check_env(env.unwrapped, skip_render_check=True)  # rendering: tests/test_envs_render.py
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and env.action_space.shape == (3,)
    assert len(env.unwrapped.observation_labels) == env.observation_space.shape[0]
    env.close()


def rollout(env_id, seed, steps=30, **kwargs):
    env = gymnasium.make(env_id, **kwargs)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        out.append(np.append(obs, reward))
        if terminated or truncated:
            break
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_seeding_is_deterministic(env_id):
    a, b, c = rollout(env_id, 5), rollout(env_id, 5), rollout(env_id, 6)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])  # another seed, another start


def drive(env_id, robot, controller, tilt, duration, estimator=None, sensor_seed=0, action="torque"):
    """The env stepped with a shipped controller's torques, against the same controller's run."""
    run = cubli_mj.make(robot, controller=controller, estimator=estimator).run(duration, tilt_deg=tilt,
                                                                               seed=sensor_seed)
    env = gymnasium.make(env_id, action=action, estimator=estimator).unwrapped
    law = cubli_mj.make(robot, controller=controller).controller
    options = {"tilt_deg": tilt, "sensor_seed": sensor_seed}
    if env.sim.robot.attitude_is_pivot_ball:
        options["direction_deg"] = 0.0
    obs, info = env.reset(seed=1, options=options)
    law.reset()
    nq, nv, scale = env.core.nq, env.core.nv, 1.0 if action == "torque" else env.core.torque_limit
    qpos, estimates = [info["qpos"]], [info.get("estimated_qpos")]
    for _ in range(int(round(duration / env.core.period))):
        tau = law(info["time"], obs[:nq].tolist(), obs[nq:nq + nv].tolist())
        obs, _, terminated, truncated, info = env.step(np.asarray(tau) / scale)
        assert not terminated
        qpos.append(info["qpos"])
        estimates.append(info.get("estimated_qpos"))
    every = env.core.steps_per_tick
    return run, np.array(qpos), run["qpos"][::every], estimates, every


@pytest.mark.parametrize("env_id, robot, controller, tilt, duration, action", [
    ("cubli_mj/CubliBalance-v0", "cubli", "nonlinear", 10.0, 0.4, "torque"),
    ("cubli_mj/CubliBalance-v0", "cubli", "backstepping", 8.0, 0.2, "normalized"),
    ("cubli_mj/Pendulum6DofBalance-v0", "pendulum6dof", "lqr-exact-wheels", 5.0, 0.3, "torque"),
    ("cubli_mj/KugleBalance-v0", "kugle", "smc", 10.0, 0.6, "torque"),  # the exact model, its C constraint
])
def test_env_steps_what_a_run_steps(env_id, robot, controller, tilt, duration, action):
    run, env_qpos, run_qpos, _, _ = drive(env_id, robot, controller, tilt, duration, action=action)
    assert env_qpos.shape == run_qpos.shape
    assert np.abs(env_qpos - run_qpos).max() <= 1e-9
    assert np.abs(env_qpos[-1] - env_qpos[0]).max() > 1e-3  # it moved


@pytest.mark.parametrize("env_id, robot, controller, tilt, estimator", [
    ("cubli_mj/CubliBalance-v0", "cubli", "nonlinear", 10.0, "complementary"),
    ("cubli_mj/KugleBalance-v0", "kugle", "smc", 5.0, "qekf"),
])
def test_with_an_estimator_the_agent_sees_what_the_runs_controller_sees(env_id, robot, controller, tilt, estimator):
    run, env_qpos, run_qpos, estimates, every = drive(env_id, robot, controller, tilt, 0.3, estimator, sensor_seed=7)
    assert np.abs(env_qpos - run_qpos).max() <= 1e-9
    seen = np.array(estimates[:-1])
    assert np.abs(seen - run["estimated_qpos"][::every][: len(seen)]).max() <= 1e-9
    assert np.abs(seen - env_qpos[:-1]).max() > 0  # an estimate, not the true state


def test_reset_options():
    env = gymnasium.make("cubli_mj/CubliBalance-v0").unwrapped
    _, info = env.reset(seed=0, options={"tilt_deg": 7.0, "direction_deg": 90.0})
    assert info["tilt_deg"] == pytest.approx(7.0, abs=1e-9) and info["drawn"]["direction_deg"] == 90.0
    _, info = env.reset(seed=0, options={"tilt_deg": [2.0, 3.0]})
    assert 2.0 <= info["tilt_deg"] <= 3.0
    qpos, qvel = env.sim.initial_state(tilt_deg=4.0)
    qvel = qvel.copy()
    qvel[3] = 50.0
    obs, info = env.reset(seed=0, options={"state": (qpos, qvel)})
    assert np.array_equal(obs, np.concatenate([qpos, qvel]))
    _, info = env.reset(seed=2, options={"params": {"structure.mass": [0.38, 0.42], "wheel.mass": {"percent": 5}}})
    mass = info["drawn"]["structure.mass"]
    assert 0.38 <= mass <= 0.42 and env.sim.params.structure.mass == mass
    assert abs(info["drawn"]["wheel.mass"] / cubli_mj.load_params("cubli").wheel.mass - 1) <= 0.05
    _, again = env.reset(seed=2, options={"params": {"structure.mass": [0.38, 0.42], "wheel.mass": {"percent": 5}}})
    assert again["drawn"] == info["drawn"]
    for bad in ({"tilt": 3}, {"tilt_deg": [5, 1]}, {"params": {"structure.nope": [1, 2]}},
                {"state": (qpos, qvel), "tilt_deg": 3.0}):
        with pytest.raises(cubli_mj.ParamError):
            env.reset(seed=0, options=bad)
    kugle = gymnasium.make("cubli_mj/KugleVelocity-v0").unwrapped
    obs, info = kugle.reset(seed=0, options={"velocity": (0.1, [-0.05, 0.05])})
    assert obs[-2] == 0.1 and abs(obs[-1]) <= 0.05 and np.array_equal(obs[-2:], info["velocity_command"])
    with pytest.raises(cubli_mj.ParamError):
        kugle.reset(seed=0, options={"direction_deg": 30.0})  # no ball-joint attitude: heading_deg instead


def test_termination_truncation_reward_and_info():
    env = gymnasium.make("cubli_mj/CubliBalance-v0", duration_s=0.02).unwrapped
    obs, info = env.reset(seed=0, options={"tilt_deg": 0.0})
    obs, reward, terminated, truncated, info = env.step(np.zeros(3))
    assert reward == pytest.approx(1.0, abs=1e-9) and not terminated and not truncated  # upright, still, no torque
    assert set(info["reward_terms"]) == {"alive", "tilt", "action", "wheel_speed", "reward"}
    for _ in range(18):
        env.step(np.zeros(3))
    obs, reward, terminated, truncated, info = env.step(np.zeros(3))
    assert truncated and not terminated and info["time"] == pytest.approx(0.02) and info["is_success"]
    with pytest.raises(RuntimeError):
        env.step(np.zeros(3))
    env = gymnasium.make("cubli_mj/CubliBalance-v0").unwrapped
    env.reset(seed=0, options={"tilt_deg": 40.0, "direction_deg": 0.0})
    a = np.array([1.0, -1.0, 0.5])
    for k in range(2000):
        obs, reward, terminated, truncated, info = env.step(a)
        terms = info["reward_terms"]
        expected = 1 - (math.radians(info["tilt_deg"]) / math.radians(45.0)) ** 2 - tasks.W_ACTION * np.mean(a ** 2) \
            - tasks.W_WHEEL * np.mean((info["wheel_speed"] / env.core.no_load_speed) ** 2)
        assert reward == pytest.approx(expected, abs=1e-12) and reward == pytest.approx(terms["reward"])
        if terminated:
            break
    assert terminated and not truncated and info["tilt_deg"] > 45.0 and not info["is_success"]
    assert "divergence limit" in info["divergence_reason"]
    assert np.array_equal(info["torque_requested"], a * 0.5) and info["time"] < 1.0


def test_importing_cubli_mj_needs_no_gymnasium():
    code = ("import sys, cubli_mj; cubli_mj.make('cubli').run(0.01); "
            "assert 'gymnasium' not in sys.modules and 'cubli_mj.envs' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_the_readme_and_docs_examples_run():
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    start = readme.index("## Reinforcement-learning environments")
    section = readme[start:readme.index("\n## ", start + 1)]
    docs = (root / "docs" / "envs.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", section, re.S) + re.findall(r"```python\n(.*?)```", docs, re.S)[:1]
    assert len(blocks) == 2
    for block in blocks:
        namespace = {}
        exec(compile(block, "example", "exec"), namespace)
        assert namespace["envs"].num_envs == 64 and namespace["dm"].action_spec().shape == (3,)
        namespace["envs"].close()
