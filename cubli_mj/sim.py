"""The one run path: :func:`make` builds a :class:`Sim` (parameters, plant, compiled model, controller), and
:meth:`Sim.run` returns a :class:`cubli_mj.run.Run`. ``cubli-mj simulate``, ``bench``, the experiments and users
all go through here.

    >>> import cubli_mj
    >>> sim = cubli_mj.make("cubli", controller="nonlinear")
    >>> run = sim.run(2.0, tilt_deg=10.0)
    >>> run.summary["final_tilt_deg"] < 1.0
    True
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from cubli_mj.params import ParamError, Params, parse_override
from cubli_mj.robots import get_robot
from cubli_mj.run import Run, TrajectorySpool, add_run_details, controller_name, summarize


def resolve_params(robot, params: Params | str | Path | Mapping | None, overrides: Sequence[str] = ()) -> Params:
    """``params`` as a validated parameter set of ``robot``: None (the shipped ``models/<robot>.toml``), a path
    to a TOML file (its optional keys default to the shipped file's), a ``{section: {key: value}}`` mapping
    (changes to the shipped values) or a :class:`Params`; then the ``--set`` style ``overrides``."""
    if isinstance(params, Params):
        if params.robot != robot.name:
            raise ParamError(f"params are the {params.robot}'s, not the {robot.name}'s")
        if not overrides:
            return params
        return params.with_overrides(dict(parse_override(o) for o in overrides), overrides)
    return robot.load_params(params, overrides)


def _check_controller_object(controller) -> None:
    if not (callable(controller) and callable(getattr(controller, "reset", None))):
        raise ParamError(f"controller {controller!r}: expected a controller name or an object with reset() and "
                         "__call__(t, qpos, qvel) -> torques (the cubli_mj.Controller protocol)")


def make(robot: str, *, controller=None, estimator: str | None = None,
         params: Params | str | Path | Mapping | None = None, overrides: Sequence[str] = ()) -> "Sim":
    """A simulation of ``robot`` ready to run.

    Args:
        robot: a robot name (``cubli_mj.list_robots()``).
        controller: a controller name (``cubli_mj.list_controllers(robot)``; default the robot's first), or an
            object with ``reset()`` and ``__call__(t, qpos, qvel) -> torques`` (the :class:`cubli_mj.Controller`
            protocol: time [s], the robot's qpos and qvel as lists of floats, motor torques [N m]). It runs in
            MuJoCo's control callback at ``controller.rate_hz`` with a zero-order hold, behind the motors' torque
            and speed limits, like a shipped one.
        estimator: None (the controller sees the true state) or an estimator name: the controller then acts on
            its estimate from the robot's simulated sensors.
        params: None (``models/<robot>.toml``), a TOML file path, a ``{section: {key: value}}`` dict (keys left
            out take the shipped file's values where they are optional) or a :class:`cubli_mj.params.Params`.
        overrides: ``"section.key=value"`` strings applied on top (as ``--set``), in the file's units.

    Returns:
        A :class:`Sim`. Raises :class:`cubli_mj.params.ParamError` (a one-line message naming the file, key or
        value) on bad input.
    """
    spec = get_robot(robot)
    resolved = resolve_params(spec, params, overrides)
    if controller is None or isinstance(controller, str):
        name = spec.controllers[0] if controller is None else controller
        resolved = spec.params_for_controller(name, resolved)
        ctrl = spec.make_controller(name, resolved)
    else:
        _check_controller_object(controller)
        ctrl = controller
    return Sim(spec, resolved, ctrl, "none" if estimator in (None, "none") else estimator)


class Sim:
    """A robot's simulation: its parameters (``params``), plant constants (``plant``, derived once), compiled
    MuJoCo model (``model``, ``data``), controller and estimator. Build it with :func:`make`.

    :meth:`run` simulates from a start and returns a :class:`cubli_mj.run.Run`; for a loop of your own,
    :meth:`reset` then :meth:`step`, reading :attr:`state` (and ``sim.data`` for anything MuJoCo computes).
    """

    def __init__(self, robot, params: Params, controller, estimator: str = "none"):
        self.robot, self.params, self.controller, self.estimator = robot, params, controller, estimator
        self.plant = robot.plant(params)
        self.simulation = robot.make_simulation(params, controller, estimator)
        self.tilt_rad = robot.tilt_function(params)

    @property
    def model(self):
        """The compiled ``mujoco.MjModel``."""
        return self.simulation.model

    @property
    def data(self):
        """The live ``mujoco.MjData`` (the state :meth:`step` advances)."""
        return self.simulation.data

    @property
    def controller_name(self) -> str:
        return controller_name(self.controller)

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the current (qpos, qvel), in the robot's layout (``sim.robot.qpos_labels``)."""
        return self.data.qpos.copy(), self.data.qvel.copy()

    @property
    def time(self) -> float:
        """The simulated time [s]."""
        return float(self.data.time)

    def initial_state(self, tilt_deg: float | None = None, state=None, seed: int = 0):
        """The (qpos, qvel) a run starts from: ``state`` as given, or at rest tilted by ``tilt_deg`` [deg] as
        the robot's ``tilt_meaning`` says (default: the controller's start, ``robot.start_tilt_deg``)."""
        if state is not None:
            if tilt_deg is not None:
                raise ParamError("give the initial state or the tilt, not both")
            qpos, qvel = (np.asarray(v, dtype=float) for v in state)
            m = self.model
            if qpos.shape != (m.nq,) or qvel.shape != (m.nv,):
                raise ParamError(f"state: expected qpos ({m.nq},) and qvel ({m.nv},), got {qpos.shape} and "
                                 f"{qvel.shape}")
            return qpos, qvel
        tilt = self.robot.start_tilt_deg(self.controller_name) if tilt_deg is None else tilt_deg
        if not math.isfinite(tilt):
            raise ParamError(f"--tilt {tilt}: must be a finite angle in degrees")
        if abs(tilt) >= self.robot.tilt_range_deg:
            raise ParamError(f"--tilt {tilt:g}: the {self.robot.name}'s start ({self.robot.tilt_meaning}) is "
                             f"meaningful within +-{self.robot.tilt_range_deg:g} deg only (beyond, it wraps round)")
        qpos, qvel = self.robot.initial_state(self.params, tilt, np.random.default_rng(seed))
        limit = self.params.simulation.divergence_tilt_deg
        start = math.degrees(self.tilt_rad(qpos))
        if start >= limit:
            raise ParamError(f"--tilt {tilt:g}: starts {start:.1f} deg from upright, beyond "
                             f"simulation.divergence_tilt_deg = {limit:g}")
        return qpos, qvel

    def _start(self, tilt_deg, state, seed: int, disturbances):
        """Put the robot at the start of a run, with the run's disturbances and sensor-noise seed."""
        qpos, qvel = self.initial_state(tilt_deg, state, seed)
        self.robot.apply_disturbances(self.simulation, disturbances)
        if self.simulation.sensors is not None:
            self.simulation.sensors.seed = seed
        self.simulation.set_state(qpos, qvel)
        return qpos, qvel

    def reset(self, tilt_deg: float | None = None, *, state=None, seed: int = 0, disturbances=None):
        """Put the robot at its start (as :meth:`run` does) and reset the controller, sensors and estimator, for
        :meth:`step`; returns the state (qpos, qvel)."""
        self._start(tilt_deg, state, seed, disturbances)
        self.simulation.start()
        return self.state

    def step(self, n: int = 1):
        """Advance ``n`` physics steps (``params.simulation.timestep`` each) with the controller in the control
        callback; returns the state (qpos, qvel)."""
        if not (isinstance(n, int) and n >= 1):
            raise ParamError(f"step(n={n!r}): n must be a whole number of physics steps >= 1")
        self.simulation.step(n)
        return self.state

    def run(self, duration: float | None = None, *, tilt_deg: float | None = None, state=None, seed: int = 0,
            disturbances=None, progress: bool = False, record_to: str | Path | None = None) -> Run:
        """Simulate from a start and summarize.

        Args:
            duration: simulated time [s] (default the robot's, ``robot.default_duration_s``).
            tilt_deg: start at rest tilted by this angle [deg] (the robot's ``tilt_meaning``; default the
                controller's start). Or ``state``: the initial (qpos, qvel).
            seed: seed of the run's random generator (the sensor noise); same seed, same run.
            disturbances: a :class:`cubli_mj.disturbances.Disturbances` (pushes, motor and sensor offsets).
            progress: a progress bar on stderr for runs longer than 2 s (when it is a terminal).
            record_to: a directory to stream the trajectory into as it is simulated (raw arrays, see
                :class:`cubli_mj.run.TrajectorySpool`), so that memory stays flat however long the run;
                ``Run.save`` then streams it into its files. Without it the trajectory is kept in memory.

        Returns:
            A :class:`cubli_mj.run.Run`; ``run.summary["diverged"]`` says whether the robot fell.
        """
        duration = self.robot.default_duration_s if duration is None else duration
        if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
            raise ParamError(f"--duration {duration}: must be a finite number of seconds > 0")
        qpos, _ = self._start(tilt_deg, state, seed, disturbances)
        tilt_sink = None
        if record_to is None:
            traj = self.simulation.run(duration, progress=progress)
        else:
            traj = TrajectorySpool(Path(record_to))
            traj.finish(self.simulation.run(duration, progress=progress, sink=traj))
            tilt_sink = traj.series_writer("tilt_deg")
        if state is not None:  # the summary's requested tilt: the start's, when a state was given
            requested_tilt = math.degrees(self.tilt_rad(qpos))
        else:
            requested_tilt = self.robot.start_tilt_deg(self.controller_name) if tilt_deg is None else tilt_deg
        summary = summarize(self.robot, self.params, self.model, self.controller, traj, duration, requested_tilt,
                            seed, self.tilt_rad, tilt_sink=tilt_sink)
        add_run_details(self.robot, summary, traj, self.estimator, disturbances)
        return Run(self.robot, self.params, self.model, traj, summary, self.tilt_rad)
