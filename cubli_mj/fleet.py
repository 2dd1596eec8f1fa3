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
import types
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Callable, Sequence

import mujoco
import mujoco.batch
import numpy as np

from cubli_mj.params import ParamError, Params
from cubli_mj.sim import make
from cubli_mj.simulation import control_callback


class Elementwise:
    """A batched law from a controller written elementwise: it is called once per tick with the transposed
    states of every run (those that stopped too: their rows are frozen, their torques unused), so that each of
    its variables is an array with one entry per run and its state, if it keeps any, stays aligned with the
    runs."""

    every_run = True

    def __init__(self, controller):
        if not getattr(controller, "elementwise", False):
            raise ValueError(f"{type(controller).__name__} is not written elementwise; use OnePerRun")
        self.controller = controller
        self.name = getattr(controller, "name", type(controller).__name__)

    def reset(self, n: int) -> None:
        self.controller.reset()

    def __call__(self, t: float, qpos: np.ndarray, qvel: np.ndarray, runs: np.ndarray) -> np.ndarray:
        tau = self.controller(t, qpos.T, qvel.T)  # one entry per motor, an array over the runs (or one number)
        try:
            columns = np.array(tau, dtype=float)
        except ValueError:  # some entries are one number for every run
            columns = None
        if columns is None or columns.shape != (len(tau), len(runs)):
            columns = np.empty((len(tau), len(runs)))
            for k, column in enumerate(tau):
                columns[k] = column
        return columns.T


class OnePerRun:
    """A batched law from any controller: ``make_controller(run)`` builds run ``run``'s instance (controllers may
    keep state), each called with its run's state as lists of floats, as in the control callback; only the
    runs still going are called."""

    every_run = False

    def __init__(self, make_controller: Callable[[int], object], name: str):
        self.make_controller, self.name = make_controller, name
        self.controllers: list = []

    def reset(self, n: int) -> None:
        self.controllers = [self.make_controller(run) for run in range(n)]
        for c in self.controllers:
            c.reset()

    def __call__(self, t: float, qpos: np.ndarray, qvel: np.ndarray, runs: np.ndarray) -> np.ndarray:
        return np.array([self.controllers[r](t, q.tolist(), v.tolist()) for r, q, v in zip(runs, qpos, qvel)],
                        dtype=float).reshape(len(runs), -1)


def _is_cached_property(cls, name: str) -> bool:
    import functools

    return isinstance(getattr(cls, name, None), functools.cached_property)


def stack(values: Sequence, where: str = "controller"):
    """One object standing for ``values``, one object per run, all of one kind: the parts equal in every run are
    kept as they are, numbers that differ become (n,) arrays (so an elementwise law built n times with different
    gains or nominal models runs as one law over the fleet's runs, in run order), and anything else that differs
    (a gain matrix too) is refused with a ParamError naming it."""
    first = values[0]
    if all(v is first for v in values):
        return first
    if isinstance(first, (bool, str, type(None))):
        if all(v == first for v in values):
            return first
    elif isinstance(first, (int, float)) and all(isinstance(v, (int, float)) for v in values):
        numbers = np.array(values, float)
        return first if (numbers == numbers[0]).all() else numbers
    elif isinstance(first, np.ndarray):  # (a law may use it as a matrix: no run axis can be added safely)
        if all(np.array_equal(v, first) for v in values):
            return first
    elif isinstance(first, (tuple, list)) and len({len(v) for v in values}) == 1:
        items = [stack(list(column), f"{where}[{k}]") for k, column in enumerate(zip(*values))]
        if all(a is b for a, b in zip(items, first)):
            return first
        return type(first)(*items) if hasattr(first, "_fields") else type(first)(items)
    elif isinstance(first, types.MethodType) and all(isinstance(v, types.MethodType) and v.__func__ is first.__func__
                                                     for v in values):  # a method of each run's own object
        return types.MethodType(first.__func__, stack([v.__self__ for v in values], f"{where}.__self__"))
    elif hasattr(first, "__dict__") and all(type(v) is type(first) for v in values):
        stacked = object.__new__(type(first))
        for key, value in vars(first).items():
            if not all(key in vars(v) for v in values) and _is_cached_property(type(first), key):
                continue  # computed on some runs' objects only: the stacked one computes its own when asked
            object.__setattr__(stacked, key, stack([vars(v)[key] for v in values], f"{where}.{key}"))
        return stacked
    elif callable(first) and all(v == first for v in values):
        return first
    raise ParamError(f"{where} differs between the runs ({first!r}, ...): only numbers may vary run by run")


@dataclass(frozen=True)
class _RunLimits:
    """Motor limits that differ run by run: (n, 1) columns, broadcast over the motors."""

    torque_limit: np.ndarray
    no_load_speed: np.ndarray

    def of(self, rows) -> "_RunLimits":
        return _RunLimits(self.torque_limit[rows], self.no_load_speed[rows])


def limit_torques(limits, tau: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """:meth:`cubli_mj.simulation.MotorLimits.apply` for every run at once: |tau| <= torque_limit, and in the
    direction that accelerates a wheel the torque falls linearly to zero at the no-load speed."""
    # Where no torque reaches the limit of the fastest wheel, nothing is limited: each motor's limit is at least
    # that one's (the rounded operations are monotonic), so the torques pass unchanged, as the clip below would
    # leave them (a NaN fails the test and goes the long way).
    lowest, slowest = limits.torque_limit, limits.no_load_speed  # (floats, or (n, 1) columns of them)
    lowest = lowest if isinstance(lowest, float) else float(np.min(lowest))
    slowest = slowest if isinstance(slowest, float) else float(np.min(slowest))
    if np.abs(tau).max(initial=0.0) <= lowest * max(0.0, 1.0 - np.abs(speed).max(initial=0.0) / slowest):
        return tau
    hi = np.where(tau * speed > 0.0,
                  limits.torque_limit * np.maximum(0.0, 1.0 - np.abs(speed) / limits.no_load_speed),
                  limits.torque_limit)
    return np.clip(tau, -hi, hi)


def _raise_to(highest: np.ndarray, rows, values: np.ndarray) -> None:
    """``highest[rows] = max(highest[rows], values)``, in place while every run goes on (``rows`` a slice)."""
    if isinstance(rows, slice):
        np.maximum(highest, values, out=highest)
    else:
        highest[rows] = np.maximum(highest[rows], values)


def _run_major(trajectory: np.ndarray | None) -> np.ndarray | None:
    """The (run, tick, ...) view of a trajectory kept (tick, run, ...)."""
    return None if trajectory is None else np.swapaxes(trajectory, 0, 1)


def _finite_rows(q: np.ndarray, v: np.ndarray) -> np.ndarray | None:
    """Which runs' states are finite; None if all are (their sum is: one pass over each array instead of a
    reduction per run, the rows checked one by one only when a value is not finite or the sum overflows)."""
    if math.isfinite(q.sum() + v.sum()):
        return None
    return np.isfinite(q).all(axis=1) & np.isfinite(v).all(axis=1)


class FleetDisturbances:
    """Every run's pushes and motor offsets (:mod:`cubli_mj.disturbances`) as flat arrays, one row per
    disturbance with the run it belongs to, so that a tick costs a few array operations whatever their number.

    Applied as on the single path: a motor offset is added to the controller's request at the control ticks in
    its window (before the motor limits); a push's wrench is set in ``xfrc_applied`` at the start of every
    physics step whose start time (each run's own ``time``) is in its window and held over the step.
    """

    def __init__(self, model, per_run: Sequence, main_body: str):
        from cubli_mj.disturbances import AppliedDisturbances

        offsets, pushes = [], []
        for run, disturbances in enumerate(per_run):
            if not disturbances:
                continue
            if disturbances.sensor is not None:
                raise ParamError("a sensor offset is not supported in a fleet; misalign the IMU in the parameters "
                                 "(sensors.gyro_misalignment_deg) or run it on the single path")
            applied = AppliedDisturbances(model, disturbances, main_body)  # validates bodies and motor counts
            offsets += [(run, o.t_start, o.t_start + o.duration, o.torque) for o in applied.motor_offsets]
            pushes += [(run, body, p.t_start, p.t_start + p.duration, (*p.force, *p.torque))
                       for body, p in applied.pushes]
        self.offset_run = np.array([o[0] for o in offsets], int)
        self.offset_window = np.array([o[1:3] for o in offsets], float).reshape(-1, 2)
        self.offset_torque = np.array([o[3] for o in offsets], float).reshape(-1, model.nu)
        self.push_run = np.array([p[0] for p in pushes], int)
        self.push_body = np.array([p[1] for p in pushes], int)
        self.push_window = np.array([p[2:4] for p in pushes], float).reshape(-1, 2)
        self.push_wrench = np.array([p[4] for p in pushes], float).reshape(-1, 6)
        self.pushed_bodies = np.unique(self.push_body)
        self.n, self.nu = len(per_run), model.nu

    @property
    def pushes(self) -> bool:
        return len(self.push_run) > 0

    def add_motor_offsets(self, t: float, tau: np.ndarray, rows) -> None:
        """Add, in place, the offsets active at ``t`` to the requests ``tau`` (k, nu) of the runs ``rows`` (two
        offsets active at once on one run are summed before they are added: the last bit may differ from the
        single path's one after the other)."""
        if not len(self.offset_run):
            return
        on = (self.offset_window[:, 0] <= t) & (t < self.offset_window[:, 1])
        if on.any():
            extra = np.zeros((self.n, self.nu))
            np.add.at(extra, self.offset_run[on], self.offset_torque[on])
            tau += extra[rows]

    def apply_pushes(self, time: np.ndarray, xfrc: np.ndarray) -> None:
        """Set every run's pushed rows of ``xfrc`` (n, nbody, 6) to the sum of its pushes active at its ``time``."""
        xfrc[:, self.pushed_bodies] = 0.0
        on = (self.push_window[:, 0] <= time[self.push_run]) & (time[self.push_run] < self.push_window[:, 1])
        np.add.at(xfrc, (self.push_run[on], self.push_body[on]), self.push_wrench[on])

    def push_edge_within(self, t0: float, t1: float) -> bool:
        """Whether a push starts or ends in (t0, t1] (a tick over which pushes must be stepped one step at a
        time), with a margin for the rounding of the accumulated time."""
        edges = self.push_window.ravel()
        return bool(((edges > t0 - 1e-9) & (edges <= t1 + 1e-9)).any())


@dataclass
class FleetResult:
    """Per-run results of :meth:`Fleet.run`, one entry (row) per run, all at the control ticks.

    ``recovered``: did not diverge and ended within the settling band; ``settling_time_s``: the earliest tick
    after which the tilt stays within ``settling_band_deg`` = max(2 % of the initial tilt, 0.1 deg), NaN if it
    never does; ``diverged``, ``divergence_time_s`` (NaN if it did not, or if only MuJoCo's warnings say so) and
    ``divergence_reason`` ("" or why: the tilt limit, a non-finite state, MuJoCo warnings, as the single path
    says); tilts [deg], applied torques [N m], wheel speeds [rad/s]; ``qpos``/``qvel`` the final states (of a
    diverged run: where it stopped). With ``record`` (True, or some of "qpos", "qvel", "ctrl", "tilt"),
    ``trajectory_qpos`` (N, ticks + 1, nq), ``trajectory_qvel``, ``trajectory_ctrl`` (N, ticks, nu: the torques
    applied over each tick; zero after a run stopped) and ``trajectory_tilt_deg`` (N, ticks + 1). ``wall_time_s``
    is the run's, ``stepping_time_s`` the part of it inside MuJoCo's ``Batch.step`` calls (``python_time_s`` the
    rest: the laws, limits and metrics, while MuJoCo's threads wait), ``cpu_time_s`` the CPU time of the process
    over the run (every thread's: what the run cost the machine, whatever else is running).
    """

    t_end: float
    initial_tilt_deg: np.ndarray
    final_tilt_deg: np.ndarray
    max_tilt_deg: np.ndarray
    settling_band_deg: np.ndarray
    settling_time_s: np.ndarray
    diverged: np.ndarray
    divergence_time_s: np.ndarray
    divergence_reason: np.ndarray
    max_abs_torque_Nm: np.ndarray
    max_abs_wheel_speed_rad_s: np.ndarray
    final_wheel_speed_rad_s: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    wall_time_s: float
    stepping_time_s: float = math.nan
    cpu_time_s: float = math.nan
    trajectory_qpos: np.ndarray | None = None
    trajectory_qvel: np.ndarray | None = None
    trajectory_ctrl: np.ndarray | None = None
    trajectory_tilt_deg: np.ndarray | None = None

    @property
    def python_time_s(self) -> float:
        return self.wall_time_s - self.stepping_time_s

    @property
    def recovered(self) -> np.ndarray:
        return ~self.diverged & (self.final_tilt_deg <= self.settling_band_deg)


def wheel_speed_of(model) -> Callable | None:
    """``qvel (N, nv) -> (N, nu)`` MuJoCo's actuator_velocity (gear x joint rate) when every actuator drives a
    hinge or a slide directly, so the fleet need not have MuJoCo compute the velocity stage after each step;
    None otherwise (then MuJoCo's own is read)."""
    joint, one_dof = mujoco.mjtTrn.mjTRN_JOINT, (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
    if not all(model.actuator_trntype[a] == joint and int(model.jnt_type[model.actuator_trnid[a, 0]]) in one_dof
               for a in range(model.nu)):  # (int: a numpy integer is never "in" a tuple of MuJoCo's enums)
        return None
    dofs = np.array([model.jnt_dofadr[model.actuator_trnid[a, 0]] for a in range(model.nu)])
    gear = model.actuator_gear[:, 0].copy()
    if (np.diff(dofs) == 1).all():  # the usual layout, the motors' joints in a row: a view of qvel, no copy
        dofs = slice(int(dofs[0]), int(dofs[-1]) + 1)
    if (gear == 1.0).all():
        return lambda qvel: qvel[:, dofs]
    return lambda qvel: gear * qvel[:, dofs]


class Fleet:
    """``n`` runs of a robot under one controller, stepped together (see the module docstring).

    Args:
        robot: a robot name.
        n: the number of runs.
        controller: a controller name (default the robot's first) or a :class:`cubli_mj.Controller` object (a
            new instance is needed per run for stateful ones: pass ``make_controller``, a function returning one).
        params, overrides: as for :func:`cubli_mj.make`; every run's MuJoCo model is built from them (vary it run
            by run with :meth:`per_run`).
        controller_params: one parameter set per run for its controller (gains, its nominal model): a
            plant-model mismatch run by run. An elementwise law is built once per run and the n laws run as one
            (:func:`stack`).
        plant_params: one parameter set per run for its plant: run i steps the MuJoCo model built from it (any
            parameter of the robot's model: masses, inertias, centre of mass, friction) behind its motor limits,
            while the controller keeps ``params`` (or ``controller_params``).
        estimator: as for :func:`cubli_mj.make`: the controllers act on estimates from each run's simulated
            sensors (an estimator with a fleet form: the Cubli's ``complementary``).
        nthread: MuJoCo's threads (0: one per CPU).
    """

    def __init__(self, robot: str, n: int, *, controller=None, make_controller: Callable | None = None,
                 params: Params | None = None, overrides: Sequence[str] = (),
                 controller_params: Sequence[Params] | None = None, plant_params: Sequence[Params] | None = None,
                 estimator: str | None = None, nthread: int = 0):
        if not (isinstance(n, int) and n >= 1):
            raise ParamError(f"fleet size {n!r}: must be a whole number of runs >= 1")
        self.sim = make(robot, controller=controller if make_controller is None else make_controller(),
                        estimator=estimator, params=params, overrides=overrides)
        self.robot, self.params, self.model, self.n = self.sim.robot, self.sim.params, self.sim.model, n
        self.estimating = estimator not in (None, "none")
        if self.estimating:
            from cubli_mj.fleet_estimation import FleetEstimation

            if FleetEstimation.batched_form(self.sim) is None:
                raise ParamError(f"estimator {estimator!r}: the {robot}'s has no form for a fleet (the Cubli's "
                                 "complementary has); run it on the single path (cubli_mj.make)")
        spec_controller = self.sim.controller
        name = self.sim.controller_name
        if controller_params is not None:
            if make_controller is not None or not (isinstance(controller, str) or controller is None):
                raise ParamError("controller_params: give the controller by name (each run's is built from its "
                                 "own parameters)")
            if len(controller_params) != n:
                raise ParamError(f"controller_params: {len(controller_params)} parameter sets for a fleet of {n}")
            if getattr(spec_controller, "elementwise", False):
                laws = [self.robot.make_controller(name, p) for p in controller_params]
                self.law = Elementwise(stack(laws, f"controller {name}"))
            else:
                self.law = OnePerRun(lambda run: self.robot.make_controller(name, controller_params[run]), name)
        elif make_controller is not None:
            self.law = OnePerRun(lambda run: make_controller(), name)
        elif getattr(spec_controller, "elementwise", False):
            self.law = Elementwise(spec_controller)
        elif isinstance(controller, str) or controller is None:
            self.law = OnePerRun(lambda run: self.robot.make_controller(name, self.params), name)
        else:
            raise ParamError(f"controller {type(controller).__name__}: a fleet needs one instance per run unless "
                             "the law is elementwise; pass make_controller=<a function returning a new one>")
        self.limits = self.robot.motor_limits(self.params)
        self.passive = self.robot.passive_forces(self.params)
        # a constraint the model's runs need at every dynamics evaluation (the Kugle's exact omniwheels): MuJoCo's
        # threads call it as the control callback while the batch steps, so it must be native code
        constraint = self.sim.simulation.constraint
        self.native_constraint = getattr(constraint, "native", None)
        if constraint is not None and self.native_constraint is None:
            raise ParamError(f"the {robot}'s model ({self.params.model.variant!r}) needs its compiled constraint in a "
                             "fleet, and this machine has no C compiler (run it on the single path, cubli_mj.make)")
        self.tilt_rad = self.robot.tilt_function(self.params)
        self.wheel_speed = wheel_speed_of(self.model)
        # the stages MuJoCo computes after each tick's steps: the velocity stage only when the fleet reads a field of
        # it (MuJoCo's actuator velocities, or the sensors of an estimator)
        self.stage = mujoco.mjtStage.mjSTAGE_NONE if self.wheel_speed is not None and not self.estimating else \
            mujoco.mjtStage.mjSTAGE_VEL
        # One MjData per run (persistent) only when the next step can resume from that velocity stage; otherwise each
        # of MuJoCo's threads loads a run's state row into its own MjData, steps it and saves it back, so that a tick
        # over every run touches the small state rows instead of a whole MjData per run. Both give the same bits
        # (the state row is MuJoCo's whole integration state); the shared MjData keeps the caches warm.
        self.batch = mujoco.batch.Batch(self.model, n, nthread, self.stage != mujoco.mjtStage.mjSTAGE_NONE)
        self._varied = False
        if plant_params is not None:
            self._set_plants(plant_params)
        self.steps_per_tick = round(1.0 / (self.params.controller.rate_hz * self.model.opt.timestep))

    _run_limits = None

    def _set_plants(self, plant_params: Sequence[Params]) -> None:
        """Run i on the MuJoCo model built from ``plant_params[i]`` behind that plant's motor limits (compiled once
        per distinct parameter set; ``Batch.set_models``)."""
        if len(plant_params) != self.n:
            raise ParamError(f"plant_params: {len(plant_params)} parameter sets for a fleet of {self.n}")
        if self.passive is not None:
            raise ParamError(f"plant_params: the {self.robot.name}'s passive forces (parameters "
                             f"{self.params.source}) are evaluated from one parameter set; vary the plant with "
                             "per_run instead")
        built: dict[int, mujoco.MjModel] = {}
        models = [built.setdefault(id(p), self.robot.build_model(p, with_sensors=self.estimating))
                  for p in plant_params]
        layout = (self.model.nq, self.model.nv, self.model.nu, self.model.nbody)
        for p, m in zip(plant_params, models):
            if (m.nq, m.nv, m.nu, m.nbody) != layout:
                raise ParamError(f"plant_params ({p.source}): its model's layout differs from the fleet's "
                                 "(another variant of the robot?); every run's model must have the same joints")
        self._plant_models = models  # kept alive while the batch runs on them
        self.batch.set_models(models)
        limits = [self.robot.motor_limits(p) for p in plant_params]
        self._run_limits = _RunLimits(np.array([[lim.torque_limit] for lim in limits]),
                                      np.array([[lim.no_load_speed] for lim in limits]))

    def per_run(self, field: str) -> np.ndarray:
        """The live (n, ...) per-run values of the MuJoCo model field ``field`` (e.g. ``"body_mass"``,
        ``"body_inertia"``, ``"body_ipos"``, ``"dof_frictionloss"``, ``"actuator_ctrlrange"``), to perturb the
        plant run by run; the controllers keep the nominal model of ``params`` (a plant-model mismatch). Fields
        that MuJoCo derives constants from are followed by ``mj_setConst`` at the next :meth:`run`."""
        if self._run_limits is not None:
            raise ParamError("per_run: this fleet runs a model per run (plant_params); vary those parameters instead")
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

    def _disturbances(self, disturbances) -> FleetDisturbances | None:
        """None, one :class:`cubli_mj.disturbances.Disturbances` for every run, or a sequence of n (each None or
        one), as flat arrays."""
        if not disturbances:
            return None
        per_run = [disturbances] * self.n if not isinstance(disturbances, Sequence) else list(disturbances)
        if len(per_run) != self.n:
            raise ParamError(f"disturbances: {len(per_run)} given for a fleet of {self.n} runs; give one for "
                             "every run, or one for all")
        batched = FleetDisturbances(self.model, per_run, self.robot.main_body)
        return batched if len(batched.offset_run) or batched.pushes else None

    def run(self, duration: float | None = None, *, tilt_deg=None, states=None, seed: int = 0, seeds=None,
            disturbances=None, record: bool | Sequence[str] = False) -> FleetResult:
        """Run every member for ``duration`` s (default the robot's) from ``states`` = (qpos (n, nq), qvel (n, nv))
        or at rest from ``tilt_deg`` (scalar or (n,)), with ``disturbances`` (None, one
        :class:`cubli_mj.disturbances.Disturbances` for all, or one per run: pushes and motor offsets); see
        :class:`FleetResult`. With an estimator, run r's sensor noise is drawn from ``seeds[r]`` (default ``seed +
        r``) as a single run's with that seed."""
        import time

        duration = self.robot.default_duration_s if duration is None else duration
        if not (math.isfinite(duration) and duration > 0):
            raise ParamError(f"duration {duration}: must be a finite number of seconds > 0")
        qpos0, qvel0 = self.initial_states(tilt_deg, seed) if states is None else (np.asarray(s, float)
                                                                                   for s in states)
        if qpos0.shape != (self.n, self.model.nq) or qvel0.shape != (self.n, self.model.nv):
            raise ParamError(f"states: qpos {qpos0.shape} and qvel {qvel0.shape} given; a fleet of {self.n} runs "
                             f"needs ({self.n}, {self.model.nq}) and ({self.n}, {self.model.nv})")
        shocks = self._disturbances(disturbances)
        m, n, b = self.model, self.n, self.batch
        h, per_tick = m.opt.timestep, self.steps_per_tick
        ticks = int(round(duration / h)) // per_tick
        period = per_tick * h
        if self._varied:
            b.set_const()
        b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        qpos, qvel, ctrl, clock = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl"), b.bind("time")
        qpos[:], qvel[:] = qpos0, qvel0
        ctrl[:] = 0.0
        wheel_speed, stage = self.wheel_speed, self.stage
        b.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
        estimation = commanded = None
        if self.estimating:
            from cubli_mj.fleet_estimation import FleetEstimation

            estimation = FleetEstimation(self.sim, n, seed + np.arange(n) if seeds is None else seeds)
            estimation.start(b, qpos0)
            commanded = np.zeros((n, m.nu))
        speeds = b.bind("actuator_velocity")  # with stage VEL, current after every step

        def speed_of(runs, v):
            return wheel_speed(v) if wheel_speed is not None else speeds[runs]
        qfrc = b.bind("qfrc_applied") if self.passive is not None else None
        xfrc = b.bind("xfrc_applied") if shocks is not None and shocks.pushes else None
        self.law.reset(n)
        everyone = np.arange(n)

        tilt0 = self._tilts_deg(qpos)
        band = np.maximum(0.02 * np.abs(tilt0), 0.1)
        max_tilt, last_outside = tilt0.copy(), np.where(tilt0 > band, 0, -1)
        # per motor while running, the largest over the motors at the end (one reduction instead of one per tick)
        # (column-major: the layout of the state copies below and of an elementwise law's torques)
        max_tau, max_speed = np.zeros((n, m.nu), order="F"), np.asfortranarray(np.abs(speed_of(everyone, qvel)))
        diverged, t_div = np.zeros(n, bool), np.full(n, np.nan)
        reason = np.full(n, "", dtype=object)
        limit = self.params.simulation.divergence_tilt_deg
        final_tilt = tilt0.copy()
        kept = {"qpos", "qvel", "ctrl", "tilt"} if record is True else set(record or ())
        if kept - {"qpos", "qvel", "ctrl", "tilt"}:
            raise ParamError(f"record {sorted(kept)}: True, or some of qpos, qvel, ctrl, tilt")
        # kept tick-major, so that a tick writes one contiguous block, not a cache line per run; the result has
        # the (run, tick, ...) views
        traj_q = np.empty((ticks + 1, n, m.nq)) if "qpos" in kept else None
        traj_v = np.empty((ticks + 1, n, m.nv)) if "qvel" in kept else None
        traj_u = np.zeros((ticks, n, m.nu)) if "ctrl" in kept else None
        traj_tilt = np.empty((ticks + 1, n)) if "tilt" in kept else None
        active = everyone
        # While every run goes on, a tick reads the batch's state once, into contiguous (nq, n) and (nv, n) copies
        # that the metrics and the law then share: the bound qpos and qvel are strided views of MuJoCo's whole
        # integration state, a cache line per run and field, just written by MuJoCo's threads.
        q_all, v_all = np.empty((m.nq, n)), np.empty((m.nv, n))
        wall0, cpu0, stepping = time.perf_counter(), time.process_time(), 0.0
        with np.errstate(invalid="ignore", over="ignore"), \
                control_callback(self.native_constraint) if self.native_constraint is not None else nullcontext():
            # (errstate: the frozen rows of runs that blew up)
            for k in range(ticks + 1):
                if len(active) == n:
                    rows = slice(None)  # (a slice while every run goes on: views, not copies)
                    np.copyto(q_all, qpos.T)
                    np.copyto(v_all, qvel.T)
                    q, v = q_all.T, v_all.T
                else:
                    rows = active
                    q, v = qpos[rows], qvel[rows]
                if k > 0:  # the wheel speeds the last tick's steps reached (the rows stepped are these)
                    _raise_to(max_speed, rows, np.abs(speed_of(rows, v)))
                if traj_q is not None:
                    traj_q[k, rows] = q
                if traj_v is not None:
                    traj_v[k, rows] = v
                tilt = self._tilts_deg(q)
                if traj_tilt is not None:
                    traj_tilt[k, rows] = tilt
                final_tilt[rows] = tilt  # (rows: a slice while every run goes on, cheaper than active)
                _raise_to(max_tilt, rows, tilt)
                last_outside[rows] = np.where(tilt > band[rows], k, last_outside[rows])
                finite = _finite_rows(q, v)
                fell = tilt > limit if finite is None else ~finite | (tilt > limit)
                if fell.any():
                    stopped = active[fell]
                    diverged[stopped], t_div[stopped] = True, k * period
                    reason[stopped] = f"tilt exceeded the divergence limit ({limit:g} deg)" if finite is None else \
                        np.where(finite[fell], f"tilt exceeded the divergence limit ({limit:g} deg)",
                                 "non-finite state")
                    for r in stopped:  # a stopped run's rows repeat where it stopped
                        if traj_q is not None:
                            traj_q[k:, r] = qpos[r]
                        if traj_v is not None:
                            traj_v[k:, r] = qvel[r]
                        if traj_tilt is not None:
                            traj_tilt[k:, r] = final_tilt[r]
                    active = active[~fell]
                    rows = active
                    q, v = qpos[rows], qvel[rows]
                if k == ticks or len(active) == 0:
                    break
                t = float(clock[active[0]])  # MuJoCo's accumulated time, as the single path's d.time (not k * period)
                seen_q, seen_v = q, v
                if estimation is not None:  # what the controller acts on: the estimate, not the true state
                    seen_q, seen_v = estimation.estimate(t, b, active, commanded[active])
                if self.law.every_run:
                    if estimation is not None:
                        every_q, every_v = qpos.copy(), qvel.copy()
                        every_q[active], every_v[active] = seen_q, seen_v
                        tau = self.law(t, every_q, every_v, everyone)[rows]
                    elif isinstance(rows, slice):
                        tau = self.law(t, q, v, everyone)
                    else:
                        tau = self.law(t, qpos, qvel, everyone)[rows]
                else:
                    tau = self.law(t, seen_q, seen_v, active)
                if estimation is not None:  # what firmware knows it commanded: the request within the torque limit
                    most = self.limits.torque_limit if self._run_limits is None else \
                        self._run_limits.torque_limit[active]
                    commanded[active] = np.clip(tau, -most, most)
                if shocks is not None:
                    shocks.add_motor_offsets(t, tau, active)
                tau = limit_torques(self.limits if self._run_limits is None else self._run_limits.of(rows), tau,
                                    speed_of(rows, v))
                ctrl[rows] = tau
                if traj_u is not None:
                    traj_u[k, rows] = tau
                _raise_to(max_tau, rows, np.abs(tau))
                if qfrc is not None:  # held over the tick (the single path evaluates them at every RK4 stage)
                    f = np.zeros((len(active), m.nv))
                    self.passive(q.T, v.T, f.T)
                    qfrc[rows] = f
                ids = None if len(active) == n else active
                stepping_from = time.perf_counter()
                if xfrc is None or (per_tick > 1 and not shocks.push_edge_within(t, t + period)):
                    if xfrc is not None:
                        shocks.apply_pushes(clock, xfrc)
                    b.step(ids, nstep=per_tick, stage=stage)
                else:  # a push begins or ends in this tick: set the pushes at every physics step
                    for _ in range(per_tick):
                        shocks.apply_pushes(clock, xfrc)
                        b.step(ids, nstep=1, stage=stage)
                stepping += time.perf_counter() - stepping_from
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        self._warned(diverged, reason)
        settle = np.where(last_outside < 0, 0.0, (last_outside + 1) * period)
        settle = np.where(diverged | (last_outside == ticks), np.nan, settle)
        return FleetResult(
            t_end=ticks * period, initial_tilt_deg=tilt0, final_tilt_deg=final_tilt, max_tilt_deg=max_tilt,
            settling_band_deg=band, settling_time_s=settle, diverged=diverged, divergence_time_s=t_div,
            divergence_reason=reason, max_abs_torque_Nm=max_tau.max(axis=1),
            max_abs_wheel_speed_rad_s=max_speed.max(axis=1),
            final_wheel_speed_rad_s=np.array(speed_of(everyone, qvel)), qpos=qpos.copy(), qvel=qvel.copy(),
            wall_time_s=wall, stepping_time_s=stepping, cpu_time_s=cpu,
            trajectory_qpos=_run_major(traj_q), trajectory_qvel=_run_major(traj_v),
            trajectory_ctrl=_run_major(traj_u), trajectory_tilt_deg=_run_major(traj_tilt))

    def _warned(self, diverged: np.ndarray, reason: np.ndarray) -> None:
        """Mark, as the single path does, the runs MuJoCo warned about as diverged (an unstable acceleration makes
        MuJoCo reset a run to the model's default state, which would otherwise look like a recovery)."""
        counts = self.batch.warning[:, :, 1]
        for r in np.nonzero(counts.any(axis=1) & ~diverged)[0]:
            named = {mujoco.mjtWarning(i).name: int(c) for i, c in enumerate(counts[r]) if c}
            diverged[r], reason[r] = True, f"MuJoCo warnings {named}"
