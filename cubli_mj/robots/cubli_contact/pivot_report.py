"""The pivot-force report over every Cubli experiment's runs (issue 14 item 2): for each simulation an experiment
logs, the pivot's normal force and the friction coefficient it needs (``pivot_force.py``), and whether a real cube
on its vertex, on a floor of friction mu, would have lifted off, slipped or left its vertex. The Monte Carlo
experiment's fleets are rerun recording their runs (:func:`monte_carlo_report`, one row per controller). ``python
scripts/cubli_contact_report.py --pivot-forces`` writes the table into docs/cubli-contact.md.

A run the report puts at risk, on the floor: :func:`mirante_452_on_the_floor` (``--at-risk``), Mirante 4.5.2 from
10 deg with the motor limits lifted on the contact model at several floors.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from cubli_mj import experiments as ex
from cubli_mj.robots.cubli_contact.pivot_force import joint_reaction, pivot_forces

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

    def cells(self) -> list[str]:
        """The report table's cells of this run."""
        v = self.verdict
        need = "-" if self.gravity <= 0 else f"{_fmt(v['max_required_friction'])} ({_fmt(self.t_max_friction_s)})"
        return [self.experiment, self.run, f"{self.duration_s:.3g}", _fmt(v["min_normal_force_N"]),
                _fmt(v["max_normal_force_N"]), need, self.summary()]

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


#: the Monte Carlo experiment's runs the report takes per controller: all of them (None). A number n takes the first
#: n of its seeded draws, the same plants, starts and noise seeds as the experiment's first n runs (the draws are
#: independent and identically distributed, so they are a random sample of the 1000), for a quicker look
MONTE_CARLO_RUNS: int | None = None


def report(names=None, mu: float = DEFAULT_MU, monte_carlo_runs: int | None = MONTE_CARLO_RUNS,
           progress=print) -> list:
    """Every Cubli experiment's runs (``names`` to choose). The Monte Carlo experiment's fleets are rerun recording
    their trajectories (:func:`monte_carlo_report`, its first ``monte_carlo_runs`` draws; None: all), one row per
    controller; every other experiment is run as it is and reported run by run."""
    rows = []
    for name in cubli_experiments():
        if names is not None and name not in names:
            continue
        t0 = time.perf_counter()
        if name == MONTE_CARLO:
            found = monte_carlo_report(mu, monte_carlo_runs, progress)
        else:
            found = report_runs(name, ex.get_experiment(name).run(), mu)
        rows += found
        if progress is not None:
            progress(f"{name}: {len(found)} rows, {time.perf_counter() - t0:.1f} s")
    return rows


def cubli_experiments() -> list[str]:
    """The names of the cubli robot's experiments, in the registry's order: the ones the report covers."""
    return [name for name, experiment in ex.all_experiments().items() if experiment.robot == "cubli"]


def _fmt(x, digits=3) -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return "inf"
    return f"{x:.{digits}g}"


def format_report(rows: list) -> str:
    """Markdown: one row per run (F_n range, the largest |F_t|/F_n and when, what the real cube would do at mu), or
    per :class:`FleetReport` one row of its runs."""
    first = rows[0] if rows else None
    first = first.reports[0] if isinstance(first, FleetReport) else first
    mu = first.verdict["mu"] if first is not None else DEFAULT_MU
    lines = ["| experiment | run | s | min F_n [N] | max F_n [N] | max abs(F_t)/F_n (at s) | "
             f"on a floor with mu = {mu:g} |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append("| " + " | ".join(r.cells()) + " |")
    return "\n".join(lines)


# --- the runs at risk, on the floor --------------------------------------------------------------------------------

#: Mirante 4.5.2 from 10 deg with the motor limits lifted, on the floor: the floors tried (mu, extra overrides of the
#: contact model, label). 0.8 is the contact model's; 1.2 a generous dry rubber; 6 more than the
#: 5.42 the pivot needs (no floor has it); then 6 on a contact ten times stiffer, and the real floor with the motors
#: lifted to 10 N m only (20x the real 0.5 N m, under the 23.8 N m the law asks at the first tick)
MIRANTE_452_FLOORS = (
    (0.8, (), "shipped contact"),
    (1.2, (), "shipped contact"),
    (6.0, (), "shipped contact"),
    (6.0, ("simulation.timestep=0.0001", "contact.solref_timeconst=0.0002", "contact.solimp_d=0.9999"),
     "contact 10x stiffer: dt 0.1 ms, solref 0.2 ms, d 0.9999"),
    (0.8, ("motor.torque_limit=10",), "shipped contact, torque limit 10 N m"),
)


def _on_vertex(quats: np.ndarray) -> np.ndarray:
    """Whether the three edges at O point upwards (the third row of R(q) all positive), per sample."""
    w, x, y, z = quats[:, 0], quats[:, 1], quats[:, 2], quats[:, 3]
    up = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)
    return (up > 0.0).all(axis=1)


def mirante_452_on_the_floor(floors=MIRANTE_452_FLOORS, duration: float = 3.0) -> dict:
    """Mirante 4.5.2's run from 10 deg with the motor limits lifted (the experiment's controller, start, overrides
    and duration) on the pivot model and on the contact model at each of ``floors``: per floor, the vertex's
    slide while the cube is still on its vertex, until when it is, whether the run balances (not diverged, final
    tilt under 0.2 deg, the experiment's criterion) and the tilt against the pivot run's over their common samples.
    Returns {"pivot": {...}, "floors": [{...}, ...]}."""
    from cubli_mj.robots.cubli.experiments import mirante
    from cubli_mj.sim import make

    overrides = list(mirante.UNLIMITED)
    sim = make("cubli", controller="backstepping", params=ex.base_params("cubli", overrides))
    pivot = sim.run(duration, tilt_deg=mirante.NEAR_TILT_DEG)
    # the ball joint's force at the first samples with the torque the controller then holds over the tick (MuJoCo's
    # reaction): the differentiated force of the report averages two ticks, and this law's torque flips every tick
    data = mujoco.MjData(sim.model)
    first = []
    for k in range(6):
        data.qpos[:], data.qvel[:], data.ctrl[:] = pivot["qpos"][k], pivot["qvel"][k], pivot["ctrl"][k]
        mujoco.mj_forward(sim.model, data)
        first.append(joint_reaction(sim.model, data).tolist())
    out = {"pivot": {"final_tilt_deg": pivot.summary["final_tilt_deg"], "diverged": pivot.summary["diverged"],
                     "max_abs_torque_Nm": pivot.summary["max_abs_torque_Nm"],
                     "reaction_first_samples_N": first}, "floors": []}
    for mu, extra, label in floors:
        params = ex.base_params("cubli-contact", [*overrides, f"contact.floor_friction={mu}", *extra])
        run = make("cubli-contact", controller="backstepping", params=params).run(
            duration, tilt_deg=mirante.NEAR_TILT_DEG)
        t, qpos = run["t"], run["qpos"]
        on = _on_vertex(qpos[:, 3:7])
        until = len(t) if on.all() else int(np.argmax(~on))
        slide = np.hypot(qpos[:until, 0] - qpos[0, 0], qpos[:until, 1] - qpos[0, 1])
        rise = qpos[:until, 2] - qpos[0, 2]
        # the tilt against the pivot run's at the same times (the records are on the same 1 kHz grid)
        n = min(len(t), len(pivot["t"]))
        s = run.summary
        out["floors"].append({
            "mu": mu, "label": label, "overrides": list(extra),
            "max_slide_on_vertex_m": float(slide.max()) if until else 0.0,
            "max_rise_on_vertex_m": float(rise.max()) if until else 0.0,
            "slide_at_2ms_m": float(slide[min(2, until - 1)]) if until else 0.0,
            "on_vertex_until_s": None if on.all() else float(t[until]),
            "diverged": bool(s["diverged"]), "divergence_reason": s["divergence_reason"],
            "duration_s": float(t[-1]),
            "balances": (not s["diverged"]) and s["final_tilt_deg"] < 0.2,
            "final_tilt_deg": float(s["final_tilt_deg"]),
            "max_tilt_difference_deg": float(np.abs(run["tilt_deg"][:n] - pivot["tilt_deg"][:n]).max()),
            "first_torques_Nm": [float(u) for u in run["ctrl"][:4, 0]],
        })
    out["pivot"]["first_torques_Nm"] = [float(u) for u in pivot["ctrl"][:4, 0]]
    return out


# --- the Monte Carlo experiment's fleets ---------------------------------------------------------------------------

MONTE_CARLO = "cubli-monte-carlo-robustness"


@dataclass
class FleetReport:
    """The pivot-force report of one controller's runs of the Monte Carlo experiment, one table row: the extremes
    over its runs and how many would do what on the floor."""

    experiment: str
    run: str
    duration_s: float
    reports: list  # of RunReport, one per run
    fell: int = 0  # runs the fleet stopped at the fall limit (simulation.divergence_tilt_deg)
    fall_limit_deg: float = 45.0

    def _extreme(self, key, pick):
        values = [r.verdict[key] for r in self.reports if r.verdict[key] is not None]
        return pick(values) if values else None

    def counts(self) -> dict:
        at_risk = [r for r in self.reports if r.at_risk]
        return {"runs": len(self.reports),
                "holds": sum(r.summary() == "holds" for r in self.reports),
                "falls_onto_an_edge": sum(r.summary().startswith("holds until") for r in self.reports),
                "slips": sum("slips" in r.summary() for r in at_risk),
                "lifts_off": sum("lifts off" in r.summary() for r in at_risk),
                "fell": self.fell}

    def cells(self) -> list[str]:
        need = max(self.reports, key=lambda r: r.verdict["max_required_friction"] or -1.0)
        c = self.counts()
        holding = [r.verdict["max_required_friction"] for r in self.reports if r.summary() == "holds"]
        slips = f"**{c['slips']} slip**" if c["slips"] else "0 slip"
        lifts = f"**{c['lifts_off']} lift off**" if c["lifts_off"] else "0 lift off"
        summary = (f"{slips} and {lifts} while on the vertex; the floor holds the "
                   f"other {c['holds'] + c['falls_onto_an_edge']}, {c['falls_onto_an_edge']} of them until an edge "
                   f"reaches it ({c['fell']} runs fell past {self.fall_limit_deg:g} deg)")
        if holding:
            summary += f"; the {len(holding)} held on the vertex throughout need at most {_fmt(max(holding))}"
        return [self.experiment, self.run, f"{self.duration_s:.3g}",
                _fmt(self._extreme("min_normal_force_N", min)), _fmt(self._extreme("max_normal_force_N", max)),
                f"{_fmt(need.verdict['max_required_friction'])} ({need.run}, {_fmt(need.t_max_friction_s)})",
                summary]

    def as_dict(self) -> dict:
        return {"experiment": self.experiment, "run": self.run, "duration_s": self.duration_s, **self.counts(),
                "runs_reports": [r.as_dict() for r in self.reports]}


def monte_carlo_report(mu: float = DEFAULT_MU, runs: int | None = None, progress=print) -> list[FleetReport]:
    """The Monte Carlo experiment's runs (``robustness.py``: every controller on the same drawn plants, starts and
    noise seeds, on the fleet engine) again, recording each run's trajectory at the control ticks (1 kHz, the
    single path's record rate), through the pivot force with each run's own plant's mass and centre of mass. With
    ``runs`` the first ``runs`` of its draws (the same plants, starts and seeds as the experiment's first runs), else
    all of them. A run that falls is cut where the fleet stopped it. One row per controller."""
    from cubli_mj.robots import get_robot
    from cubli_mj.robots.cubli.experiments import robustness as mc
    from cubli_mj.robots.cubli_contact.pivot_force import com_in_body

    params = ex.base_params("cubli")
    n = mc.RUNS if runs is None else min(runs, mc.RUNS)
    plants, directions, _ = mc.draw_plants(params, mc.RUNS, mc.SEED)
    plants, directions = plants[:n], directions[:n]
    robot = get_robot("cubli")
    models = [robot.build_model(p) for p in plants]
    coms = [com_in_body(m) for m in models]
    rows = []
    for controller in mc.CONTROLLERS:
        t0 = time.perf_counter()
        metrics, fleet = mc.run_controller(controller, plants, directions, params, record=("qpos", "qvel"))
        period = fleet.steps_per_tick * fleet.model.opt.timestep
        qpos, qvel = metrics["trajectory_qpos"], metrics["trajectory_qvel"]
        reports = []
        for r in range(n):
            end = qpos.shape[1] if not metrics["fell"][r] else int(round(metrics["divergence_time_s"][r] / period)) + 1
            t = np.arange(end) * period
            forces = pivot_forces(models[r], t, qpos[r, :end], qvel[r, :end], com=coms[r])
            need = forces.required_friction()
            finite = np.isfinite(need)
            t_max = float(t[np.argmax(np.where(finite, need, -1.0))]) if finite.any() else None
            reports.append(RunReport(MONTE_CARLO, f"run {r}", float(t[-1]), -float(models[r].opt.gravity[2]),
                                     forces.verdict(mu), t_max))
        row = FleetReport(MONTE_CARLO, f"{controller}, {n} runs", mc.DURATION_S, reports,
                          int(metrics["fell"].sum()), float(params.simulation.divergence_tilt_deg))
        del metrics, qpos, qvel
        rows.append(row)
        if progress is not None:
            progress(f"{MONTE_CARLO} {controller}: {n} runs, {time.perf_counter() - t0:.1f} s, {row.counts()}")
    return rows


def format_mirante_452(result: dict) -> str:
    """Markdown of :func:`mirante_452_on_the_floor`: the pivot model's first reactions, then one row per floor."""
    p = result["pivot"]
    first = ", ".join(f"{f[2]:.3g}" for f in p["reaction_first_samples_N"][:4])
    need = ", ".join(f"{math.hypot(f[0], f[1]) / f[2]:.3g}" if f[2] > 0 else "pulls"
                     for f in p["reaction_first_samples_N"][:4])
    torques = ", ".join(f"{u:.3g}" for u in p["first_torques_Nm"])
    lines = [f"Pivot model: balances (final tilt {p['final_tilt_deg']:.3g} deg), tau_1 at the first ticks {torques} "
             f"N m; the joint's normal force with each tick's torque {first} N, abs(F_t)/F_n {need}.", "",
             "| floor | mu | vertex slide at 2 ms [mm] | largest vertex slide on its vertex [mm] | vertex rise [mm] | on its vertex until [s] | "
             "tau_1 at the first ticks [N m] | outcome | max tilt difference from the pivot model [deg] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for f in result["floors"]:
        until = "the end" if f["on_vertex_until_s"] is None else f"{f['on_vertex_until_s']:.3f}"
        if f["balances"]:
            outcome = f"balances (final tilt {f['final_tilt_deg']:.3g} deg)"
        elif f["diverged"]:
            outcome = f"thrown over: tilt {f['final_tilt_deg']:.0f} deg at {f['duration_s']:.3f} s"
        else:
            outcome = f"does not settle: final tilt {f['final_tilt_deg']:.3g} deg"
        torques = ", ".join(f"{u:.3g}" for u in f["first_torques_Nm"])
        lines.append(f"| {f['label']} | {f['mu']:g} | {1e3 * f['slide_at_2ms_m']:.3g} | "
                     f"{1e3 * f['max_slide_on_vertex_m']:.3g} | "
                     f"{1e3 * f['max_rise_on_vertex_m']:.3g} | {until} | {torques} | {outcome} | "
                     f"{f['max_tilt_difference_deg']:.3g} |")
    return "\n".join(lines)
