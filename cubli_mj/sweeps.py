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

    [axes]                        # each axis: values = [...], or from/to/steps (a grid), or a random draw:
                                  # uniform = [lo, hi] or normal = [mean, std]
    tilt_deg = {from = 0.0, to = 40.0, steps = 21}      # the robot's tilt (its tilt_meaning), at rest
    direction_deg = {from = 0.0, to = 330.0, steps = 12}  # which way the tilt points [deg] (ball-joint robots)
    heading_deg = {values = [0.0, 90.0]}                # the whole start turned about the vertical [deg]
    tilt_rate_deg_s = {values = [0.0, 20.0]}            # the tilt's initial rate [deg/s] (> 0: away from upright)
    wheel_speed_rad_s = {values = [0.0, 200.0]}         # every wheel's initial rate (robots with wheel states)
    push_Nm = {values = [0.1, 0.3]}                     # a torque push (timing and axis: [sweep] push)
    motor_offset_Nm = {values = [0.2, 0.4]}             # a motor-torque offset ([sweep] motor_offset)
    "plant.structure.mass" = {uniform = [-10, 10], percent = true}     # the plant's parameter, run by run
    "controller.controller.kp" = {values = [40.0, 60.0]}               # the controller's parameter (gains or
                                                                       # its nominal model), run by run

A ``plant.SECTION.KEY`` axis changes that parameter of the MuJoCo model (and the motor limits) a run steps,
while the controller keeps the nominal parameters: a plant-model mismatch; ``controller.SECTION.KEY`` changes
what the controller is built from (its gains, its nominal model) while the plant stays nominal. A vector
parameter's component is ``KEY[i]`` (e.g. ``"plant.structure.com_offset[0]"``). With ``percent = true`` the
axis's values are percent changes of the nominal value (the table keeps the percent).

The runs are every combination of the grid axes, each with ``samples`` draws of the random axes (drawn from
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
    "push": (dict, {}, "a table {t_start_s, duration_s, axis = [x, y, z]}"),
    "motor_offset": (dict, {}, "a table {t_start_s, duration_s, motors = [w1, w2, ...]}"),
}
#: the disturbance axes' settings in [sweep] and their defaults: a push about the world x axis at 1 s for 0.1 s,
#: and Bobrow §9.4's motor disturbance (motors 1 and 2 at 1 s for 0.2 s)
DISTURBANCE_DEFAULTS = {"push": {"t_start_s": 1.0, "duration_s": 0.1, "axis": [1.0, 0.0, 0.0]},
                        "motor_offset": {"t_start_s": 1.0, "duration_s": 0.2, "motors": [1.0, 1.0, 0.0]}}
#: the axes a sweep may vary: unit and meaning
AXES = {
    "tilt_deg": "the initial tilt [deg] (the robot's tilt_meaning), at rest",
    "direction_deg": "which way the initial tilt points, turned about the vertical from the robot's own [deg] "
                     "(robots on a ball joint)",
    "heading_deg": "the whole start (tilt and heading) turned about the vertical: a heading error [deg]",
    "wheel_speed_rad_s": "every wheel's initial rate relative to the body [rad/s]",
    "tilt_rate_deg_s": "the initial rate of the tilt [deg/s] (> 0: falling further; robots on a ball joint)",
    "push_Nm": "the size [N m] of a torque push on the robot's body ([sweep] push: when, how long, about what)",
    "motor_offset_Nm": "the size [N m] of a torque added to the motors' requests ([sweep] motor_offset)",
    "plant.SECTION.KEY": "a parameter of the plant the run steps (the controller keeps the nominal one)",
    "controller.SECTION.KEY": "a parameter the run's controller is built from (gains, its nominal model)",
}
#: the forms of an [axes] entry (a grid, or a random draw), and the modifier of parameter axes
AXIS_FORMS = {"values": {"values"}, "range": {"from", "to", "steps"}, "uniform": {"uniform"}, "normal": {"normal"}}
PARAMETER_TARGETS = ("plant", "controller")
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
    random: dict[str, tuple[str, float, float]]  # axis -> ("uniform", lo, hi) or ("normal", mean, std)
    percent: frozenset = frozenset()  # the parameter axes given in percent of the nominal value
    push: Mapping = field(default_factory=dict)
    motor_offset: Mapping = field(default_factory=dict)

    @property
    def axes(self) -> list[str]:
        return [*self.grid, *self.random]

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
    """('grid', values) or ('random', (kind, a, b)) of one [axes] entry, and whether it is in percent."""
    if not isinstance(spec, Mapping):
        raise ParamError(f"{where}: expected a table such as {{values = [...]}}, {{from = 0, to = 40, steps = 21}}, "
                         "{uniform = [lo, hi]} or {normal = [mean, std]}")
    percent = spec.get("percent", False)
    if not isinstance(percent, bool):
        raise ParamError(f"{where}.percent = {percent!r}: must be true or false")
    if percent and not name.startswith(tuple(f"{t}." for t in PARAMETER_TARGETS)):
        raise ParamError(f"{where}.percent: only parameter axes (plant.*, controller.*) take percent")
    keys = set(spec) - {"percent"}
    form = next((f for f, wanted in AXIS_FORMS.items() if keys == wanted), None)
    if form is None:
        raise ParamError(f"{where} has keys {sorted(spec)}: give exactly one of values, from/to/steps, uniform or "
                         "normal (and, on a parameter axis, percent)")
    if form == "values":
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise ParamError(f"{where}.values: must be a non-empty list of numbers")
        return "grid", np.array([_number(v, f"{where}.values") for v in values]), percent
    if form == "range":
        steps = _number(spec["steps"], f"{where}.steps", int)
        if steps < 1:
            raise ParamError(f"{where}.steps = {steps}: must be >= 1")
        return ("grid", np.linspace(_number(spec["from"], f"{where}.from"), _number(spec["to"], f"{where}.to"), steps),
                percent)
    pair = spec[form]
    if not isinstance(pair, list) or len(pair) != 2:
        raise ParamError(f"{where}.{form}: must be " + ("[lo, hi]" if form == "uniform" else "[mean, std]"))
    a, b = (_number(x, f"{where}.{form}") for x in pair)
    if form == "uniform" and not a < b:
        raise ParamError(f"{where}.uniform = {pair}: needs lo < hi")
    if form == "normal" and not b > 0:
        raise ParamError(f"{where}.normal = {pair}: needs std > 0")
    return "random", (form, a, b), percent


def _leaves(axes: Mapping, prefix: str = ""):
    """(name, entry) of every [axes] entry, nested tables flattened: ``[axes.plant.structure] mass = {...}`` and
    ``"plant.structure.mass" = {...}`` name the same axis."""
    for key, value in axes.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value and not (set(value) & set().union(*AXIS_FORMS.values())):
            yield from _leaves(value, name + ".")
        else:
            yield name, value


def parameter_axis(name: str) -> tuple[str, str, str, int | None] | None:
    """(target, section, key, component or None) of a ``plant.SECTION.KEY[i]`` or ``controller.SECTION.KEY[i]``
    axis name; None for any other name."""
    target, _, rest = name.partition(".")
    if target not in PARAMETER_TARGETS or rest.count(".") != 1:
        return None
    section, key = rest.split(".")
    index = None
    if key.endswith("]") and "[" in key:
        key, _, number = key[:-1].partition("[")
        if not number.isdigit():
            return None
        index = int(number)
    return target, section, key, index


def _disturbance_setting(kind: str, value, where: str) -> dict:
    """[sweep] push / motor_offset: the defaults updated by the table given, validated."""
    defaults = DISTURBANCE_DEFAULTS[kind]
    if not isinstance(value, Mapping) or set(value) - set(defaults):
        raise ParamError(f"{where}: must be a table with keys among {', '.join(defaults)}")
    merged = {**defaults, **value}
    t_start = _number(merged["t_start_s"], f"{where}.t_start_s")
    duration = _number(merged["duration_s"], f"{where}.duration_s")
    if t_start < 0 or duration <= 0:
        raise ParamError(f"{where}: needs t_start_s >= 0 and duration_s > 0")
    vector_key = "axis" if kind == "push" else "motors"
    vector = merged[vector_key]
    if not isinstance(vector, list) or not vector or (kind == "push" and len(vector) != 3):
        raise ParamError(f"{where}.{vector_key}: must be a list of " + ("three numbers" if kind == "push" else
                                                                        "one weight per motor"))
    return {"t_start_s": t_start, "duration_s": duration,
            vector_key: [_number(x, f"{where}.{vector_key}") for x in vector]}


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
        elif kind is dict:
            values[key] = value
        else:
            number = _number(value, here, kind)
            if (key == "duration_s" and not number > 0) or (kind is int and number < (1 if key == "chunk" else 0)):
                raise ParamError(f"{here} = {value!r}: must be {what}")
            values[key] = number
    axes = raw.get("axes", {})
    if not axes:
        raise ParamError(f"{where}: no [axes]; give at least one of {', '.join(AXES)}")
    grid, random, percent = {}, {}, set()
    for name, entry in _leaves(axes):
        if name not in AXES and parameter_axis(name) is None:
            raise ParamError(f"{where}: unknown axis {name!r} in [axes]; allowed: {', '.join(AXES)} (KEY[i] for a "
                             "vector's component)")
        form, value, in_percent = _axis(name, entry, f"{where}: [axes] {name}")
        (grid if form == "grid" else random)[name] = value
        if in_percent:
            percent.add(name)
    if random and values["samples"] < 1:
        raise ParamError(f"{where}: random axes ({', '.join(random)}) need [sweep] samples >= 1")
    if values["samples"] and not random:
        raise ParamError(f"{where}: [sweep] samples = {values['samples']} but no axis is random")
    disturbances = {}
    for kind, axis in (("push", "push_Nm"), ("motor_offset", "motor_offset_Nm")):
        if values[kind] and axis not in grid and axis not in random:
            raise ParamError(f"{where}: [sweep] {kind} is set but no {axis} axis gives its size")
        disturbances[kind] = _disturbance_setting(kind, values[kind], f"{where}: [sweep] {kind}")
    return SweepSpec(where, text, values["controller"], values["duration_s"], values["seed"], values["samples"],
                     values["chunk"], values["overrides"], grid, random, frozenset(percent), disturbances["push"],
                     disturbances["motor_offset"])


def run_inputs(spec: SweepSpec) -> dict[str, np.ndarray]:
    """Every run's axis values, ``{axis: (runs,)}``: the grid's combinations (the first axis slowest), each with
    ``samples`` draws of the random axes from ``seed``."""
    names = list(spec.grid)
    points = list(itertools.product(*spec.grid.values())) or [()]
    draws = max(1, spec.samples)
    inputs = {name: np.repeat([p[k] for p in points], draws).astype(float) for k, name in enumerate(names)}
    rng = np.random.default_rng(spec.seed)
    for name, (kind, a, b) in spec.random.items():
        inputs[name] = getattr(rng, kind)(a, b, len(points) * draws)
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

    def save(self, out, worst=None) -> list[str]:
        """Write ``results.parquet`` (with the metadata), ``results.csv``, the figures, with ``worst`` (a function
        writing a rerun recording at the path it is given) ``worst_runs.rrd``, and ``summary.json`` into ``out``
        (a path, or an entered :class:`cubli_mj.fileio.OutputFolder`): staged, then swapped in as a set with
        ``summary.json`` last, so the folder holds this sweep's files or the previous ones, never a mix; returns
        the names written."""
        from cubli_mj.fileio import OutputFolder

        if isinstance(out, OutputFolder):
            return self._save_into(out, worst)
        with OutputFolder(Path(out)) as folder:
            return self._save_into(folder, worst)

    def _save_into(self, folder, worst) -> list[str]:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({k: pa.array(v) for k, v in self.columns.items()})
        table = table.replace_schema_metadata({k: json.dumps(v) for k, v in self.metadata.items()})
        pq.write_table(table, folder.stage("results.parquet"))
        names = list(self.columns)
        rows = "".join(",".join(map(str, r)) + "\n" for r in zip(*(self.columns[n].tolist() for n in names)))
        folder.stage("results.csv").write_text(",".join(names) + "\n" + rows)
        written = ["results.parquet", "results.csv"]
        for stem, figure in self.figures().items():
            figure.savefig(folder.stage(f"{stem}.png"), format="png", dpi=120)
            written.append(f"{stem}.png")
        worst_labels = None
        if worst is not None:
            worst_labels = worst(folder.stage("worst_runs.rrd"))
            written.append("worst_runs.rrd")
        summary = {"robot": self.robot, "controller": self.controller, "runs": self.runs,
                   "recovered": int(self.columns["recovered"].sum()), "robustness": self.robustness(),
                   "files": written + ["summary.json"],
                   **({"worst_runs": worst_labels} if worst_labels is not None else {}), **self.metadata}
        folder.stage("summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        folder.commit(written + ["summary.json"])
        return written + ["summary.json"]

    def axes(self) -> list[str]:
        """The table's axis columns (those before the metrics)."""
        names = list(self.columns)
        return names[:names.index(METRICS[0])]

    def robustness(self, bins: int = 5) -> dict:
        """Per axis: the runs in each part of its range (a grid axis: each value; a random one: ``bins``
        quantile bins), with the fraction recovered, the fraction diverged and the median settling time."""
        c = self.columns
        table = {}
        for axis in self.axes():
            x = np.asarray(c[axis], float)
            distinct = np.unique(x)
            if len(distinct) <= max(bins, 12):
                parts = [(float(v), float(v), x == v) for v in distinct]
            else:
                edges = np.quantile(x, np.linspace(0.0, 1.0, bins + 1))
                parts = [(float(lo), float(hi), (x >= lo) & ((x < hi) if k < bins - 1 else (x <= hi)))
                         for k, (lo, hi) in enumerate(zip(edges[:-1], edges[1:]))]
            rows = []
            for lo, hi, inside in parts:
                settled = c["settling_time_s"][inside]
                settled = settled[np.isfinite(settled)]
                rows.append({"from": lo, "to": hi, "runs": int(inside.sum()),
                             "recovered_fraction": float(np.mean(c["recovered"][inside])),
                             "diverged_fraction": float(np.mean(c["diverged"][inside])),
                             "median_settling_time_s": float(np.median(settled)) if len(settled) else None})
            table[axis] = rows
        return table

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
        fig = Figure(figsize=(9.0, 5.5), layout="constrained")
        for k, (metric, label) in enumerate((("max_tilt_deg", "peak tilt [deg]"),
                                             ("settling_time_s", "settling time [s] (settled runs)"),
                                             ("max_abs_torque_Nm", "peak motor torque [N m]"),
                                             ("max_abs_wheel_speed_rad_s", "peak wheel speed [rad/s]"))):
            ax = fig.add_subplot(2, 2, k + 1)
            values = np.sort(c[metric][np.isfinite(c[metric])])
            ax.step(values, np.arange(1, len(values) + 1) / max(1, len(c[metric])), where="post")
            ax.set_xlabel(label)
            ax.set_ylabel("fraction of runs")
            ax.grid(alpha=0.3)
        fig.suptitle(f"{self.robot} / {self.controller}: distributions of the metrics over {self.runs} runs")
        figures["metric_distributions"] = fig
        varied = [axis for axis in self.axes() if axis not in ("tilt_deg", "direction_deg", "heading_deg",
                                                               "tilt_rate_deg_s")]
        if varied:
            fig = Figure(figsize=(7.0, 2.6 * len(varied)), layout="constrained")
            for k, (axis, rows) in enumerate((a, self.robustness()[a]) for a in varied):
                ax = fig.add_subplot(len(varied), 1, k + 1)
                middle = [0.5 * (r["from"] + r["to"]) for r in rows]
                ax.plot(middle, [r["recovered_fraction"] for r in rows], "o-", label="recovered")
                ax.plot(middle, [r["diverged_fraction"] for r in rows], "x--", label="diverged")
                ax.set_xlabel(axis)
                ax.set_ylim(-0.05, 1.05)
                ax.set_ylabel("fraction")
                ax.legend(fontsize="small")
            fig.suptitle(f"{self.robot} / {self.controller}: robustness over each varied axis")
            figures["robustness"] = fig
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


def tilt_axis_in_body(q, q_up, spec: SweepSpec) -> np.ndarray:
    """The unit axis, in the body frame (a ball joint's qvel), of the rotation that takes the upright attitude
    ``q_up`` to ``q`` (world frame): turning about it increases the tilt."""
    from cubli_mj import quaternion as quat

    rotation = quat.multiply(q, quat.conjugate(q_up))
    axis = np.asarray(rotation[1:]) * np.sign(rotation[0] or 1.0)
    if np.linalg.norm(axis) < 1e-12:
        raise ParamError(f"{spec.source}: axis tilt_rate_deg_s: a start at zero tilt has no direction to fall in")
    return quat.to_matrix(q).T @ (axis / np.linalg.norm(axis))


def starts(fleet, spec: SweepSpec, inputs: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The initial (qpos, qvel) of the runs whose axis values are ``inputs`` (``{axis: (k,)}``): at rest tilted
    by ``tilt_deg`` (default the controller's start), the tilt pointed ``direction_deg`` further round about the
    vertical (the attitude's rotation from upright turned, :func:`cubli_mj.regions.turned_attitude`: the same
    tilt relative to the world, another side of the body down), the whole start turned about the vertical by
    ``heading_deg`` (the tilt keeps its side of the body, the heading changes), the tilt changing at
    ``tilt_rate_deg_s`` (about :func:`tilt_axis_in_body`), every wheel at ``wheel_speed_rad_s``."""
    from cubli_mj import quaternion as quat
    from cubli_mj.regions import turned_attitude

    count = len(next(iter(inputs.values())))
    qpos, qvel = fleet.initial_states(inputs.get("tilt_deg", np.full(count, fleet.robot.start_tilt_deg(
        fleet.sim.controller_name))))
    def upright_attitude(axis: str):
        """The ball joint's attitude at zero tilt, which the axis ``axis`` turns the starts from."""
        if not fleet.robot.attitude_is_pivot_ball:
            raise ParamError(f"{spec.source}: axis {axis}: the {fleet.robot.name}'s attitude is not a ball joint's"
                             + ("; turn its start with heading_deg" if axis == "direction_deg" else ""))
        return fleet.initial_states(np.zeros(1))[0][0, :4]

    if "direction_deg" in inputs:
        q_up = upright_attitude("direction_deg")
        for k, angle in enumerate(np.radians(inputs["direction_deg"])):
            qpos[k, :4] = turned_attitude(qpos[k, :4], q_up, float(angle))
    if "heading_deg" in inputs:
        for k, angle in enumerate(np.radians(inputs["heading_deg"])):
            qpos[k] = fleet.robot.turn_about_vertical(qpos[k], quat.from_axis_angle((0.0, 0.0, 1.0), float(angle)))
    if "tilt_rate_deg_s" in inputs:
        q_up = upright_attitude("tilt_rate_deg_s")
        for k, rate in enumerate(np.radians(inputs["tilt_rate_deg_s"])):
            qvel[k, :3] = rate * tilt_axis_in_body(qpos[k, :4], q_up, spec)
    if "wheel_speed_rad_s" in inputs:
        rates = fleet.robot.wheel_rates(fleet.params)
        if rates is None:
            raise ParamError(f"{spec.source}: axis wheel_speed_rad_s: the {fleet.robot.name} has no wheel-rate state")
        qvel[:, rates] = np.asarray(inputs["wheel_speed_rad_s"])[:, None]
    return qpos, qvel


def _nominal(params, spec: SweepSpec, name: str, section: str, key: str, index: int | None):
    """The nominal value of a parameter axis (the whole vector for a component), checked to be a number."""
    values = params.as_dict()
    if section not in values or key not in values[section]:
        raise ParamError(f"{spec.source}: [axes] {name}: the {params.robot} has no parameter {section}.{key}")
    value = values[section][key]
    if index is not None:
        if not isinstance(value, (list, tuple)) or not index < len(value):
            raise ParamError(f"{spec.source}: [axes] {name}: {section}.{key} has no component {index}")
        return list(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamError(f"{spec.source}: [axes] {name}: {section}.{key} = {value!r} is not a number to vary")
    return value


def per_run_setup(params, spec: SweepSpec, inputs: Mapping[str, np.ndarray]) -> dict:
    """What the runs whose axis values are ``inputs`` change besides their start, for :class:`cubli_mj.fleet.Fleet`
    and :meth:`cubli_mj.fleet.Fleet.run`: ``plant_params`` and ``controller_params`` (one parameter set per run,
    or None when no axis varies that side; runs with the same values share one) and ``disturbances`` (one per
    run, or None)."""
    from cubli_mj.disturbances import Disturbances, MotorOffset, Push

    count = len(next(iter(inputs.values())))
    changes: dict[str, list[dict]] = {target: [{} for _ in range(count)] for target in PARAMETER_TARGETS}
    varied = set()
    for name in spec.axes:
        parsed = parameter_axis(name)
        if parsed is None:
            continue
        target, section, key, index = parsed
        varied.add(target)
        nominal = _nominal(params, spec, name, section, key, index)
        base = nominal if index is None else nominal[index]
        for k, v in enumerate(np.asarray(inputs[name], float).tolist()):
            value = base * (1.0 + v / 100.0) if name in spec.percent else v
            if index is None:
                changes[target][k][f"{section}.{key}"] = value
            else:
                vector = changes[target][k].setdefault(f"{section}.{key}", list(nominal))
                vector[index] = value
    setup: dict[str, Any] = {"plant_params": None, "controller_params": None, "disturbances": None}
    for target in varied:
        made: dict = {}
        per_run = []
        for change in changes[target]:
            signature = json.dumps(change, sort_keys=True)
            if signature not in made:
                try:
                    made[signature] = params.with_overrides(change)
                except ParamError as exc:
                    raise ParamError(f"{spec.source}: [axes] {target} parameter: {exc}") from None
            per_run.append(made[signature])
        setup[f"{target}_params"] = per_run
    if "push_Nm" in inputs or "motor_offset_Nm" in inputs:
        shocks = []
        for k in range(count):
            pushes, offsets = (), ()
            if "push_Nm" in inputs:
                axis = np.asarray(spec.push["axis"], float)
                torque = float(inputs["push_Nm"][k]) * axis / np.linalg.norm(axis)
                pushes = (Push(spec.push["t_start_s"], spec.push["duration_s"], torque=tuple(torque.tolist())),)
            if "motor_offset_Nm" in inputs:
                size = float(inputs["motor_offset_Nm"][k])
                offsets = (MotorOffset(tuple(w * size for w in spec.motor_offset["motors"]),
                                       spec.motor_offset["t_start_s"], spec.motor_offset["duration_s"]),)
            shocks.append(Disturbances(pushes=pushes, motor_offsets=offsets))
        setup["disturbances"] = shocks
    return setup


def worst_runs(result: "SweepResult", count: int) -> list[int]:
    """The rows of the ``count`` worst runs: those that diverged, earliest first, then the largest peak tilts."""
    c = result.columns
    order = sorted(range(result.runs), key=lambda k: (not c["diverged"][k],
                                                       c["divergence_time_s"][k] if c["diverged"][k] else 0.0,
                                                       -c["max_tilt_deg"][k]))
    return order[:count]


def log_worst(result: "SweepResult", fleet, spec: SweepSpec, path: Path, count: int) -> list[str]:
    """Re-simulate the ``count`` worst runs on the single path (``Sim.run``, each with its own plant, controller
    and disturbances) and write them into one rerun recording at ``path``, each under its own entity root;
    returns their labels."""
    from cubli_mj.rerun_log import LoggedRun, write_runs_rrd
    from cubli_mj.sim import make

    rows = worst_runs(result, count)
    inputs = {name: result.columns[name][rows] for name in spec.axes}
    qpos, qvel = starts(fleet, spec, inputs)
    setup = per_run_setup(fleet.params, spec, inputs)
    name = fleet.sim.controller_name
    logged = []
    for k, row in enumerate(rows):
        label = f"run {row}: " + ", ".join(f"{axis} {inputs[axis][k]:.4g}" for axis in inputs)
        own = setup["controller_params"]
        sim = make(fleet.robot.name, params=(setup["plant_params"] or [fleet.params] * len(rows))[k],
                   controller=name if own is None else fleet.robot.make_controller(name, own[k]))
        run = sim.run(spec.duration_s, state=(qpos[k], qvel[k]),
                      disturbances=None if setup["disturbances"] is None else setup["disturbances"][k])
        logged.append(LoggedRun(label, sim.model, run.trajectory, run.panels()))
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
    from cubli_mj.robots import get_robot
    from cubli_mj.sim import resolve_params

    size = len(next(iter(inputs.values())))
    nominal = resolve_params(get_robot(robot), params, spec.overrides)
    setup = per_run_setup(nominal, spec, inputs)
    fleet = Fleet(robot, size, controller=spec.controller, params=nominal, nthread=threads,
                  controller_params=setup["controller_params"], plant_params=setup["plant_params"])
    result = fleet.run(spec.duration_s, states=starts(fleet, spec, inputs), disturbances=setup["disturbances"])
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
    import signal
    import threading

    if ray.is_initialized():
        return False
    # ray.init puts its own SIGTERM handler in place (sys.exit, and its core's stack dump on stderr): the
    # caller's handlers go back afterwards, so that a signal stops a sweep the way the caller chose
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)} \
        if threading.current_thread() is threading.main_thread() else {}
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
    finally:
        for signum, handler in handlers.items():
            if handler is not None:  # None: a handler not set from Python, which cannot be put back
                signal.signal(signum, handler)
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
        out: a directory (or an entered :class:`cubli_mj.fileio.OutputFolder`) for the table, the figures,
            ``worst_runs.rrd`` and ``summary.json``, swapped in as a set; None writes nothing.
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
    first = per_run_setup(local.params, spec, _slice(inputs, 0, 1))  # the parameter and disturbance axes too
    if first["disturbances"] is not None:
        from cubli_mj.fleet import FleetDisturbances

        FleetDisturbances(local.model, first["disturbances"], local.robot.main_body)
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
