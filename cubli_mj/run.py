"""A finished run (:class:`Run`): its summary, its trajectory with named access, its plot, its artefacts.

Artefacts in the output directory (:meth:`Run.save`, which ``cubli-mj simulate`` uses): ``trajectory.npz``,
``run.rrd`` and ``plots.png`` (unless disabled) and ``summary.json``. They are staged in a hidden folder and
swapped in as a set, ``summary.json`` last, under the folder's lock (:class:`cubli_mj.fileio.OutputFolder`), so
an interrupted run never leaves a mixed set or a summary that vouches for files it did not write, and files
this project did not write are never touched.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np

from cubli_mj.fileio import OutputFolder
from cubli_mj.simulation import CHUNK_ROWS, Trajectory


def settling_time(t: np.ndarray, tilt_deg: np.ndarray, band_deg: float) -> float | None:
    """Earliest time after which the tilt stays within ``band_deg`` until the end; None if it ends outside."""
    outside = np.nonzero(tilt_deg > band_deg)[0]
    if len(outside) == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return None
    return float(t[outside[-1] + 1])


def jsonable(value):
    """``value`` with numpy arrays and scalars as lists and floats, complex numbers as [re, im]."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in value]
    if isinstance(value, (complex, np.complexfloating)):
        return [float(value.real), float(value.imag)]
    if isinstance(value, np.generic):
        return value.item()
    return value


#: MuJoCo's integrator enum -> the names of the parameter files
INTEGRATORS = {0: "Euler", 1: "RK4", 2: "implicit", 3: "implicitfast"}


#: rows of a spooled trajectory kept in memory after its run (``TrajectorySpool.tail``)
TAIL_ROWS = 16


class TrajectorySpool:
    """A run's trajectory streamed to disk as it is simulated, so that memory stays flat however long the run:
    the sink of :meth:`cubli_mj.simulation.Simulation.run`. Each array goes to its own raw float64 file in
    ``folder`` (row after row); :meth:`chunks` reads it back in :class:`Trajectory` chunks, :meth:`load` whole.
    After the run, ``diverged``, ``divergence_reason``, ``wall_time_s`` and ``warnings`` are the run's and
    ``tail`` holds the last TAIL_ROWS rows (in memory)."""

    FIELDS = ("t", "qpos", "qvel", "ctrl", "controller_ctrl", "wheel_speed", "estimated_qpos", "estimated_qvel",
              "qfrc_applied")

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.widths: dict[str, int] = {}
        self.ndims: dict[str, int] = {}
        self._files: dict = {}
        self.n = 0
        self.tail: Trajectory | None = None

    def __call__(self, chunk: Trajectory) -> None:
        for name in self.FIELDS:
            values = getattr(chunk, name)
            if values is None:
                continue
            values = np.ascontiguousarray(values, dtype=float)
            if name not in self._files:
                self.widths[name] = 1 if values.ndim == 1 else values.shape[1]
                self.ndims[name] = values.ndim
                self._files[name] = open(self.path(name), "wb")
            values.tofile(self._files[name])
        self.n += len(chunk.t)
        self.tail = chunk
        self.joint_names, self.actuator_names = chunk.joint_names, chunk.actuator_names

    def finish(self, last: Trajectory) -> None:
        """Close the files; ``last`` is what :meth:`Simulation.run` returned (the run's metadata)."""
        for f in self._files.values():
            f.close()
        self._files = {}
        # the last rows, copied out of the run's reused buffers: what the summary's final values need
        self.tail = Trajectory(**{**vars(last), **{k: np.array(v[-TAIL_ROWS:], copy=True)
                                                   for k, v in vars(last).items() if isinstance(v, np.ndarray)}})
        self.diverged, self.divergence_reason = last.diverged, last.divergence_reason
        self.wall_time_s, self.warnings = last.wall_time_s, last.warnings

    def path(self, name: str) -> Path:
        return self.folder / f"{name}.f8"

    @property
    def estimated(self) -> bool:
        return "estimated_qpos" in self.widths

    def __len__(self) -> int:
        return self.n

    def read(self, name: str, start: int, stop: int) -> np.ndarray:
        """Rows ``start:stop`` of the array ``name`` (a field or an added series)."""
        width, ndim = self.widths[name], self.ndims[name]
        values = np.fromfile(self.path(name), dtype=np.float64, count=(stop - start) * width,
                             offset=start * width * 8)
        return values.reshape(-1, width) if ndim == 2 else values

    def chunks(self, rows: int = CHUNK_ROWS) -> Iterator[Trajectory]:
        """The trajectory in chunks of ``rows`` rows, read back from disk."""
        for start in range(0, self.n, rows):
            stop = min(self.n, start + rows)
            part = {name: self.read(name, start, stop) for name in self.FIELDS if name in self.widths}
            yield Trajectory(t=part["t"], qpos=part["qpos"], qvel=part["qvel"], ctrl=part["ctrl"],
                             controller_ctrl=part["controller_ctrl"], wheel_speed=part["wheel_speed"],
                             joint_names=self.joint_names, actuator_names=self.actuator_names,
                             diverged=self.diverged, divergence_reason=self.divergence_reason,
                             wall_time_s=self.wall_time_s, warnings=self.warnings,
                             estimated_qpos=part.get("estimated_qpos"), estimated_qvel=part.get("estimated_qvel"),
                             qfrc_applied=part.get("qfrc_applied"))
            del part  # before the next chunk is read

    def load(self) -> Trajectory:
        """The whole trajectory in memory."""
        parts = list(self.chunks(max(1, self.n)))
        return parts[0] if parts else self.tail

    def series_writer(self, name: str) -> Callable[[np.ndarray], None]:
        """A function that appends each chunk of a derived per-row series (e.g. ``tilt_deg``) beside the
        fields, in the order the chunks come."""
        open(self.path(name), "wb").close()
        self.widths[name], self.ndims[name] = 1, 1

        def append(values: np.ndarray) -> None:
            with open(self.path(name), "ab") as f:
                np.ascontiguousarray(values, dtype=float).tofile(f)

        return append


def trajectory_chunks(traj) -> Iterable[Trajectory]:
    """``traj`` in chunks: a :class:`TrajectorySpool`'s read back from disk, an in-memory Trajectory whole."""
    return traj.chunks() if isinstance(traj, TrajectorySpool) else [traj]


def last_rows(traj) -> Trajectory:
    return traj.tail if isinstance(traj, TrajectorySpool) else traj


#: bytes per sample and line of a rerun time series (value, time and the chunks' overhead; measured with
#: rerun-sdk 0.41 on a 60 s Cubli run: 21.7 B, rounded up)
RRD_BYTES_PER_SCALAR = 24
#: the 3D frames per simulated second of run.rrd (rerun_log.MAX_SCENE_FPS)
SCENE_FPS = 60.0
PLOT_BYTES = 400_000


def expected_output_bytes(sim, duration: float, *, rerun: bool = True, plot: bool = True) -> dict[str, int]:
    """What a run of ``duration`` seconds of ``sim`` (a :class:`cubli_mj.sim.Sim`) would write, file by file
    [bytes], estimated before it starts (an upper bound for trajectory.npz, whose compression is not counted):
    float64 samples at the record rate, and in run.rrd every sample of every plot line plus the 3D scene at
    its display rate. Raises ParamError as :meth:`Simulation.plan` does."""
    m = sim.model
    steps, n = sim.simulation.plan(duration)
    estimating = sim.simulation.estimator is not None
    width = 1 + m.nq + m.nv + 3 * m.nu + 1 + ((m.nq + m.nv) if estimating else 0)
    sizes = {"trajectory.npz": 8 * n * width}
    if rerun:
        qpos, qvel = sim.state
        rows = lambda v: np.tile(np.asarray(v, dtype=float), (2, 1))  # noqa: E731
        probe = Trajectory(t=np.array([0.0, m.opt.timestep]), qpos=rows(qpos), qvel=rows(qvel), ctrl=np.zeros((2, m.nu)),
                           controller_ctrl=np.zeros((2, m.nu)), wheel_speed=np.zeros((2, m.nu)), joint_names=[],
                           actuator_names=[], diverged=False, divergence_reason="", wall_time_s=0.0,
                           estimated_qpos=rows(qpos) if estimating else None,
                           estimated_qvel=rows(qvel) if estimating else None)
        panels = sim.robot.log_series(sim.params, probe)
        if estimating:
            panels.update(estimation_series(sim.robot, probe))
        lines = sum(len(v) for v in panels.values())
        frames = min(n, int(steps * m.opt.timestep * SCENE_FPS) + 1)
        per_frame = 8 * ((m.nbody - 1) * 7 + (2 * m.nu + 5) * 3) + 64
        sizes["run.rrd"] = n * lines * RRD_BYTES_PER_SCALAR + frames * per_frame
    if plot:
        sizes["plots.png"] = PLOT_BYTES
    return sizes


class _Pending:
    """The settling time's marker for "the row after the last one outside the band is in the next chunk"."""


def summarize(robot, params, model, controller, traj, requested_duration: float, tilt_deg0: float,
              seed: int, tilt_rad=None, tilt_sink: Callable[[np.ndarray], None] | None = None) -> dict:
    """The run's ``summary.json`` (the design card's required keys, then details) of a :class:`Trajectory` or
    a :class:`TrajectorySpool`, computed chunk by chunk (the same numbers either way); ``tilt_rad`` is the
    model's tilt function (default the robot's); ``tilt_sink`` receives each chunk's tilt [deg]."""
    tilt_of = tilt_rad or robot.tilt_rad
    n = 0
    t0 = t_end = None
    band = tilt_first = tilt_last = None
    tilt_max = -math.inf
    torque_max = wheel_max = 0.0
    settle = None
    maxima: dict[str, float] = {}
    qpos0 = None
    for part in trajectory_chunks(traj):
        tilt = np.degrees([tilt_of(q) for q in part.qpos])
        if tilt_sink is not None:
            tilt_sink(tilt)
        if not len(tilt):
            continue
        if t0 is None:
            t0, tilt_first = float(part.t[0]), float(tilt[0])
            band = max(0.02 * abs(tilt_first), 0.1)
            settle = t0
        outside = np.nonzero(tilt > band)[0]
        if len(outside):
            k = outside[-1]
            settle = float(part.t[k + 1]) if k + 1 < len(tilt) else _Pending
        elif settle is _Pending:
            settle = float(part.t[0])
        tilt_max = max(tilt_max, float(tilt.max()))
        tilt_last, t_end = float(tilt[-1]), float(part.t[-1])
        torque_max = max(torque_max, float(np.abs(part.ctrl).max(initial=0.0)))
        wheel_max = max(wheel_max, float(np.abs(part.wheel_speed).max(initial=0.0)))
        qpos0 = np.array(part.qpos[0]) if qpos0 is None else qpos0
        for key, value in robot.summary_maxima(params, part, qpos0).items():
            maxima[key] = max(maxima.get(key, -math.inf), float(value))
        n += len(tilt)
        part = tilt = outside = None  # one chunk in memory at a time, not two
    tail = last_rows(traj)
    simulated = t_end - t0 if n > 1 else 0.0
    summary = {
        "robot": robot.name,
        "controller": controller_name(controller),
        "duration_s": requested_duration,
        "timestep_s": float(model.opt.timestep),  # what was simulated (a model variant may set its own)
        "control_rate_hz": float(params.controller.rate_hz),
        "initial_tilt_deg": tilt_first,
        "final_tilt_deg": tilt_last,
        "max_tilt_deg": tilt_max,
        "settling_time_s": None if settle is _Pending else settle,
        "max_abs_torque_Nm": torque_max,
        "max_abs_wheel_speed_rad_s": wheel_max,
        "final_wheel_speed_rad_s": [float(v) for v in tail.wheel_speed[-1]],
        "diverged": bool(traj.diverged),
        "wall_time_s": float(traj.wall_time_s),
        "realtime_factor": simulated / traj.wall_time_s if traj.wall_time_s > 0 else None,
        # details
        "divergence_reason": traj.divergence_reason,
        "simulated_s": simulated,
        "settling_band_deg": band,
        "requested_tilt_deg": tilt_deg0,
        "integrator": INTEGRATORS.get(int(model.opt.integrator), str(model.opt.integrator)),
        "seed": seed,
        "params_file": params.source.split(" + ")[0],
        "overrides": list(params.overrides),
        "params_defaulted": list(params.defaulted),
        "mujoco_warnings": traj.warnings,
        "samples": int(n),
    }
    gains = getattr(controller, "gains", None)
    if gains is not None:
        summary["gains"] = jsonable(gains.as_dict())
    summary.update(robot.summary_details(params, tail))
    summary.update(maxima)
    return summary


def estimation_errors(robot, traj: Trajectory) -> dict[str, np.ndarray]:
    """Per sample [deg]: the true and the estimated tilt, the tilt error (the angle between the world vertical
    seen in the true and in the estimated body frame: yaw does not enter) and the attitude error (the whole
    rotation between the two, yaw included)."""
    from cubli_mj import quaternion as quat

    q_true = [robot.body_quaternion(q) for q in traj.qpos]
    q_hat = [robot.body_quaternion(q) for q in traj.estimated_qpos]
    up_true = np.array([quat.to_matrix(q)[2] for q in q_true])  # third row of R = world z in the body frame
    up_hat = np.array([quat.to_matrix(q)[2] for q in q_hat])
    return {
        "tilt": np.degrees([robot.tilt_rad(q) for q in traj.qpos]),
        "tilt_estimated": np.degrees([robot.tilt_rad(q) for q in traj.estimated_qpos]),
        "tilt_error": np.degrees(np.arccos(np.clip(np.sum(up_true * up_hat, axis=1), -1.0, 1.0))),
        "attitude_error": np.degrees([quat.angle_between(a, b) for a, b in zip(q_true, q_hat)]),
    }


def estimation_series(robot, traj: Trajectory) -> dict:
    """Plot panels of the true against the estimated state."""
    e = estimation_errors(robot, traj)
    what, unit, columns = robot.estimated_velocities
    labels = robot.qvel_labels[columns]
    k0 = columns.start
    velocities = {label: traj.qvel[:, k0 + k] for k, label in enumerate(labels)}
    velocities.update({f"{label} est.": traj.estimated_qvel[:, k0 + k] for k, label in enumerate(labels)})
    return {
        "tilt and its estimate [deg]": {"true": e["tilt"], "estimated": e["tilt_estimated"]},
        "estimation error [deg]": {"tilt": e["tilt_error"], "attitude (with yaw)": e["attitude_error"]},
        f"{what} and their estimates [{unit}]": velocities,
    }


def estimation_summary(robot, traj) -> dict:
    """The estimation errors of a run (a Trajectory or a TrajectorySpool, chunk by chunk)."""
    tilt_max = attitude_max = -math.inf
    final = None
    for part in trajectory_chunks(traj):
        if not len(part.t):
            continue
        e = estimation_errors(robot, part)
        tilt_max = max(tilt_max, float(e["tilt_error"].max()))
        attitude_max = max(attitude_max, float(e["attitude_error"].max()))
        final = float(e["tilt_error"][-1])
    return {"max_tilt_estimation_error_deg": tilt_max, "final_tilt_estimation_error_deg": final,
            "max_attitude_estimation_error_deg": attitude_max}


def add_run_details(robot, summary: dict, traj, estimator: str, disturbances) -> None:
    """The estimator's and the disturbances' entries of a run's summary."""
    summary["estimator"] = estimator
    if (traj.estimated if isinstance(traj, TrajectorySpool) else traj.estimated_qpos is not None):
        summary.update(estimation_summary(robot, traj))
    if disturbances:
        from cubli_mj.disturbances import describe

        summary["disturbances"] = describe(disturbances)


def controller_name(controller) -> str:
    """A controller's name: its ``name`` attribute, else its class name (a user's controller need not have one)."""
    return str(getattr(controller, "name", None) or type(controller).__name__)


class Run:
    """One finished simulation: what ``cubli-mj simulate`` reports and writes, for a script or a notebook.

    Attributes:
        summary: the ``summary.json`` dict (robot, controller, tilts [deg], settling time [s], torques [N m],
            wheel speeds [rad/s], divergence, timing, then the robot's details).
        trajectory: the :class:`cubli_mj.simulation.Trajectory` (numpy arrays sampled at
            ``simulation.record_rate_hz``).
        params: the :class:`cubli_mj.params.Params` it ran with; ``robot`` its :class:`cubli_mj.robot.RobotSpec`.

    Named access: ``run["tilt_deg"]`` (any key of :meth:`series`, the arrays of ``trajectory.npz``),
    ``run.qpos("theta_1")``, ``run.qvel("omega_1")``, ``run.ctrl("tau_1")`` by the robot's layout labels.
    """

    def __init__(self, robot, params, model, trajectory, summary: dict, tilt_rad):
        self.robot, self.params, self.model = robot, params, model
        self.summary = summary
        self._source = trajectory  # a Trajectory, or a TrajectorySpool on disk (Sim.run(record_to=...))
        self._trajectory = trajectory if isinstance(trajectory, Trajectory) else None
        self._tilt_rad = tilt_rad
        self._series = None
        self._panels = None

    @property
    def trajectory(self) -> Trajectory:
        """The :class:`cubli_mj.simulation.Trajectory`; a run recorded to disk reads it into memory here, on
        first use (:meth:`save` streams it instead)."""
        if self._trajectory is None:
            self._trajectory = self._source.load()
        return self._trajectory

    @property
    def spooled(self) -> bool:
        """Whether the trajectory is on disk (a :class:`TrajectorySpool`) rather than in memory."""
        return isinstance(self._source, TrajectorySpool)

    def __repr__(self) -> str:
        s = self.summary
        return (f"<Run {s['robot']} / {s['controller']}: {s['simulated_s']:.3g} s, tilt {s['initial_tilt_deg']:.3g} -> "
                f"{s['final_tilt_deg']:.3g} deg{', DIVERGED' if s['diverged'] else ''}>")

    @property
    def diverged(self) -> bool:
        return bool(self.summary["diverged"])

    def series(self) -> dict[str, np.ndarray]:
        """Every recorded series by name, as ``trajectory.npz`` holds them: ``t`` [s], ``qpos``, ``qvel``,
        ``ctrl`` and ``ctrl_requested`` [N m], ``wheel_speed`` [rad/s], ``tilt_deg`` [deg], with an estimator
        ``estimated_qpos`` and ``estimated_qvel``, with brakes (the Cubli on a floor's jump-up) ``qfrc_applied``
        (their joint-space torques, nv entries) [N m]; and the names: ``joint_names``, ``actuator_names`` and the
        layout labels ``qpos_labels``, ``qvel_labels``, ``ctrl_labels`` (when they describe this model)."""
        if self._series is None:
            traj = self.trajectory
            arrays = {"t": traj.t, "qpos": traj.qpos, "qvel": traj.qvel, "ctrl": traj.ctrl,
                      "ctrl_requested": traj.controller_ctrl, "wheel_speed": traj.wheel_speed}
            if traj.estimated_qpos is not None:
                arrays.update(estimated_qpos=traj.estimated_qpos, estimated_qvel=traj.estimated_qvel)
            if traj.qfrc_applied is not None:
                arrays["qfrc_applied"] = traj.qfrc_applied
            arrays["tilt_deg"] = np.degrees([self._tilt_rad(q) for q in traj.qpos])
            arrays["joint_names"] = np.array(traj.joint_names)
            arrays["actuator_names"] = np.array(traj.actuator_names)
            layout = self.robot.labels(self.params)
            if layout is not None:
                arrays.update(qpos_labels=np.array(layout[0]), qvel_labels=np.array(layout[1]),
                              ctrl_labels=np.array(layout[2]))
            self._series = arrays
        return self._series

    def __getitem__(self, name: str) -> np.ndarray:
        series = self.series()
        if name not in series:
            raise KeyError(f"{name!r}: a run records {', '.join(series)}")
        return series[name]

    def _column(self, what: str, label: str) -> np.ndarray:
        layout = self.robot.labels(self.params)
        if layout is None:
            raise KeyError(f"the layout labels of the {self.robot.name} do not describe this model "
                           f"({self.params.model.variant!r} variant); use run[{what!r}] and run['joint_names']")
        labels = layout[("qpos", "qvel", "ctrl").index(what)]
        if label not in labels:
            raise KeyError(f"{label!r}: the {self.robot.name}'s {what} entries are {', '.join(labels)}")
        return self[what][:, list(labels).index(label)]

    def qpos(self, label: str) -> np.ndarray:
        """One qpos entry over time by its layout label, e.g. ``run.qpos("theta_1")`` [rad]."""
        return self._column("qpos", label)

    def qvel(self, label: str) -> np.ndarray:
        """One qvel entry over time by its layout label, e.g. ``run.qvel("omega_1")`` [rad/s]."""
        return self._column("qvel", label)

    def ctrl(self, label: str) -> np.ndarray:
        """One applied motor torque over time by its layout label, e.g. ``run.ctrl("tau_1")`` [N m]."""
        return self._column("ctrl", label)

    def panels(self, series=None) -> dict:
        """The plot panels of the logs: ``{panel title: {line name: (N,) array}}``: the robot's (or those of
        ``series(params, trajectory)``, an experiment's own), and with an estimator the true against the
        estimated state."""
        if series is not None:
            return self._with_estimates(series(self.params, self.trajectory))
        if self._panels is None:
            self._panels = self._with_estimates(self.robot.log_series(self.params, self.trajectory))
        return self._panels

    def _with_estimates(self, panels: dict) -> dict:
        if self.trajectory.estimated_qpos is not None:
            panels.update(estimation_series(self.robot, self.trajectory))
        return panels

    @property
    def title(self) -> str:
        return f"{self.robot.name} / {self.summary['controller']}"

    def plot(self, path: str | Path | None = None):
        """The run's figure (tilt, attitude, rates, wheel speeds, torques against time) as a matplotlib
        ``Figure``; with ``path`` also written there as PNG (atomically)."""
        from cubli_mj import plots

        return plots.run_figure(self.panels(), self.trajectory.t, self.title, summary=self.summary, path=path)

    def log_rerun(self, path: str | Path) -> Path:
        """Write the run as a rerun recording (the robot in 3D with its vectors, and the plot panels) at
        ``path``; returns the path."""
        from cubli_mj import rerun_log

        rerun_log.write_rrd(Path(path), self.model, self.trajectory, self.panels(), self.title)
        return Path(path)

    def save(self, out, *, rerun: bool = True, plot: bool = True) -> list[str]:
        """Write ``trajectory.npz``, ``run.rrd`` (unless ``rerun`` is False), ``plots.png`` (unless ``plot`` is
        False) and ``summary.json`` into the directory ``out``; returns the names written, in order.

        ``out`` is a path or an entered :class:`cubli_mj.fileio.OutputFolder` (the CLI's, locked before the run).
        The files are staged and swapped in as a set, ``summary.json`` last; the files an earlier run of this
        project wrote there and this one does not (``run.rrd`` after ``rerun=False``, say) are removed; no other
        file is touched. Raises :class:`cubli_mj.fileio.OutputError` when ``out`` cannot be used (another
        process is writing there, not writable)."""
        if isinstance(out, OutputFolder):
            return self._save_into(out, rerun, plot)
        with OutputFolder(Path(out), option="out") as folder:
            return self._save_into(folder, rerun, plot)

    def _save_into(self, folder: OutputFolder, rerun: bool, plot: bool) -> list[str]:
        names = ["trajectory.npz"] + (["run.rrd"] if rerun else []) + (["plots.png"] if plot else []) + ["summary.json"]
        self._write_npz(folder.stage("trajectory.npz"))
        if rerun:
            self._write_rrd(folder.stage("run.rrd"))
        if plot:
            self._write_plot(folder.stage("plots.png"))
        folder.stage("summary.json").write_text(json.dumps(self.summary, indent=2, allow_nan=False) + "\n")
        folder.commit(names)
        return names

    def _names(self) -> dict[str, np.ndarray]:
        arrays = {"joint_names": np.array(self._source.joint_names),
                  "actuator_names": np.array(self._source.actuator_names)}
        layout = self.robot.labels(self.params)
        if layout is not None:
            arrays.update(qpos_labels=np.array(layout[0]), qvel_labels=np.array(layout[1]),
                          ctrl_labels=np.array(layout[2]))
        return arrays

    def _write_npz(self, path: Path) -> None:
        """``trajectory.npz``: in one go from memory, or streamed from the spool (the same arrays)."""
        if not self.spooled:
            with open(path, "wb") as f:
                np.savez_compressed(f, **self.series())
            return
        spool = self._source
        fields = [("t", "t"), ("qpos", "qpos"), ("qvel", "qvel"), ("ctrl", "ctrl"), ("ctrl_requested", "controller_ctrl"),
                  ("wheel_speed", "wheel_speed")]
        if spool.estimated:
            fields += [("estimated_qpos", "estimated_qpos"), ("estimated_qvel", "estimated_qvel")]
        if "qfrc_applied" in spool.widths:
            fields.append(("qfrc_applied", "qfrc_applied"))
        fields.append(("tilt_deg", "tilt_deg"))
        write_npz_stream(path, [(key, spool.path(name), spool.n, spool.widths[name], spool.ndims[name])
                                for key, name in fields], self._names())

    def _chunk_panels(self, part: Trajectory) -> dict:
        panels = self.robot.log_series(self.params, part)
        if part.estimated_qpos is not None:
            panels.update(estimation_series(self.robot, part))
        return panels

    def _write_rrd(self, path: Path) -> None:
        if not self.spooled:
            self.log_rerun(path)
            return
        from cubli_mj import rerun_log

        spool = self._source
        source = rerun_log.ChunkedRun("", self.model, lambda: ((part, self._chunk_panels(part))
                                                               for part in spool.chunks()))
        rerun_log.write_runs_rrd(path, [source], self.title)

    def _write_plot(self, path: Path) -> None:
        """plots.png; a long run's lines drawn as their envelope (each line's minimum and maximum over
        PLOT_POINTS / 2 equal stretches of the run), so that memory stays flat."""
        if not self.spooled:
            self.plot(path)
            return
        from cubli_mj import plots

        envelope = _Envelope(self._source.n)
        for part in self._source.chunks():
            envelope.add(part.t, self._chunk_panels(part))
        t, panels = envelope.result()
        plots.run_figure(panels, t, self.title, summary=self.summary, path=path)


#: a long run's plot keeps about this many points per line (its envelope)
PLOT_POINTS = 4000


class _Envelope:
    """The plot panels of a long run, chunk by chunk, reduced to each line's minimum and maximum over stretches
    of ``ceil(n / (PLOT_POINTS / 2))`` samples (drawn at each stretch's first and middle times); a run of at
    most PLOT_POINTS samples keeps every one."""

    def __init__(self, n: int):
        self.every = max(1, math.ceil(n / (PLOT_POINTS // 2))) if n > PLOT_POINTS else 1
        self.carry_t = np.zeros(0)
        self.carry: dict = {}
        self.t: list = []
        self.out: dict = {}
        self.order: list = []

    def add(self, t: np.ndarray, panels: dict, final: bool = False) -> None:
        t = np.concatenate([self.carry_t, t])
        lines = {(p, name): np.concatenate([self.carry.get((p, name), np.zeros(0)), np.asarray(v, dtype=float)])
                 for p, ls in panels.items() for name, v in ls.items()}
        self.order = [(p, list(ls)) for p, ls in panels.items()]
        b = self.every
        whole = len(t) if (final or b == 1) else (len(t) // b) * b
        if whole:
            if b == 1:
                self.t.append(t[:whole])
            else:
                starts = np.arange(0, whole, b)
                mids = np.minimum(starts + b // 2, whole - 1)
                self.t.append(np.column_stack([t[starts], t[mids]]).ravel())
            for key, v in lines.items():
                if b == 1:
                    reduced = v[:whole]
                else:
                    lo = np.minimum.reduceat(v[:whole], starts)
                    hi = np.maximum.reduceat(v[:whole], starts)
                    reduced = np.column_stack([lo, hi]).ravel()
                self.out.setdefault(key, []).append(reduced)
        self.carry_t = t[whole:]
        self.carry = {key: v[whole:] for key, v in lines.items()}

    def result(self) -> tuple[np.ndarray, dict]:
        if len(self.carry_t):
            self.add(np.zeros(0), {p: {n: np.zeros(0) for n in names} for p, names in self.order}, final=True)
        t = np.concatenate(self.t) if self.t else np.zeros(0)
        return t, {p: {n: np.concatenate(self.out[(p, n)]) for n in names} for p, names in self.order}


def write_npz_stream(path: Path, fields, names: dict[str, np.ndarray]) -> None:
    """An ``.npz`` (as ``np.savez_compressed`` writes it) whose float arrays are copied from raw float64 files
    piece by piece, never whole in memory: ``fields`` lists (array name, raw file, rows, width, ndim)."""
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, raw, rows, width, ndim in fields:
            shape = (rows, width) if ndim == 2 else (rows,)
            with zf.open(f"{key}.npy", "w", force_zip64=True) as out, open(raw, "rb") as src:
                np.lib.format.write_array_header_1_0(out, {"descr": np.lib.format.dtype_to_descr(np.dtype("<f8")),
                                                           "fortran_order": False, "shape": shape})
                while block := src.read(1 << 18):  # 256 kB at a time
                    out.write(block)
        for key, values in names.items():
            with zf.open(f"{key}.npy", "w") as out:
                np.lib.format.write_array(out, values, allow_pickle=False)
