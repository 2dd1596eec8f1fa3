"""The cross-checks of the Kugle's ``exact`` MuJoCo model (exact.py, exact_constraint.c): three independent models
of the same robot agree, and the constrained dynamics conserve energy.

* MuJoCo's rigid-body dynamics of the hinge bodies, with the omniwheel (and gear) constraint force of
  exact_constraint.c;
* :class:`~cubli_mj.robots.kugle.exact_analytic.KugleExactAnalytic`: Ch. 5's Lagrangian with the cross term of the
  wheels' spin, treated by Lagrange-d'Alembert (derived with sympy, scripts/derive_kugle_exact_model.py);
* :mod:`~cubli_mj.robots.kugle.newton_euler`: every body in maximal coordinates with the constraints' multipliers.

They share only KuglePlant's numbers. The states are the issue's: tilts up to 20 deg in any direction at any
heading, ball and tilt rates of about 1 m/s and 1 rad/s, yaw rates up to 2 rad/s, torques up to the 1.6 N m limit.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.checks import CheckResult, sorted_eigenvalues
from cubli_mj.params import Params
from cubli_mj.robots.kugle import exact, newton_euler
from cubli_mj.robots.kugle.analytic import KugleAnalytic, upright_state
from cubli_mj.robots.kugle.exact_analytic import KugleExactAnalytic
from cubli_mj.robots.kugle.plant import KuglePlant

#: the three-way agreement [relative: max |difference| / max |chidd| at a state]; measured ~1e-13
AGREEMENT = 1e-8
STATES = 300


def moving_states(n: int, seed: int, tilt_deg: float = 20.0, yaw_rate: float = 2.0, torque: float = 1.6):
    """``n`` seeded (thesis state (5.97), torques): the body tilted up to ``tilt_deg`` about a random horizontal
    axis and turned to a random heading, ball and tilt rates N(0, 1) [m/s, rad/s], yaw rate uniform in
    +-``yaw_rate`` [rad/s], torques uniform in +-``torque`` [N m]."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        heading = quat.from_axis_angle([0, 0, 1], rng.uniform(-math.pi, math.pi))
        axis = [math.cos(a := rng.uniform(-math.pi, math.pi)), math.sin(a), 0.0]
        q = quat.multiply(heading, quat.from_axis_angle(axis, math.radians(rng.uniform(0.0, tilt_deg))))
        omega = [rng.normal(), rng.normal(), rng.uniform(-yaw_rate, yaw_rate)]
        x = KugleAnalytic.state(rng.normal(size=2), q, rng.normal(size=2), omega)
        out.append((x, rng.uniform(-torque, torque, 3)))
    return out


def mujoco_accelerations(plant: KuglePlant, model, data, constraint, x, tau, rotors: bool) -> np.ndarray:
    """chidd (5.98) of the exact MuJoCo model at the thesis state ``x`` under ``tau``, constrained."""
    data.qpos[:], data.qvel[:] = exact.mujoco_state(plant, x, rotors=rotors)
    data.ctrl[:] = tau
    data.qfrc_applied[:] = 0.0
    mujoco.mj_forward(model, data)
    constraint(model, data)
    mujoco.mj_forward(model, data)  # (no callback installed) with the constraint force in qfrc_applied
    return exact.thesis_accelerations(data.qpos, data.qvel, data.qacc)


def three_way(params: Params, n: int = STATES, seed: int = 12) -> dict:
    """Per state, the relative differences MuJoCo - Lagrange, MuJoCo - Newton-Euler, Lagrange - Newton-Euler,
    and the exact model against the thesis's (KugleAnalytic), for the drivetrain setting of ``params``."""
    plant = KuglePlant.from_params(params)
    rotors = exact.drivetrain(params)
    model = exact.compile_xml(exact.to_xml(params))
    data = mujoco.MjData(model)
    constraint = exact.constraint_callback(model)
    lagrange = KugleExactAnalytic(plant, drivetrain=rotors)
    thesis = KugleAnalytic(plant)
    rows = {"mujoco_lagrange": [], "mujoco_newton_euler": [], "lagrange_newton_euler": [], "exact_thesis": []}
    for x, tau in moving_states(n, seed):
        a_mj = mujoco_accelerations(plant, model, data, constraint, x, tau, rotors)
        a_la = lagrange.accelerations(x, tau)
        a_ne = newton_euler.accelerations(plant, x, tau, drivetrain=rotors)
        scale = float(np.abs(a_la).max())
        rows["mujoco_lagrange"].append(float(np.abs(a_mj - a_la).max()) / scale)
        rows["mujoco_newton_euler"].append(float(np.abs(a_mj - a_ne).max()) / scale)
        rows["lagrange_newton_euler"].append(float(np.abs(a_la - a_ne).max()) / scale)
        rows["exact_thesis"].append(float(np.abs(a_mj - thesis.accelerations(x, tau)).max()) / scale)
    return {k: np.array(v) for k, v in rows.items()}


def zero_torque_energy(params: Params, seconds: float = 10.0) -> dict:
    """Energy and constraint residual of the exact MuJoCo model over ``seconds`` at zero torque (RK4 at the
    model's timestep, the constraint at every stage), from a tilted, turning, rolling start: the relative energy
    drift, the largest constraint residual |G v| [rad/s] and where the body got to."""
    plant = KuglePlant.from_params(params)
    model = exact.compile_xml(exact.to_xml(params))
    data = mujoco.MjData(model)
    x = KugleAnalytic.state((0.1, 0.2), (0.98, 0.1, 0.05, 0.1), (0.3, -0.2), (0.4, -0.3, 1.5))
    data.qpos[:], data.qvel[:] = exact.mujoco_state(plant, x, rotors=exact.drivetrain(params))
    E0 = exact.energy(model, data)
    constraint = exact.constraint_callback(model)
    worst, steps = 0.0, int(round(seconds / model.opt.timestep))
    native = getattr(constraint, "native", None)
    mujoco.set_mjcb_control(native if native is not None else constraint)
    try:
        for _ in range(steps // 100):
            mujoco.mj_step(model, data, 100)
            worst = max(worst, float(np.abs(exact.residual(model, data)).max()))
    finally:
        mujoco.set_mjcb_control(None)
    E1 = exact.energy(model, data)
    return {"relative_drift": abs(E1 - E0) / abs(E0), "energy_J": E0, "max_residual_rad_s": worst,
            "final_tilt_deg": math.degrees(exact.body_tilt(data.qpos)), "seconds": seconds}


def thesis_model_is_dalembert(params: Params, n: int = 20, seed: int = 6) -> tuple[float, float, float]:
    """The ``thesis`` MuJoCo model (the thesis's energy, the omniwheels as armature on the body-ball joint) against
    the corrected Ch. 5 without the cross term (the thesis's energy by Lagrange-d'Alembert) and against Ch. 5 as
    printed, at ``n`` moving states: (max |difference| to the corrected, to the printed, largest |chidd|)."""
    from cubli_mj.robots.kugle import builder, conventions

    plant = KuglePlant.from_params(params)
    model = builder.compile_model(params)
    data = mujoco.MjData(model)
    corrected, printed = KugleExactAnalytic(plant, cross_term=False), KugleAnalytic(plant)
    worst_corrected = worst_printed = largest = 0.0
    for x, tau in moving_states(n, seed):
        data.qpos[:], data.qvel[:] = builder.mujoco_state(plant, x)
        data.ctrl[:] = tau
        mujoco.mj_forward(model, data)
        a = conventions.thesis_accelerations(data.qpos, data.qvel, data.qacc)
        b = corrected.accelerations(x, tau)
        worst_corrected = max(worst_corrected, float(np.abs(a - b).max()))
        worst_printed = max(worst_printed, float(np.abs(a - printed.accelerations(x, tau)).max()))
        largest = max(largest, float(np.abs(b).max()))
    return worst_corrected, worst_printed, largest


def mujoco_linearization(params: Params, eps: float = 3e-4, torque_step: float = 0.1):
    """(A, B) of the exact MuJoCo model at upright by central differences in the thesis's state (5.97), as
    :func:`cubli_mj.robots.kugle.crosscheck.mujoco_linearization` does for the thesis model (NaN in the q0, qd0
    columns, which no MuJoCo state reaches)."""
    plant = KuglePlant.from_params(params)
    rotors = exact.drivetrain(params)
    model = exact.compile_xml(exact.to_xml(params))
    data = mujoco.MjData(model)
    constraint = exact.constraint_callback(model)

    def chidd(x, tau):
        return mujoco_accelerations(plant, model, data, constraint, x, tau, rotors)

    zero = np.zeros(3)
    A = np.zeros((12, 12))
    A[:6, 6:] = np.eye(6)
    A[6:, 2] = A[6:, 8] = np.nan
    for j in (0, 1, 3, 4, 5, 6, 7, 9, 10, 11):
        d = np.zeros(12)
        d[j] = eps
        A[6:, j] = (chidd(upright_state(d), zero) - chidd(upright_state(-d), zero)) / (2.0 * eps)
    B = np.zeros((12, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = torque_step
        B[6:, j] = (chidd(upright_state(), d) - chidd(upright_state(), -d)) / (2.0 * torque_step)
    return A, B


def linearization_comparison(params: Params) -> dict:
    """At upright: the exact model's (A, B) (MuJoCo by finite differences and the corrected Ch. 5) beside the
    thesis's model (Ch. 5 as printed), with the poles and the yaw inertia of each: what the cross term changes."""
    from cubli_mj.robots.kugle.exact_analytic import yaw_inertia

    p = params.with_overrides({"model.variant": "exact"})
    plant = KuglePlant.from_params(p)
    rotors = exact.drivetrain(p)
    thesis, corrected = KugleAnalytic(plant), KugleExactAnalytic(plant, drivetrain=rotors)
    lin = {"exact_mujoco": mujoco_linearization(p), "exact_analytic": corrected.linearize(),
           "thesis_analytic": thesis.linearize()}
    return {"drivetrain": rotors, "linearizations": lin,
            "eigenvalues": {k: sorted_eigenvalues(A) for k, (A, _) in lin.items()},
            "yaw_inertia_kg_m2": {"exact": yaw_inertia(corrected)[0], "thesis": yaw_inertia(thesis)[0]}}


def _stats(errors: np.ndarray) -> dict:
    return {"median": float(np.median(errors)), "p95": float(np.percentile(errors, 95)), "max": float(errors.max())}


def run_all(params: Params) -> list[CheckResult]:
    exact_params = params.with_overrides({"model.variant": "exact"})
    corrected, printed, largest = thesis_model_is_dalembert(params)
    checks = [CheckResult(
        "thesis MuJoCo model = Ch. 5 by Lagrange-d'Alembert (the thesis's energy) at 20 moving states",
        corrected, 2e-4, "1/s^2, m/s^2",
        "MuJoCo's armature is d'Alembert's treatment of the thesis's wheel energy; only the soft normal contact "
        "separates them, as at rest (measured 7e-5). Ch. 5 as printed misses by its substitution force "
        "(docs/errata.md K4)", {"ch5_as_printed_max_difference": printed, "largest_acceleration": largest})]
    for rotors in (True, False):
        p = exact_params.with_overrides({"model.drivetrain": rotors})
        which = "geared rotors (drivetrain)" if rotors else "lumped J_w wheels"
        r = three_way(p)
        for key, name in (("mujoco_lagrange", "exact MuJoCo = corrected Ch. 5 (Lagrange-d'Alembert)"),
                          ("mujoco_newton_euler", "exact MuJoCo = Newton-Euler in maximal coordinates"),
                          ("lagrange_newton_euler", "corrected Ch. 5 = Newton-Euler")):
            checks.append(CheckResult(
                f"{name}, {which}: chidd at {STATES} moving states", float(r[key].max()), AGREEMENT, "relative",
                "three derivations of the same equations (hinge bodies with a constraint force; a Lagrangian with "
                "the cross term; multipliers on every body): only rounding and the solves' conditioning differ",
                {**_stats(r[key]), "exact_vs_thesis_model": _stats(r["exact_thesis"])}))
        e = zero_torque_energy(p)
        checks.append(CheckResult(
            f"exact MuJoCo, {which}: energy at zero torque over {e['seconds']:g} s (RK4, 1 ms)",
            e["relative_drift"], 1e-9, "relative",
            "the constraint forces do no work; RK4's error at 1 ms is ~1e-11 (the Baumgarte term only acts on the "
            "integrator's residual)", e))
        checks.append(CheckResult(
            f"exact MuJoCo, {which}: omniwheel constraint residual |G v| over the same run",
            e["max_residual_rad_s"], 1e-5, "rad/s",
            "RK4's per-step error in G v, held by the Baumgarte rate 0.05/timestep (measured ~5e-7)", {}))
    return checks
