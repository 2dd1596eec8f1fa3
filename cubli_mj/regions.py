"""Recovery limits and regions of attraction on the fleet engine (:class:`cubli_mj.fleet.Fleet`), for the
experiments.

* :class:`KSection`: the largest start a controller recovers from, by k-section. Each round tests ``points``
  values inside the bracket at once (one fleet, or a share of one) and keeps the sub-interval around the first
  value that fails, so a round narrows the bracket ``points + 1`` times (a bisection step narrows it twice):
  ``points = 7`` and two rounds resolve what six bisections do. The first round also tests the bracket's ends.
  Where recovery is not monotonic in the start, the search keeps the lowest failure it has seen, so its ``lo``
  is a value below which every tested start recovered.
* :func:`turned_attitude` and :func:`pivot_starts`: a robot's own start (its ``tilt_meaning``) with its rotation
  from upright turned about the vertical, so that the tilt points another way while the heading is left alone.
  (The sweeps' ``direction_deg`` turns the whole tilted robot about the vertical instead, which leaves the tilt
  where it was relative to the body: for a robot and a law that ignore the heading every direction is then the
  same start, and a law that regulates the heading sees a heading error as large as the direction. Here the
  direction is the tilt's, relative to the body.)
* :class:`Region`: recovered or not over a grid of tilts x directions, with the numbers the experiments report
  (the fraction recovered, the largest tilt recovered in every direction, ...) and a polar figure.

``recovered`` is :attr:`cubli_mj.fleet.FleetResult.recovered`: not fallen and, at the end, within the settling
band max(2 % of the start's tilt, 0.1 deg) of upright.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from cubli_mj import quaternion as quat

#: MuJoCo threads per fleet. One: on the 2-core machines this project runs on, a second batch thread made no
#: fleet faster (measured from 8 to 252 runs; below ~60 runs it made them up to twice slower), and
#: scripts/run_experiments.py runs two experiments at once
NTHREAD = 1


# --- k-section -----------------------------------------------------------------------------------------------


@dataclass
class KSection:
    """A search for the largest value ``x`` in [lo, hi] that still recovers.

    Use: ``xs = s.candidates()``, evaluate them (``ok`` a bool per value), ``s.update(xs, ok)``; repeat for
    ``rounds``. Afterwards ``lo`` recovered (every value tested at or below it did), ``hi`` failed, or ``hi``
    is None when even the bracket's top recovered; ``lo`` is None when the bracket's bottom already failed.
    ``tested`` lists every (value, recovered) in the order tested.
    """

    lo: float | None
    hi: float | None
    points: int = 7
    tested: list = field(default_factory=list)
    rounds: int = 0

    def __post_init__(self):
        if not (self.lo is not None and self.hi is not None and self.lo < self.hi):
            raise ValueError(f"a k-section needs lo < hi, got [{self.lo}, {self.hi}]")
        if self.points < 1:
            raise ValueError("a k-section needs at least one point per round")

    @property
    def done(self) -> bool:
        """Nothing left to narrow: the bottom failed or the top recovered."""
        return self.lo is None or self.hi is None

    @property
    def width(self) -> float | None:
        return None if self.done else self.hi - self.lo

    def candidates(self) -> np.ndarray:
        """The values of the next round: ``points`` evenly inside the bracket, and in the first round its ends."""
        if self.done:
            return np.empty(0)
        xs = np.linspace(self.lo, self.hi, self.points + 2)
        return xs if self.rounds == 0 else xs[1:-1]

    def update(self, xs, ok) -> None:
        """Narrow the bracket with the outcomes ``ok`` of the values ``xs`` (from :meth:`candidates`)."""
        xs, ok = np.asarray(xs, float), np.asarray(ok, bool)
        if xs.shape != ok.shape:
            raise ValueError("one outcome per candidate")
        self.tested.extend(zip(xs.tolist(), ok.tolist()))
        first = self.rounds == 0
        self.rounds += 1
        failed = np.nonzero(~ok)[0]
        if len(failed) == 0:
            if first:
                self.lo, self.hi = float(xs[-1]), None  # the whole bracket recovers
            else:
                self.lo = float(xs[-1])
            return
        j = failed[0]
        if j == 0 and first:
            self.lo, self.hi = None, float(xs[0])  # the bracket's bottom already fails
            return
        self.lo, self.hi = (float(xs[j - 1]) if j > 0 else self.lo), float(xs[j])

    def as_dict(self) -> dict:
        return {"recovers": self.lo, "fails": self.hi, "rounds": self.rounds, "runs": len(self.tested)}


def k_section(evaluate: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, *, points: int = 7,
              rounds: int = 2) -> KSection:
    """One :class:`KSection` run to the end: ``evaluate(xs) -> ok`` runs a round's values (e.g. as one fleet)."""
    search = KSection(lo, hi, points)
    while search.rounds < rounds and not search.done:
        xs = search.candidates()
        search.update(xs, evaluate(xs))
    return search


def run_searches(searches: Mapping, evaluate: Callable[[dict], dict], rounds: int) -> None:
    """Advance several searches round by round together: ``evaluate({key: xs}) -> {key: ok}`` gets every
    unfinished search's values of a round at once (so that it can put them into shared fleets)."""
    for _ in range(rounds):
        pending = {k: s.candidates() for k, s in searches.items() if not s.done and s.rounds < rounds}
        if not pending:
            return
        results = evaluate(pending)
        for k, xs in pending.items():
            searches[k].update(xs, results[k])


# --- starts --------------------------------------------------------------------------------------------------


def vertical_turn(direction_rad: float) -> np.ndarray:
    return quat.from_axis_angle((0.0, 0.0, 1.0), direction_rad)


def turned_attitude(q_start, q_up, direction_rad: float) -> np.ndarray:
    """The attitude whose rotation from ``q_up`` (world frame) is ``q_start``'s turned about the vertical by
    ``direction_rad``: T (q_start q_up^-1) T^-1 q_up. The tilt keeps its size and points ``direction_rad``
    further round; the rotation's component about the vertical (a heading change the start may have) stays."""
    turn = vertical_turn(direction_rad)
    rotation = quat.multiply(q_start, quat.conjugate(q_up))
    out = quat.multiply(quat.multiply(quat.multiply(turn, rotation), quat.conjugate(turn)), q_up)
    return out / np.linalg.norm(out)


def pivot_starts(fleet, tilts_deg, directions_deg, wheel_speed_rad_s=0.0) -> tuple[np.ndarray, np.ndarray]:
    """(qpos (k, nq), qvel (k, nv)) of a robot on a ball joint (the Cubli, the pendulum: attitude at qpos[0:4]):
    its own start at each tilt, turned about the vertical by each direction (:func:`turned_attitude`), at rest
    but for every wheel at ``wheel_speed_rad_s`` (a scalar or one value per start) relative to the body."""
    tilts = np.asarray(tilts_deg, float)
    qpos, qvel = fleet.initial_states(tilts)
    q_up = fleet.initial_states(np.zeros(1))[0][0, :4]
    for k, d in enumerate(np.radians(np.asarray(directions_deg, float))):
        qpos[k, :4] = turned_attitude(qpos[k, :4], q_up, float(d))
    rates = fleet.robot.wheel_rates(fleet.params)
    if np.any(np.asarray(wheel_speed_rad_s) != 0.0):
        if rates is None:
            raise ValueError(f"the {fleet.robot.name} has no wheel-rate state")
        qvel[:, rates] = np.broadcast_to(np.asarray(wheel_speed_rad_s, float), (len(tilts),))[:, None]
    return qpos, qvel


def grid(tilts_deg: Sequence[float], directions_deg: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Every (tilt, direction) of the two axes, the tilt slowest, as two (k,) arrays."""
    t, d = np.meshgrid(np.asarray(tilts_deg, float), np.asarray(directions_deg, float), indexing="ij")
    return t.ravel(), d.ravel()


# --- regions of attraction -------------------------------------------------------------------------------------


@dataclass
class Region:
    """Recovered or not over a grid of starts: ``tilt_deg``, ``direction_deg``, ``recovered`` and ``diverged``
    (fell) are (k,) arrays (the grid of :func:`grid`), ``settling_time_s`` likewise; ``start`` and ``final`` the
    (qpos, qvel) arrays at the start and at the end (of a run that fell: where it stopped)."""

    label: str
    tilt_deg: np.ndarray
    direction_deg: np.ndarray
    recovered: np.ndarray
    diverged: np.ndarray
    settling_time_s: np.ndarray
    start: tuple | None = None
    final: tuple | None = None
    wall_time_s: float = 0.0

    @classmethod
    def from_result(cls, label: str, tilts, directions, result, start=None) -> "Region":
        """The region of a :class:`cubli_mj.fleet.FleetResult` whose runs started at ``tilts`` x ``directions``
        (flat, as :func:`grid` gives them) from the states ``start``."""
        return cls(label, np.asarray(tilts, float), np.asarray(directions, float),
                   np.asarray(result.recovered, bool), np.asarray(result.diverged, bool),
                   np.asarray(result.settling_time_s, float), start, (result.qpos, result.qvel),
                   float(result.wall_time_s))

    @property
    def tilts(self) -> np.ndarray:
        return np.unique(self.tilt_deg)

    @property
    def directions(self) -> np.ndarray:
        return np.unique(self.direction_deg)

    @property
    def fraction(self) -> float:
        """The fraction of the grid's starts recovered from."""
        return float(self.recovered.mean())

    def largest_by_direction(self) -> dict[float, float | None]:
        """Per direction, the largest grid tilt up to which every tilt of that direction recovered (None: not
        even the smallest)."""
        out = {}
        for d in self.directions:
            m = self.direction_deg == d
            order = np.argsort(self.tilt_deg[m])
            tilts, ok = self.tilt_deg[m][order], self.recovered[m][order]
            bad = np.nonzero(~ok)[0]
            upto = len(ok) if len(bad) == 0 else bad[0]
            out[float(d)] = float(tilts[upto - 1]) if upto > 0 else None
        return out

    def largest_in_every_direction(self) -> float | None:
        """The largest grid tilt up to which every start, in every direction, recovered."""
        per = list(self.largest_by_direction().values())
        return None if any(v is None for v in per) else float(min(per))

    def largest_recovered(self) -> float | None:
        """The largest grid tilt recovered from in some direction."""
        return float(self.tilt_deg[self.recovered].max()) if self.recovered.any() else None

    def holes(self) -> int:
        """Starts that failed although a larger tilt in the same direction recovered (the region is not
        star-shaped along the tilt there)."""
        count = 0
        for d in self.directions:
            m = self.direction_deg == d
            t, ok = self.tilt_deg[m], self.recovered[m]
            if ok.any():
                count += int(np.sum(~ok & (t < t[ok].max())))
        return count

    def recovers(self, tilt_deg: float, direction_deg: float) -> bool:
        """The outcome at a grid point (KeyError if it is not one)."""
        m = np.isclose(self.tilt_deg, tilt_deg) & np.isclose(self.direction_deg, direction_deg)
        if not m.any():
            raise KeyError(f"({tilt_deg}, {direction_deg}) deg is not on the grid")
        return bool(self.recovered[m][0])

    def boundary(self, direction_deg: float) -> tuple[int | None, int | None]:
        """Row indices of the last tilt recovered from (with every smaller one) in ``direction_deg`` and of the
        first that failed (None where there is none)."""
        rows = np.nonzero(np.isclose(self.direction_deg, direction_deg))[0]
        rows = rows[np.argsort(self.tilt_deg[rows])]
        bad = np.nonzero(~self.recovered[rows])[0]
        upto = len(rows) if len(bad) == 0 else bad[0]
        return (int(rows[upto - 1]) if upto > 0 else None), (int(rows[upto]) if upto < len(rows) else None)

    def worst_direction(self) -> float:
        """The direction whose largest recovered tilt (:meth:`largest_by_direction`) is smallest."""
        per = self.largest_by_direction()
        return min(per, key=lambda d: -1.0 if per[d] is None else per[d])

    def summary(self) -> dict:
        """The numbers an experiment reports (JSON-able)."""
        settled = self.settling_time_s[self.recovered]
        return {"runs": int(len(self.recovered)), "recovered": int(self.recovered.sum()),
                "fraction_recovered": self.fraction, "fell": int(self.diverged.sum()),
                "largest_tilt_recovered_in_every_direction_deg": self.largest_in_every_direction(),
                "largest_tilt_recovered_deg": self.largest_recovered(),
                "largest_tilt_by_direction_deg": {f"{d:g}": v for d, v in self.largest_by_direction().items()},
                "starts_failed_below_a_recovered_tilt": self.holes(),
                "max_settling_time_s": float(np.nanmax(settled)) if settled.size else None,
                "fleet_wall_time_s": self.wall_time_s}

    def describe(self, angle: str = "X") -> str:
        """One line of :meth:`summary` for a claim's evidence; ``angle`` names the start's tilt."""
        s = self.summary()
        per = [v for v in s["largest_tilt_by_direction_deg"].values() if v is not None]
        return (f"{s['recovered']} of {s['runs']} starts ({100 * s['fraction_recovered']:.1f} %), largest {angle} "
                f"recovered in every direction {s['largest_tilt_recovered_in_every_direction_deg']} deg "
                f"({min(per, default=0):g}-{max(per, default=0):g} by direction), {s['fell']} fell")


def pivot_region(robot: str, controller: str, tilts_deg, directions_deg, *, duration: float,
                 wheel_speed_rad_s: float = 0.0, params=None, label: str | None = None,
                 nthread: int = NTHREAD) -> Region:
    """The :class:`Region` of ``controller`` on a robot on a ball joint over the grid ``tilts_deg`` x
    ``directions_deg`` (:func:`pivot_starts`), every wheel at ``wheel_speed_rad_s``, as one fleet of
    ``duration`` s runs on ``params`` (a :class:`cubli_mj.params.Params`; None: the robot's file)."""
    from cubli_mj.fleet import Fleet

    tilts, directions = grid(tilts_deg, directions_deg)
    probe = Fleet(robot, 1, controller=controller, params=params, nthread=1)
    start = pivot_starts(probe, tilts, directions, wheel_speed_rad_s)
    return run_region(label or controller, robot, controller, tilts, directions, start, duration=duration,
                      params=params, nthread=nthread)


def run_region(label: str, robot: str, controller, tilts, directions, start, *, duration: float, params=None,
               nthread: int = NTHREAD, **fleet_options) -> Region:
    """The :class:`Region` of the starts ``start`` = (qpos (k, nq), qvel (k, nv)) labelled by ``tilts`` and
    ``directions`` (k,), as one fleet; a start that several grid points share (a zero tilt in every direction)
    runs once, its result copied to each (the runs are deterministic and independent)."""
    from types import SimpleNamespace

    from cubli_mj.fleet import Fleet

    qpos, qvel = (np.asarray(a, float) for a in start)
    _, first, inverse = np.unique(np.hstack([qpos, qvel]), axis=0, return_index=True, return_inverse=True)
    inverse = np.ravel(inverse)
    order = np.sort(first)  # the distinct starts in grid order
    where = {int(k): i for i, k in enumerate(order)}
    rows = np.array([where[int(first[j])] for j in inverse])
    fleet = Fleet(robot, len(order), controller=controller, params=params, nthread=nthread, **fleet_options)
    result = fleet.run(duration, states=(qpos[order], qvel[order]))
    copied = SimpleNamespace(recovered=result.recovered[rows], diverged=result.diverged[rows],
                             settling_time_s=result.settling_time_s[rows], qpos=result.qpos[rows],
                             qvel=result.qvel[rows], wall_time_s=result.wall_time_s)
    return Region.from_result(label, tilts, directions, copied, (qpos, qvel))


def region_figure(title: str, panels: Mapping[str, Region], *, columns: int = 3, tilt_max: float | None = None):
    """Polar panels (direction around, tilt outwards), one per region: recovered starts as green dots, those that
    fell as red crosses, the others (up, but not back within the settling band at the end) as orange pluses."""
    from matplotlib.figure import Figure

    count = len(panels)
    cols = min(columns, count)
    rows = math.ceil(count / cols)
    fig = Figure(figsize=(3.3 * cols, 3.4 * rows + 0.6), layout="constrained")
    fig.suptitle(title)
    for k, (name, region) in enumerate(panels.items()):
        ax = fig.add_subplot(rows, cols, k + 1, projection="polar")
        theta, ok = np.radians(region.direction_deg), region.recovered
        ax.scatter(theta[ok], region.tilt_deg[ok], s=7, c="tab:green", label="recovered")
        fell = ~ok & region.diverged
        ax.scatter(theta[~ok & ~fell], region.tilt_deg[~ok & ~fell], s=9, c="tab:orange", marker="+",
                   linewidths=0.7, label="not fallen, not settled")
        ax.scatter(theta[fell], region.tilt_deg[fell], s=9, c="tab:red", marker="x", linewidths=0.7,
                   label="fell")
        ax.set_ylim(0, tilt_max if tilt_max is not None else float(region.tilt_deg.max()))
        ax.set_title(f"{name}: {100 * region.fraction:.0f} %", fontsize="small")
        ax.tick_params(labelsize="x-small")
        if k == 0:
            ax.legend(loc="lower left", bbox_to_anchor=(-0.25, -0.25), fontsize="x-small", frameon=False)
    return fig
