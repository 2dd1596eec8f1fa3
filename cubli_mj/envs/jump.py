"""The jump-up as an environment: ``cubli_mj/CubliJumpUp-v0`` (Gymnasium and dm_env), the Cubli on a floor lying on
a face, to be brought up onto its vertex and balanced there with the motors and the wheel brakes
(docs/cubli-contact.md).

Spaces. Observation: as every task's, the robot's ``qpos`` (10) then ``qvel`` (9) in the cubli-contact layout.
Action: ``Box`` (6,): the three motor torques, normalised to [-1, 1] as in every task (``action="torque"``: N m),
then the three brake commands in [0, 1] (0 released, 1 applied; ``[brake]``: 10 N m, engaged over 2 ms), held over
the control period as the torques are. The episode starts at rest on the face at the edge along e_3
(``contact.stance = face``, no draw but the heading, ``heading_deg``) and falls when the body diagonal passes 90 deg
from the vertical (``simulation.divergence_tilt_deg = 90``; the face is at 54.7 deg). Reward: the balance tasks'
(:mod:`cubli_mj.envs.tasks`), its tilt the diagonal's against that 90 deg, so lying on the face earns
1 - (54.7/90)^2 = 0.63 a step and standing on the vertex 1; success: not fallen and within 1 deg at the time limit
(4 s). ``info`` adds ``brake_command`` and ``brake_torque`` [N m].

This module is the task's engine, :class:`JumpTaskRun` (no RL library): the Gymnasium environment
(``cubli_mj.envs.gym_env.CubliJumpUpEnv``) and the dm_env one (``cubli_mj.envs.load("cubli-contact", "jump-up")``,
:class:`cubli_mj.envs.dm.DmEnv`) both step it. The brakes are Python at every RK4 stage, which the fleet engine's
threads cannot call, so ``gymnasium.make_vec`` steps this id's copies one after the other (Gymnasium's synchronous
vector environment). The shipped jump-up controller is its baseline (tests/test_envs_jump.py: driven by it, an
episode steps what ``cubli-mj simulate cubli-contact --controller jump-up`` steps; docs/envs.md's table).
"""

from __future__ import annotations

import numpy as np

from cubli_mj.envs.core import HeldAction, TaskRun
from cubli_mj.envs.tasks import JUMP_TASK
from cubli_mj.params import ParamError

JUMP_ENV_ID = JUMP_TASK.env_id
#: the parameters every episode runs with (what ``cubli_mj.make(..., controller="jump-up")`` sets too)
JUMP_OVERRIDES = ("contact.stance=face", "simulation.divergence_tilt_deg=90")
#: the brake commands an action carries after the torques
N_BRAKES = 3

__all__ = ["JUMP_ENV_ID", "JUMP_OVERRIDES", "JUMP_TASK", "HeldActionAndBrakes", "JumpTaskRun", "N_BRAKES"]


class HeldActionAndBrakes(HeldAction):
    """The agent's held torques and brake commands (``brake``: the robot's wheel brakes read it)."""

    def __init__(self, nu: int):
        super().__init__(nu)
        self.brake = [0.0] * N_BRAKES

    def reset(self) -> None:
        super().reset()
        self.brake[:] = [0.0] * N_BRAKES


class JumpTaskRun(TaskRun):
    """:class:`cubli_mj.envs.core.TaskRun` of the jump-up: actions of six entries, torques then brakes."""

    n_brakes = N_BRAKES

    def __init__(self, task=JUMP_TASK, *, overrides=(), **kwargs):
        if task not in (JUMP_TASK, JUMP_TASK.name, JUMP_ENV_ID):
            raise ParamError(f"task {task!r}: the jump-up's engine runs {JUMP_TASK.env_id} only")
        super().__init__(JUMP_TASK, overrides=(*JUMP_OVERRIDES, *overrides), **kwargs)

    def _hold(self) -> HeldActionAndBrakes:
        return HeldActionAndBrakes(3)

    def action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low, high = super().action_bounds()
        return np.concatenate([low, np.zeros(N_BRAKES)]), np.concatenate([high, np.ones(N_BRAKES)])

    def step(self, action):
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (self.nu + N_BRAKES,):
            raise ParamError(f"action of shape {np.shape(action)}: expected ({self.nu + N_BRAKES},): torques, then "
                             "brakes")
        if not np.isfinite(a).all():
            raise ParamError(f"action {a.tolist()}: not finite")
        brake = np.clip(a[self.nu:], 0.0, 1.0)
        self.sim.hold.brake[:] = brake.tolist()
        obs, reward, terminated, truncated, info = super().step(a[:self.nu])
        d = self.sim.data
        info["brake_command"] = brake
        info["brake_torque"] = np.array(self.sim.simulation.constraint.torques(d.time, d.qvel))
        return obs, reward, terminated, truncated, info
