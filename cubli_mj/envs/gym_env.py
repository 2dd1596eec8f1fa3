"""The Gymnasium environment of a task (:class:`CubliMjEnv`), on :class:`cubli_mj.envs.core.TaskRun`.

Spaces. Observation: ``Box`` (float64) of the robot's ``qpos`` then ``qvel`` in its documented layout
(``env.unwrapped.observation_labels``; quaternions bounded by [-1, 1], the rest unbounded), then for the velocity
task the command (v_ref_x, v_ref_y) [m/s]. Action: ``Box(-1, 1, (nu,))`` by default, **normalised**: the torque
of motor i is a_i times the motor torque limit (0.5 N m on the Cubli, 1.6 N m on the Kugle), because learning
algorithms assume actions of order one in a symmetric box (Gaussian and squashed policies) and one scale then fits
every robot; ``action="torque"`` gives actions in N m within the torque limit instead. Either way the plant then
applies the motors' speed-torque line (a wheel is never driven past its no-load speed), as in every run.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from cubli_mj.envs.core import TaskRun
from cubli_mj.envs.jump import JumpTaskRun
from cubli_mj.envs.tasks import JUMP_TASK


def observation_bounds(labels) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation: +-1 for quaternion entries, unbounded otherwise."""
    quaternion = {"q_w", "q_x", "q_y", "q_z", "qk_w", "qk_x", "qk_y", "qk_z", "qr_w", "qr_x", "qr_y", "qr_z"}
    high = np.array([1.0 if k in quaternion else np.inf for k in labels])
    return -high, high


class CubliMjEnv(gym.Env):
    """A cubli-mj task as a Gymnasium environment (module docstring for the spaces, :mod:`cubli_mj.envs.tasks` for
    the reward and the reset options, docs/envs.md for all of it).

    Args:
        task: the task's name or id (``"CubliBalance"``, ``"cubli_mj/KugleVelocity-v0"``); set by the registration.
        render_mode: None or ``"rgb_array"`` (MuJoCo's renderer; needs a headless OpenGL backend, ``MUJOCO_GL=egl``
            or ``osmesa`` set before MuJoCo is imported, or a display).
        width, height: the rendered image's size [pixels].
        record: keep the episode, for :meth:`write_rerun` (a rerun recording, which needs no OpenGL).
        **kwargs: passed to :class:`cubli_mj.envs.core.TaskRun`: ``params``, ``overrides``, ``estimator``,
            ``sensor_noise``, ``action``, ``duration_s``, ``randomize``.

    One step is one control period of the robot (1 ms on the Cubli and the pendulum, 5 ms on the Kugle): the
    action's torques are held over its physics steps. ``terminated``: the tilt passed the robot's
    ``simulation.divergence_tilt_deg``, the state became non-finite or MuJoCo warned (``info["divergence_reason"]``
    says which); ``truncated``: the time limit (``duration_s``, default 5 s) was reached. ``info`` has the physical
    quantities: ``time`` [s], ``tilt_deg``, the true ``qpos`` and ``qvel``, the applied ``torque`` [N m],
    ``torque_requested``, ``wheel_speed`` [rad/s], ``reward_terms``, with an estimator ``estimated_qpos`` and
    ``estimated_qvel``, for the velocity task ``velocity_command`` and ``ball_velocity_heading`` [m/s], at the reset
    the ``drawn`` start and parameters, and at an episode's end ``is_success``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    #: the episodes' engine (the jump-up's adds the brakes: cubli_mj/envs/jump.py, CubliJumpUpEnv below)
    core_class = TaskRun

    def __init__(self, task: str = "CubliBalance", render_mode: str | None = None, width: int = 480,
                 height: int = 480, record: bool = False, **kwargs):
        self.core = self.core_class(task, record=record, **kwargs)
        self.task = self.core.task
        self.observation_labels = self.core.observation_labels
        low, high = observation_bounds(self.observation_labels)
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float64)
        low, high = self.core.action_bounds()
        self.action_space = gym.spaces.Box(low, high, dtype=np.float64)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: allowed: None, {', '.join(self.metadata['render_modes'])}")
        self.render_mode = render_mode
        self._size = (int(height), int(width))
        self._renderer = None
        if render_mode == "rgb_array":
            from cubli_mj.envs.render import Renderer

            self._renderer = Renderer(self.core.sim.model, *self._size)

    @property
    def sim(self):
        """The current episode's :class:`cubli_mj.Sim` (``sim.model``, ``sim.data``)."""
        return self.core.sim

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``options`` (:func:`cubli_mj.envs.tasks.draw_start`, ``draw_params``,
        ``draw_velocity``): ``tilt_deg``, ``direction_deg``, ``heading_deg``, ``state``, ``velocity``, ``params``
        (parameter randomisation ranges), ``estimator``, ``sensor_noise``, ``disturbances``."""
        super().reset(seed=seed)
        obs, info = self.core.reset(self.np_random, options)
        return obs, info

    def step(self, action):
        return self.core.step(action)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self._renderer.render(self.core.sim.model, self.core.sim.data)

    def write_rerun(self, path, title: str | None = None) -> None:
        """Write the current (or last) episode as a rerun recording (``record=True``): the always-available
        alternative to ``render_mode="rgb_array"``; open it with ``rerun PATH`` or ``cubli-mj view PATH``."""
        self.core.write_rerun(path, title)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class CubliJumpUpEnv(CubliMjEnv):
    """``cubli_mj/CubliJumpUp-v0`` (:mod:`cubli_mj.envs.jump`: actions of six entries, the three torques then the
    three brake commands in [0, 1]); the arguments of :class:`CubliMjEnv`."""

    core_class = JumpTaskRun

    def __init__(self, task: str = JUMP_TASK.name, **kwargs):
        super().__init__(task, **kwargs)
