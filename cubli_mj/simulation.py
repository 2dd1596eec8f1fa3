"""The simulation runner: controllers run inside MuJoCo's control callback at their own rate.

``mujoco.set_mjcb_control`` is process-global and MuJoCo calls it on every evaluation of the dynamics (four
times per step under RK4, at t, t+h/2, t+h/2 and t+h). The runner therefore

* installs the callback only inside :func:`control_callback` (a context manager that always clears it);
* evaluates the controller only on the *first* call of a step whose time has reached the next control tick,
  and latches its output in ``data.ctrl`` (zero-order hold): every RK4 stage of a step sees the same input,
  and the control period is independent of the physics timestep;
* on every call, lets the robot add state-dependent physical forces that MJCF cannot express (the Cubli's
  aerodynamic wheel drag, say) to ``qfrc_applied``, so that they are evaluated at every RK4 stage;
* on every call, after the controller, lets the robot enforce constraints MJCF cannot express (the Kugle's
  omniwheels in its ``exact`` model), whose forces depend on this stage's input.

The per-call work is plain Python floats on preallocated buffers; no numpy temporaries in the hot path.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol, Sequence

import mujoco
import numpy as np

from cubli_mj.params import ParamError


class Controller(Protocol):
    """A control law: ``reset()`` before a run, then ``__call__(t, qpos, qvel)`` at each control tick with the time
    [s] and the state (the robot's qpos/qvel layout, as lists of floats), returning the motor torques [N m]. The
    shipped ones live in ``controllers/`` and import no MuJoCo; a user's own runs the same way (``cubli_mj.make(
    robot, controller=obj)``). A ``name`` attribute, if any, names it in the summaries."""

    def reset(self) -> None: ...

    def __call__(self, t: float, qpos: Sequence[float], qvel: Sequence[float]) -> Sequence[float]: ...


@dataclass(frozen=True)
class MotorLimits:
    """Actuator limits of DC motors driving wheels: |tau| <= torque_limit, and in the direction that
    accelerates the wheel the available torque falls linearly to zero at the no-load speed (the motor's
    speed-torque line), so a wheel can never be driven past ``no_load_speed`` (both at the wheel)."""

    torque_limit: float
    no_load_speed: float

    def apply(self, tau: Sequence[float], speed: Sequence[float], out: list) -> None:
        """Limit the torques ``tau`` of motors turning at ``speed`` (MuJoCo's actuator_velocity: the wheel
        rates, through any gear) into ``out``."""
        limit, nl = self.torque_limit, self.no_load_speed
        for k in range(len(out)):
            t = tau[k]
            w = speed[k]
            hi = limit
            if t * w > 0.0:  # accelerating: the back-EMF leaves less torque as the speed rises
                hi = limit * max(0.0, 1.0 - abs(w) / nl)
            out[k] = hi if t > hi else (-hi if t < -hi else t)

    def clip(self, tau: Sequence[float], out: list) -> None:
        """``tau`` clipped to +-torque_limit into ``out``: what a controller knows it commanded (the speed-torque
        line is the motor's physics, which it does not see)."""
        limit = self.torque_limit
        for k in range(len(out)):
            t = tau[k]
            out[k] = limit if t > limit else (-limit if t < -limit else t)


def _memory_budget() -> float:
    """Half the machine's physical memory [bytes] (4 GB where it cannot be read): the most an in-memory
    trajectory may take."""
    try:
        return 0.5 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 4e9


#: the most physics steps a run may take (1e15: some 30,000 years of 1 ms steps; a bound for the arithmetic)
MAX_STEPS = 1e15

#: rows of a trajectory chunk handed to a run's sink (8192 rows of the Cubli: about 1.5 MB)
CHUNK_ROWS = 8192


@contextlib.contextmanager
def _warnings_to(hook: Callable[[str], None]):
    """MuJoCo's warnings (``mju_warning``: the first of each kind per run, e.g. the automatic reset after a huge
    acceleration) go to ``hook`` for the block instead of stdout and MUJOCO_LOG.TXT."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(hook)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


@contextlib.contextmanager
def control_callback(callback: Callable):
    """Install ``callback`` as MuJoCo's control callback for the duration of the block."""
    if mujoco.get_mjcb_control() is not None:
        raise RuntimeError("a MuJoCo control callback is already installed (is another Simulation running?)")
    mujoco.set_mjcb_control(callback)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(None)


@dataclass
class Trajectory:
    """What a run produced, as numpy arrays sampled at ``record_rate``."""

    t: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    controller_ctrl: np.ndarray  # what the controller asked for, before the actuator limits
    wheel_speed: np.ndarray  # MuJoCo's actuator_velocity: each motor's wheel rate [rad/s]
    joint_names: list[str]
    actuator_names: list[str]
    diverged: bool
    divergence_reason: str
    wall_time_s: float
    warnings: dict = field(default_factory=dict)
    # what the estimator told the controller (same layouts as qpos/qvel), when the run had one
    estimated_qpos: np.ndarray | None = None
    estimated_qvel: np.ndarray | None = None
    # the joint-space forces (nv) a recording constraint applied at each sample (the Cubli on a floor's brakes)
    qfrc_applied: np.ndarray | None = None


class Simulation:
    """One run of a compiled model under a controller.

    ``passive(qpos, qvel, qfrc_applied)`` (optional) writes extra physical forces at every dynamics
    evaluation; ``constraint(m, d)`` (optional) runs after it and after the controller at every dynamics
    evaluation; ``tilt_rad(qpos)`` gives the robot's tilt for the divergence check. A constraint with ``reset()``
    is reset at the start of each run, and one with ``record(d, out)`` (writing the joint-space forces it applies
    at ``d``'s time and state into ``out``, nv entries) has them recorded as the trajectory's ``qfrc_applied``.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        controller: Controller,
        limits: MotorLimits,
        control_rate_hz: float,
        record_rate_hz: float,
        tilt_rad: Callable[[Sequence[float]], float],
        divergence_tilt_rad: float,
        passive: Callable | None = None,
        constraint: Callable | None = None,
    ):
        steps_per_tick = model.opt.timestep * control_rate_hz
        steps_per_tick = 1.0 / steps_per_tick if steps_per_tick > 0 else math.inf
        if not (math.isfinite(steps_per_tick) and steps_per_tick >= 1 - 1e-9
                and abs(steps_per_tick - round(steps_per_tick)) < 1e-6):
            raise ParamError(
                f"controller.rate_hz = {control_rate_hz:g}: the control period must be a whole number of physics "
                f"steps (simulation.timestep = {model.opt.timestep:g} s), e.g. {1.0 / model.opt.timestep:g} Hz or "
                f"{0.5 / model.opt.timestep:g} Hz")
        self.model = model
        self.data = mujoco.MjData(model)
        self.controller = controller
        self.limits = limits
        self.control_period = 1.0 / control_rate_hz
        self.record_rate_hz = record_rate_hz
        self.record_every = max(1, round(1.0 / (record_rate_hz * model.opt.timestep)))
        self.tilt_rad = tilt_rad
        self.divergence_tilt_rad = divergence_tilt_rad
        self.passive = passive
        # a C constraint bound to this run's model and data once (it is called four times per RK4 step)
        self.constraint = constraint.bind(model, self.data) if hasattr(constraint, "bind") else constraint
        self._requested = [0.0] * model.nu
        self._limited = [0.0] * model.nu
        self._commanded = [0.0] * model.nu
        self._step_start = False
        self._next_tick = 0.0
        self.disturbances = None
        self.sensors = None
        self.estimator = None
        self._estimate = None

    def set_estimation(self, sensors, estimator) -> None:
        """Let the controller act on ``estimator``'s state instead of the true one: at each control tick the
        estimator gets the time, the :class:`cubli_mj.sensors.Reading` of ``sensors`` and the torques commanded for
        the period just ended (the controller's request within the torque limit: what firmware knows, not the
        disturbances' offsets or the motors' speed-torque line), and returns (qpos, qvel) in the robot's layout. Before a run it is reset with a
        function that returns readings of the robot held still at its initial pose (for its calibration) and the
        initial qpos (for what a real robot knows at start-up without sensing it, such as a heading)."""
        self.sensors, self.estimator = sensors, estimator

    def set_disturbances(self, disturbances, main_body: str) -> None:
        """Apply ``disturbances`` (:class:`cubli_mj.disturbances.Disturbances`) in this simulation's runs;
        pushes without a body act on ``main_body``."""
        from cubli_mj.disturbances import AppliedDisturbances

        self.disturbances = AppliedDisturbances(self.model, disturbances, main_body) if disturbances else None

    def set_state(self, qpos, qvel) -> None:
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_forward(self.model, d)

    def _callback(self, m, d) -> None:
        if self.passive is not None:
            self.passive(d.qpos, d.qvel, d.qfrc_applied)
        if self._step_start:
            self._control(m, d)
        if self.constraint is not None:
            self.constraint(m, d)

    def _control(self, m, d) -> None:
        """The first evaluation of a step: the pushes, and at a control tick the controller."""
        self._step_start = False
        disturbances = self.disturbances
        if disturbances is not None and disturbances.pushes:
            # once per physics step, held over its RK4 stages: a window on the step grid acts exactly over its steps
            disturbances.apply_pushes(d.time, d.xfrc_applied)
        # half a physics step of slack absorbs the rounding of the accumulated d.time
        if d.time + 0.5 * m.opt.timestep < self._next_tick:
            return
        self._next_tick += self.control_period
        if self.estimator is not None:
            qpos, qvel = self.estimator(d.time, self.sensors.read(d), self._commanded)
            self._estimate = (qpos, qvel)
        else:
            qpos = d.qpos.tolist()
            qvel = d.qvel.tolist()
        if disturbances is not None:
            disturbances.measure(qpos, qvel)
        requested = self.controller(d.time, qpos, qvel)
        self._requested[:] = requested
        if self.estimator is not None:
            self.limits.clip(requested, self._commanded)
        if disturbances is not None and disturbances.motor_offsets:
            requested = list(requested)
            disturbances.add_motor_offsets(d.time, requested)
        self.limits.apply(requested, d.actuator_velocity.tolist(), self._limited)
        ctrl = d.ctrl
        for k, u in enumerate(self._limited):
            ctrl[k] = u

    def plan(self, duration: float) -> tuple[int, int]:
        """(physics steps, trajectory samples) of a run of ``duration`` [s], checked before anything runs:
        ParamError when it is shorter than one step or the record rate leaves fewer than two samples in it."""
        dt = self.model.opt.timestep
        if not (math.isfinite(duration) and duration > 0):
            raise ParamError(f"duration {duration:g} s: must be a finite number of seconds > 0")
        if duration / dt > MAX_STEPS:
            raise ParamError(f"duration {duration:g} s: more than {MAX_STEPS:.0e} physics steps of {dt:g} s")
        steps = int(round(duration / dt))
        if steps < 1:
            raise ParamError(f"duration {duration:g} s is shorter than one physics step ({dt:g} s)")
        if self.record_every > steps:
            raise ParamError(f"simulation.record_rate_hz = {self.record_rate_hz:g}: one sample every "
                             f"{self.record_every * dt:g} s leaves only the start of a {duration:g} s run; needs "
                             f">= {1.0 / (steps * dt):g} Hz (1/duration)")
        return steps, steps // self.record_every + 1

    def run(self, duration: float, progress: bool = False, sink: Callable[[Trajectory], None] | None = None,
            chunk_rows: int = CHUNK_ROWS) -> Trajectory:
        """Simulate ``duration`` seconds from the current state and record it at ``record_rate_hz``.

        The run stops early when the robot diverges (tilt beyond the limit, a non-finite state) or at MuJoCo's
        first warning (its automatic reset after a huge value among them): the trajectory then ends with the
        last state before the step that raised it, and ``divergence_reason`` names the warning and that time.
        Time only moves forward in a trajectory.

        Without ``sink`` the returned :class:`Trajectory` holds every sample. With ``sink``, samples are handed
        to ``sink`` as Trajectory chunks of at most ``chunk_rows`` rows as the run goes (views of reused buffers:
        copy or write them out before returning), so memory stays flat however long the run; the returned
        Trajectory then holds the last chunk only, with the run's divergence, warnings and wall time.

        SIGINT (KeyboardInterrupt) and SIGTERM, if the program raises it as a KeyboardInterrupt, propagate with
        the simulated time as ``exc.sim_time``."""
        m, d = self.model, self.data
        steps, n_rec = self.plan(duration)
        rows = n_rec if sink is None else max(1, min(n_rec, chunk_rows))
        if sink is None:
            row_bytes = 8 * (1 + 2 * m.nq + 2 * m.nv + 3 * m.nu)
            if n_rec * row_bytes > _memory_budget():
                raise ParamError(f"duration {duration:g} s: {n_rec:,} samples would need {n_rec * row_bytes / 1e9:.3g} "
                                 f"GB of memory; record the run to disk (Sim.run(..., record_to=DIR), as cubli-mj "
                                 "simulate does), shorten it or lower simulation.record_rate_hz")
        t_rec = np.empty(rows)
        qpos_rec = np.empty((rows, m.nq))
        qvel_rec = np.empty((rows, m.nv))
        ctrl_rec = np.empty((rows, m.nu))
        req_rec = np.empty((rows, m.nu))
        speed_rec = np.empty((rows, m.nu))
        estimating = self.estimator is not None
        est_qpos_rec = np.empty((rows, m.nq)) if estimating else None
        est_qvel_rec = np.empty((rows, m.nv)) if estimating else None
        record_applied = getattr(self.constraint, "record", None)
        applied_rec = np.empty((rows, m.nv)) if record_applied is not None else None
        joint_names = [m.joint(j).name for j in range(m.njnt)]
        actuator_names = [m.actuator(a).name for a in range(m.nu)]

        def chunk(n: int, copy: bool) -> Trajectory:
            take = (lambda a: a[:n].copy()) if copy else (lambda a: a[:n])
            return Trajectory(
                t=take(t_rec), qpos=take(qpos_rec), qvel=take(qvel_rec), ctrl=take(ctrl_rec),
                controller_ctrl=take(req_rec), wheel_speed=take(speed_rec), joint_names=joint_names,
                actuator_names=actuator_names, diverged=False, divergence_reason="", wall_time_s=0.0,
                estimated_qpos=take(est_qpos_rec) if estimating else None,
                estimated_qvel=take(est_qvel_rec) if estimating else None,
                qfrc_applied=take(applied_rec) if applied_rec is not None else None)

        self.start()
        diverged, reason = False, ""
        bar = _ProgressBar(duration) if progress else None
        messages: list[str] = []  # MuJoCo's warnings, through its user-warning hook, as they happen
        wall0 = time.perf_counter()
        rec = 0
        try:
            with control_callback(self._callback), _warnings_to(messages.append):
                for step in range(steps + 1):
                    recording = step % self.record_every == 0
                    if recording:
                        if rec == rows:  # only with a sink: hand the full chunk over, reuse the buffers
                            sink(chunk(rec, copy=False))
                            rec = 0
                        t_rec[rec] = d.time
                        qpos_rec[rec] = d.qpos
                        qvel_rec[rec] = d.qvel
                        speed_rec[rec] = d.actuator_velocity
                        # until the step is taken, the row holds the input in force now (overwritten below)
                        ctrl_rec[rec] = d.ctrl
                        req_rec[rec] = self._requested
                        if estimating:
                            est_qpos_rec[rec], est_qvel_rec[rec] = self._estimate
                        if applied_rec is not None:
                            record_applied(d, applied_rec[rec])
                        rec += 1
                        qpos = d.qpos.tolist()
                        # a NaN or inf anywhere makes the sum non-finite (cheaper than np.isfinite on small arrays)
                        if not math.isfinite(sum(qpos) + sum(d.qvel.tolist())):
                            diverged, reason = True, f"non-finite state at t = {d.time:.3f} s"
                            break
                        tilt = self.tilt_rad(qpos)
                        if tilt > self.divergence_tilt_rad:
                            diverged = True
                            reason = (f"tilt {math.degrees(tilt):.1f} deg exceeded the divergence limit at "
                                      f"t = {d.time:.3f} s")
                            break
                        if bar is not None and rec % 500 == 0:
                            bar.update(d.time)
                    if step == steps:
                        break
                    self._step_start = True
                    t_step = d.time
                    mujoco.mj_step(m, d)
                    if messages:  # the first warning ends the run before this step (a reset sets time back)
                        diverged = True
                        reason = (f"MuJoCo warning in the step from t = {t_step:.4f} s: {messages[0]} (the run "
                                  "stops before that step)")
                        break
                    if recording:  # the input held over the step that started at this row's time
                        ctrl_rec[rec - 1] = d.ctrl
                        req_rec[rec - 1] = self._requested
                        if estimating:  # and the estimate it was computed from
                            est_qpos_rec[rec - 1], est_qvel_rec[rec - 1] = self._estimate
        except KeyboardInterrupt as exc:  # SIGINT / SIGTERM: the time it came, for the command line's message
            exc.sim_time = float(d.time)
            raise
        finally:
            if bar is not None:
                bar.close(d.time)
        wall = time.perf_counter() - wall0
        warnings = {
            mujoco.mjtWarning(i).name: int(d.warning[i].number) for i in range(len(d.warning)) if d.warning[i].number
        }
        if warnings and not diverged:
            diverged, reason = True, f"MuJoCo warnings {warnings}"
        last = chunk(rec, copy=sink is None)
        if sink is not None:
            sink(last)
        last.diverged, last.divergence_reason, last.wall_time_s, last.warnings = diverged, reason, wall, warnings
        return last

    def start(self) -> None:
        """Begin a run from the current state: reset the controller (and the sensors and estimator, which
        calibrate on the robot held still at this pose); the first control tick is at the next step."""
        if self.estimator is not None:
            self._start_estimator()
        self.controller.reset()
        reset = getattr(self.constraint, "reset", None)
        if reset is not None:
            reset()
        self._requested[:] = [0.0] * self.model.nu
        self._commanded[:] = [0.0] * self.model.nu
        self._next_tick = self.data.time

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps with the controller in the control callback, as :meth:`run` does (for a
        user's own loop; call :meth:`start` first). No recording and no divergence check."""
        m, d = self.model, self.data
        with control_callback(self._callback):
            for _ in range(n):
                self._step_start = True
                mujoco.mj_step(m, d)

    def _start_estimator(self) -> None:
        """Reset the sensors and the estimator; the estimator calibrates on readings of the robot held still at
        the current (initial) pose. The first control tick (at the first step) replaces the placeholder
        estimate set here."""
        m, d = self.model, self.data
        sensors = self.sensors
        sensors.reset()
        # the IMU site's orientation in the world at the initial pose (the robot held still there)
        site = m.site("imu").id
        mujoco.mj_kinematics(m, d)
        R0 = d.site_xmat[site].reshape(3, 3).copy()
        self.estimator.reset(lambda: sensors.static_reading(R0), d.qpos.tolist())
        self._estimate = (d.qpos.tolist(), d.qvel.tolist())


class _ProgressBar:
    """A one-line progress bar on stderr (only used when stderr is a terminal)."""

    def __init__(self, duration: float):
        self.duration = duration
        self.enabled = sys.stderr.isatty() and duration > 2.0
        self.t0 = time.perf_counter()

    def update(self, t: float) -> None:
        if not self.enabled:
            return
        frac = min(1.0, t / self.duration)
        n = int(30 * frac)
        elapsed = time.perf_counter() - self.t0
        sys.stderr.write(f"\r  [{'#' * n}{'.' * (30 - n)}] {t:6.2f}/{self.duration:.2f} s sim, {elapsed:5.1f} s wall")
        sys.stderr.flush()

    def close(self, t: float) -> None:
        if self.enabled:
            self.update(t)
            sys.stderr.write("\n")
            sys.stderr.flush()
