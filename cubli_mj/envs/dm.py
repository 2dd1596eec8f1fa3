"""The tasks as ``dm_env.Environment``\\ s (``cubli_mj.envs.load(robot, task)``), on the same
:class:`cubli_mj.envs.core.TaskRun` as the Gymnasium environments: the same spaces, start, reward and ends.

Specs: the observation is an ordered dict of named arrays, ``qpos`` (nq,) and ``qvel`` (nv,) in the robot's layout
and, for the velocity task, ``velocity_command`` (2,) [m/s]; the action a ``BoundedArray`` (nu,) in [-1, 1]
(normalised torques; ``action="torque"``: N m within the torque limit); the jump-up's (``load("cubli-contact",
"jump-up")``, :mod:`cubli_mj.envs.jump`) a ``BoundedArray`` (6,), the three torques then the three brake commands
in [0, 1], its minimum and maximum per entry. A fall ends the episode with discount 0
(``dm_env.termination``), the time limit with discount 1 (``dm_env.truncation``). A step after the last one, or
on a fresh environment, starts a new episode (as ``dm_env`` asks). ``env.info`` is the last step's Gymnasium-style
``info`` (the physical quantities), ``env.sim`` the episode's :class:`cubli_mj.Sim`.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Mapping

import dm_env
import numpy as np
from dm_env import specs

from cubli_mj.envs import tasks as T
from cubli_mj.envs.core import TaskRun
from cubli_mj.envs.jump import JumpTaskRun


class DmEnv(dm_env.Environment):
    """A task as a ``dm_env.Environment`` (module docstring).

    Args:
        task: the task's name or id (the jump-up's runs on its engine with the brakes, ``JumpTaskRun``).
        seed: the seed of the episodes' draws (None: fresh entropy); the same seed gives the same episodes.
        options: reset options for every episode (those of the Gymnasium environment's ``reset``).
        **kwargs: for :class:`cubli_mj.envs.core.TaskRun` (``params``, ``overrides``, ``estimator``,
            ``sensor_noise``, ``action``, ``duration_s``, ``randomize``, ``record``).
    """

    def __init__(self, task: str, *, seed: int | None = None, options: Mapping | None = None, **kwargs):
        resolved = task if isinstance(task, T.Task) else T.get_task(task)
        self.core = (JumpTaskRun if resolved == T.JUMP_TASK else TaskRun)(resolved, **kwargs)
        self.task = self.core.task
        self._rng = np.random.default_rng(seed)
        self.options = dict(options or {})
        self._need_reset = True
        self.info: dict = {}

    @property
    def sim(self):
        return self.core.sim

    def _observation(self, flat: np.ndarray) -> OrderedDict:
        nq, nv = self.core.nq, self.core.nv
        obs = OrderedDict(qpos=flat[:nq].copy(), qvel=flat[nq:nq + nv].copy())
        if self.core.n_command:
            obs["velocity_command"] = flat[nq + nv:].copy()
        return obs

    def reset(self) -> dm_env.TimeStep:
        flat, self.info = self.core.reset(self._rng, self.options)
        self._need_reset = False
        return dm_env.restart(self._observation(flat))

    def step(self, action) -> dm_env.TimeStep:
        if self._need_reset:
            return self.reset()
        flat, reward, terminated, truncated, self.info = self.core.step(action)
        obs = self._observation(flat)
        if terminated:
            self._need_reset = True
            return dm_env.termination(reward, obs)
        if truncated:
            self._need_reset = True
            return dm_env.truncation(reward, obs)
        return dm_env.transition(reward, obs)

    def observation_spec(self):
        out = OrderedDict(qpos=specs.Array((self.core.nq,), np.float64, "qpos"),
                          qvel=specs.Array((self.core.nv,), np.float64, "qvel"))
        if self.core.n_command:
            out["velocity_command"] = specs.Array((2,), np.float64, "velocity_command")
        return out

    def action_spec(self):
        low, high = self.core.action_bounds()
        shape = low.shape
        if (low == low[0]).all() and (high == high[0]).all():  # one bound for every entry: as scalars
            low, high = low[0], high[0]
        return specs.BoundedArray(shape, np.float64, low, high, "action")

    def reward_spec(self):
        return specs.Array((), np.float64, "reward")

    def discount_spec(self):
        return specs.BoundedArray((), np.float64, 0.0, 1.0, "discount")
