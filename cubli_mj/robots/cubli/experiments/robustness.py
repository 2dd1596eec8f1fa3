"""Monte Carlo robustness of the Cubli's controllers: each shipped law on plants that are not its model, through
the firmware's estimators on noisy sensors, many runs at once on the fleet engine (``cubli_mj/fleet.py``).

``cubli-monte-carlo-robustness``: for every controller, ``RUNS`` runs from a 10 deg release (Bobrow §9.1) in a
random direction, each on its own plant drawn around the nominal one while the controller keeps the nominal
parameters:

* the structure's mass m_s, the wheels' mass m_w and the structure's inertia I_s each off by a factor uniform
  in [0.9, 1.1] (not the wheels' spin inertia, a datasheet value, whose thin-disc repair (docs/errata.md) sits
  on MuJoCo's triangle inequality);
* the whole Cubli's centre of mass displaced by up to 10 % of |r_c| (4.95), uniformly in magnitude, in a
  uniformly random direction (the structure's ``com_offset``, which moves the total centre of mass by m_s / m_c
  of itself): a displacement normal to the diagonal tilts the balancing equilibrium by up to
  atan(0.1) = 5.7 deg, as the "construction imperfections" of §9.1 did by about 4 deg;
* the controller acts on ``complementary`` (the complementary filter (7.18)-(7.29) and the wheel observer (7.8))
  on the IMU and hall sensors with their noise, each run with its own noise seed.

A run *balances* when it has not fallen (45 deg) and over its last second its tilt stays within
``SETTLED_BAND_DEG`` of where it ends (the mean of its last 0.5 s, the equilibrium it found, which a centre-of-mass
error moves off upright); its settling time is the first time after which the tilt stays within that band of the
end. No seed gives success rates under model errors, so the rates are reported, not judged; §9.4's "the
nonlinear controller is the more robust" (said of a motor disturbance) is carried over to these model errors and
judged as that extension.
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import experiments as ex
from cubli_mj import quaternion as quat
from cubli_mj.robots.cubli.plant import CubliPlant

RUNS = 1000
DURATION_S = 5.0
START_TILT_DEG = 10.0
#: the relative error of each mass and inertia, and the largest centre-of-mass displacement as a fraction of |r_c|
MODEL_ERROR = 0.10
SEED = 2026
SETTLED_BAND_DEG = 1.0
ESTIMATOR = "complementary"
#: the laws compared (the robot's controllers but the open loop)
CONTROLLERS = ("nonlinear", "nonlinear-angle", "nonlinear-attitude", "linear", "backstepping")


def draw_plants(params, n: int, seed: int) -> tuple[list, np.ndarray, np.ndarray]:
    """``n`` plants around ``params`` (see the module docstring), the start directions [deg] and the total
    centre-of-mass displacements as fractions of |r_c|, from ``seed``."""
    rng = np.random.default_rng(seed)
    plant = CubliPlant.from_params(params)
    scales = rng.uniform(1.0 - MODEL_ERROR, 1.0 + MODEL_ERROR, (n, 3))
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    fraction = rng.uniform(0.0, MODEL_ERROR, n)
    # the structure's own offset that moves the total centre of mass (of mass m_c) by fraction x |r_c|
    offsets = direction * (fraction * plant.r_c * plant.m_c / plant.m_s)[:, None]
    s, w = params.structure, params.wheel
    plants = [params.with_overrides({"structure.mass": s.mass * a, "wheel.mass": w.mass * b,
                                     "structure.inertia_cm": s.inertia_cm * c,
                                     "structure.com_offset": (np.asarray(s.com_offset) + delta).tolist()})
              for (a, b, c), delta in zip(scales, offsets)]
    return plants, rng.uniform(0.0, 360.0, n), fraction


def balance_metrics(tilt: np.ndarray, fell: np.ndarray, period: float) -> dict:
    """Per run, from the tilts [deg] at the ticks (n, ticks + 1): the equilibrium reached (mean of the last
    0.5 s), whether it balances (see the module docstring) and its settling time (NaN if it does not)."""
    last_half, last_second = int(round(0.5 / period)), int(round(1.0 / period))
    end = tilt[:, -last_half:].mean(axis=1)
    outside = np.abs(tilt - end[:, None]) > SETTLED_BAND_DEG
    balances = ~fell & ~outside[:, -last_second:].any(axis=1)
    last_out = np.where(outside.any(axis=1), tilt.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1), -1)
    settling = np.where(balances, (last_out + 1) * period, np.nan)
    return {"equilibrium_tilt_deg": end, "balances": balances, "settling_time_s": settling}


def run_controller(controller: str, plants: list, directions: np.ndarray, params,
                   record: tuple[str, ...] = ()) -> tuple[dict, object]:
    """The fleet of ``controller`` on ``plants`` from 10 deg turned by ``directions``, each run's noise from its
    index; returns (:func:`balance_metrics` with the fleet's own, the fleet). ``record`` ("qpos", "qvel") adds
    those trajectories at the control ticks (``trajectory_qpos``, ``trajectory_qvel``) and ``divergence_time_s``
    (for the pivot-force report, ``cubli_contact/pivot_report.py``)."""
    from cubli_mj.fleet import Fleet

    fleet = Fleet("cubli", len(plants), controller=controller, params=params, plant_params=plants,
                  estimator=ESTIMATOR)
    qpos, qvel = fleet.initial_states(np.full(len(plants), START_TILT_DEG))
    for k, angle in enumerate(np.radians(directions)):
        qpos[k] = fleet.robot.turn_about_vertical(qpos[k], quat.from_axis_angle((0.0, 0.0, 1.0), float(angle)))
    result = fleet.run(DURATION_S, states=(qpos, qvel), seeds=np.arange(len(plants)), record=("tilt", *record))
    metrics = balance_metrics(result.trajectory_tilt_deg, result.diverged,
                              fleet.steps_per_tick * fleet.model.opt.timestep)
    metrics.update(fell=result.diverged, max_tilt_deg=result.max_tilt_deg, final_tilt_deg=result.final_tilt_deg,
                   max_abs_torque_Nm=result.max_abs_torque_Nm, wall_time_s=result.wall_time_s,
                   max_abs_wheel_speed_rad_s=result.max_abs_wheel_speed_rad_s, states=(qpos, qvel))
    if record:
        metrics.update(trajectory_qpos=result.trajectory_qpos, trajectory_qvel=result.trajectory_qvel,
                       divergence_time_s=result.divergence_time_s)
    return metrics, fleet


def _stats(m: dict) -> dict:
    settled = m["settling_time_s"][np.isfinite(m["settling_time_s"])]
    ok = m["balances"]
    return {"runs": int(len(ok)), "balanced_fraction": float(ok.mean()), "fell_fraction": float(m["fell"].mean()),
            "settling_time_median_s": float(np.median(settled)) if len(settled) else None,
            "settling_time_p90_s": float(np.percentile(settled, 90)) if len(settled) else None,
            "equilibrium_tilt_median_deg": float(np.median(m["equilibrium_tilt_deg"][ok])) if ok.any() else None,
            "equilibrium_tilt_max_deg": float(np.max(m["equilibrium_tilt_deg"][ok])) if ok.any() else None,
            "max_abs_torque_median_Nm": float(np.median(m["max_abs_torque_Nm"])),
            "wall_time_s": float(m["wall_time_s"])}


def monte_carlo() -> ex.Outcome:
    """Every controller on the same ``RUNS`` drawn plants, starts and noise seeds."""
    params = ex.base_params("cubli")
    plants, directions, com_fraction = draw_plants(params, RUNS, SEED)
    results, fleets = {}, {}
    for c in CONTROLLERS:
        results[c], fleets[c] = run_controller(c, plants, directions, params)
    stats = {c: _stats(m) for c, m in results.items()}

    def rate(c):
        return stats[c]["balanced_fraction"]

    def settle(c):
        return stats[c]["settling_time_p90_s"] or math.inf

    summary = "; ".join(f"{c} {100 * rate(c):.1f} % (90 % settled by {settle(c):.2f} s)" for c in CONTROLLERS)
    more_robust = rate("nonlinear") > rate("linear") or (rate("nonlinear") == rate("linear")
                                                         and settle("nonlinear") < settle("linear"))
    claims = [ex.not_comparable(
        f"{c}: balanced from a 10 deg release on plants with +-10 % mass and inertia errors and a centre of mass "
        f"off by up to 10 % of |r_c|, through the estimators on noisy sensors ({RUNS} runs)",
        "fraction of runs balanced after 5 s", None, rate(c),
        "no seed reports success rates under model errors; measured: "
        f"{100 * rate(c):.1f} % balance, {100 * stats[c]['fell_fraction']:.1f} % fall, settling (1 deg of the end) "
        f"median {stats[c]['settling_time_median_s'] or math.nan:.2f} s, 90 % by {settle(c):.2f} s")
        for c in CONTROLLERS]
    claims.append(ex.holds(
        "§9.4's 'the nonlinear controller is the more robust' (shown there for a motor disturbance), extended to "
        "model errors and sensor noise: (6.19)/(6.28) balances more of the perturbed plants than the linear (6.22), "
        "or as many and sooner", "nonlinear success > linear, or equal with a shorter 90 % settling time",
        more_robust, evidence=summary,
        if_differs="the linear regulator does as well on these plants: the model errors here change the gravity "
                   "torque the feedback linearization cancels by at most about 20 %, which the linear law's "
                   "stiffness also absorbs"))

    fig, axes = ex.figure(1, 2, f"Cubli Monte Carlo: {RUNS} plants with +-10 % model errors, estimators on noisy "
                          "sensors, from 10 deg", row_height_in=3.4, width_in=10.0)
    for c in CONTROLLERS:
        settled = np.sort(results[c]["settling_time_s"][np.isfinite(results[c]["settling_time_s"])])
        axes[0, 0].step(settled, np.arange(1, len(settled) + 1) / RUNS, where="post",
                        label=f"{c} ({100 * rate(c):.1f} % balance)")
        ok = results[c]["balances"]
        axes[0, 1].scatter(100 * com_fraction[ok], results[c]["equilibrium_tilt_deg"][ok], s=3, label=c)
    axes[0, 0].set_xlabel("settling time [s] (within 1 deg of the end)")
    axes[0, 0].set_ylabel("fraction of all runs settled")
    axes[0, 0].legend(fontsize="x-small")
    axes[0, 1].set_xlabel("centre-of-mass displacement [% of |r_c|]")
    axes[0, 1].set_ylabel("equilibrium tilt reached [deg]")
    axes[0, 1].legend(fontsize="x-small", markerscale=3)

    # the nonlinear law's slowest (or a fallen) run, again on the single path for the log
    m = results["nonlinear"]
    worst = int(np.argmax(np.where(m["fell"], np.inf, np.nan_to_num(m["settling_time_s"], nan=1e9))))
    qpos, qvel = m["states"]
    law = fleets["nonlinear"].robot.make_controller("nonlinear", params)
    logged = ex.logged_run("cubli", f"nonlinear, its worst plant of {RUNS} (run {worst})", DURATION_S,
                           controller_object=law, params=plants[worst], state=(qpos[worst], qvel[worst]),
                           seed=worst, estimator=ESTIMATOR)
    details = {"per_controller": stats, "runs": RUNS, "seed": SEED, "model_error": MODEL_ERROR,
               "settled_band_deg": SETTLED_BAND_DEG, "estimator": ESTIMATOR, "duration_s": DURATION_S,
               "start_tilt_deg": START_TILT_DEG, "worst_nonlinear_run": worst,
               "worst_nonlinear_run_single_path_final_tilt_deg": logged.summary["final_tilt_deg"],
               "worst_nonlinear_run_fleet_final_tilt_deg": float(m["final_tilt_deg"][worst])}
    return ex.Outcome(claims, {"monte-carlo": fig}, [logged.logged], details)


EXPERIMENTS = [
    ex.Experiment("cubli-monte-carlo-robustness", "cubli", "Bobrow §9.1 (release, imperfections), §9.4 (robustness)",
                  f"{RUNS} perturbed plants per controller, estimators on noisy sensors", monte_carlo, slow=True),
]
