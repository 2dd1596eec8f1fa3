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
"""

from __future__ import annotations

import itertools
import json
import math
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


def sweep(robot: str, spec: str | Path | Mapping | SweepSpec, *, params=None, threads: int = 0,
          out: str | Path | None = None, worst: int = 5, progress: bool = False) -> SweepResult:
    """Run the sweep ``spec`` (a sweep file, its contents as a dict, or a :class:`SweepSpec`) of ``robot`` on
    the fleet engine, ``chunk`` runs at a time on ``threads`` MuJoCo threads (0: one per CPU).

    Args:
        robot: a robot name.
        spec: the sweep (see the module docstring).
        params: the base parameters (as in :func:`cubli_mj.make`); the sweep's overrides apply on top.
        threads: MuJoCo's threads.
        out: a directory for the table, the figures, ``worst_runs.rrd`` and ``summary.json``; None writes nothing.
        worst: how many of the worst runs ``worst_runs.rrd`` holds, re-simulated on the single path (0: none).
        progress: a progress bar (tqdm) on stderr when it is a terminal.

    Returns:
        A :class:`SweepResult`.
    """
    import mujoco

    from cubli_mj.fleet import Fleet

    spec = spec if isinstance(spec, SweepSpec) else load_spec(spec)
    inputs = run_inputs(spec)
    n = len(next(iter(inputs.values())))
    columns: dict[str, list] = {name: [] for name in (*inputs, *METRICS)}
    wheels: list = []
    fleet, controller = None, spec.controller
    bar = None
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=n, unit="run", file=sys.stderr)
    for start in range(0, n, spec.chunk):
        size = min(spec.chunk, n - start)
        if fleet is None or fleet.n != size:
            fleet = Fleet(robot, size, controller=controller, params=params, overrides=spec.overrides,
                          nthread=threads)
        chunk = {name: values[start:start + size] for name, values in inputs.items()}
        result = fleet.run(spec.duration_s, states=starts(fleet, spec, chunk))
        for name, values in chunk.items():
            columns[name].extend(values.tolist())
        for name in METRICS:
            columns[name].extend(np.asarray(getattr(result, name)).tolist())
        wheels.extend(result.final_wheel_speed_rad_s.tolist())
        if bar is not None:
            bar.update(size)
    if bar is not None:
        bar.close()
    table = {name: np.asarray(values) for name, values in columns.items()}
    for k, column in enumerate(np.asarray(wheels).T):
        table[f"final_wheel_speed_{k + 1}_rad_s"] = column
    metadata = {"sweep_file": spec.source, "sweep": spec.text, "robot": robot, "controller": fleet.sim.controller_name,
                "duration_s": spec.duration_s or fleet.robot.default_duration_s, "overrides": list(spec.overrides),
                "cubli_mj_version": _installed_version(), "mujoco_version": mujoco.__version__,
                "git_revision": _git_revision()}
    swept = SweepResult(robot, fleet.sim.controller_name, table, metadata)
    if out is not None:
        swept.written = swept.save(out, worst=(lambda path: log_worst(swept, fleet, spec, path, worst))
                                   if worst else None)
    return swept
