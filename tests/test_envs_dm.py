"""The dm_env environments (cubli_mj.envs.load): dm_env's own conformance checks (EnvironmentTestMixin) on every
task (the jump-up's too), and the same episodes as the Gymnasium environment with the same seed (the jump-up's
driven by its shipped controller's torques and brake commands)."""

from __future__ import annotations

import unittest

import dm_env
import gymnasium
import numpy as np
import pytest
from dm_env import test_utils

import cubli_mj
import cubli_mj.envs

TASKS = [("cubli", "balance"), ("pendulum6dof", "balance"), ("kugle", "balance"), ("kugle", "velocity"),
         ("cubli-contact", "jump-up")]


def make_conformance_case(robot, task):
    class Conformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
        def make_object_under_test(self):
            return cubli_mj.envs.load(robot, task, seed=0, duration_s=0.01 if robot != "kugle" else 0.05)

    Conformance.__name__ = Conformance.__qualname__ = f"TestConformance_{robot}_{task}".replace("-", "_")
    return Conformance


for _robot, _task in TASKS:
    _case = make_conformance_case(_robot, _task)
    globals()[_case.__name__] = _case
del _case  # (collected once, by its name)


def test_specs_and_ends():
    env = cubli_mj.envs.load("kugle", "velocity", seed=3, duration_s=0.02)
    obs_spec, action_spec = env.observation_spec(), env.action_spec()
    assert list(obs_spec) == ["qpos", "qvel", "velocity_command"] and action_spec.shape == (3,)
    assert action_spec.minimum == -1.0 and action_spec.maximum == 1.0
    step = env.reset()
    assert step.first() and obs_spec["qpos"].shape == step.observation["qpos"].shape == (12,)
    for _ in range(4):
        step = env.step(np.zeros(3))
    assert step.last() and step.discount == 1.0  # the time limit: truncation
    assert env.step(np.zeros(3)).first()
    env = cubli_mj.envs.load("cubli", options={"tilt_deg": 40.0})
    env.reset()
    while not (step := env.step(np.ones(3))).last():
        pass
    assert step.discount == 0.0 and "divergence limit" in env.info["divergence_reason"]  # a fall: termination
    with pytest.raises(cubli_mj.ParamError):
        cubli_mj.envs.load("cubli", "velocity")


def test_same_episodes_as_gymnasium():
    dm = cubli_mj.envs.load("cubli", seed=4)
    gym_env = gymnasium.make("cubli_mj/CubliBalance-v0")
    step = dm.reset()
    obs, _ = gym_env.reset(seed=4)
    assert np.array_equal(np.concatenate([step.observation["qpos"], step.observation["qvel"]]), obs)
    for k in range(20):
        action = np.full(3, 0.1 * (-1) ** k)
        step = dm.step(action)
        obs, reward, *_ = gym_env.step(action)
        assert step.step_type == dm_env.StepType.MID and step.reward == reward
        assert np.array_equal(np.concatenate([step.observation["qpos"], step.observation["qvel"]]), obs)


def test_every_gymnasium_id_has_a_dm_env_form():
    assert {cubli_mj.envs.get_task(cubli_mj.envs.BY_ROBOT_AND_TASK[t]).env_id for t in TASKS} == \
        set(cubli_mj.envs.ALL_ENV_IDS)


def test_jump_up_specs_and_the_jump_up_controller_episode_equals_gymnasium():
    """The jump-up's dm_env form: a 6-vector action spec (torques in [-1, 1], brakes in [0, 1]; in N m with
    action="torque"), and driven by the shipped jump-up controller (ControllerPolicy: its torques, then its brake
    commands) the whole 4 s episode equals the Gymnasium environment's, step for step, and ends at the time limit
    upright (truncation, discount 1)."""
    from cubli_mj.envs.baselines import ControllerPolicy

    dm = cubli_mj.envs.load("cubli-contact", "jump-up", seed=0)
    spec = dm.action_spec()
    assert spec.shape == (6,) and spec.minimum.tolist() == [-1, -1, -1, 0, 0, 0] and spec.maximum.tolist() == [1] * 6
    assert [(k, a.shape) for k, a in dm.observation_spec().items()] == [("qpos", (10,)), ("qvel", (9,))]
    torque_spec = cubli_mj.envs.load("cubli-contact", "jump-up", action="torque").action_spec()
    assert torque_spec.minimum.tolist() == [-0.5] * 3 + [0] * 3 and torque_spec.maximum.tolist() == [0.5] * 3 + [1] * 3
    gym_env = gymnasium.make(cubli_mj.envs.JUMP_ENV_ID)
    dm_policy, gym_policy = ControllerPolicy(dm, "jump-up"), ControllerPolicy(gym_env, "jump-up")
    step = dm.reset()
    obs, info = gym_env.reset(seed=0)
    dm_policy.reset(dm.info)
    gym_policy.reset(info)
    steps = 0
    while True:
        dm_obs = np.concatenate([step.observation["qpos"], step.observation["qvel"]])
        assert np.array_equal(dm_obs, obs)
        action = dm_policy(dm_obs, dm.info)
        assert np.array_equal(action, gym_policy(obs, info)) and action.shape == (6,)
        step = dm.step(action)
        obs, reward, terminated, truncated, info = gym_env.step(action)
        steps += 1
        assert step.reward == reward and np.array_equal(dm.info["brake_command"], info["brake_command"])
        if step.last():
            break
    assert truncated and not terminated and steps == 4000 and step.discount == 1.0 and dm.info["is_success"]
    assert np.array_equal(np.concatenate([step.observation["qpos"], step.observation["qvel"]]), obs)
    assert dm_policy.law.controller.phase == "balance corner"  # it braked its way up onto the vertex
