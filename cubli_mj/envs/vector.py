"""A Gymnasium ``VectorEnv`` on the fleet engine: N episodes of a task stepped together on MuJoCo's threads.

``gymnasium.make_vec("cubli_mj/CubliBalance-v0", num_envs=N)`` (or :class:`FleetVectorEnv` directly) holds one
:class:`cubli_mj.Fleet` of N runs, whose ``mujoco.batch.Batch`` steps every episode on C threads; between the
steps the torques of all N actions go through the motor limits at once (``cubli_mj.fleet.limit_torques``) and
the observations, rewards and ends are computed as arrays (the functions of :mod:`cubli_mj.envs.tasks`). No
subprocesses: one process, MuJoCo's threads. A constraint the model needs at every dynamics evaluation (the exact
Kugle's omniwheels) runs as MuJoCo's native control callback on those threads, as in a fleet.

Episode i of the vector env with ``reset(seed=s)`` is the single environment's with ``reset(seed=s + i)``: the
same start, the same steps (the same physics steps under the same held torques; tests/test_envs_vector.py holds
them equal). Autoreset is Gymnasium's default ``NEXT_STEP``: the step after an episode ends returns the next
episode's first observation (its action ignored, reward 0, neither terminated nor truncated), drawn with the
episode's own generator and the options of the last ``reset``.

Parameter randomisation (``options["params"]``, the constructor's ``randomize``) as the single environment's:
each new episode draws its parameter set from its own generator first (:func:`cubli_mj.envs.tasks.draw_params`),
then its start on that set's Sim (``cubli_mj.make``, about 0.2-0.4 s an episode, as the single environment's
reset), and runs on that Sim's compiled model (``Batch.set_models``: MuJoCo's threads step each episode on its own
model) behind that set's motor limits; the action's scale and the reward's normalisation stay the nominal
parameters', as in the single environment. Not randomised here: ``controller.*`` and ``simulation.*`` (the
control period and the physics step are the fleet's, one for every episode), or a draw that adds passive forces.

Not here (the single environment has them): estimators and sensor noise, disturbances, rendering.

``info`` (arrays over the N episodes): ``time`` [s], ``tilt_deg``, ``torque`` (applied) [N m], ``wheel_speed``
[rad/s], ``reward_terms``; with masks (``info["_key"]``): ``is_success`` and ``divergence_reason`` for the
episodes that end at this step.
"""

from __future__ import annotations

import math
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Mapping

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from cubli_mj.envs import tasks as T
from cubli_mj.envs.core import ACTIONS, base_params
from cubli_mj.envs.gym_env import observation_bounds
from cubli_mj.fleet import Fleet, limit_torques, wheel_speed_of
from cubli_mj.params import ParamError
from cubli_mj.sim import make
from cubli_mj.simulation import control_callback

UNSUPPORTED = ("estimator", "sensor_noise", "sensor_seed", "disturbances")
#: parameter sections an episode's draw may not vary on the fleet (module docstring)
FIXED_SECTIONS = ("controller", "simulation")


@dataclass
class _RowLimits:
    """The motor limits of each episode, (n, 1) columns broadcast over the motors (``limit_torques`` reads them)."""

    torque_limit: np.ndarray
    no_load_speed: np.ndarray

    def of(self, rows) -> "_RowLimits":
        return _RowLimits(self.torque_limit[rows], self.no_load_speed[rows])


class FleetVectorEnv(VectorEnv):
    """``num_envs`` episodes of ``task`` on one fleet (module docstring).

    Args:
        num_envs: the number of episodes stepped together.
        task: the task's name or id (set by the registration).
        nthread: MuJoCo's threads (0: one per CPU).
        params, overrides, action, duration_s: as for the single environment.
        randomize: default parameter randomisation of every episode, as the single environment's (a reset's
            ``options["params"]`` replaces it; module docstring).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, task: str = "CubliBalance", *, nthread: int = 0, params=None,
                 overrides=(), action: str = "normalized", duration_s: float | None = None,
                 randomize: Mapping | None = None, render_mode: str | None = None, **unsupported):
        if unsupported:
            raise ParamError(f"FleetVectorEnv: {', '.join(sorted(unsupported))} not supported on the fleet engine "
                             "(the single environment has them: gymnasium.make_vec(..., vectorization_mode='sync'))")
        if render_mode is not None:
            raise ParamError("FleetVectorEnv renders nothing; render the single environment, or record it")
        if action not in ACTIONS:
            raise ParamError(f"action={action!r}: allowed: {', '.join(ACTIONS)}")
        self.task = task if isinstance(task, T.Task) else T.get_task(task)
        if self.task == T.JUMP_TASK:
            raise ParamError(f"FleetVectorEnv: {self.task.env_id}'s wheel brakes are Python at every RK4 stage, which "
                             "the fleet's threads cannot call (gymnasium.make_vec steps its copies one by one)")
        self.fleet = fleet = Fleet(self.task.robot, int(num_envs), controller="none",
                                   params=base_params(self.task, params, overrides), nthread=nthread)
        if fleet.passive is not None:
            raise ParamError(f"FleetVectorEnv: the {fleet.robot.name}'s passive forces (parameters "
                             f"{fleet.params.source}) are not supported; use the single environment")
        self.num_envs = n = fleet.n
        self.render_mode = None
        self.action_type = action
        m = fleet.model
        self.nq, self.nv, self.nu = m.nq, m.nv, m.nu
        self.torque_limit = float(fleet.limits.torque_limit)
        self.no_load_speed = float(fleet.limits.no_load_speed)
        self.period = fleet.steps_per_tick * m.opt.timestep
        self.duration_s = self.task.duration_s if duration_s is None else float(duration_s)
        self.max_steps = max(1, int(round(self.duration_s / self.period)))
        self.tilt_limit_rad = math.radians(fleet.params.simulation.divergence_tilt_deg)
        self.n_command = 2 if self.task.task == "velocity" else 0
        labels = fleet.robot.labels(fleet.params)
        if labels is None:
            raise ParamError(f"the {fleet.robot.name}'s model has no state layout labels (e.g. model.variant=exact)")
        self.observation_labels = (*labels[0], *labels[1], *(("v_ref_x", "v_ref_y") if self.n_command else ()))
        if self.n_command:
            self._ball_velocity = [labels[1].index(k) for k in ("vx", "vy")]
        low, high = observation_bounds(self.observation_labels)
        self.single_observation_space = gym.spaces.Box(low, high, dtype=np.float64)
        limit = 1.0 if action == "normalized" else self.torque_limit
        self.single_action_space = gym.spaces.Box(-limit, limit, (self.nu,), dtype=np.float64)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._speed = wheel_speed_of(m)
        if self._speed is None:
            raise ParamError(f"FleetVectorEnv: the {fleet.robot.name}'s motors do not drive hinges "
                             "(e.g. the Kugle's thesis model); use model.variant=exact or the single environment")
        b = fleet.batch
        self._qpos, self._qvel, self._ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self._time = b.bind("time")
        self._rngs = [np.random.default_rng() for _ in range(n)]
        self._options: dict = {}
        self._command = np.zeros((n, self.n_command))
        self._steps = np.zeros(n, int)
        self._ended = np.zeros(n, bool)
        self._callback = fleet.native_constraint
        self._randomize = dict(randomize or {})
        self._check_randomize(self._randomize)
        nominal = fleet.robot.motor_limits(fleet.params)
        self._models = [m] * n  # each episode's model (kept alive while the batch steps it)
        self._limits = _RowLimits(np.full((n, 1), float(nominal.torque_limit)),
                                  np.full((n, 1), float(nominal.no_load_speed)))
        self._randomized = False  # whether any episode has run on its own model

    # --- episodes -------------------------------------------------------------------------------------------

    def _check_randomize(self, randomize) -> None:
        if not isinstance(randomize, Mapping):
            raise ParamError(f"options['params'] = {randomize!r}: a mapping of 'section.key' to [lo, hi]")
        fixed = sorted(k for k in randomize if k.partition(".")[0] in FIXED_SECTIONS)
        if fixed:
            raise ParamError(f"parameter randomisation of {fixed}: not on the fleet engine, whose control period and "
                             f"physics step are one for every episode (use the single environment)")

    def _episode_sim(self, params):
        """The Sim of an episode's drawn parameter set, as the single environment builds it."""
        fleet = self.fleet
        sim = make(self.task.robot, controller="none", params=params)
        m, m0 = sim.model, fleet.model
        if (m.nq, m.nv, m.nu, m.nbody, m.nsensordata) != (m0.nq, m0.nv, m0.nu, m0.nbody, m0.nsensordata):
            raise ParamError(f"parameters {params.overrides}: the model's layout changes; randomise parameters of "
                             "one model variant only")
        if not (np.array_equal(m.actuator_gear, m0.actuator_gear)
                and np.array_equal(m.actuator_trnid, m0.actuator_trnid)):
            raise ParamError(f"parameters {params.overrides}: they change the motors' gear or joints, which the fleet "
                             "reads the wheel rates through for every episode (use the single environment)")
        if m.opt.timestep != m0.opt.timestep or fleet.robot.passive_forces(params) is not None:
            raise ParamError(f"parameters {params.overrides}: they change the physics step or add passive forces, "
                             "which the fleet has one of for every episode (use the single environment)")
        return sim

    def _start(self, rows: np.ndarray) -> None:
        """New episodes in ``rows``: their parameters and starts drawn from their own generators with the last
        reset's options (in the single environment's order: parameters, start, command, sensor seed)."""
        fleet, b = self.fleet, self.fleet.batch
        randomize = self._options.get("params", self._randomize)
        starts, models, limits = [], {}, {}
        for r in rows:
            rng = self._rngs[r]
            params, _ = T.draw_params(fleet.params, randomize, rng)
            sim = fleet.sim if params is fleet.params else self._episode_sim(params)
            if sim.model is not self._models[r]:
                models[r], limits[r] = sim.model, fleet.robot.motor_limits(params)
            qpos, qvel, _ = T.draw_start(sim, self.task, rng, self._options)
            self._command[r] = T.draw_velocity(self.task, rng, self._options)
            rng.integers(2 ** 31 - 1)  # the sensor seed the single environment draws
            starts.append((qpos, qvel))
        if models:  # (once every draw went through: a refused one changes nothing)
            for r, model in models.items():
                self._models[r] = model
                self._limits.torque_limit[r] = limits[r].torque_limit
                self._limits.no_load_speed[r] = limits[r].no_load_speed
            self._randomized = any(model is not fleet.model for model in self._models)
            b.set_models(self._models if self._randomized else None)
        ids = np.asarray(rows, dtype=np.int64)
        b.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._qpos[ids] = np.array([s[0] for s in starts])
        self._qvel[ids] = np.array([s[1] for s in starts])
        self._ctrl[ids] = 0.0
        b.forward(ids, stage=mujoco.mjtStage.mjSTAGE_VEL)
        self._steps[ids] = 0
        self._ended[ids] = False

    def reset(self, *, seed=None, options: dict | None = None):
        """Every episode anew; ``seed`` an int (episode i seeded with seed + i) or one per episode; ``options``
        those of the single environment, for every episode (``params`` too; not ``estimator``, ``sensor_noise``,
        ``sensor_seed``, ``disturbances``)."""
        options = dict(options or {})
        bad = sorted(set(options) & set(UNSUPPORTED))
        if bad:
            raise ParamError(f"reset options {bad}: not supported on the fleet engine (use the single environment)")
        if "params" in options:
            self._check_randomize(options["params"])
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, (int, np.integer)) else list(seed)
            if len(seeds) != self.num_envs:
                raise ParamError(f"seed: {len(seeds)} seeds for {self.num_envs} environments")
            self._rngs = [np.random.default_rng(s) for s in seeds]
        self._options = options
        self._start(np.arange(self.num_envs))
        obs = self._observation()
        return obs, {"time": self._time.copy(), "tilt_deg": np.degrees(self._tilt())}

    def _tilt(self) -> np.ndarray:
        return np.broadcast_to(self.fleet.tilt_rad(self._qpos.T), (self.num_envs,)).astype(float)

    def _observation(self) -> np.ndarray:
        return T.observation(self._qpos, self._qvel, self._command)

    def step(self, actions):
        n = self.num_envs
        a = np.asarray(actions, dtype=float).reshape(n, self.nu)
        if not np.isfinite(a).all():
            raise ParamError("actions: not finite")
        restart = np.flatnonzero(self._ended)
        going = np.flatnonzero(~self._ended)
        if self.action_type == "normalized":
            torque = np.clip(a, -1.0, 1.0) * self.torque_limit
        else:
            torque = np.clip(a, -self.torque_limit, self.torque_limit)
        b = self.fleet.batch
        if len(going):
            ids = None if len(going) == n else going.astype(np.int64)
            rows = slice(None) if ids is None else going
            limits = self._limits.of(rows) if self._randomized else self.fleet.limits
            applied = limit_torques(limits, torque[rows], self._speed(self._qvel[rows]))
            self._ctrl[rows] = applied
            before = b.warning[:, :, 1].sum(axis=1)
            with control_callback(self._callback) if self._callback is not None else nullcontext():
                b.step(ids, nstep=self.fleet.steps_per_tick)
            warned = b.warning[:, :, 1].sum(axis=1) > before
        else:
            warned = np.zeros(n, bool)
        if len(restart):
            self._start(restart)
        self._steps[going] += 1
        qpos, qvel = self._qpos, self._qvel
        with np.errstate(invalid="ignore"):
            tilt = self._tilt()
        finite = np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)
        fell = ~finite | (tilt > self.tilt_limit_rad) | warned
        terminated = fell & ~self._ended
        truncated = ~terminated & ~self._ended & (self._steps >= self.max_steps)
        speed = self._speed(qvel)
        v_err = None
        if self.n_command:
            q_body = np.asarray(self.fleet.robot.body_quaternion(qpos.T), float).T
            v_err = T.heading_velocity(q_body, qvel[:, self._ball_velocity]) - self._command
        safe_tilt = np.where(np.isfinite(tilt), np.minimum(tilt, math.pi), math.pi)
        terms = T.reward_terms(safe_tilt, self.tilt_limit_rad, torque / self.torque_limit, np.nan_to_num(speed),
                               self.no_load_speed, None if v_err is None else np.nan_to_num(v_err))
        reward = terms["reward"]
        reward[restart] = 0.0
        terminated[restart] = truncated[restart] = False
        ended = terminated | truncated
        info = {"time": self._time.copy(), "tilt_deg": np.degrees(tilt), "torque": self._ctrl.copy(),
                "wheel_speed": speed, "reward_terms": terms}
        if ended.any():
            ok = T.success(self.task, terminated, safe_tilt, v_err)
            info["is_success"], info["_is_success"] = ok & ended, ended
            reason = np.full(n, "", dtype=object)
            reason[terminated] = np.where(warned[terminated], "MuJoCo warning", np.where(
                finite[terminated], "tilt exceeded the divergence limit", "non-finite state"))
            info["divergence_reason"], info["_divergence_reason"] = reason, terminated
        self._ended = ended
        obs = self._observation()
        if not finite.all():
            obs = np.nan_to_num(obs)
        return obs, reward, terminated, truncated, info

    def close_extras(self, **kwargs):
        self.fleet = None
