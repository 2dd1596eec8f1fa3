"""A finished run (:class:`Run`): its summary, its trajectory with named access, its plot, its artefacts.

Artefacts in the output directory (:meth:`Run.save`, which ``cubli-mj simulate`` uses): ``trajectory.npz``,
``run.rrd`` and ``plots.png`` (unless disabled) and ``summary.json``. They are staged in a hidden folder and
swapped in as a set, ``summary.json`` last, under the folder's lock (:class:`cubli_mj.fileio.OutputFolder`), so
an interrupted run never leaves a mixed set or a summary that vouches for files it did not write, and files
this project did not write are never touched.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cubli_mj.fileio import OutputFolder
from cubli_mj.simulation import Trajectory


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


def summarize(robot, params, model, controller, traj: Trajectory, requested_duration: float, tilt_deg0: float,
              seed: int, tilt_rad=None) -> dict:
    """The run's ``summary.json`` (the design card's required keys, then details); ``tilt_rad`` is the model's
    tilt function (default the robot's)."""
    tilt = np.degrees([(tilt_rad or robot.tilt_rad)(q) for q in traj.qpos])
    wheel = traj.wheel_speed
    band = max(0.02 * abs(tilt[0]), 0.1)
    simulated = float(traj.t[-1] - traj.t[0]) if len(traj.t) > 1 else 0.0
    summary = {
        "robot": robot.name,
        "controller": controller_name(controller),
        "duration_s": requested_duration,
        "timestep_s": float(model.opt.timestep),  # what was simulated (a model variant may set its own)
        "control_rate_hz": float(params.controller.rate_hz),
        "initial_tilt_deg": float(tilt[0]),
        "final_tilt_deg": float(tilt[-1]),
        "max_tilt_deg": float(tilt.max()),
        "settling_time_s": settling_time(traj.t, tilt, band),
        "max_abs_torque_Nm": float(np.abs(traj.ctrl).max()),
        "max_abs_wheel_speed_rad_s": float(np.abs(wheel).max()),
        "final_wheel_speed_rad_s": [float(v) for v in wheel[-1]],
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
        "samples": int(len(traj.t)),
    }
    gains = getattr(controller, "gains", None)
    if gains is not None:
        summary["gains"] = jsonable(gains.as_dict())
    summary.update(robot.summary_details(params, traj))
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


def estimation_summary(robot, traj: Trajectory) -> dict:
    e = estimation_errors(robot, traj)
    return {"max_tilt_estimation_error_deg": float(e["tilt_error"].max()),
            "final_tilt_estimation_error_deg": float(e["tilt_error"][-1]),
            "max_attitude_estimation_error_deg": float(e["attitude_error"].max())}


def add_run_details(robot, summary: dict, traj: Trajectory, estimator: str, disturbances) -> None:
    """The estimator's and the disturbances' entries of a run's summary."""
    summary["estimator"] = estimator
    if traj.estimated_qpos is not None:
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

    def __init__(self, robot, params, model, trajectory: Trajectory, summary: dict, tilt_rad):
        self.robot, self.params, self.model = robot, params, model
        self.trajectory, self.summary = trajectory, summary
        self._tilt_rad = tilt_rad
        self._series = None
        self._panels = None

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
        ``estimated_qpos`` and ``estimated_qvel``; and the names: ``joint_names``, ``actuator_names`` and the
        layout labels ``qpos_labels``, ``qvel_labels``, ``ctrl_labels`` (when they describe this model)."""
        if self._series is None:
            traj = self.trajectory
            arrays = {"t": traj.t, "qpos": traj.qpos, "qvel": traj.qvel, "ctrl": traj.ctrl,
                      "ctrl_requested": traj.controller_ctrl, "wheel_speed": traj.wheel_speed}
            if traj.estimated_qpos is not None:
                arrays.update(estimated_qpos=traj.estimated_qpos, estimated_qvel=traj.estimated_qvel)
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
        with open(folder.stage("trajectory.npz"), "wb") as f:
            np.savez_compressed(f, **self.series())
        if rerun:
            self.log_rerun(folder.stage("run.rrd"))
        if plot:
            self.plot(folder.stage("plots.png"))
        folder.stage("summary.json").write_text(json.dumps(self.summary, indent=2, allow_nan=False) + "\n")
        folder.commit(names)
        return names
