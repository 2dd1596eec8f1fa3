"""The pivot-force report over every Cubli experiment's runs (issue 14 item 2): for each simulation an experiment
logs, the pivot's normal force and the friction coefficient it needs (``pivot_force.py``), and whether a real cube
on its vertex, on a floor of friction mu, would have lifted off, slipped or left its vertex. ``python
scripts/cubli_contact_report.py --pivot-forces`` writes the table into docs/cubli-contact.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from cubli_mj import experiments as ex
from cubli_mj.robots.cubli_contact.pivot_force import pivot_forces

#: the floor's friction the verdicts use: the contact model's ([contact] floor_friction, ASSUMED aluminium on rubber)
DEFAULT_MU = 0.8


@dataclass
class RunReport:
    experiment: str
    run: str
    duration_s: float
    gravity: float
    verdict: dict
    t_max_friction_s: float | None

    def on_vertex_until(self) -> float:
        """The time the cube stops standing on its vertex (an edge reaches the floor), inf if never."""
        first = self.verdict["first_off_vertex_s"]
        return math.inf if first is None else first

    @property
    def at_risk(self) -> bool:
        """Whether, with gravity and while still on its vertex, the real cube would lift off or slip."""
        v, until = self.verdict, self.on_vertex_until()
        return self.gravity > 0 and any(v[key] is not None and v[key] < until
                                        for key in ("first_lift_off_s", "first_slip_s"))

    def summary(self) -> str:
        """One phrase: what the real cube would do."""
        v, until = self.verdict, self.on_vertex_until()
        if self.gravity <= 0:
            return "g = 0: no floor holds it"
        if until == 0.0:
            return "starts off its vertex (below the floor or on an edge)"
        events = []
        if v["first_lift_off_s"] is not None and v["first_lift_off_s"] < until:
            events.append(f"**lifts off at {v['first_lift_off_s']:.3f} s**")
        if v["first_slip_s"] is not None and v["first_slip_s"] < until:
            events.append(f"**slips at {v['first_slip_s']:.3f} s**")
        if events:
            return ", ".join(events) + " while on its vertex"
        if math.isfinite(until):
            return f"holds until it falls onto an edge at {until:.3f} s"
        return "holds"

    def as_dict(self) -> dict:
        return {"experiment": self.experiment, "run": self.run, "duration_s": self.duration_s,
                "gravity": self.gravity, **self.verdict, "t_max_required_friction_s": self.t_max_friction_s}


def _trajectory_of(logged):
    """(t, qpos, qvel) of a logged run, its chunks joined."""
    parts = [trajectory for trajectory, _ in logged.chunks()]
    return (np.concatenate([p.t for p in parts]), np.concatenate([p.qpos for p in parts]),
            np.concatenate([p.qvel for p in parts]))


def report_runs(name: str, outcome, mu: float = DEFAULT_MU) -> list[RunReport]:
    """The pivot-force report of each pivot-model run an experiment's ``outcome`` logged."""
    rows = []
    for logged in outcome.runs:
        model = logged.model
        if model.nq != 7 or model.njnt < 1 or model.joint(0).name != "pivot":
            continue  # not a pivot model's run
        t, qpos, qvel = _trajectory_of(logged)
        if len(t) < 3:
            continue
        forces = pivot_forces(model, t, qpos, qvel)
        need = forces.required_friction()
        finite = np.isfinite(need)
        t_max = float(t[np.argmax(np.where(finite, need, -1.0))]) if finite.any() else None
        rows.append(RunReport(name, logged.label or name, float(t[-1] - t[0]), -float(model.opt.gravity[2]),
                              forces.verdict(mu), t_max))
    return rows


def report(names=None, mu: float = DEFAULT_MU, include_slow: bool = False, progress=print) -> list[RunReport]:
    """Every Cubli experiment's runs (``names`` to choose; the slow ones only with ``include_slow``)."""
    rows = []
    for name, experiment in ex.all_experiments().items():
        if experiment.robot != "cubli" or (names is not None and name not in names):
            continue
        if experiment.slow and not include_slow and names is None:
            continue
        t0 = time.perf_counter()
        outcome = experiment.run()
        found = report_runs(name, outcome, mu)
        rows += found
        if progress is not None:
            progress(f"{name}: {len(found)} runs, {time.perf_counter() - t0:.1f} s")
    return rows


def _fmt(x, digits=3) -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return "inf"
    return f"{x:.{digits}g}"


def format_report(rows: list[RunReport]) -> str:
    """Markdown: one row per run (F_n range, the largest |F_t|/F_n and when, what the real cube would do at mu)."""
    mu = rows[0].verdict["mu"] if rows else DEFAULT_MU
    lines = ["| experiment | run | s | min F_n [N] | max F_n [N] | max abs(F_t)/F_n (at s) | "
             f"on a floor with mu = {mu:g} |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        v = r.verdict
        need = "-" if r.gravity <= 0 else f"{_fmt(v['max_required_friction'])} ({_fmt(r.t_max_friction_s)})"
        lines.append(f"| {r.experiment} | {r.run} | {r.duration_s:.3g} | {_fmt(v['min_normal_force_N'])} | "
                     f"{_fmt(v['max_normal_force_N'])} | {need} | {r.summary()} |")
    return "\n".join(lines)
