"""Reinforcement-learning environments of every robot: Gymnasium (single and vectorized on the fleet engine) and
dm_env, one set of tasks (:mod:`cubli_mj.envs.tasks`) on the library's run path. An optional extra:
``pip install 'cubli-mj[envs]'`` (Gymnasium; dm_env comes with dm-control). ``import cubli_mj`` never imports them.

    >>> import gymnasium
    >>> import cubli_mj.envs  # registers the ids below
    >>> env = gymnasium.make("cubli_mj/CubliBalance-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Ids: ``cubli_mj/CubliBalance-v0``, ``cubli_mj/Pendulum6DofBalance-v0``, ``cubli_mj/KugleBalance-v0``,
``cubli_mj/KugleVelocity-v0`` (:data:`ENV_IDS`). ``gymnasium.make_vec(id, num_envs=N)`` gives
:class:`cubli_mj.envs.vector.FleetVectorEnv` (N runs stepped together on MuJoCo's threads). And
``cubli_mj/CubliJumpUp-v0`` (:data:`JUMP_ENV_ID`, :mod:`cubli_mj.envs.jump`): the Cubli on a floor from a face
onto its vertex with the motors and the wheel brakes (its vector environment is Gymnasium's synchronous one);
:data:`ALL_ENV_IDS` all five. ``cubli_mj.envs.load(robot, task)`` gives any of them as a ``dm_env.Environment``
(``load("cubli-contact", "jump-up")`` the jump-up). docs/envs.md documents the spaces, reward, options
and the baselines.
"""

from __future__ import annotations

from cubli_mj.envs.tasks import BY_ROBOT_AND_TASK, JUMP_TASK, TASKS, get_task

#: the ids of the tasks on the fleet engine's vector env
ENV_IDS = tuple(t.env_id for t in TASKS.values())
#: the jump-up's id (cubli_mj/envs/jump.py), apart from ENV_IDS: no fleet (its brakes are Python)
JUMP_ENV_ID = JUMP_TASK.env_id
#: every registered id
ALL_ENV_IDS = (*ENV_IDS, JUMP_ENV_ID)

__all__ = ["ALL_ENV_IDS", "ENV_IDS", "JUMP_ENV_ID", "TASKS", "get_task", "load", "register_envs"]


def register_envs() -> None:
    """Register :data:`ENV_IDS` and :data:`JUMP_ENV_ID` with Gymnasium (done on import when Gymnasium is installed;
    idempotent)."""
    import gymnasium

    for task in TASKS.values():
        if task.env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=task.env_id,
            entry_point="cubli_mj.envs.gym_env:CubliMjEnv",
            vector_entry_point="cubli_mj.envs.vector:FleetVectorEnv",
            kwargs={"task": task.name},
        )
    if JUMP_ENV_ID not in gymnasium.registry:
        gymnasium.register(id=JUMP_ENV_ID, entry_point="cubli_mj.envs.gym_env:CubliJumpUpEnv")


def load(robot: str, task: str = "balance", **kwargs):
    """The ``dm_env.Environment`` of ``robot``'s ``task`` (``"balance"``; the Kugle also ``"velocity"``; the
    ``"cubli-contact"`` ``"jump-up"``), the same task as the Gymnasium id; ``kwargs`` as
    :class:`cubli_mj.envs.dm.DmEnv` takes them (``seed``, ``params``, ``overrides``, ``estimator``,
    ``sensor_noise``, ``action``, ``duration_s``, ``randomize``, ``options``)."""
    from cubli_mj.envs.dm import DmEnv
    from cubli_mj.params import ParamError

    name = BY_ROBOT_AND_TASK.get((robot, task))
    if name is None:
        allowed = ", ".join(f"({r!r}, {t!r})" for r, t in BY_ROBOT_AND_TASK)
        raise ParamError(f"no environment for robot {robot!r} and task {task!r}; allowed: {allowed}")
    return DmEnv(name, **kwargs)


try:
    import gymnasium  # noqa: F401
except ImportError:  # the envs extra is not installed: dm_env still works
    pass
else:
    register_envs()
