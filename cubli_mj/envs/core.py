"""One episode of a task on the library's run path, one control period at a time (no RL library needed).

:class:`TaskRun` holds a :class:`cubli_mj.Sim` (``cubli_mj.make``) whose controller is :class:`HeldAction`, the
agent's torques: a step sets them and advances the Sim by the physics steps of one control period
(``Sim.step``), so MuJoCo's control callback applies them exactly as it applies a shipped controller's in a run,
held over the period (zero-order hold), behind the motors' torque and speed-torque limits, with the model's
constraint callback (the exact Kugle's omniwheels) at every dynamics evaluation. An environment driven by a
shipped controller's torques therefore steps what ``cubli_mj.make(robot, controller=...).run(...)`` steps
(tests/test_envs.py holds them equal).

With an estimator the agent observes the estimate instead of the true state. The estimator and the sensors are
the Sim's own (``sim.simulation.estimator``, ``.sensors``), taken out of the control callback and called here at
each period's start, once the position and velocity stages (and their sensors) are computed at the new state, as
the callback would see them; the accelerometer keeps the previous evaluation's value, as in a run
(``cubli_mj/fleet_estimation.py``), so the estimate equals a run's too.
"""

from __future__ import annotations

import contextlib
import math
from typing import Mapping, Sequence

import mujoco
import numpy as np

from cubli_mj.envs import tasks as T
from cubli_mj.fleet import wheel_speed_of
from cubli_mj.params import ParamError
from cubli_mj.robots import get_robot
from cubli_mj.sim import make, resolve_params

ACTIONS = ("normalized", "torque")


class HeldAction:
    """The controller of a task's Sim (the :class:`cubli_mj.Controller` protocol): the agent's last torques [N m],
    returned at every control tick."""

    name = "agent"

    def __init__(self, nu: int):
        self.torque = [0.0] * nu

    def reset(self) -> None:
        self.torque[:] = [0.0] * len(self.torque)

    def __call__(self, t, qpos, qvel):
        return self.torque


@contextlib.contextmanager
def mujoco_warnings_to(messages: list):
    """MuJoCo's warnings go into ``messages`` for the block (not to stdout or MUJOCO_LOG.TXT)."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def base_params(task: T.Task, params=None, overrides: Sequence[str] = (), sensor_noise: bool | None = None):
    """The task's parameter set: ``params`` as ``cubli_mj.make`` takes it, then ``overrides``, then the sensor
    noise switch (``sensors.noise``) where given."""
    spec = get_robot(task.robot)
    extra = list(overrides)
    if sensor_noise is not None:
        if "noise" not in spec.load_params().as_dict().get("sensors", {}):
            raise ParamError(f"sensor_noise: the {spec.name} has no sensor models")
        extra.append(f"sensors.noise={'true' if sensor_noise else 'false'}")
    return resolve_params(spec, params, extra)


class TaskRun:
    """A task's episodes on one :class:`cubli_mj.Sim`.

    Args:
        task: a :class:`cubli_mj.envs.tasks.Task` or its name/id.
        params, overrides: the plant's parameters, as for :func:`cubli_mj.make`.
        estimator: None (observe the true state) or one of the robot's estimators (``cubli_mj.list_estimators``).
        sensor_noise: None (the parameters' ``sensors.noise``), True or False.
        action: ``"normalized"`` (default: actions in [-1, 1], times the motor torque limit) or ``"torque"``
            (actions in N m within the torque limit).
        duration_s: the time limit [s] (default the task's).
        randomize: default parameter randomisation of every reset (``{"section.key": [lo, hi]}``, see
            :func:`cubli_mj.envs.tasks.draw_params`); a reset's ``options["params"]`` replaces it.
        record: keep every step of the current episode, for :meth:`trajectory` and :meth:`write_rerun`.
    """

    #: the brake commands an action carries after the torques (the jump-up's engine: 3)
    n_brakes = 0

    def __init__(self, task, *, params=None, overrides: Sequence[str] = (), estimator: str | None = None,
                 sensor_noise: bool | None = None, action: str = "normalized", duration_s: float | None = None,
                 randomize: Mapping | None = None, record: bool = False):
        self.task = task if isinstance(task, T.Task) else T.get_task(task)
        if (self.task == T.JUMP_TASK) != (self.n_brakes > 0):
            raise ParamError(f"{self.task.env_id}: the jump-up's episodes need its engine with the wheel brakes "
                             "(cubli_mj.envs.jump.JumpTaskRun), and that engine runs the jump-up only")
        self.spec = get_robot(self.task.robot)
        if action not in ACTIONS:
            raise ParamError(f"action={action!r}: allowed: {', '.join(ACTIONS)}")
        self.action_type = action
        self.params = base_params(self.task, params, overrides, sensor_noise)
        self.default_estimator = None if estimator in (None, "none") else estimator
        if self.default_estimator is not None:
            self.spec.check_estimator(self.default_estimator)
        self.default_randomize = dict(randomize or {})
        self.record = record
        self.duration_s = self.task.duration_s if duration_s is None else float(duration_s)
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ParamError(f"duration_s={duration_s!r}: a finite number of seconds > 0")
        self._sims: dict = {}
        self._speed_fns: dict = {}
        self.sim = self._sim(self.params, self.default_estimator)
        m = self.sim.model
        self.nq, self.nv, self.nu = m.nq, m.nv, m.nu
        limits = self.spec.motor_limits(self.params)
        self.torque_limit, self.no_load_speed = float(limits.torque_limit), float(limits.no_load_speed)
        self.period = 1.0 / self.params.controller.rate_hz
        self.steps_per_tick = int(round(self.period / m.opt.timestep))
        self.max_steps = max(1, int(round(self.duration_s / self.period)))
        self.tilt_limit_rad = math.radians(self.params.simulation.divergence_tilt_deg)
        self.n_command = 2 if self.task.task == "velocity" else 0
        layout = self.spec.labels(self.params)
        if layout is None:
            raise ParamError(f"the {self.spec.name}'s model {self.params.as_dict().get('model', {})} has no state "
                             "layout labels; the environments need one (e.g. model.variant=exact)")
        self.qpos_labels, self.qvel_labels, self.ctrl_labels = layout
        self.observation_labels = (*self.qpos_labels, *self.qvel_labels,
                                   *(("v_ref_x", "v_ref_y") if self.n_command else ()))
        if self.task.task == "velocity":
            self._ball_velocity = [self.qvel_labels.index(k) for k in ("vx", "vy")]
        self.steps = 0
        self.command = np.zeros(self.n_command)
        self.drawn: dict = {}
        self._obs_state = None
        self._ended = True

    # --- building -------------------------------------------------------------------------------------------

    def _sim(self, params, estimator):
        """The Sim of a parameter set and estimator (the last few are kept: a reset with the same draw reuses it)."""
        key = (params.overrides, params.source, estimator)
        sim = self._sims.get(key)
        if sim is None:
            hold = self._hold()
            sim = make(self.task.robot, controller=hold, estimator=estimator, params=params)
            if sim.model.nu != len(hold.torque):
                hold.torque = [0.0] * sim.model.nu
            sim.hold = hold
            # the estimator runs here, between the periods (module docstring), not in the control callback
            sim.env_estimation = (sim.simulation.sensors, sim.simulation.estimator) if estimator else None
            if estimator:
                sim.simulation.set_estimation(None, None)
            if hasattr(self, "nq") and (sim.model.nq, sim.model.nv, sim.model.nu) != (self.nq, self.nv, self.nu):
                raise ParamError(f"parameters {params.overrides}: the model's layout changes; randomise parameters "
                                 "of one model variant only")
            if len(self._sims) >= 4:
                self._sims.pop(next(iter(self._sims)))
            self._sims[key] = sim
        return sim

    def _hold(self) -> HeldAction:
        """The controller object of the task's Sims: the agent's held torques."""
        return HeldAction(3)

    def action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of an action: [-1, 1] per motor, normalised, or +-the torque limit in N m."""
        limit = 1.0 if self.action_type == "normalized" else self.torque_limit
        return np.full(self.nu, -limit), np.full(self.nu, limit)

    @property
    def obs_size(self) -> int:
        return self.nq + self.nv + self.n_command

    @property
    def estimating(self) -> bool:
        return self.sim.env_estimation is not None

    # --- episodes -------------------------------------------------------------------------------------------

    def reset(self, rng: np.random.Generator, options: Mapping | None = None):
        """Start an episode with draws from ``rng`` (module :mod:`cubli_mj.envs.tasks` for the options); returns
        (observation, info)."""
        options = dict(options or {})
        estimator = options.get("estimator", self.default_estimator)
        estimator = None if estimator in (None, "none") else estimator
        params = self.params
        if "sensor_noise" in options:
            params = base_params(self.task, params, (), bool(options["sensor_noise"]))
        params, drawn = T.draw_params(params, options.get("params", self.default_randomize), rng)
        self.sim = sim = self._sim(params, estimator)
        qpos, qvel, start = T.draw_start(sim, self.task, rng, options)
        self.command = T.draw_velocity(self.task, rng, options)
        seed = int(rng.integers(2 ** 31 - 1))  # the sensor noise's (drawn even where given, to keep the order)
        if options.get("sensor_seed") is not None:
            seed = int(options["sensor_seed"])
        drawn.update(start)
        self.drawn = drawn
        sim.reset(state=(qpos, qvel), seed=seed, disturbances=options.get("disturbances"))
        if sim.env_estimation is not None:
            self._start_estimator(sim, seed)
        self.steps = 0
        self._ended = False
        self._speed = sim.data.actuator_velocity.copy()  # current: the start's mj_forward
        self._observe()
        if self.record:
            self._rows = []
            self._record_row()
        info = self._info(None, None)
        info["drawn"] = dict(drawn)
        return self._observation(), info

    def _start_estimator(self, sim, seed: int) -> None:
        """The sensors back to their seed, the estimator calibrated on the robot held still at the start pose, as a
        run's start does (``Simulation.start``)."""
        from cubli_mj.sensors import SITE

        sensors, estimator = sim.env_estimation
        m, d = sim.model, sim.data
        sensors.seed = seed
        sensors.reset()
        mujoco.mj_kinematics(m, d)
        R0 = d.site_xmat[m.site(SITE).id].reshape(3, 3).copy()
        estimator.reset(lambda: sensors.static_reading(R0), d.qpos.tolist())
        self._commanded = [0.0] * self.nu

    def _observe(self) -> None:
        """What the agent sees at the current state: the true (qpos, qvel), or the estimator's from the sensors."""
        sim = self.sim
        d = sim.data
        if sim.env_estimation is None:
            self._obs_state = (d.qpos.copy(), d.qvel.copy())
            return
        sensors, estimator = sim.env_estimation
        qpos, qvel = estimator(d.time, sensors.read(d), self._commanded)
        self._obs_state = (np.array(qpos, float), np.array(qvel, float))

    def _observation(self) -> np.ndarray:
        qpos, qvel = self._obs_state
        return T.observation(qpos[None], qvel[None], self.command[None])[0]

    def torque_of(self, action) -> np.ndarray:
        """The torques [N m] of an action (clipped to the action space)."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (self.nu,):
            raise ParamError(f"action of shape {np.shape(action)}: expected ({self.nu},)")
        if not np.isfinite(a).all():
            raise ParamError(f"action {a.tolist()}: not finite")
        if self.action_type == "normalized":
            return np.clip(a, -1.0, 1.0) * self.torque_limit
        return np.clip(a, -self.torque_limit, self.torque_limit)

    def step(self, action):
        """One control period under ``action``: (observation, reward, terminated, truncated, info)."""
        if self._ended:
            raise RuntimeError("step() after the episode ended: call reset() first")
        sim = self.sim
        m, d = sim.model, sim.data
        torque = self.torque_of(action)
        sim.hold.torque[:] = torque.tolist()
        if self.record:
            self._rows[-1]["requested"] = torque
        messages: list[str] = []
        t_step = d.time
        with mujoco_warnings_to(messages):
            sim.step(self.steps_per_tick)
        self.steps += 1
        if sim.env_estimation is not None:
            self._commanded = torque.tolist()  # the request within the torque limit: what firmware knows
            mujoco.mj_fwdPosition(m, d)
            mujoco.mj_sensorPos(m, d)
            mujoco.mj_fwdVelocity(m, d)
            mujoco.mj_sensorVel(m, d)
        qpos, qvel = d.qpos, d.qvel
        self._speed = self._wheel_speed()
        tilt = float(sim.tilt_rad(qpos.tolist()))
        reason = ""
        if messages:
            reason = f"MuJoCo warning in the period from t = {t_step:.4f} s: {messages[0]}"
        elif not (np.isfinite(qpos).all() and np.isfinite(qvel).all()):
            reason = f"non-finite state at t = {d.time:.4f} s"
        elif tilt > self.tilt_limit_rad:
            reason = (f"tilt {math.degrees(tilt):.1f} deg exceeded the divergence limit "
                      f"({math.degrees(self.tilt_limit_rad):g} deg) at t = {d.time:.4f} s")
        terminated = bool(reason)
        truncated = not terminated and self.steps >= self.max_steps
        if terminated and reason.startswith("non-finite"):
            self._obs_state = (np.nan_to_num(qpos.copy()), np.nan_to_num(qvel.copy()))
        else:
            self._observe()
        if self.record:
            self._rows[-1]["ctrl"] = d.ctrl.copy()
            self._record_row()
        normalized = torque / self.torque_limit
        v_err = self._velocity_error(np.nan_to_num(qpos), np.nan_to_num(qvel))
        terms = T.reward_terms(np.array([min(tilt, math.pi) if math.isfinite(tilt) else math.pi]),
                               self.tilt_limit_rad, normalized[None],
                               np.nan_to_num(self._speed)[None], self.no_load_speed,
                               None if v_err is None else v_err[None])
        info = self._info(torque, {k: float(v[0]) for k, v in terms.items()})
        if terminated:
            info["divergence_reason"] = reason
        if terminated or truncated:
            self._ended = True
            info["is_success"] = bool(T.success(self.task, np.array([terminated]), np.array([tilt]),
                                                None if v_err is None else v_err[None])[0])
        return self._observation(), float(terms["reward"][0]), terminated, truncated, info

    def _wheel_speed(self) -> np.ndarray:
        """The motors' wheel rates at the current state (MuJoCo's actuator_velocity, which mj_step leaves at the
        state before its last substep): gear x joint rate for actuators on hinges, else the velocity stage."""
        m, d = self.sim.model, self.sim.data
        if id(m) not in self._speed_fns:
            self._speed_fns[id(m)] = wheel_speed_of(m)
        fn = self._speed_fns[id(m)]
        if fn is not None:
            return fn(d.qvel[None])[0]
        if self.sim.env_estimation is None:  # (with an estimator the stages were computed above)
            mujoco.mj_fwdPosition(m, d)
            mujoco.mj_fwdVelocity(m, d)
        return d.actuator_velocity.copy()

    def _velocity_error(self, qpos, qvel):
        if self.task.task != "velocity":
            return None
        v = T.heading_velocity(np.asarray(self.spec.body_quaternion(qpos), float)[None],
                               np.asarray(qvel, float)[self._ball_velocity][None])[0]
        return v - self.command

    def _info(self, torque, terms) -> dict:
        d = self.sim.data
        info = {
            "time": float(d.time),
            "tilt_deg": math.degrees(float(self.sim.tilt_rad(d.qpos.tolist()))),
            "qpos": d.qpos.copy(),
            "qvel": d.qvel.copy(),
            "torque": d.ctrl.copy(),
            "wheel_speed": self._speed.copy(),
        }
        if torque is not None:
            info["torque_requested"] = np.array(torque)
            info["reward_terms"] = terms
        if self.sim.env_estimation is not None:
            info["estimated_qpos"], info["estimated_qvel"] = (a.copy() for a in self._obs_state)
        if self.task.task == "velocity":
            info["velocity_command"] = self.command.copy()
            info["ball_velocity_heading"] = self._velocity_error(d.qpos, d.qvel) + self.command
        return info

    # --- recording ------------------------------------------------------------------------------------------

    def _record_row(self) -> None:
        d = self.sim.data
        row = {"t": float(d.time), "qpos": d.qpos.copy(), "qvel": d.qvel.copy(), "ctrl": d.ctrl.copy(),
               "requested": np.zeros(self.nu), "wheel_speed": self._speed.copy()}
        if self.sim.env_estimation is not None:
            row["estimated_qpos"], row["estimated_qvel"] = (a.copy() for a in self._obs_state)
        self._rows.append(row)

    def trajectory(self):
        """The current (or last) episode as a :class:`cubli_mj.simulation.Trajectory` sampled at the control
        ticks (with ``record=True``)."""
        from cubli_mj.simulation import Trajectory

        if not self.record or not getattr(self, "_rows", None):
            raise ParamError("no episode recorded: make the environment with record=True and reset it")
        rows, m = self._rows, self.sim.model
        stack = lambda key: np.array([r[key] for r in rows])  # noqa: E731
        estimated = "estimated_qpos" in rows[0]
        return Trajectory(
            t=stack("t"), qpos=stack("qpos"), qvel=stack("qvel"), ctrl=stack("ctrl"),
            controller_ctrl=stack("requested"), wheel_speed=stack("wheel_speed"),
            joint_names=[m.joint(j).name for j in range(m.njnt)],
            actuator_names=[m.actuator(a).name for a in range(m.nu)], diverged=False, divergence_reason="",
            wall_time_s=0.0, estimated_qpos=stack("estimated_qpos") if estimated else None,
            estimated_qvel=stack("estimated_qvel") if estimated else None)

    def write_rerun(self, path, title: str | None = None) -> None:
        """Write the recorded episode as a rerun recording (``.rrd``) at ``path``: the robot in 3D and the robot's
        plots, as ``cubli-mj simulate`` writes them (``cubli_mj.rerun_log``)."""
        from cubli_mj.rerun_log import LoggedRun, write_runs_rrd

        traj = self.trajectory()
        series = self.spec.log_series(self.sim.params, traj)
        write_runs_rrd(path, [LoggedRun("", self.sim.model, traj, series)],
                       title or f"{self.task.env_id} episode")
