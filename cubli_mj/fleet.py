"""Fleets: many closed-loop runs of one robot stepped together on MuJoCo's own threads.

A :class:`Fleet` holds one ``mujoco.batch.Batch`` (MuJoCo 4: ``nsim`` simulations of the model on ``nthread`` C
threads, with live ``(nsim, ...)`` views of their state through ``bind``). A run of the fleet goes control tick
by control tick: MuJoCo steps every active run ``steps_per_tick`` physics steps on its threads; between the
steps the controller is evaluated once for all runs as a batched function (a leading run axis), then the motor
limits, and the torques are written back into the batch's ``ctrl`` rows. That is the single run's control
callback (``cubli_mj.simulation``) turned inside out: the same law at the same ticks with the same zero-order
hold and limits, so K runs of the fleet reproduce K runs of :meth:`cubli_mj.Sim.run` (tests/test_fleet.py).

Two differences from the single path, both stated where they matter:

* forces the callback writes at every RK4 stage because MJCF cannot express them (the Cubli's pivot friction
  b of (4.124), zero in the shipped parameters; the wheels' friction is in the model) are evaluated once per
  tick and held over it;
* metrics are taken at the control ticks (the single path samples at ``simulation.record_rate_hz``).

Controllers: a law written elementwise (``elementwise = True``, ``cubli_mj/elementwise.py``) runs on the
transposed ``(nq, N)``, ``(nv, N)`` arrays directly (:class:`Elementwise`); any other controller, a user's too,
runs through :class:`OnePerRun`, one instance per run called in a Python loop (slower, the same numbers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import mujoco
import mujoco.batch
import numpy as np

from cubli_mj.params import ParamError, Params
from cubli_mj.sim import make


class Elementwise:
    """A batched law from a controller written elementwise: it is called once per tick with the transposed
    states of the active runs, so that each of its variables is an array with one entry per run."""

    def __init__(self, controller):
        if not getattr(controller, "elementwise", False):
            raise ValueError(f"{type(controller).__name__} is not written elementwise; use OnePerRun")
        self.controller = controller
        self.name = getattr(controller, "name", type(controller).__name__)

    def reset(self, n: int) -> None:
        self.controller.reset()

    def __call__(self, t: float, qpos: np.ndarray, qvel: np.ndarray, runs: np.ndarray) -> np.ndarray:
        tau = self.controller(t, qpos.T, qvel.T)
        return np.array([np.broadcast_to(v, (len(runs),)) for v in tau]).T


class OnePerRun:
    """A batched law from any controller: ``make_controller()`` builds one instance per run (controllers may
    keep state), each called with its run's state as lists of floats, as in the control callback."""

    def __init__(self, make_controller: Callable[[], object], name: str):
        self.make_controller, self.name = make_controller, name
        self.controllers: list = []

    def reset(self, n: int) -> None:
        self.controllers = [self.make_controller() for _ in range(n)]
        for c in self.controllers:
            c.reset()

    def __call__(self, t: float, qpos: np.ndarray, qvel: np.ndarray, runs: np.ndarray) -> np.ndarray:
        return np.array([self.controllers[r](t, q.tolist(), v.tolist()) for r, q, v in zip(runs, qpos, qvel)],
                        dtype=float).reshape(len(runs), -1)


def limit_torques(limits, tau: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """:meth:`cubli_mj.simulation.MotorLimits.apply` for every run at once: |tau| <= torque_limit, and in the
    direction that accelerates a wheel the torque falls linearly to zero at the no-load speed."""
    hi = np.where(tau * speed > 0.0,
                  limits.torque_limit * np.maximum(0.0, 1.0 - np.abs(speed) / limits.no_load_speed),
                  limits.torque_limit)
    return np.clip(tau, -hi, hi)


@dataclass
class FleetResult:
    """Per-run results of :meth:`Fleet.run`, one entry (row) per run, all at the control ticks.

    ``recovered``: did not diverge and ended within the settling band; ``settling_time_s``: the earliest tick
    after which the tilt stays within ``settling_band_deg`` = max(2 % of the initial tilt, 0.1 deg), NaN if it
    never does; ``diverged`` and ``divergence_time_s`` (NaN if it did not); tilts [deg], applied torques [N m],
    wheel speeds [rad/s]; ``qpos``/``qvel`` the final states (of a diverged run: where it stopped). With
    ``record``, ``trajectory_qpos`` (N, ticks + 1, nq) and ``trajectory_qvel``.
    """

    t_end: float
    initial_tilt_deg: np.ndarray
    final_tilt_deg: np.ndarray
    max_tilt_deg: np.ndarray
    settling_band_deg: np.ndarray
    settling_time_s: np.ndarray
    diverged: np.ndarray
    divergence_time_s: np.ndarray
    max_abs_torque_Nm: np.ndarray
    max_abs_wheel_speed_rad_s: np.ndarray
    final_wheel_speed_rad_s: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    wall_time_s: float
    trajectory_qpos: np.ndarray | None = None
    trajectory_qvel: np.ndarray | None = None

    @property
    def recovered(self) -> np.ndarray:
        return ~self.diverged & (self.final_tilt_deg <= self.settling_band_deg)


def _wheel_speed_of(model) -> Callable | None:
    """``qvel (N, nv) -> (N, nu)`` MuJoCo's actuator_velocity (gear x joint rate) when every actuator drives a
    hinge or a slide directly, so the fleet need not have MuJoCo compute the velocity stage after each step;
    None otherwise (then MuJoCo's own is read)."""
    joint, one_dof = mujoco.mjtTrn.mjTRN_JOINT, (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
    if not all(model.actuator_trntype[a] == joint and model.jnt_type[model.actuator_trnid[a, 0]] in one_dof
               for a in range(model.nu)):
        return None
    dofs = np.array([model.jnt_dofadr[model.actuator_trnid[a, 0]] for a in range(model.nu)])
    gear = model.actuator_gear[:, 0].copy()
    return lambda qvel: gear * qvel[:, dofs]


class Fleet:
    """``n`` runs of a robot under one controller, stepped together (see the module docstring).

    Args:
        robot: a robot name.
        n: the number of runs.
        controller: a controller name (default the robot's first) or a :class:`cubli_mj.Controller` object (a
            new instance is needed per run for stateful ones: pass ``make_controller``, a function returning one).
        params, overrides: as for :func:`cubli_mj.make`; every run shares them.
        nthread: MuJoCo's threads (0: one per CPU).
    """

    def __init__(self, robot: str, n: int, *, controller=None, make_controller: Callable | None = None,
                 params: Params | None = None, overrides: Sequence[str] = (), nthread: int = 0):
        if not (isinstance(n, int) and n >= 1):
            raise ParamError(f"fleet size {n!r}: must be a whole number of runs >= 1")
        self.sim = make(robot, controller=controller if make_controller is None else make_controller(),
                        params=params, overrides=overrides)
        self.robot, self.params, self.model, self.n = self.sim.robot, self.sim.params, self.sim.model, n
        spec_controller = self.sim.controller
        if make_controller is not None:
            self.law = OnePerRun(make_controller, self.sim.controller_name)
        elif getattr(spec_controller, "elementwise", False):
            self.law = Elementwise(spec_controller)
        elif isinstance(controller, str) or controller is None:
            name = self.sim.controller_name
            self.law = OnePerRun(lambda: self.robot.make_controller(name, self.params), name)
        else:
            raise ParamError(f"controller {type(controller).__name__}: a fleet needs one instance per run unless "
                             "the law is elementwise; pass make_controller=<a function returning a new one>")
        self.limits = self.robot.motor_limits(self.params)
        self.passive = self.robot.passive_forces(self.params)
        self.tilt_rad = self.robot.tilt_function(self.params)
        self.batch = mujoco.batch.Batch(self.model, n, nthread, True)
        self._varied = False
        self.steps_per_tick = round(1.0 / (self.params.controller.rate_hz * self.model.opt.timestep))

    def per_run(self, field: str) -> np.ndarray:
        """The live (n, ...) per-run values of the MuJoCo model field ``field`` (e.g. ``"body_mass"``,
        ``"body_inertia"``, ``"body_ipos"``, ``"dof_frictionloss"``, ``"actuator_ctrlrange"``), to perturb the
        plant run by run; the controllers keep the nominal model of ``params`` (a plant-model mismatch). Fields
        that MuJoCo derives constants from are followed by ``mj_setConst`` at the next :meth:`run`."""
        self._varied = True
        return self.batch.expand(field)

    def initial_states(self, tilt_deg=None, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(qpos (k, nq), qvel (k, nv)) at rest tilted by ``tilt_deg`` as the robot's ``tilt_meaning`` says: one
        angle (or None, the controller's start) for each of the n runs, or a (k,) array of angles."""
        tilts = np.asarray(self.robot.start_tilt_deg(self.sim.controller_name) if tilt_deg is None else tilt_deg,
                           float)
        tilts = np.broadcast_to(tilts, (self.n,)) if tilts.ndim == 0 else tilts
        states = [self.sim.initial_state(float(a), seed=seed) for a in tilts]
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def _tilts_deg(self, qpos: np.ndarray) -> np.ndarray:
        """Every run's tilt [deg]: the robots' tilt functions are elementwise, so one call on the transpose."""
        return np.degrees(np.broadcast_to(self.tilt_rad(qpos.T), (len(qpos),)))

    def run(self, duration: float | None = None, *, tilt_deg=None, states=None, seed: int = 0,
            record: bool = False) -> FleetResult:
        """Run every member for ``duration`` s (default the robot's) from ``states`` = (qpos (n, nq), qvel (n, nv))
        or at rest from ``tilt_deg`` (scalar or (n,)); see :class:`FleetResult`."""
        import time

        duration = self.robot.default_duration_s if duration is None else duration
        if not (math.isfinite(duration) and duration > 0):
            raise ParamError(f"duration {duration}: must be a finite number of seconds > 0")
        qpos0, qvel0 = self.initial_states(tilt_deg, seed) if states is None else (np.asarray(s, float)
                                                                                   for s in states)
        m, n, b = self.model, self.n, self.batch
        ticks = int(round(duration / m.opt.timestep)) // self.steps_per_tick
        period = self.steps_per_tick * m.opt.timestep
        if self._varied:
            b.set_const()
        b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        qpos, qvel, ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        qpos[:], qvel[:] = qpos0, qvel0
        ctrl[:] = 0.0
        wheel_speed = _wheel_speed_of(m)
        stage = mujoco.mjtStage.mjSTAGE_NONE if wheel_speed is not None else mujoco.mjtStage.mjSTAGE_VEL
        b.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
        speeds = b.bind("actuator_velocity")  # with stage VEL, current after every step

        def speed_of(runs, v):
            return wheel_speed(v) if wheel_speed is not None else speeds[runs]
        qfrc = b.bind("qfrc_applied") if self.passive is not None else None
        self.law.reset(n)

        tilt0 = self._tilts_deg(qpos)
        band = np.maximum(0.02 * np.abs(tilt0), 0.1)
        max_tilt, last_outside = tilt0.copy(), np.where(tilt0 > band, 0, -1)
        max_tau, max_speed = np.zeros(n), np.abs(speed_of(np.arange(n), qvel)).max(axis=1)
        diverged, t_div = np.zeros(n, bool), np.full(n, np.nan)
        limit = self.params.simulation.divergence_tilt_deg
        final_tilt = tilt0.copy()
        traj_q = np.empty((n, ticks + 1, m.nq)) if record else None
        traj_v = np.empty((n, ticks + 1, m.nv)) if record else None
        active = everyone = np.arange(n)
        wall0 = time.perf_counter()
        for k in range(ticks + 1):
            rows = slice(None) if len(active) == n else active  # a view, not a copy, while all run
            q, v = qpos[rows], qvel[rows]
            if record:
                traj_q[active, k], traj_v[active, k] = q, v
            tilt = self._tilts_deg(q)
            final_tilt[active] = tilt
            max_tilt[active] = np.maximum(max_tilt[active], tilt)
            last_outside[active] = np.where(tilt > band[active], k, last_outside[active])
            fell = (tilt > limit) | ~np.isfinite(q).all(axis=1) | ~np.isfinite(v).all(axis=1)
            if fell.any():
                diverged[active[fell]], t_div[active[fell]] = True, k * period
                active = active[~fell]
                if record:  # a stopped run's rows repeat where it stopped
                    for r in np.nonzero(diverged)[0]:
                        traj_q[r, k:], traj_v[r, k:] = qpos[r], qvel[r]
                rows = active
                q, v = qpos[rows], qvel[rows]
            if k == ticks or len(active) == 0:
                break
            tau = limit_torques(self.limits, self.law(k * period, q, v, active), speed_of(rows, v))
            ctrl[rows] = tau
            max_tau[rows] = np.maximum(max_tau[rows], np.abs(tau).max(axis=1))
            if qfrc is not None:  # held over the tick (the single path evaluates them at every RK4 stage)
                f = np.zeros((len(active), m.nv))
                self.passive(q.T, v.T, f.T)
                qfrc[rows] = f
            b.step(None if len(active) == n else active, nstep=self.steps_per_tick, stage=stage)
            max_speed[rows] = np.maximum(max_speed[rows], np.abs(speed_of(rows, qvel[rows])).max(axis=1))
        wall = time.perf_counter() - wall0
        settle = np.where(last_outside < 0, 0.0, (last_outside + 1) * period)
        settle = np.where(diverged | (last_outside == ticks), np.nan, settle)
        return FleetResult(
            t_end=ticks * period, initial_tilt_deg=tilt0, final_tilt_deg=final_tilt, max_tilt_deg=max_tilt,
            settling_band_deg=band, settling_time_s=settle, diverged=diverged, divergence_time_s=t_div,
            max_abs_torque_Nm=max_tau, max_abs_wheel_speed_rad_s=max_speed,
            final_wheel_speed_rad_s=np.array(speed_of(everyone, qvel)),
            qpos=qpos.copy(), qvel=qvel.copy(), wall_time_s=wall, trajectory_qpos=traj_q, trajectory_qvel=traj_v)
