"""The shipped controllers as policies of the environments: the classical baselines a learned policy is measured
against (docs/envs.md; ``scripts/env_baselines.py`` computes its table).

    >>> import gymnasium, cubli_mj.envs
    >>> from cubli_mj.envs.baselines import ControllerPolicy
    >>> env = gymnasium.make("cubli_mj/CubliBalance-v0")
    >>> policy = ControllerPolicy(env, "nonlinear")
    >>> obs, info = env.reset(seed=0)
    >>> policy.reset(info)
    >>> obs, reward, terminated, truncated, info = env.step(policy(obs, info))

A policy reads the observation's qpos and qvel (the robot's layout, as the controller does in a run) and the
time from ``info``, and returns the controller's torques as the environment's action (normalised by the torque
limit and clipped, or in N m for ``action="torque"``). Its gains come from the environment's nominal parameters,
so under parameter randomisation it meets a plant it was not designed for. On the velocity task the
``velocity-lqr`` controller is given the episode's command (its ``velocity_reference``, in the heading frame as the
task's); the balance controllers ignore the command. On the jump-up (``cubli_mj/CubliJumpUp-v0``, actions of torques
then brake commands) a braking controller's (``jump-up``) brake commands follow its torques in the action, every
other controller's brakes stay released. A controller whose runs start elsewhere than the environment's episodes
(``edge-lqr`` balances on the edge, ``jump-up`` starts on a face: ``RobotSpec.params_for_controller``) is refused
with a :class:`cubli_mj.params.ParamError`.

The environment may be a Gymnasium one or a ``dm_env`` one (``cubli_mj.envs.load``: pass ``env.info`` as ``info``
and the observation's ``qpos`` and ``qvel`` concatenated).
"""

from __future__ import annotations

import numpy as np

from cubli_mj.params import ParamError
from cubli_mj.sim import make


class ControllerPolicy:
    """The shipped controller ``name`` of the environment's robot (``cubli_mj.list_controllers``) as a policy."""

    def __init__(self, env, name: str):
        self.core = getattr(env, "unwrapped", env).core
        self.name = name
        core = self.core
        if core.spec.params_for_controller(name, core.params) is not core.params:
            raise ParamError(f"controller {name!r}: its runs start from another stance or with other limits than "
                             f"{core.task.env_id}'s episodes (RobotSpec.params_for_controller); it does not apply")
        self.law = make(core.task.robot, controller=name, params=core.params).controller
        self.brake = getattr(self.law, "brake", None)  # a braking controller's commands (updated at each call)
        if self.brake is not None and core.n_brakes == 0:
            raise ParamError(f"controller {name!r} brakes its wheels; {core.task.env_id} has no brakes")
        self._scale = core.torque_limit if core.action_type == "normalized" else 1.0

    def reset(self, info: dict) -> None:
        """Before an episode (``info`` of its reset): the controller's state anew, the velocity command set."""
        inner = getattr(self.law, "controller", self.law)
        if "velocity_command" in info and hasattr(inner, "velocity_reference"):
            inner.velocity_reference = tuple(float(v) for v in info["velocity_command"])
        self.law.reset()

    def __call__(self, obs, info) -> np.ndarray:
        nq, nv = self.core.nq, self.core.nv
        tau = np.asarray(self.law(info["time"], obs[:nq].tolist(), obs[nq:nq + nv].tolist()), dtype=float)
        limit = self.core.torque_limit / self._scale
        action = np.clip(tau / self._scale, -limit, limit)
        if self.core.n_brakes:
            brake = np.zeros(self.core.n_brakes) if self.brake is None else np.asarray(self.brake, dtype=float)
            action = np.concatenate([action, brake])
        return action


def evaluate(env_id: str, controller: str, episodes: int = 10, seed: int = 0, **env_kwargs) -> dict:
    """``controller`` on ``episodes`` episodes of ``env_id`` (reset seeds ``seed``, ``seed + 1``, ...): the mean and
    standard deviation of the return, the success rate (``info["is_success"]``), the fraction that fell and the
    mean episode length [s]."""
    import gymnasium

    import cubli_mj.envs  # noqa: F401  (registers the ids)

    env = gymnasium.make(env_id, **env_kwargs)
    policy = ControllerPolicy(env, controller)
    returns, successes, falls, lengths = [], [], [], []
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode)
        policy.reset(info)
        total = 0.0
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs, info))
            total += reward
            if terminated or truncated:
                break
        returns.append(total)
        successes.append(info["is_success"])
        falls.append(terminated)
        lengths.append(info["time"])
    env.close()
    return {"env": env_id, "controller": controller, "episodes": episodes, "seed": seed,
            "mean_return": float(np.mean(returns)), "std_return": float(np.std(returns)),
            "success_rate": float(np.mean(successes)), "fell": float(np.mean(falls)),
            "mean_length_s": float(np.mean(lengths)), "max_return": float(env.unwrapped.core.max_steps)}
