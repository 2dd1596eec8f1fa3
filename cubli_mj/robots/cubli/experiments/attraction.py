"""Regions of attraction of every Cubli controller, on the fleet engine (cubli_mj/fleet.py, cubli_mj/regions.py):
recovered or not from a grid of tilts x tilt directions, at rest and with the wheels spinning; and the
backstepping law's "global" stabilization (Mirante et al. §3) with the motor limits lifted.

The starts: the Cubli tilted from q_u about the horizontal axis e_u of (4.139) (direction 0, the project's
``--tilt``), that rotation turned about the vertical by the direction (cubli_mj.regions.turned_attitude): the tilt
points another way relative to the body while the heading stays q_u's. (Turning the whole tilted cube about the
vertical, as the sweeps' ``direction_deg`` does, would leave the tilt relative to the body where it was and add a
heading error for the laws that regulate the full attitude.)

With spinning wheels every wheel starts at +SPIN_RAD_S relative to the body: their momentum, I_w w (1, 1, 1), lies
along the body diagonal, which is the vertical at q_u: a momentum about the vertical that gravity cannot change
(Mirante §2: "the momentum around g is conserved"), so no law can bring the wheels and the body both to rest; and
a wheel already turning has less torque left in one direction behind the speed-torque line (200 rad/s: 28 % of
the 703 rad/s no-load speed). (-SPIN_RAD_S gives the mirror image: a reflection in a plane through the diagonal
maps the cube, its laws and the grid of directions onto themselves and reverses the momentum.)

"Recovered" is the fleet's: not fallen (45 deg, the cube on an edge) and, at the end, within max(2 % of the start's
tilt, 0.1 deg) of upright. The runs last DURATION_S = 4 s: the slowest settling of a recovered run of the
nonlinear laws and of the backstepping is 3.75 s (nonlinear-angle, wheels spinning); the linear law with the exact
gains returns much more slowly (bobrow-9.4: 0.20 omega_n0^2 of stiffness), so its starts that are still up but not
back are shown apart.
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import experiments as ex
from cubli_mj import regions
from cubli_mj.robots import get_robot
from cubli_mj.robots.cubli.experiments.mirante import UNLIMITED

ROBOT_NAME = "cubli"
#: the grid: 2 deg steps from 10 to 40 deg (45 deg is the divergence limit), where the regions end (the smallest
#: limit of a law that recovers at all is 16 deg), 0 and 5 deg below, x 12 directions 30 deg apart; the coarser
#: steps below 10 deg keep the two experiments within their share of scripts/run_experiments.py's time (the runs
#: that recover cost the full duration)
TILTS_DEG = np.concatenate([[0.0, 5.0], np.arange(10.0, 40.0 + 1e-9, 2.0)])
DIRECTIONS_DEG = np.arange(0.0, 360.0, 30.0)
DURATION_S = 4.0
#: every wheel's initial rate relative to the body in the spinning case [rad/s] (module docstring)
SPIN_RAD_S = 200.0
#: Mirante §3's "global" claim: the law's own state space, the limits lifted (mirante.UNLIMITED), starts out to
#: 170 deg (the pivot model has no floor; the hanging equilibrium at 180 deg is excluded by the seed's (16))
GLOBAL_TILTS_DEG = np.arange(10.0, 170.0 + 1e-9, 20.0)
GLOBAL_OVERRIDES = tuple(o for o in UNLIMITED if not o.startswith("simulation.divergence_tilt_deg")) + (
    "simulation.divergence_tilt_deg=179.9",)
GLOBAL_DURATION_S = 3.0
#: six directions 60 deg apart: with its scalar gains the law is symmetric about the diagonal (the structure's
#: inertia is), so the tilt range, not the direction, is what this grid tests
GLOBAL_DIRECTIONS_DEG = np.arange(0.0, 360.0, 60.0)
#: Mirante (14): the heading turns and wheel-angle shifts under which the law must not change
HEADINGS_DEG = (0.0, 90.0, 200.0)
WHEEL_ANGLE_SHIFT_RAD = (0.0, 1.0, -2.5)


def controllers() -> tuple[str, ...]:
    """Every Cubli controller (``cubli_mj.list_controllers("cubli")``), "none" included as the baseline."""
    return get_robot(ROBOT_NAME).controllers


def regions_of(wheel_speed: float, overrides=(), names=None, tilts=TILTS_DEG, directions=DIRECTIONS_DEG,
               duration: float = DURATION_S) -> dict[str, regions.Region]:
    """Every controller's region (one fleet each) with every wheel at ``wheel_speed``."""
    params = ex.base_params(ROBOT_NAME, overrides)
    return {c: regions.pivot_region(ROBOT_NAME, c, tilts, directions, duration=duration, wheel_speed_rad_s=wheel_speed,
                                    params=params)
            for c in (controllers() if names is None else names)}


def boundary_runs(region: regions.Region, controller: str, duration: float, params, what: str) -> list:
    """The single-path runs (for run.rrd) of the last start recovered from and the first that failed, in the
    region's worst direction."""
    d = region.worst_direction()
    out = []
    for row, kind in zip(region.boundary(d), ("last recovered", "first failed")):
        if row is None:
            continue
        qpos, qvel = region.start[0][row], region.start[1][row]
        label = f"{controller} {what}: {kind}, {region.tilt_deg[row]:g} deg towards {d:g} deg"
        out.append(ex.logged_run(ROBOT_NAME, label, duration, controller=controller, state=(qpos, qvel),
                                 params=params).logged)
    return out


def _numbers(region: regions.Region) -> str:
    s = region.summary()
    every = s["largest_tilt_recovered_in_every_direction_deg"]
    per = [v for v in s["largest_tilt_by_direction_deg"].values() if v is not None]
    spread = f"{min(per):g}-{max(per):g} deg by direction" if per else "none in any direction"
    return (f"{s['recovered']} of {s['runs']} starts ({100 * s['fraction_recovered']:.1f} %), up to "
            f"{'none' if every is None else f'{every:g} deg'} in every direction ({spread}), {s['fell']} fell")


def _informational(found: dict, case: str) -> list:
    grid_text = (f"grid 0, 5, then {TILTS_DEG[2]:g}-{TILTS_DEG[-1]:g} deg in {TILTS_DEG[-1] - TILTS_DEG[-2]:g} deg "
                 f"steps x {len(DIRECTIONS_DEG)} directions, {DURATION_S:g} s runs, {case}")
    out = []
    for c, region in found.items():
        s = region.summary()
        out.append(ex.not_comparable(
            f"(no seed number) the region of attraction of '{c}', {case}",
            "starts recovered [fraction], the largest tilt recovered in every direction [deg]", None,
            [s["fraction_recovered"], s["largest_tilt_recovered_in_every_direction_deg"]],
            f"no seed gives a region for this law on this plant; {_numbers(region)}; {grid_text}"))
    return out


def _details(found: dict) -> dict:
    return {c: r.summary() for c, r in found.items()}


def _grid_details(wheel_speed: float) -> dict:
    return {"tilts_deg": TILTS_DEG.tolist(), "directions_deg": DIRECTIONS_DEG.tolist(), "duration_s": DURATION_S,
            "wheel_speed_rad_s": wheel_speed, "recovered": "not fallen (45 deg) and within max(2 % of the start's "
            "tilt, 0.1 deg) of upright at the end"}


def region_at_rest() -> ex.Outcome:
    """Every controller's region from rest; Bobrow's "much more robust than a linear one" and Mirante's "globally"
    behind the real motors."""
    found = regions_of(0.0)
    nl, lin = found["nonlinear"], found["linear"]
    up_nl, up_lin = ~nl.diverged, ~lin.diverged
    wider = (bool(np.all(nl.recovered[lin.recovered])) and nl.recovered.sum() > lin.recovered.sum()
             and bool(np.all(up_nl[up_lin])) and up_nl.sum() > up_lin.sum())
    bs = found["backstepping"]
    claims = [
        ex.holds("Bobrow Ch. 10: 'the designed nonlinear control law is consistent and much more robust than a "
                 "linear one' (the region of attraction from rest)", "nonlinear (6.28) recovers from every start "
                 "the linear (6.22) does and from more, and likewise stays up (not fallen) from every start the "
                 "linear one does and from more", wider,
                 evidence=f"recovered: nonlinear {_numbers(nl)}; linear {_numbers(lin)}; not fallen: nonlinear "
                          f"{int(up_nl.sum())}, linear {int(up_lin.sum())} of {len(up_nl)} (the linear law returns "
                          "slowly: without the feedback linearization only k_p - omega_n0^2 of stiffness is left, "
                          "bobrow-9.4)",
                 if_differs="the linear law recovers from, or stays up from, starts the nonlinear one does not"),
        ex.not_comparable("Mirante §3: the backstepping law 'globally stabilize[s]' the upright, behind the real "
                          "0.5 N m motors", "the largest tilt recovered in every direction [deg]", None,
                          bs.largest_in_every_direction(),
                          f"the seed's simulator has no motor limit (mirante-3-global-stability judges the law "
                          f"without them); behind the real motors: {_numbers(bs)}"),
        *_informational(found, "wheels at rest"),
    ]
    params = ex.base_params(ROBOT_NAME)
    fig = regions.region_figure("Cubli: regions of attraction from rest (tilt [deg] outwards, its direction "
                                "around, 0 = about e_u)", found, tilt_max=TILTS_DEG[-1])
    return ex.Outcome(claims, {"region-of-attraction": fig}, boundary_runs(nl, "nonlinear", DURATION_S, params,
                                                                           "from rest"),
                      {"controllers": _details(found), "grid": _grid_details(0.0)})


def vertical_momentum(params, qpos, qvel) -> np.ndarray:
    """Each state's angular momentum about the pivot projected on the vertical [N m s] (the analytic model's)."""
    from cubli_mj.mujoco_runs import to_gyrostat_state
    from cubli_mj.robots.cubli.analytic import CubliAnalytic
    from cubli_mj.robots.cubli.plant import CubliPlant

    model = CubliAnalytic(CubliPlant.from_params(params))
    return np.array([model.momentum_vertical(to_gyrostat_state(q, v)) for q, v in zip(qpos, qvel)])


def region_spinning() -> ex.Outcome:
    """Every controller's region with every wheel at SPIN_RAD_S; Mirante §2's conserved vertical momentum."""
    found = regions_of(SPIN_RAD_S)
    params = ex.base_params(ROBOT_NAME)
    drift = {}
    for c, region in found.items():
        h0 = vertical_momentum(params, *region.start)
        h1 = vertical_momentum(params, *region.final)
        drift[c] = float(np.max(np.abs(h1 - h0) / np.abs(h0)))
    h_start = vertical_momentum(params, *found["nonlinear"].start)
    worst = max(drift.values())
    at_rest_wheels = {c: float(np.linalg.norm(r.final[1][r.recovered, 3:6], axis=1).min()) if r.recovered.any()
                      else None for c, r in found.items()}
    spin_rates = {c: float(np.abs(r.final[1][r.recovered, :3] @ np.ones(3) / math.sqrt(3)).max())
                  if r.recovered.any() else None for c, r in found.items()}
    claims = [
        ex.within("Mirante §2: 'independently of the control input chosen, the momentum around g is conserved' "
                  "(every controller, every start of the grid, the wheels spinning)", "max |H_z(end) - H_z(0)| / "
                  "|H_z(0)| over all runs", worst, upper=1e-6,
                  if_agrees=f"H_z(0) = {h_start.min():.4g}-{h_start.max():.4g} N m s; per law "
                            + ", ".join(f"{c} {v:.1e}" for c, v in drift.items())
                            + "; tolerance: the 1 ms RK4's error over 4 s (the wheels' friction is internal, the "
                              "pivot's b is 0)",
                  if_differs="the closed loop changes the momentum about the vertical: something outside the "
                             "body-wheel system exerts a vertical torque"),
        *_informational(found, f"every wheel at {SPIN_RAD_S:g} rad/s"),
    ]
    nl = found["nonlinear"]
    fig = regions.region_figure(f"Cubli: regions of attraction with every wheel at {SPIN_RAD_S:g} rad/s (tilt [deg] "
                                "outwards, its direction around, 0 = about e_u)", found, tilt_max=TILTS_DEG[-1])
    return ex.Outcome(claims, {"region-of-attraction-spinning": fig},
                      boundary_runs(nl, "nonlinear", DURATION_S, params, f"wheels at {SPIN_RAD_S:g} rad/s"),
                      {"controllers": _details(found), "grid": _grid_details(SPIN_RAD_S),
                       "vertical_momentum_relative_change": drift,
                       "recovered_runs_smallest_final_wheel_speed_rad_s": at_rest_wheels,
                       "recovered_runs_largest_final_spin_about_the_diagonal_rad_s": spin_rates})


def heading_variants(fleet, tilts_deg, directions_deg, wheel_speed) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each start of the grid repeated for every (heading, wheel-angle shift) of HEADINGS_DEG x
    WHEEL_ANGLE_SHIFT_RAD (paired): the whole cube turned about the vertical, the wheels' angles shifted.
    Returns (qpos, qvel, index of the start each variant copies)."""
    from cubli_mj import quaternion as quat

    base_q, base_v = regions.pivot_starts(fleet, tilts_deg, directions_deg, wheel_speed)
    qpos, qvel, source = [], [], []
    for k in range(len(base_q)):
        for heading, shift in zip(HEADINGS_DEG, WHEEL_ANGLE_SHIFT_RAD):
            q = fleet.robot.turn_about_vertical(base_q[k], quat.from_axis_angle((0, 0, 1), math.radians(heading)))
            q[4:7] += shift
            qpos.append(q)
            qvel.append(base_v[k])
            source.append(k)
    return np.array(qpos), np.array(qvel), np.array(source)


def global_stability() -> ex.Outcome:
    """Mirante §3: the backstepping law 'globally' stabilizes the upright (limits lifted, as in the seed's
    simulator), and (14): the law does not change with the orientation about gravity or the wheels' angles."""
    from cubli_mj.fleet import Fleet

    params = ex.base_params(ROBOT_NAME, GLOBAL_OVERRIDES)
    found = {f"wheels {w:g} rad/s": regions.pivot_region(ROBOT_NAME, "backstepping", GLOBAL_TILTS_DEG,
                                                         GLOBAL_DIRECTIONS_DEG, duration=GLOBAL_DURATION_S,
                                                         wheel_speed_rad_s=w, params=params,
                                                         label=f"wheels at {w:g} rad/s")
             for w in (0.0, SPIN_RAD_S)}
    every = all(bool(r.recovered.all()) for r in found.values())
    # (14): a few starts, each turned about the vertical and with its wheel angles shifted, on the real motors
    real = ex.base_params(ROBOT_NAME)
    tilts, directions = regions.grid((10.0, 25.0), (0.0, 90.0))
    invariance = {}
    for law in ("backstepping", "nonlinear"):
        fleet = Fleet(ROBOT_NAME, len(tilts) * len(HEADINGS_DEG), controller=law, params=real)
        qpos, qvel, source = heading_variants(fleet, tilts, directions, SPIN_RAD_S)
        result = fleet.run(GLOBAL_DURATION_S, states=(qpos, qvel))
        tilt = result.final_tilt_deg.reshape(len(tilts), len(HEADINGS_DEG))
        rates = result.qvel.reshape(len(tilts), len(HEADINGS_DEG), -1)
        invariance[law] = {"final_tilt_spread_deg": float(np.ptp(tilt, axis=1).max()),
                           "final_rates_spread_rad_s": float(np.ptp(rates, axis=1).max()),
                           "fell": int(result.diverged.sum())}
    inv = invariance["backstepping"]
    claims = [
        ex.holds("Mirante §3: backstepping 'smooth, globally stabilize[s]' the upright (the seed's simulator: no "
                 "motor limit, no friction)", f"recovered from every start, tilts {GLOBAL_TILTS_DEG[0]:g}-"
                 f"{GLOBAL_TILTS_DEG[-1]:g} deg x {len(GLOBAL_DIRECTIONS_DEG)} directions, at rest and with every "
                 f"wheel at {SPIN_RAD_S:g} rad/s, in {GLOBAL_DURATION_S:g} s", every,
                 evidence="; ".join(f"{k}: {_numbers(r)}, settled within {r.summary()['max_settling_time_s']:.2f} s"
                                    for k, r in found.items())
                 + "; starts beyond 90 deg put the cube below its pivot (the pivot model has no floor): the law's "
                   "state space S^2 x R^3 x R^3 of (14), not the robot's",
                 if_differs="the law loses the upright from some start of its own state space"),
        ex.within("Mirante §3 (14): 'the feedback control laws will not change based on the orientation around "
                  "gravity and the reaction wheel positions'", "spread of the final body rates and wheel speeds "
                  f"between copies of a start turned about the vertical by {', '.join(f'{h:g}' for h in HEADINGS_DEG)} "
                  f"deg with the wheel angles shifted [rad/s] ({len(tilts)} starts, wheels at {SPIN_RAD_S:g} rad/s, "
                  "real motors)", inv["final_rates_spread_rad_s"], upper=1e-6,
                  if_agrees=f"tolerance: rounding, grown over {GLOBAL_DURATION_S:g} s; final tilts agree to "
                            f"{inv['final_tilt_spread_deg']:.1e} deg; for contrast Bobrow's "
                            "nonlinear law (6.28), which regulates the heading too, differs by "
                            f"{invariance['nonlinear']['final_rates_spread_rad_s']:.3g} rad/s",
                  if_differs="the law reads the heading or the wheels' angles"),
    ]
    fig = regions.region_figure("Mirante §3: backstepping with the limits lifted\n(tilt [deg] outwards, its "
                                "direction around)", found, columns=2, tilt_max=180.0)
    one = found[f"wheels {SPIN_RAD_S:g} rad/s"]
    row = int(np.argmax(one.tilt_deg))
    logged = [ex.logged_run(ROBOT_NAME, f"backstepping, limits lifted, {one.tilt_deg[row]:g} deg, wheels at "
                            f"{SPIN_RAD_S:g} rad/s", GLOBAL_DURATION_S, controller="backstepping",
                            state=(one.start[0][row], one.start[1][row]), params=params).logged]
    return ex.Outcome(claims, {"global-stability": fig}, logged,
                      {"regions": _details(found), "tilts_deg": GLOBAL_TILTS_DEG.tolist(),
                       "overrides": list(GLOBAL_OVERRIDES), "heading_invariance": invariance})


EXPERIMENTS = [
    ex.Experiment("cubli-region-of-attraction", ROBOT_NAME, "Bobrow Ch. 10; Mirante et al. §3",
                  "every controller's region of attraction from rest", region_at_rest),
    ex.Experiment("cubli-region-of-attraction-spinning", ROBOT_NAME, "Mirante et al. §2",
                  f"every controller's region of attraction with the wheels at {SPIN_RAD_S:g} rad/s", region_spinning),
    ex.Experiment("mirante-3-global-stability", ROBOT_NAME, "Mirante et al. §3, (14)",
                  "backstepping from anywhere, the limits lifted", global_stability),
]
