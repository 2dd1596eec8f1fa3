"""Sweeps: a declared set of closed-loop runs (a grid and random draws of the start) on the fleet engine, with a
per-run table and the region of attraction. ``cubli-mj sweep ROBOT SPEC.toml`` and :func:`sweep`.

A sweep file (TOML; examples in ``models/sweeps/``)::

    [sweep]
    controller = "nonlinear"      # default: the robot's first
    duration_s = 5.0              # default: the robot's
    seed = 0                      # of the random draws
    samples = 0                   # random draws per grid point (needs a uniform axis; 0: grid only)
    chunk = 256                   # runs stepped together (memory is flat in the number of runs)
    overrides = ["friction.enabled=false"]   # --set strings, on every run

    [axes]                        # each axis: values = [...], or from/to/steps (a grid), or uniform = [lo, hi]
    tilt_deg = {from = 0.0, to = 40.0, steps = 21}      # the robot's tilt (its tilt_meaning), at rest
    direction_deg = {from = 0.0, to = 330.0, steps = 12}  # the tilt turned about the vertical [deg]
    wheel_speed_rad_s = {values = [0.0, 200.0]}         # every wheel's initial rate (robots with wheel states)

The runs are every combination of the grid axes, each with ``samples`` draws of the uniform axes (drawn from
``seed`` in a fixed order): the same file gives the same table whatever the threads or the chunk size.

Each chunk is one call of :func:`run_chunk` (a pure function of the robot, the sweep, the parameters, the
chunk's axis values and the threads), either in this process one chunk after the other, or as Ray tasks
(``ray=``, ``cubli-mj sweep --ray [ADDRESS]``, the ``ray`` extra) on a local Ray or a cluster; the driver puts
the chunks' columns back in run order, so the backend does not change the table either. Ray is imported only
when it is asked for.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cubli_mj.fileio import atomic_path
from cubli_mj.params import ParamError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

#: the [sweep] keys: (type, default, what)
SWEEP_KEYS = {
    "controller": (str, None, "a controller name of the robot"),
    "duration_s": (float, None, "a finite number of seconds > 0"),
    "seed": (int, 0, "a whole number >= 0"),
    "samples": (int, 0, "a whole number >= 0"),
    "chunk": (int, 256, "a whole number >= 1"),
    "overrides": (list, [], "a list of section.key=value strings"),
}
#: the axes a sweep may vary: unit and meaning
AXES = {
    "tilt_deg": "the initial tilt [deg] (the robot's tilt_meaning), at rest",
    "direction_deg": "the initial tilt turned about the vertical [deg]",
    "wheel_speed_rad_s": "every wheel's initial rate relative to the body [rad/s]",
}
#: the per-run metrics of the table (after the axes)
METRICS = ("recovered", "diverged", "divergence_time_s", "settling_time_s", "initial_tilt_deg", "max_tilt_deg",
           "final_tilt_deg", "max_abs_torque_Nm", "max_abs_wheel_speed_rad_s")


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file."""

    source: str
    text: str
    controller: str | None
    duration_s: float | None
    seed: int
    samples: int
    chunk: int
    overrides: tuple[str, ...]
    grid: dict[str, np.ndarray]
    uniform: dict[str, tuple[float, float]]

    @property
    def runs(self) -> int:
        return int(np.prod([len(v) for v in self.grid.values()], dtype=int)) * max(1, self.samples)


def _number(value, where: str, kind=float):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise ParamError(f"{where} = {value!r}: must be a finite number")
    if kind is int and (float(value) != int(value)):
        raise ParamError(f"{where} = {value!r}: must be a whole number")
    return kind(value)


def _axis(name: str, spec, where: str):
    """('grid', values) or ('uniform', (lo, hi)) of one [axes] entry."""
    if not isinstance(spec, Mapping):
        raise ParamError(f"{where}: expected a table such as {{values = [...]}}, {{from = 0, to = 40, steps = 21}} "
                         "or {uniform = [lo, hi]}")
    forms = {"values": {"values"}, "range": {"from", "to", "steps"}, "uniform": {"uniform"}}
    form = next((f for f, keys in forms.items() if set(spec) == keys), None)
    if form is None:
        raise ParamError(f"{where} has keys {sorted(spec)}: give exactly one of values, from/to/steps or uniform")
    if form == "values":
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise ParamError(f"{where}.values: must be a non-empty list of numbers")
        return "grid", np.array([_number(v, f"{where}.values") for v in values])
    if form == "range":
        steps = _number(spec["steps"], f"{where}.steps", int)
        if steps < 1:
            raise ParamError(f"{where}.steps = {steps}: must be >= 1")
        return "grid", np.linspace(_number(spec["from"], f"{where}.from"), _number(spec["to"], f"{where}.to"), steps)
    bounds = spec["uniform"]
    if not isinstance(bounds, list) or len(bounds) != 2:
        raise ParamError(f"{where}.uniform: must be [lo, hi]")
    lo, hi = (_number(b, f"{where}.uniform") for b in bounds)
    if not lo < hi:
        raise ParamError(f"{where}.uniform = {bounds}: needs lo < hi")
    return "uniform", (lo, hi)


def load_spec(source: str | Path | Mapping) -> SweepSpec:
    """A sweep file (path) or its contents (a mapping), validated: ParamError (one line, naming the file and the
    key) on anything else."""
    if isinstance(source, Mapping):
        raw, where, text = dict(source), "sweep given as a dict", json.dumps(source, default=str)
    else:
        path = Path(source)
        where = str(path)
        if not path.is_file():
            raise ParamError(f"{path}: sweep file not found")
        try:
            text = path.read_text(encoding="utf-8")
            raw = tomllib.loads(text)
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ParamError(f"{path}: not valid TOML ({str(exc).splitlines()[0]})") from None
        except OSError as exc:
            raise ParamError(f"{path}: cannot read the sweep file ({exc.strerror or exc})") from None
    unknown = set(raw) - {"sweep", "axes"}
    if unknown:
        raise ParamError(f"{where}: unknown section [{sorted(unknown)[0]}]; allowed: sweep, axes")
    settings = raw.get("sweep", {})
    for key in settings:
        if key not in SWEEP_KEYS:
            raise ParamError(f"{where}: unknown key {key!r} in [sweep]; allowed: {', '.join(SWEEP_KEYS)}")
    values: dict[str, Any] = {}
    for key, (kind, default, what) in SWEEP_KEYS.items():
        value = settings.get(key, default)
        here = f"{where}: [sweep] {key}"
        if value is None:
            values[key] = None
        elif kind is str:
            if not isinstance(value, str) or not value:
                raise ParamError(f"{here} = {value!r}: must be {what}")
            values[key] = value
        elif kind is list:
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise ParamError(f"{here} = {value!r}: must be {what}")
            values[key] = tuple(value)
        else:
            number = _number(value, here, kind)
            if (key == "duration_s" and not number > 0) or (kind is int and number < (1 if key == "chunk" else 0)):
                raise ParamError(f"{here} = {value!r}: must be {what}")
            values[key] = number
    axes = raw.get("axes", {})
    if not axes:
        raise ParamError(f"{where}: no [axes]; give at least one of {', '.join(AXES)}")
    grid, uniform = {}, {}
    for name, spec in axes.items():
        if name not in AXES:
            raise ParamError(f"{where}: unknown axis {name!r} in [axes]; allowed: {', '.join(AXES)}")
        form, value = _axis(name, spec, f"{where}: [axes] {name}")
        (grid if form == "grid" else uniform)[name] = value
    if uniform and values["samples"] < 1:
        raise ParamError(f"{where}: uniform axes ({', '.join(uniform)}) need [sweep] samples >= 1")
    if values["samples"] and not uniform:
        raise ParamError(f"{where}: [sweep] samples = {values['samples']} but no axis is uniform")
    return SweepSpec(where, text, values["controller"], values["duration_s"], values["seed"], values["samples"],
                     values["chunk"], values["overrides"], grid, uniform)


def run_inputs(spec: SweepSpec) -> dict[str, np.ndarray]:
    """Every run's axis values, ``{axis: (runs,)}``: the grid's combinations (the first axis slowest), each with
    ``samples`` uniform draws from ``seed``."""
    names = list(spec.grid)
    points = list(itertools.product(*spec.grid.values())) or [()]
    draws = max(1, spec.samples)
    inputs = {name: np.repeat([p[k] for p in points], draws).astype(float) for k, name in enumerate(names)}
    rng = np.random.default_rng(spec.seed)
    for name, (lo, hi) in spec.uniform.items():
        inputs[name] = rng.uniform(lo, hi, len(points) * draws)
    return inputs


@dataclass
class SweepResult:
    """The table of a sweep: ``columns`` maps each axis and metric to a (runs,) array (final wheel speeds as
    ``final_wheel_speed_<k>_rad_s``); ``metadata`` the sweep file, the robot, controller and versions."""

    robot: str
    controller: str
    columns: dict[str, np.ndarray]
    metadata: dict = field(default_factory=dict)
    #: the files :func:`sweep` wrote (with ``out``), in order
    written: list = field(default_factory=list)

    @property
    def runs(self) -> int:
        return len(self.columns["recovered"])

    def save(self, out: str | Path, worst=None) -> list[str]:
        """Write ``results.parquet`` (with the metadata), ``results.csv``, the figures, with ``worst`` (a function
        writing a rerun recording at the path it is given) ``worst_runs.rrd``, and, last, ``summary.json`` into
        ``out``; returns the names written."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").unlink(missing_ok=True)
        table = pa.table({k: pa.array(v) for k, v in self.columns.items()})
        table = table.replace_schema_metadata({k: json.dumps(v) for k, v in self.metadata.items()})
        with atomic_path(out / "results.parquet") as tmp:
            pq.write_table(table, tmp)
        with atomic_path(out / "results.csv") as tmp:
            names = list(self.columns)
            rows = zip(*(self.columns[n].tolist() for n in names))
            tmp.write_text(",".join(names) + "\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
        written = ["results.parquet", "results.csv"]
        for stem, figure in self.figures().items():
            with atomic_path(out / f"{stem}.png") as tmp:
                figure.savefig(tmp, format="png", dpi=120)
            written.append(f"{stem}.png")
        worst_labels = None
        if worst is not None:
            worst_labels = worst(out / "worst_runs.rrd")
            written.append("worst_runs.rrd")
        summary = {"robot": self.robot, "controller": self.controller, "runs": self.runs,
                   "recovered": int(self.columns["recovered"].sum()), "files": written + ["summary.json"],
                   **({"worst_runs": worst_labels} if worst_labels is not None else {}), **self.metadata}
        with atomic_path(out / "summary.json") as tmp:
            tmp.write_text(json.dumps(summary, indent=2) + "\n")
        return written + ["summary.json"]

    def figures(self) -> dict:
        """The region of attraction (recovered over the grid's tilt and direction, or over the tilt alone) and
        the distribution of the settling times, as matplotlib Figures."""
        from matplotlib.figure import Figure

        c = self.columns
        figures = {}
        if "tilt_deg" in c:
            fig = Figure(figsize=(7.0, 5.0), layout="constrained")
            ax = fig.add_subplot(projection="polar" if "direction_deg" in c else None)
            ok = c["recovered"].astype(bool)
            if "direction_deg" in c:
                theta = np.radians(c["direction_deg"])
                ax.scatter(theta[ok], c["tilt_deg"][ok], s=14, c="tab:green", label="recovered")
                ax.scatter(theta[~ok], c["tilt_deg"][~ok], s=14, c="tab:red", marker="x", label="not recovered")
                ax.set_title("region of attraction: initial tilt [deg] by its direction", pad=18)
            else:
                ax.scatter(c["tilt_deg"][ok], np.ones(ok.sum()), c="tab:green", label="recovered")
                ax.scatter(c["tilt_deg"][~ok], np.zeros((~ok).sum()), c="tab:red", marker="x",
                           label="not recovered")
                ax.set_xlabel("initial tilt [deg]")
                ax.set_yticks([0, 1], ["no", "yes"])
                ax.set_title("region of attraction")
            ax.legend(loc="lower left", bbox_to_anchor=(1.02, 0.0), fontsize="small", frameon=False)
            fig.suptitle(f"{self.robot} / {self.controller}: {int(ok.sum())} of {len(ok)} runs recovered")
            figures["region_of_attraction"] = fig
        settled = c["settling_time_s"][np.isfinite(c["settling_time_s"])]
        fig = Figure(figsize=(7.0, 3.5), layout="constrained")
        ax = fig.add_subplot()
        ax.hist(settled, bins=max(5, min(50, len(settled) // 5)) if len(settled) else 5, color="tab:blue")
        ax.set_xlabel("settling time [s]")
        ax.set_ylabel("runs")
        ax.set_title(f"settling times of the {len(settled)} runs that settled")
        figures["settling_times"] = fig
        return figures


def _installed_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("cubli-mj")
    except PackageNotFoundError:
        return "unknown (not installed)"


def _git_revision() -> str:
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                              text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"


def starts(fleet, spec: SweepSpec, inputs: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The initial (qpos, qvel) of the runs whose axis values are ``inputs`` (``{axis: (k,)}``): at rest tilted
    by ``tilt_deg`` (default the controller's start), turned about the vertical by ``direction_deg``, every
    wheel at ``wheel_speed_rad_s``."""
    from cubli_mj import quaternion as quat

    count = len(next(iter(inputs.values())))
    qpos, qvel = fleet.initial_states(inputs.get("tilt_deg", np.full(count, fleet.robot.start_tilt_deg(
        fleet.sim.controller_name))))
    if "direction_deg" in inputs:
        for k, angle in enumerate(np.radians(inputs["direction_deg"])):
            qpos[k] = fleet.robot.turn_about_vertical(qpos[k], quat.from_axis_angle((0.0, 0.0, 1.0), float(angle)))
    if "wheel_speed_rad_s" in inputs:
        rates = fleet.robot.wheel_rates(fleet.params)
        if rates is None:
            raise ParamError(f"{spec.source}: axis wheel_speed_rad_s: the {fleet.robot.name} has no wheel-rate state")
        qvel[:, rates] = np.asarray(inputs["wheel_speed_rad_s"])[:, None]
    return qpos, qvel


def worst_runs(result: "SweepResult", count: int) -> list[int]:
    """The rows of the ``count`` worst runs: those that diverged, earliest first, then the largest peak tilts."""
    c = result.columns
    order = sorted(range(result.runs), key=lambda k: (not c["diverged"][k],
                                                       c["divergence_time_s"][k] if c["diverged"][k] else 0.0,
                                                       -c["max_tilt_deg"][k]))
    return order[:count]


def log_worst(result: "SweepResult", fleet, spec: SweepSpec, path: Path, count: int) -> list[str]:
    """Re-simulate the ``count`` worst runs on the single path (``Sim.run``) and write them into one rerun
    recording at ``path``, each under its own entity root; returns their labels."""
    from cubli_mj.rerun_log import LoggedRun, write_runs_rrd

    rows = worst_runs(result, count)
    inputs = {name: result.columns[name][rows] for name in (*spec.grid, *spec.uniform)}
    qpos, qvel = starts(fleet, spec, inputs)
    logged = []
    for k, row in enumerate(rows):
        label = f"run {row}: " + ", ".join(f"{name} {inputs[name][k]:.4g}" for name in inputs)
        run = fleet.sim.run(spec.duration_s, state=(qpos[k], qvel[k]))
        logged.append(LoggedRun(label, fleet.sim.model, run.trajectory, run.panels()))
    write_runs_rrd(path, logged, f"{result.robot} / {result.controller}: the {len(rows)} worst runs of the sweep")
    return [run.label for run in logged]


def run_chunk(robot: str, spec: SweepSpec, params: Mapping | None, inputs: Mapping[str, np.ndarray],
              threads: int) -> dict[str, np.ndarray]:
    """One chunk of a sweep: the runs whose axis values are ``inputs`` (``{axis: (k,)}``, one entry per run),
    stepped together on one fleet on ``threads`` MuJoCo threads (0: one per CPU).

    A pure function of its arguments, all of which pickle (``params``: None for the shipped parameters, or a
    ``{section: {key: value}}`` mapping; :class:`cubli_mj.params.Params` itself does not pickle): the local loop
    and the Ray tasks call it alike, so a chunk's columns are the same in any process or on any machine with the
    same versions.

    Returns:
        ``{column: (k,)}``: the axes (as given), the :data:`METRICS`, then ``final_wheel_speed_<i>_rad_s``.
    """
    from cubli_mj.fleet import Fleet

    size = len(next(iter(inputs.values())))
    fleet = Fleet(robot, size, controller=spec.controller, params=params, overrides=spec.overrides,
                  nthread=threads)
    result = fleet.run(spec.duration_s, states=starts(fleet, spec, inputs))
    columns = {name: np.asarray(values, float) for name, values in inputs.items()}
    columns.update({name: np.asarray(getattr(result, name)) for name in METRICS})
    for k, column in enumerate(np.asarray(result.final_wheel_speed_rad_s).T):
        columns[f"final_wheel_speed_{k + 1}_rad_s"] = np.ascontiguousarray(column)
    return columns


#: what to install for --ray, and Ray's options that keep its logs and dashboard off the sweep's terminal
RAY_MISSING = "--ray needs Ray, which is not installed: pip install 'cubli-mj[ray]'"
RAY_QUIET = {"include_dashboard": False, "log_to_driver": False, "configure_logging": True}


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ParamError(RAY_MISSING) from None
    return ray


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A host:port (or ray://host:port) that does not answer fails here, at once and in one line: Ray itself
    retries an unreachable cluster for minutes."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        return  # "auto", or a form Ray reports itself
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ParamError(f"--ray {address}: no Ray cluster answers there ({exc.strerror or exc}); give the "
                         "head node's address as `ray start --head` prints it, or --ray alone for a local Ray") from None


def _connect_ray(ray, address: str | bool, workers: int | None, threads: int) -> bool:
    """Connect to Ray, unless this process already is: ``True``, a new local Ray with ``workers * threads``
    CPUs (``workers`` default: one per ``threads`` CPUs); a string, the cluster at that address
    (``ray.init(address=...)``). Returns whether this call made the connection (then the caller shuts it
    down)."""
    import logging

    if ray.is_initialized():
        return False
    try:
        if address is True:
            cpus = (workers or max(1, (os.cpu_count() or 1) // threads)) * threads
            ray.init(address="local", num_cpus=cpus, logging_level=logging.ERROR, **RAY_QUIET)
        else:
            _check_reachable(address)
            ray.init(address=address, logging_level=logging.ERROR, **RAY_QUIET)
    except ParamError:
        raise
    except Exception as exc:  # Ray's errors for an address it cannot use: ValueError, ConnectionError, ...
        where = "a local Ray" if address is True else f"the Ray cluster at {address}"
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise ParamError(f"--ray: could not connect to {where}: {first}") from None
    return True


def _chunks_on_ray(robot, spec, params, inputs, bounds, threads, address, workers, collect) -> None:
    """Run every chunk ``bounds[i] = (start, size)`` as a Ray task (``threads`` CPUs each) and hand each one's
    columns to ``collect(i, columns)`` as it finishes; a few tasks per worker are in flight at a time, so the
    driver holds finished chunks only."""
    ray = _import_ray()
    started = _connect_ray(ray, address, workers, threads)
    try:
        task = ray.remote(num_cpus=threads)(run_chunk)  # a lost worker's chunk is rerun: it is pure
        spec_ref, params_ref = ray.put(spec), ray.put(params)
        window = max(2, 2 * int(ray.cluster_resources().get("CPU", 1) // threads))
        pending, queued = {}, iter(enumerate(bounds))
        for index, (start, size) in itertools.islice(queued, window):
            pending[task.remote(robot, spec_ref, params_ref, _slice(inputs, start, size), threads)] = index
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            index = pending.pop(done[0])
            try:
                columns = {name: np.array(values) for name, values in ray.get(done[0]).items()}  # own copies
            except ray.exceptions.RayTaskError as exc:
                if isinstance(exc.cause, ParamError):
                    raise ParamError(str(exc.cause)) from None
                raise
            collect(index, columns)
            for index, (start, size) in itertools.islice(queued, 1):
                pending[task.remote(robot, spec_ref, params_ref, _slice(inputs, start, size), threads)] = index
    finally:
        if started:
            ray.shutdown()


def _slice(inputs: Mapping[str, np.ndarray], start: int, size: int) -> dict[str, np.ndarray]:
    return {name: np.ascontiguousarray(values[start:start + size]) for name, values in inputs.items()}


def sweep(robot: str, spec: str | Path | Mapping | SweepSpec, *, params=None, threads: int = 0,
          out: str | Path | None = None, worst: int = 5, progress: bool = False, ray: bool | str = False,
          workers: int | None = None) -> SweepResult:
    """Run the sweep ``spec`` (a sweep file, its contents as a dict, or a :class:`SweepSpec`) of ``robot`` on
    the fleet engine, ``chunk`` runs at a time: in this process on ``threads`` MuJoCo threads, or with ``ray``
    each chunk a Ray task. The table is the same on every backend (rows in run order; see :func:`run_chunk`).

    Args:
        robot: a robot name.
        spec: the sweep (see the module docstring).
        params: the base parameters (as in :func:`cubli_mj.make`); the sweep's overrides apply on top. They are
            validated here and sent to the chunks as a ``{section: {key: value}}`` mapping.
        threads: MuJoCo's threads per fleet: without Ray 0 means one per CPU; with Ray, per worker (task), 0
            means 1.
        out: a directory for the table, the figures, ``worst_runs.rrd`` and ``summary.json``; None writes nothing.
        worst: how many of the worst runs ``worst_runs.rrd`` holds, re-simulated on the single path (0: none).
        progress: a progress bar (tqdm) on stderr when it is a terminal; it advances as each chunk finishes.
        ray: False (no Ray; Ray is not imported), True (a local Ray started for the sweep and shut down after
            it), or a cluster's address for ``ray.init(address=...)`` (e.g. ``"auto"``, ``"10.0.0.5:6379"``).
            Either way, when this process is already connected to Ray (``ray.init`` was called), the sweep runs
            on that connection and leaves it open. Needs ``pip install 'cubli-mj[ray]'``.
        workers: with a local Ray started here, how many workers (default: the CPUs divided by ``threads``).

    Returns:
        A :class:`SweepResult`. ParamError (one line) on bad input, a missing Ray or an address that does not
        answer.
    """
    import mujoco

    from cubli_mj.fleet import Fleet
    from cubli_mj.robots import get_robot
    from cubli_mj.sim import resolve_params

    spec = spec if isinstance(spec, SweepSpec) else load_spec(spec)
    if not (isinstance(threads, int) and threads >= 0) or (workers is not None and not (
            isinstance(workers, int) and workers >= 1)):
        raise ParamError(f"threads {threads!r}, workers {workers!r}: threads must be >= 0 and workers >= 1")
    if workers is not None and ray is not True:
        raise ParamError("workers: only for a local Ray (ray=True); a cluster has the workers it has")
    if not (ray is False or ray is None or ray is True or (isinstance(ray, str) and ray)):
        raise ParamError(f"ray {ray!r}: give False, True (a local Ray) or a cluster address")
    if ray:
        _import_ray()  # a missing Ray fails before anything runs
    # validated here, before any chunk runs; the chunks get a mapping (Params does not pickle), None as None
    portable = None if params is None else resolve_params(get_robot(robot), params).as_dict()
    inputs = run_inputs(spec)
    n = len(next(iter(inputs.values())))
    # a one-run fleet here checks the controller and the starts (e.g. a wheel-speed axis on a robot without
    # wheel states) before anything runs, names the controller, and re-simulates the worst runs
    local = Fleet(robot, 1, controller=spec.controller, params=portable, overrides=spec.overrides, nthread=1)
    starts(local, spec, _slice(inputs, 0, 1))
    bounds = [(start, min(spec.chunk, n - start)) for start in range(0, n, spec.chunk)]
    parts: list = [None] * len(bounds)
    bar = None
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=n, unit="run", file=sys.stderr)

    def collect(index: int, columns: dict) -> None:
        parts[index] = columns
        if bar is not None:
            bar.update(bounds[index][1])

    try:
        if ray:
            _chunks_on_ray(robot, spec, portable, inputs, bounds, threads or 1, ray, workers, collect)
        else:
            for index, (start, size) in enumerate(bounds):
                collect(index, run_chunk(robot, spec, portable, _slice(inputs, start, size), threads))
    finally:
        if bar is not None:
            bar.close()
    table = {name: np.concatenate([part[name] for part in parts]) for name in parts[0]}
    controller = local.sim.controller_name
    metadata = {"sweep_file": spec.source, "sweep": spec.text, "robot": robot, "controller": controller,
                "duration_s": spec.duration_s or local.robot.default_duration_s, "overrides": list(spec.overrides),
                "cubli_mj_version": _installed_version(), "mujoco_version": mujoco.__version__,
                "git_revision": _git_revision()}
    swept = SweepResult(robot, controller, table, metadata)
    if out is not None:
        swept.written = swept.save(out, worst=(lambda path: log_worst(swept, local, spec, path, worst))
                                   if worst else None)
    return swept
