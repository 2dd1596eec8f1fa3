"""The dm_env environments (cubli_mj.envs.load): dm_env's own conformance checks (EnvironmentTestMixin) on every
task, and the same episodes as the Gymnasium environment with the same seed."""

from __future__ import annotations

import unittest

import dm_env
import gymnasium
import numpy as np
import pytest
from dm_env import test_utils

import cubli_mj
import cubli_mj.envs

TASKS = [("cubli", "balance"), ("pendulum6dof", "balance"), ("kugle", "balance"), ("kugle", "velocity")]


def make_conformance_case(robot, task):
    class Conformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
        def make_object_under_test(self):
            return cubli_mj.envs.load(robot, task, seed=0, duration_s=0.01 if robot != "kugle" else 0.05)

    Conformance.__name__ = Conformance.__qualname__ = f"TestConformance_{robot}_{task}"
    return Conformance


for _robot, _task in TASKS:
    globals()[f"TestConformance_{_robot}_{_task}"] = make_conformance_case(_robot, _task)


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
