"""The seeds' experiments, one command each: ``cubli-mj experiment NAME [--out DIR]``.

An experiment reruns one figure or one claim of a seed on this project's plants and says honestly whether the
simulation agrees. Each robot's experiments live with the robot, in ``cubli_mj/robots/<robot>/experiments.py``
(a module-level list ``EXPERIMENTS`` of :class:`Experiment`); this module collects them, judges the claims and
writes the artefacts.

A run of an experiment produces an :class:`Outcome`: the claims it checked (:class:`Claim`, each built by
:func:`close_to`, :func:`within`, :func:`holds` or :func:`not_comparable`, so that the verdict is always
computed from the measured value and the stated tolerance, never chosen), the matplotlib figures laid out like
the seed's, and the simulations behind them. :func:`write` puts into the output directory

* ``<figure>.png`` for each figure,
* ``run.rrd``: every simulation of the experiment, each under its own entity root (``<run label>/world``,
  ``<run label>/plots``),
* ``summary.json`` last: the claims with their verdicts and reasons, the measured details, what was written.

The files are staged and swapped in as a set, ``summary.json`` last, under the folder's lock
(:class:`cubli_mj.fileio.OutputFolder`); the files an earlier run wrote there and this one does not are removed
as the folder's manifest lists them (never as a ``summary.json`` lists them: that file may be anyone's), and no
other file in the directory is touched.
"""

from __future__ import annotations

import contextvars
import importlib
import json
import math
import re
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from cubli_mj.fileio import OutputFolder
from cubli_mj.params import ParamError

AGREES, DIFFERS, NOT_COMPARABLE = "agrees", "differs", "not comparable"
VERDICTS = (AGREES, DIFFERS, NOT_COMPARABLE)


@dataclass(frozen=True)
class Claim:
    """One statement of a seed against what the simulation measured.

    ``claim`` quotes or paraphrases the seed with its source; ``quantity`` names what is measured, with its
    unit; ``seed_value`` is the seed's number (or None when the seed states a property without one);
    ``tolerance`` says what counts as agreeing, in the quantity's unit or in words; ``reason`` explains the
    verdict (for "differs", why the simulation and the seed part, with the erratum if there is one).
    """

    claim: str
    quantity: str
    seed_value: Any
    measured: Any
    tolerance: Any
    verdict: str
    reason: str

    def as_dict(self) -> dict:
        return asdict(self)


def _number(value: float, what: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{what} is not a finite number: {value}")
    return value


def close_to(claim: str, quantity: str, seed_value: float, measured: float | None, tolerance: float, *,
             relative: bool = False, if_differs: str, if_agrees: str = "") -> Claim:
    """The seed gives a number: agrees when ``|measured - seed_value| <= tolerance`` (absolute, or relative to
    ``|seed_value|`` with ``relative``). ``measured`` None (the quantity never occurred, e.g. a run that never
    settled) differs. ``if_differs`` is the reason reported when it differs (mandatory: a disagreement must be
    explained); ``if_agrees`` is added to the automatic reason when it agrees."""
    seed_value = _number(seed_value, "seed_value")
    if relative and seed_value == 0.0:
        raise ValueError("a tolerance relative to a seed value of 0 allows nothing: give an absolute one")
    allowed = _number(tolerance, "tolerance") * (abs(seed_value) if relative else 1.0)
    tol_text = f"{tolerance:g} x |seed|" if relative else tolerance
    if measured is None:
        return Claim(claim, quantity, seed_value, None, tol_text, DIFFERS, if_differs)
    measured = _number(measured, "measured")
    error = abs(measured - seed_value)
    if error <= allowed:
        reason = f"|measured - seed| = {error:.3g} <= {allowed:.3g}" + (f"; {if_agrees}" if if_agrees else "")
        return Claim(claim, quantity, seed_value, measured, tol_text, AGREES, reason)
    return Claim(claim, quantity, seed_value, measured, tol_text, DIFFERS,
                 f"|measured - seed| = {error:.3g} > {allowed:.3g}: {if_differs}")


def within(claim: str, quantity: str, measured: float | None, *, lower: float | None = None,
           upper: float | None = None, seed_value: Any = None, if_differs: str, if_agrees: str = "") -> Claim:
    """The seed states a bound ("settles in less than 1 s"): agrees when ``lower <= measured <= upper``."""
    if lower is None and upper is None:
        raise ValueError("within() needs a lower or an upper bound")
    bounds = {"lower": lower, "upper": upper}
    if measured is None:
        return Claim(claim, quantity, seed_value, None, bounds, DIFFERS, if_differs)
    measured = _number(measured, "measured")
    ok = (lower is None or measured >= lower) and (upper is None or measured <= upper)
    text = " and ".join(t for t in (f">= {lower:g}" if lower is not None else "",
                                    f"<= {upper:g}" if upper is not None else "") if t)
    if ok:
        return Claim(claim, quantity, seed_value, measured, bounds, AGREES,
                     f"{measured:.4g} {text}" + (f"; {if_agrees}" if if_agrees else ""))
    return Claim(claim, quantity, seed_value, measured, bounds, DIFFERS, f"{measured:.4g} is not {text}: {if_differs}")


def holds(claim: str, quantity: str, measured: bool, *, expected: bool = True, if_differs: str,
          if_agrees: str = "", evidence: str = "") -> Claim:
    """The seed states a yes/no property ("the linear controller does not recover"): agrees when the
    simulation shows the same. ``evidence`` names the numbers the yes/no was read from."""
    measured = bool(measured)
    why = f" ({evidence})" if evidence else ""
    if measured == expected:
        return Claim(claim, quantity, expected, measured, "same yes/no", AGREES,
                     f"observed{why}" + (f"; {if_agrees}" if if_agrees else ""))
    return Claim(claim, quantity, expected, measured, "same yes/no", DIFFERS, f"not observed{why}: {if_differs}")


def not_comparable(claim: str, quantity: str, seed_value: Any, measured: Any, why: str) -> Claim:
    """A claim the simulation cannot test as stated (a hardware effect the model leaves out, a figure without
    numbers); ``why`` says what stands in the way. The measured value is still reported."""
    if not why:
        raise ValueError("not_comparable() needs the reason")
    return Claim(claim, quantity, seed_value, measured, None, NOT_COMPARABLE, why)


@dataclass
class Outcome:
    """What one run of an experiment produced.

    ``runs`` are :class:`cubli_mj.rerun_log.LoggedRun` (at least one: every experiment writes a ``run.rrd``);
    ``figures`` maps a file stem (``"fig63"``) to a matplotlib ``Figure``; ``details`` holds further measured
    values (JSON-able) for ``summary.json``.
    """

    claims: list[Claim]
    figures: dict[str, Any]
    runs: list
    details: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    """One seed experiment. ``run()`` computes it (no files); ``slow`` marks those that take more than ~20 s
    of wall time on a 2-core machine (the default test suite runs the others)."""

    name: str
    robot: str
    source: str
    title: str
    run: Callable[[], Outcome]
    slow: bool = False
    #: the experiment this one repeats on another plant (the same claims in the same order), if any: the doc lists
    #: the verdicts that change between the two
    twin_of: str | None = None


@dataclass
class SimRun:
    """One simulation of an experiment: its parameters, trajectory, the ``simulate`` summary and the logged
    run (for ``run.rrd``)."""

    label: str
    params: Any
    trajectory: Any
    summary: dict
    logged: Any


@dataclass(frozen=True)
class Substitute:
    """What :func:`run_experiment` puts in place of an experiment's own choices: a controller (a name, or an
    object of the Controller protocol) for every simulation, and a base parameter set (a :class:`Params`, a
    file path or a mapping) under the experiment's overrides. None keeps the experiment's."""

    controller: Any = None
    params: Any = None


_SUBSTITUTE: contextvars.ContextVar[Substitute] = contextvars.ContextVar("cubli_mj_experiment_substitute",
                                                                         default=Substitute())


def base_params(robot_name: str, overrides: Sequence[str] = ()):
    """An experiment's parameters: the shipped file (or the parameter set given to :func:`run_experiment`) with
    the experiment's ``overrides`` (``--set`` strings) on top."""
    from cubli_mj.robots import get_robot
    from cubli_mj.sim import resolve_params

    return resolve_params(get_robot(robot_name), _SUBSTITUTE.get().params, overrides)


def logged_run(robot_name: str, label: str, duration: float, *, controller: str | None = None,
               controller_object=None, tilt_deg: float | None = None, state=None, overrides: Sequence[str] = (),
               params=None, disturbances=None, seed: int = 0, series: Callable | None = None,
               estimator: str = "none") -> SimRun:
    """Simulate one run of an experiment through :func:`cubli_mj.make`, exactly as ``cubli-mj simulate`` would:
    the initial ``state`` (qpos, qvel) or ``tilt_deg``; a controller name (``controller``) or object
    (``controller_object``), either replaced by :func:`run_experiment`'s substitute; ``params`` (default
    :func:`base_params` of ``overrides``). ``series(params, trajectory)``, if given, replaces the robot's
    ``log_series`` for the plot panels of the log. With ``estimator`` the controller acts on that estimator's
    state from the robot's sensors (noise drawn from ``seed``), and the log shows both."""
    from cubli_mj.rerun_log import LoggedRun
    from cubli_mj.sim import make

    if params is None:
        params = base_params(robot_name, overrides)
    substitute = _SUBSTITUTE.get().controller
    chosen = substitute if substitute is not None else (controller_object if controller_object is not None
                                                        else controller)
    sim = make(robot_name, controller=chosen, estimator=estimator, params=params)
    run = sim.run(duration, tilt_deg=tilt_deg, state=state, seed=seed, disturbances=disturbances)
    logged = LoggedRun(label, sim.model, run.trajectory, run.panels(series))
    return SimRun(label, params, run.trajectory, run.summary, logged)


def figure(rows: int, cols: int, title: str, *, width_in: float = 9.0, row_height_in: float = 2.4):
    """A matplotlib Figure (never pyplot: no global state) with a ``rows x cols`` grid of axes, for an
    experiment's seed-like figure; returns (figure, 2-D array of axes)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, row_height_in * rows + 0.8), layout="constrained")
    fig.suptitle(title)
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat:
        ax.grid(True, color="0.85", linewidth=0.6)
    return fig, axes


def all_experiments() -> dict[str, Experiment]:
    """Every robot's experiments by name, in the robots' registry order."""
    from cubli_mj.robots import ROBOTS, get_robot

    found: dict[str, Experiment] = {}
    for robot_name in ROBOTS:
        try:
            module = importlib.import_module(f"{get_robot(robot_name).package}.experiments")
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.endswith(".experiments"):
                continue  # a robot without experiments
            raise
        for experiment in module.EXPERIMENTS:
            if experiment.name in found:
                raise RuntimeError(f"two experiments are named {experiment.name!r}")
            found[experiment.name] = experiment
    return found


def get_experiment(name: str) -> Experiment:
    experiments = all_experiments()
    if name not in experiments:
        raise ParamError(f"unknown experiment {name!r}; `cubli-mj experiment --list` shows the "
                         f"{len(experiments)} there are")
    return experiments[name]


def verdict_counts(claims: Sequence[Claim]) -> dict[str, int]:
    return {v: sum(c.verdict == v for c in claims) for v in VERDICTS}


def outcome_summary(experiment: Experiment, outcome: Outcome, wall_time_s: float, figures: Sequence[str] = (),
                    substitute: Substitute = Substitute()) -> dict:
    """The experiment's ``summary.json`` dict: the claims with their verdicts and reasons, the measured details,
    the runs, the figures written, and what :func:`run_experiment` substituted (if anything)."""
    import mujoco

    from cubli_mj.run import controller_name, jsonable

    for claim in outcome.claims:
        if claim.verdict not in VERDICTS:
            raise ValueError(f"experiment {experiment.name}: verdict {claim.verdict!r} is not one of {VERDICTS}")
    summary = {
        "experiment": experiment.name,
        "robot": experiment.robot,
        "source": experiment.source,
        "title": experiment.title,
        "verdicts": verdict_counts(outcome.claims),
        "claims": [c.as_dict() for c in outcome.claims],
        "details": outcome.details,
        "runs": [r.label for r in outcome.runs],
        "figures": list(figures),
        "wall_time_s": wall_time_s,
        "mujoco_version": mujoco.__version__,
    }
    if experiment.twin_of is not None:
        summary["twin_of"] = experiment.twin_of
    if substitute != Substitute():
        summary["substituted"] = {
            "controller": None if substitute.controller is None else (
                substitute.controller if isinstance(substitute.controller, str)
                else controller_name(substitute.controller)),
            "params": (substitute.params if substitute.params is None or isinstance(substitute.params, Mapping)
                       else str(getattr(substitute.params, "source", substitute.params))),
            "note": "the seed's claims are judged on the substituted controller or parameters",
        }
    return jsonable(summary)


def write(experiment: Experiment, outcome: Outcome, out, wall_time_s: float,
          substitute: Substitute = Substitute()) -> list[str]:
    """Write the experiment's artefacts into ``out`` (a path, or an entered :class:`cubli_mj.fileio.OutputFolder`;
    see the module docstring); returns the names written."""
    if not outcome.runs:
        raise ValueError(f"experiment {experiment.name}: no simulation to log in run.rrd")
    summary = outcome_summary(experiment, outcome, wall_time_s, [f"{stem}.png" for stem in outcome.figures],
                              substitute)  # checks the verdicts before anything is touched
    if isinstance(out, OutputFolder):
        return _write_into(experiment, outcome, out, summary)
    with OutputFolder(Path(out)) as folder:
        return _write_into(experiment, outcome, folder, summary)


def _write_into(experiment: Experiment, outcome: Outcome, folder: OutputFolder, summary: dict) -> list[str]:
    from cubli_mj import rerun_log

    written = []
    for stem, figure in outcome.figures.items():
        figure.savefig(folder.stage(f"{stem}.png"), format="png", dpi=120)
        written.append(f"{stem}.png")
    rerun_log.write_runs_rrd(folder.stage("run.rrd"), outcome.runs, f"{experiment.name}: {experiment.title}")
    written.append("run.rrd")
    folder.stage("summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    written.append("summary.json")
    folder.commit(written)
    return written


def run_experiment(name: str, out, *, controller=None, params=None) -> tuple[dict, list[str]]:
    """Run the experiment ``name`` (with ``controller`` and ``params`` in place of its own, see
    :class:`Substitute`) and, when ``out`` is given (a path or an entered
    :class:`cubli_mj.fileio.OutputFolder`), write its artefacts there; returns (summary, files written)."""
    experiment = get_experiment(name)
    substitute = Substitute(controller, params)
    token = _SUBSTITUTE.set(substitute)
    try:
        t0 = time.perf_counter()
        outcome = experiment.run()
        wall = time.perf_counter() - t0
    finally:
        _SUBSTITUTE.reset(token)
    if out is None:
        return outcome_summary(experiment, outcome, wall, [], substitute), []
    written = write(experiment, outcome, out, wall, substitute)
    folder = out.path if isinstance(out, OutputFolder) else Path(out)
    return json.loads((folder / "summary.json").read_text()), written


def format_summary(summary: dict) -> str:
    """A one-screen text version of an experiment's summary: one line per claim with its verdict."""
    counts = summary["verdicts"]
    lines = [f"{summary['experiment']} ({summary['source']}): {summary['title']}",
             f"  {counts[AGREES]} agree, {counts[DIFFERS]} differ, {counts[NOT_COMPARABLE]} not comparable "
             f"({summary['wall_time_s']:.1f} s wall)"]
    for c in summary["claims"]:
        measured = c["measured"]
        shown = f"{measured:.4g}" if isinstance(measured, float) else str(measured)
        lines.append(f"  [{c['verdict']}] {c['claim']}")
        lines.append(f"      {c['quantity']}: seed {c['seed_value']}, measured {shown}; {c['reason']}")
    return "\n".join(lines)


#: numbers printed with an exponent of -10 or below (rounding-level values, which differ from machine to machine)
_TINY = re.compile(r"-?\d+(?:\.\d+)?e-(?:1\d|[2-9]\d|\d{3,})")


def _cell(value) -> str:
    """A value for a markdown table cell: numbers to 4 significant digits, lists element-wise, no pipes;
    magnitudes below 1e-9, in numbers and in reason texts alike, as "<1e-9" (see :data:`_TINY`)."""
    if isinstance(value, bool) or value is None:
        text = "-" if value is None else ("yes" if value else "no")
    elif isinstance(value, (int, float)):
        text = f"{value:.4g}"
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(_cell(v) for v in value) + "]"
    elif isinstance(value, dict):
        text = ", ".join(f"{k} {_cell(v)}" for k, v in value.items() if v is not None)
    else:
        text = str(value)
    return _TINY.sub("<1e-9", text).replace("|", "\\|").replace("\n", " ")


def changed_verdicts(summaries: Sequence[dict]) -> list[str]:
    """The doc's lines listing, for every experiment repeated on another plant (``twin_of``), the claims whose
    verdict differs between the two (claims are matched by position: a twin checks the same claims)."""
    by_name = {s["experiment"]: s for s in summaries}
    twins = [s for s in summaries if s.get("twin_of") in by_name]
    if not twins:
        return []
    rows, unchanged = [], []
    for twin in twins:
        base = by_name[twin["twin_of"]]
        changed = [(b, t) for b, t in zip(base["claims"], twin["claims"]) if b["verdict"] != t["verdict"]]
        if not changed:
            unchanged.append(twin["twin_of"])
        for b, t in changed:
            rows.append(f"| {base['experiment']} | {_cell(b['claim'])} | {_cell(b['measured'])} | "
                        f"**{b['verdict']}** | {_cell(t['measured'])} | **{t['verdict']}** |")
    lines = ["", "## Verdicts that change on another plant", "",
             "Experiments repeated on another plant (`NAME-exact`: the Kugle's exact model, docs/errata.md K4) check",
             "the same claims; these are the ones whose verdict changes."
             + (f" Unchanged: {', '.join(unchanged)}." if unchanged else ""), ""]
    if rows:
        lines += ["| experiment | seed's claim | measured | verdict | measured on the twin | verdict on the twin |",
                  "|---|---|---|---|---|---|", *rows]
    return lines


def markdown_report(summaries: Sequence[dict]) -> str:
    """docs/experiments.md from experiment summaries (in the order given): a count of verdicts, then per
    experiment one row per claim with the seed's claim, our measured value, the verdict and its reason. Wall
    times are left out, so the text depends on the physics only."""
    total = {v: sum(s["verdicts"][v] for s in summaries) for v in VERDICTS}
    lines = [
        "# Seed experiments: claims, measured values, verdicts",
        "",
        "Generated by `scripts/run_experiments.py` from each experiment's `summary.json` (do not edit by hand;",
        "rerun the script). Each experiment: `cubli-mj experiment NAME` (writes `summary.json`, the figures and",
        "`run.rrd` into `runs/experiments/NAME`). A verdict is computed from the measured value and the stated",
        "tolerance; \"differs\" says why, with the erratum in `docs/errata.md` where there is one. Values below",
        "1e-9 (rounding level, different on every machine) are shown as <1e-9; the summaries keep them exact.",
        "",
        f"{len(summaries)} experiments, {sum(total.values())} claims: {total[AGREES]} agree, {total[DIFFERS]} differ, "
        f"{total[NOT_COMPARABLE]} not comparable.",
        "",
        "| experiment | source | agrees | differs | not comparable |",
        "|---|---|---|---|---|",
    ]
    for s in summaries:
        v = s["verdicts"]
        lines.append(f"| [{s['experiment']}](#{s['experiment'].replace('.', '')}) | {_cell(s['source'])} | "
                     f"{v[AGREES]} | {v[DIFFERS]} | {v[NOT_COMPARABLE]} |")
    lines += changed_verdicts(summaries)
    for s in summaries:
        lines += ["", f"## {s['experiment']}", "", f"{_cell(s['source'])}: {_cell(s['title'])}.", "",
                  "| seed's claim | quantity | seed | measured | tolerance | verdict | reason |",
                  "|---|---|---|---|---|---|---|"]
        for c in s["claims"]:
            lines.append("| " + " | ".join(_cell(c[k]) for k in ("claim", "quantity", "seed_value", "measured",
                                                                   "tolerance")) +
                         f" | **{c['verdict']}** | {_cell(c['reason'])} |")
    return "\n".join(lines) + "\n"
