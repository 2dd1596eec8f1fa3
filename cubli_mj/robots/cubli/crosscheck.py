"""The Cubli's cross-check triangle: the generated MuJoCo model, the analytic model of ``analytic.py`` and the
numbers printed in Bobrow's thesis. ``cubli-mj crosscheck cubli`` runs :func:`run_all`.

Every check runs with the wheel friction off (the Coulomb term of (4.123) is a constraint in MuJoCo and a
sign function in the analytic model; they agree only away from zero speed) unless it says otherwise. Each
states its tolerance and the reason for it.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.checks import CheckResult, match_poles
from cubli_mj.linearization import controller_jacobian, linearize_at_rest
from cubli_mj.mujoco_runs import simulate_open_loop, to_gyrostat_state
from cubli_mj.params import ParamError, Params
from cubli_mj.robots.cubli import builder, conventions
from cubli_mj.robots.cubli.analytic import CubliAnalytic, thesis_open_loop_poles
from cubli_mj.robots.cubli.eth_model import CubliETH
from cubli_mj.robots.cubli.plant import CubliPlant

SEED = 20221  # fixed: the random states are the same on every run

#: Bobrow 4.5.2: steady precession quoted after (4.146)
THESIS_PRECESSION_RATES = (4.40, 22.19)  # psi_1, psi_2 [rad/s]
THESIS_PRECESSION_OMEGA = (38.47, 38.47, 39.40)  # omega_c(0) [rad/s]


def frictionless(params: Params, **changes) -> Params:
    """``params`` with the wheel friction off and the given ``{"section.key": value}`` changes."""
    return params.with_overrides({"friction.enabled": False, **changes})


def _mujoco(params: Params, integrator: str = "RK4"):
    model = builder.compile_model(frictionless(params, **{"simulation.integrator": integrator}))
    return model, mujoco.MjData(model)


def _random_states(n: int, rng: np.random.Generator):
    """Seeded random states and torques spanning the robot's operating range (|omega_w| up to ~700 rad/s)."""
    for _ in range(n):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        yield q, rng.normal(scale=3.0, size=3), rng.uniform(-700, 700, size=3), rng.uniform(-0.5, 0.5, size=3)


# ---------------------------------------------------------------------------------------------------------
def check_inertia(params: Params) -> CheckResult:
    model, data = _mujoco(params)
    analytic = CubliAnalytic(CubliPlant.from_params(params, friction=False)).mass_matrix()
    rng = np.random.default_rng(SEED)
    M = np.zeros((model.nv, model.nv))
    worst = 0.0
    for q, *_ in _random_states(20, rng):
        data.qpos[:4] = q
        data.qpos[4:] = rng.uniform(-np.pi, np.pi, size=3)
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M)
        worst = max(worst, float(np.max(np.abs(M - analytic)) / np.max(np.abs(analytic))))
    return CheckResult(
        "joint-space inertia = (4.86) at 20 random orientations", worst, 1e-12, "relative",
        "same numbers through two computations (MuJoCo's composite rigid body vs I_c-bar of (4.86)-(4.88) plus I_w): "
        "only floating-point rounding, ~1e-16, may differ; 1e-12 leaves room for the 16-digit MJCF text",
        {"mujoco": M.tolist(), "analytic": analytic.tolist()},
    )


def check_qacc(params: Params) -> list[CheckResult]:
    model, data = _mujoco(params)
    plant = CubliPlant.from_params(params, friction=False)
    exact, thesis = CubliAnalytic(plant, "exact"), CubliAnalytic(plant, "thesis")
    eth = CubliETH(plant)
    rng = np.random.default_rng(SEED + 1)
    worst_exact = worst_identity = worst_eth = worst_eth_mj = 0.0
    thesis_rel = []
    n = 100
    for q, w, ww, tau in _random_states(n, rng):
        data.qpos[:4], data.qpos[4:] = q, 0.0
        data.qvel[:3], data.qvel[3:] = w, ww
        data.ctrl[:] = tau
        mujoco.mj_forward(model, data)
        mj = data.qacc.copy()
        ex = np.concatenate(exact.accelerations(q, w, ww, tau))
        th = np.concatenate(thesis.accelerations(q, w, ww, tau))
        momentum_form = np.concatenate(eth.accelerations(q, w, ww, tau))
        scale = np.max(np.abs(mj))
        worst_exact = max(worst_exact, float(np.max(np.abs(ex - mj)) / scale))
        worst_eth = max(worst_eth, float(np.max(np.abs(momentum_form - ex)) / scale))
        worst_eth_mj = max(worst_eth_mj, float(np.max(np.abs(momentum_form - mj)) / scale))
        # (4.124) drops -omega_dot from the wheel equation, and nothing else
        predicted = np.concatenate([np.zeros(3), mj[:3]])
        worst_identity = max(worst_identity, float(np.max(np.abs((th - mj) - predicted)) / scale))
        thesis_rel.append(float(np.max(np.abs(th[3:] - mj[3:])) / np.max(np.abs(mj[3:]))))
    return [
        CheckResult(
            f"qacc MuJoCo = exact Lagrange equations of (4.96), {n} random states", worst_exact, 1e-10, "relative",
            "no constraint is active, so MuJoCo's qacc is M^-1 (tau - bias): both sides are the same linear algebra "
            "in double precision (cond(M) ~ 1e2, |omega_w| up to 700 rad/s); 1e-10 is rounding with margin",
        ),
        CheckResult(
            "thesis (4.124) - MuJoCo = the omitted -omega_dot in the wheel equation", worst_identity, 1e-10,
            "relative",
            "the approximations (4.120)-(4.121) drop I_w omega_dot from the wheel equation and nothing else (the body "
            "equation is exact because omega x I_w omega = 0); rounding only",
            {"thesis_wheel_accel_error_median": float(np.median(thesis_rel)),
             "thesis_wheel_accel_error_max": float(np.max(thesis_rel))},
        ),
        CheckResult(
            f"ETH momentum model (Mirante (9)/(46)) = Bobrow's exact model, {n} random states", worst_eth, 1e-12,
            "relative",
            "two independent derivations (momenta (g, p_wh, p_ww) against Lagrange's equations in quaternions) of "
            "the same rigid-body dynamics, converted at the boundary; rounding only",
        ),
        CheckResult(
            f"ETH momentum model = MuJoCo qacc, {n} random states", worst_eth_mj, 1e-10, "relative",
            "as the exact model: the same dynamics, MuJoCo's own linear algebra; rounding with margin",
        ),
    ]


def check_eth_invariants(params: Params) -> list[CheckResult]:
    """The ETH model integrated (RK4, 1 ms, 1 s) with torques: |g| = g and the vertical momentum p_wh . g/|g|
    (conserved: the torques are internal and gravity acts through the pivot) keep their values."""
    eth = CubliETH(CubliPlant.from_params(params, friction=False))
    x0 = eth.from_bobrow(conventions.q_tilted(0.3), [1.0, -2.0, 0.5], [100.0, -50.0, 20.0])
    xs = eth.simulate(x0, 1e-3, 1000, torque=lambda t, x: 0.1 * np.sin([t, 2 * t, 3 * t]))
    vertical = np.array([eth.conserved_vertical_momentum(x) for x in xs])
    g_norm = np.linalg.norm(xs[:, :3], axis=1)
    return [
        CheckResult("ETH model, RK4 1 s with torques: vertical momentum conserved",
                    float(np.max(np.abs(vertical - vertical[0]))), 1e-8, "N m s",
                    "p_wh' = p_wh x w_h + m x g has no vertical component: RK4's truncation at 1 ms with wheels at "
                    "100 rad/s (measured 5.6e-10) and rounding"),
        CheckResult("ETH model, RK4 1 s with torques: |g| conserved", float(np.max(np.abs(g_norm - eth.g)) / eth.g),
                    1e-7, "relative", "g' = g x w_h keeps |g|; RK4 does not exactly (measured ~2e-9)"),
    ]


def check_gravity_term(params: Params) -> CheckResult:
    analytic = CubliAnalytic(CubliPlant.from_params(params))
    rng = np.random.default_rng(SEED + 2)
    worst = 0.0
    for q, *_ in _random_states(50, rng):
        true = analytic.gravity_torque(q)
        printed = analytic.gravity_torque_thesis_expression(q)
        worst = max(worst, float(np.max(np.abs(printed / 2.0 - true)) / (analytic.plant.gravity_stiffness)))
    return CheckResult(
        "gravity term of (4.111) = 2 x (r_c x m_c g)  [erratum E1]", worst, 1e-13, "relative",
        "an algebraic identity at every orientation: the printed m_bar g l G(q) Gamma q is exactly twice the gravity "
        "torque, so (5.7) and (6.33) overstate the gravity stiffness by 2 (docs/errata.md E1)",
    )


def linearizations(params: Params):
    """MuJoCo's and the analytic (exact and thesis) (A, B) at upright, viscous friction as in params."""
    model = builder.compile_model(params, coulomb=False)
    qpos = np.concatenate([conventions.q_upright(), np.zeros(3)])
    A_mj, B_mj = linearize_at_rest(model, qpos)
    plant = CubliPlant.from_params(params)
    A_ex, B_ex = CubliAnalytic(plant, "exact").linearization_upright()
    A_th, B_th = CubliAnalytic(plant, "thesis").linearization_upright()
    return (A_mj, B_mj), (A_ex, B_ex), (A_th, B_th), plant


def _sorted_eigs(A) -> np.ndarray:
    e = np.linalg.eigvals(A)
    return e[np.lexsort((e.imag, e.real))]


def check_linearization(params: Params) -> list[CheckResult]:
    (A_mj, B_mj), (A_ex, B_ex), _, plant = linearizations(params)
    err_A = float(np.max(np.abs(A_mj - A_ex)) / np.max(np.abs(A_ex)))
    err_B = float(np.max(np.abs(B_mj - B_ex)) / np.max(np.abs(B_ex)))
    e_mj, e_ex = _sorted_eigs(A_mj), _sorted_eigs(A_ex)
    err_eig = float(np.max(np.abs(e_mj - e_ex)))
    # the pole the thesis's omega_n0 describes is that of the frictionless plant (5.6)
    (A_free, _), *_ = linearizations(frictionless(params))
    lam = float(np.max(np.linalg.eigvals(A_free).real))
    thesis = thesis_open_loop_poles(plant)
    ratio = thesis["omega_n0"] / lam
    return [
        CheckResult(
            "linearization at q_u: MuJoCo finite differences = analytic A", err_A, 1e-7, "relative",
            "central differences with eps = 1e-6 have truncation error ~eps^2 |f'''| ~ 1e-10 and rounding ~1e-16/eps "
            "~ 1e-10 of the largest entry; 1e-7 is that with margin",
        ),
        CheckResult("linearization at q_u: MuJoCo finite differences = analytic B", err_B, 1e-7, "relative",
                    "as for A (B is linear in the input, so only rounding remains)"),
        CheckResult(
            "open-loop eigenvalues: MuJoCo = analytic", err_eig, 1e-5, "rad/s",
            "eigenvalues of matrices equal to 1e-7 relative (|A| ~ 1e3) move by ~1e-4 at most for these "
            "well-separated poles, in practice far less; double poles (roll/pitch) are the most sensitive",
            {"mujoco": [str(np.round(v, 6)) for v in e_mj], "analytic": [str(np.round(v, 6)) for v in e_ex]},
        ),
        CheckResult(
            "thesis omega_n0 (5.7) / MuJoCo's unstable pole = sqrt(2)  [erratum E1]", abs(ratio - math.sqrt(2.0)),
            1e-6, "",
            "(5.7) carries the doubled gravity stiffness of (4.111): its omega_n0 = sqrt(m_bar g l sqrt3 / I) is sqrt(2) "
            "times the true pole sqrt(m_c g |r_c| / I) that MuJoCo shows (equal up to the FD error above)",
            {"thesis_omega_n0": thesis["omega_n0"], "mujoco_unstable_pole": lam,
             "thesis_poles_5_6_to_5_11": thesis["poles"]},
        ),
    ]


def check_invariants(params: Params) -> list[CheckResult]:
    """Energy (4.126), H_z and H_z' (4.129) with gravity; total momentum with gravity off and motor torques."""
    results = []
    model, data = _mujoco(params)
    plant = CubliPlant.from_params(params, friction=False)
    exact = CubliAnalytic(plant, "exact")
    dt, seconds = model.opt.timestep, 10.0
    # Simulation 2 of 4.5.1: q(0) = identity, omega(0) = (1, 1, 1) (4.130), here with spinning wheels.
    qpos = np.array([1.0, 0, 0, 0, 0, 0, 0])
    qvel = np.array([1.0, 1.0, 1.0, 30.0, -20.0, 10.0])
    for label, traj in (("MuJoCo", simulate_open_loop(model, data, qpos, qvel, seconds)),
                        ("analytic", exact.simulate(to_gyrostat_state(qpos, qvel), dt, int(seconds / dt)))):
        E = np.array([exact.energy(x) for x in traj])
        Hz = np.array([exact.momentum_vertical(x) for x in traj])
        results.append(CheckResult(
            f"{label} RK4: energy (4.126) over 10 s, no torque", float(np.max(np.abs(E - E[0]))), 1e-7, "J",
            "RK4 at h = 1 ms: global error O((omega h)^4) with the 30 rad/s wheels, (0.03)^4 ~ 1e-6 of their "
            "~0.1 J; measured 7e-11 J (MuJoCo) and 3e-9 J (the analytic model renormalizes q after each step, a "
            "projection RK4 does not know about); 1e-7 J",
        ))
        results.append(CheckResult(
            f"{label} RK4: H_z (4.129) over 10 s, no torque", float(np.max(np.abs(Hz - Hz[0]))), 1e-8, "N m s",
            "gravity's torque is horizontal, so the vertical momentum is exact in the model; RK4 error as above on "
            "|H| ~ 0.03 N m s",
        ))
    # H_z' is conserved for the symmetric body when the wheels do not spin in space: omega_w = -omega.
    qvel_fixed = np.array([1.0, 1.0, 1.0, -1.0, -1.0, -1.0])
    for label, traj in (("MuJoCo", simulate_open_loop(model, data, qpos, qvel_fixed, seconds)),
                        ("analytic", exact.simulate(to_gyrostat_state(qpos, qvel_fixed), dt, int(seconds / dt)))):
        Hd = np.array([exact.momentum_diagonal(x) for x in traj])
        results.append(CheckResult(
            f"{label} RK4: H_z' (4.129) over 10 s, wheels not spinning in space", float(np.max(np.abs(Hd - Hd[0]))),
            1e-8, "N m s",
            "about the symmetry axis (the diagonal, along r_c) neither gravity nor the gyroscopic term act when the "
            "wheels carry no axial momentum of their own (omega_w = -omega keeps their absolute spin zero)",
        ))
    # Gravity off, arbitrary torques: the total angular momentum about the pivot is constant in space.
    zero_g = builder.compile_model(frictionless(params, **{"environment.gravity": 0.0}))
    zero_g_data = mujoco.MjData(zero_g)
    plant0 = CubliPlant.from_params(frictionless(params, **{"environment.gravity": 0.0}))
    ex0, th0 = CubliAnalytic(plant0, "exact"), CubliAnalytic(plant0, "thesis")

    def torque(t, x):
        return 0.3 * np.array([math.sin(3 * t), math.cos(5 * t), math.sin(7 * t + 1)])

    q0 = quat.from_axis_angle([1, 2, 3], 0.7)
    qpos0 = np.concatenate([q0, np.zeros(3)])
    qvel0 = np.array([0.5, -0.3, 0.8, 50.0, -40.0, 20.0])
    x0 = to_gyrostat_state(qpos0, qvel0)
    seconds = 5.0
    drift = {}
    for label, model_ in (("thesis", th0), ("analytic", ex0)):
        traj = model_.simulate(x0, dt, int(seconds / dt), torque)
        H = np.array([ex0.momentum_world(x) for x in traj])
        drift[label] = float(np.max(np.linalg.norm(H - H[0], axis=1)))
    traj = simulate_open_loop(zero_g, zero_g_data, qpos0, qvel0, seconds, torque)
    H = np.array([ex0.momentum_world(x) for x in traj])
    drift["MuJoCo"] = float(np.max(np.linalg.norm(H - H[0], axis=1)))
    for label in ("MuJoCo", "analytic"):
        results.append(CheckResult(
            f"{label} RK4: total angular momentum, gravity off, motor torques 0.3 N m, 5 s", drift[label], 2e-7,
            "N m s",
            "motor torques are internal, so H about the pivot is constant in space; the RK4 error is set by the "
            "fastest rate, the 50 rad/s wheel: (omega_w h)^4 |H| ~ 6e-6 * 6e-3 ~ 4e-8 N m s, tolerance 5x that",
            {"thesis_4_124_drift": drift["thesis"]} if label == "analytic" else {},
        ))
    return results


def check_equilibria(params: Params) -> list[CheckResult]:
    """Bobrow 4.5.2: static equilibria, single spin, steady precession (MuJoCo, RK4, friction off)."""
    results = []
    model, data = _mujoco(params)
    plant = CubliPlant.from_params(params, friction=False)
    zeros = np.zeros(3)

    def attitude_drift(q0, traj):
        return max(quat.angle_between(q0, x[0:4]) for x in traj)

    q_s = conventions.q_hanging()
    traj = simulate_open_loop(model, data, np.concatenate([q_s, zeros]), np.zeros(6), 10.0)
    results.append(CheckResult(
        "static equilibrium q_s (4.136) held for 10 s", attitude_drift(q_s, traj), 1e-12, "rad",
        "the hanging equilibrium is stable: only rounding of the zero gravity torque moves it",
    ))
    q_u = conventions.q_upright()
    traj = simulate_open_loop(model, data, np.concatenate([q_u, zeros]), np.zeros(6), 2.0)
    results.append(CheckResult(
        "static equilibrium q_u (4.137) held for 2 s", attitude_drift(q_u, traj), 1e-6, "rad",
        "upright is unstable (pole ~8.3 rad/s): rounding ~1e-16 grows by e^(8.3 t), ~1e-9 after 2 s, so the check "
        "stops at 2 s and allows 1e-6",
    ))
    # single spin (4.138): 2 pi rad/s about the diagonal; wheels free and initially at rest relative to the body
    spin = 2 * math.pi
    w0 = spin * conventions.DIAGONAL
    traj = simulate_open_loop(model, data, np.concatenate([q_u, zeros]), np.concatenate([w0, zeros]), 1.0)
    q_end = traj[-1, 0:4]
    # after 1 s at 2 pi rad/s about the vertical the Cubli is back at q_u; the tilt stays zero
    tilt = max(conventions.tilt_of(x[0:4]) for x in traj)
    results.append(CheckResult(
        "single spin (4.138): back at q_u after 1 s at 2 pi rad/s, no nutation", max(quat.angle_between(q_u, q_end), tilt),
        1e-7, "rad",
        "spinning about the symmetry axis at upright is a relative equilibrium (omega x I omega = 0, no gravity "
        "torque); below the gyroscopic critical speed it is unstable, so rounding grows as for q_u; RK4 phase error "
        "(2 pi h)^4 ~ 1e-9",
    ))
    # steady precession (4.144)-(4.145) at nutation 10 deg, spin 20 pi rad/s (4.143), wheels not spinning in space
    theta = math.radians(10.0)
    rates = steady_precession_rates(plant.I_tilt, plant.I_spin, plant.gravity_stiffness, 20 * math.pi, theta)
    q_ne = conventions.q_tilted(theta)
    up_body = quat.to_matrix(q_ne).T @ np.array([0, 0, 1.0])
    nutation_err = {}
    for name, rate in zip(("psi_1", "psi_2"), rates):
        w = 20 * math.pi * conventions.DIAGONAL + rate * up_body
        traj = simulate_open_loop(model, data, np.concatenate([q_ne, zeros]), np.concatenate([w, -w]), 2.0)
        nut = np.array([conventions.tilt_of(x[0:4]) for x in traj])
        nutation_err[name] = float(np.max(np.abs(nut - theta)))
    w_thesis = np.array(THESIS_PRECESSION_OMEGA)
    traj = simulate_open_loop(model, data, np.concatenate([q_ne, zeros]), np.concatenate([w_thesis, -w_thesis]), 2.0)
    nut = np.degrees([conventions.tilt_of(x[0:4]) for x in traj])
    locked = steady_precession_rates(plant.I_tilt + plant.I_w, plant.I_spin + plant.I_w, plant.gravity_stiffness,
                                     20 * math.pi, theta)
    results.append(CheckResult(
        "steady precession (4.145) at 10 deg nutation: nutation constant for 2 s", max(nutation_err.values()), 1e-6,
        "rad",
        "with psi_dot from (4.145) (using this model's principal inertias, see E3) the precession is a relative "
        "equilibrium; RK4 error at spin 63 rad/s and h = 1 ms is ~(0.063)^4 ~ 2e-5 of a cycle's phase, far less on "
        "the nutation",
        {"psi_dot_rad_s": rates, "thesis_psi_dot_rad_s": THESIS_PRECESSION_RATES,
         "psi_dot_with_wheels_locked_rad_s": locked,
         "thesis_omega0_nutation_range_deg": [float(nut.min()), float(nut.max())]},
    ))
    return results


def steady_precession_rates(I_transverse: float, I_axial: float, mgr: float, spin: float, theta: float):
    """The two roots psi_dot of (4.144): (I_o - I) psi^2 cos(theta) - I psi spin + m g r = 0, with I_o the
    transverse and I the axial principal inertia (not as (4.142) labels them: erratum E3)."""
    a = (I_transverse - I_axial) * math.cos(theta)
    b = -I_axial * spin
    disc = b * b - 4 * a * mgr
    return sorted([(-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)])


def check_open_loop_trajectory(params: Params) -> list[CheckResult]:
    """MuJoCo against the analytic RK4 from a 10 deg tilt with spinning wheels and motor torques, 0.5 s."""
    model, data = _mujoco(params)
    exact = CubliAnalytic(CubliPlant.from_params(params, friction=False), "exact")
    qpos, qvel = conventions.initial_state(10.0, omega=(0.2, -0.1, 0.3), wheel_rates=(100.0, -50.0, 20.0))

    def torque(t, x):
        return 0.2 * np.array([math.sin(4 * t), math.cos(3 * t), -math.sin(5 * t)])

    seconds, dt = 0.5, model.opt.timestep
    mj = simulate_open_loop(model, data, qpos, qvel, seconds, torque)
    an = exact.simulate(to_gyrostat_state(qpos, qvel), dt, int(round(seconds / dt)), torque)
    att = max(quat.angle_between(a[0:4], b[0:4]) for a, b in zip(mj, an))
    why = ("both are RK4 with h = 1 ms and the same held inputs; they differ only in how the quaternion is "
           "integrated (MuJoCo on the manifold, the analytic model in R^4 then normalized), an O(h^4) difference "
           "amplified by the fall (e^(8.3 * 0.5) ~ 60)")
    return [
        CheckResult("open-loop trajectory 0.5 s: attitude", att, 1e-7, "rad", why),
        CheckResult("open-loop trajectory 0.5 s: body rates", float(np.max(np.abs(mj[:, 7:10] - an[:, 7:10]))), 1e-6,
                    "rad/s", why),
        CheckResult("open-loop trajectory 0.5 s: wheel rates", float(np.max(np.abs(mj[:, 10:13] - an[:, 10:13]))), 1e-5,
                    "rad/s", why + "; wheel rates are ~100 rad/s"),
        CheckResult("open-loop trajectory 0.5 s: wheel angles", float(np.max(np.abs(mj[:, 4:7] - an[:, 4:7]))), 1e-6,
                    "rad", why),
    ]


def closed_loop_poles(params: Params, controller_name: str):
    """Eigenvalues of MuJoCo's A + B K at q_u for a controller (friction off), and its designed tilt poles."""
    from cubli_mj.controllers.cubli import CONTROLLER_WHEEL_FEEDBACK, make_controller
    from cubli_mj.controllers.cubli.gains import designed_tilt_poles

    p = frictionless(params)
    model = builder.compile_model(p, coulomb=False)
    qpos = np.concatenate([conventions.q_upright(), np.zeros(3)])
    A, B = linearize_at_rest(model, qpos)
    controller = make_controller(controller_name, p)
    K = controller_jacobian(controller, model, qpos)
    eig = np.linalg.eigvals(A + B @ K)
    g = controller.gains
    return eig, designed_tilt_poles(g.omega_n, g.zeta, g.alpha, CONTROLLER_WHEEL_FEEDBACK[controller_name])


def check_closed_loop(params: Params) -> list[CheckResult]:
    results = []
    for name in ("nonlinear-attitude", "nonlinear", "nonlinear-angle"):
        p = params.with_overrides({"controller.gain_model": "exact"})
        eig, designed = closed_loop_poles(p, name)
        err, others = match_poles(eig, designed * 2)  # roll and pitch each carry the designed set
        thesis_eig, _ = closed_loop_poles(params.with_overrides({"controller.gain_model": "thesis"}), name)
        err = max(err, others)
        results.append(CheckResult(
            f"closed loop {name} (exact gains): MuJoCo poles = designed (6.26)/(6.35)/(6.42)", float(err), 1e-3, "rad/s",
            "A + B K from finite differences of MuJoCo and of the controller (eps = 1e-6, entries good to ~1e-5 "
            "absolute): each designed pole must appear twice (roll and pitch), and no other pole may be unstable (the "
            "error is the larger of the pole mismatch and max Re of the others). A simple pole moves by ~1e-5; the "
            "double real pole of (6.42) is a Jordan block and splits by ~sqrt(1e-5 * |lambda|) ~ 3e-3 at worst, so "
            "1e-3 (measured: 1e-9 for simple poles, 2e-5 for the double one, 1e-4 at zeta = 1.5)",
            {"designed": [str(np.round(d, 4)) for d in designed],
             "max_real_of_other_poles": others,
             "mujoco": [str(np.round(v, 4)) for v in sorted(eig, key=lambda z: (z.real, z.imag))],
             "with_thesis_gains": [str(np.round(v, 4)) for v in sorted(thesis_eig, key=lambda z: (z.real, z.imag))]},
        ))
    return results


def require_nominal_com(params: Params, what: str) -> None:
    """The cross-checks compare MuJoCo with the nominal analytic model: refuse a ``[structure] com_offset``."""
    if any(params.structure.com_offset):
        raise ParamError(f"{what} compares the MuJoCo model with the nominal analytic model: it needs "
                         f"structure.com_offset = [0, 0, 0] (got {list(params.structure.com_offset)})")


def run_all(params: Params) -> list[CheckResult]:
    require_nominal_com(params, "crosscheck")
    return [
        check_inertia(params),
        *check_qacc(params),
        *check_eth_invariants(params),
        check_gravity_term(params),
        *check_linearization(params),
        *check_invariants(params),
        *check_equilibria(params),
        *check_open_loop_trajectory(params),
        *check_closed_loop(params),
    ]


def linearization_report(params: Params) -> dict:
    """What ``cubli-mj linearize cubli`` prints: A, B and eigenvalues of MuJoCo, the analytic models and the
    thesis's (5.6)-(5.11), in the tangent state [delta, theta_w, omega, omega_w]."""
    require_nominal_com(params, "linearize")
    (A_mj, B_mj), (A_ex, B_ex), (A_th, B_th), plant = linearizations(params)
    thesis = thesis_open_loop_poles(plant)
    eigs = {"mujoco": _sorted_eigs(A_mj), "analytic_exact": _sorted_eigs(A_ex), "analytic_thesis_4_124": _sorted_eigs(A_th)}
    labels = ["d_x", "d_y", "d_z", "theta_1", "theta_2", "theta_3", "omega_x", "omega_y", "omega_z",
              "omega_1", "omega_2", "omega_3"]

    def fmt(z):
        return f"{z.real:+.6f}" + (f"{z.imag:+.6f}j" if abs(z.imag) > 1e-9 else "")

    js = {
        "state": labels, "input": ["tau_1", "tau_2", "tau_3"],
        "friction": "viscous b_w included, Coulomb excluded" if params.friction.enabled else "off",
        "A": {"mujoco": A_mj.tolist(), "analytic_exact": A_ex.tolist()},
        "B": {"mujoco": B_mj.tolist(), "analytic_exact": B_ex.tolist(), "analytic_thesis_4_124": B_th.tolist()},
        "eigenvalues": {k: [fmt(z) for z in v] for k, v in eigs.items()},
        "thesis_5_6_to_5_11": {"omega_n0": thesis["omega_n0"], "omega_n1": thesis["omega_n1"],
                               "omega_n2": thesis["omega_n2"], "poles": thesis["poles"]},
    }
    np.set_printoptions(precision=4, suppress=False, linewidth=160)
    text = [
        "Cubli linearized at rest at q_u (4.135); state [delta_xyz (body rotation vector), theta_1..3, omega_xyz, "
        "omega_1..3], input tau_1..3",
        f"friction: {js['friction']}",
        "",
        "A (MuJoCo finite differences), rows omega and omega_w:",
        np.array2string(A_mj[6:], precision=4),
        "B (MuJoCo), rows omega and omega_w:",
        np.array2string(B_mj[6:], precision=4),
        f"max |A_mujoco - A_analytic| = {np.max(np.abs(A_mj - A_ex)):.3e},  max |B_mujoco - B_analytic| = "
        f"{np.max(np.abs(B_mj - B_ex)):.3e}",
        "",
        f"{'MuJoCo':>26} {'analytic (exact)':>26} {'analytic (4.124)':>26} {'thesis (5.6)-(5.11)':>22}",
    ]
    for k in range(12):
        text.append(f"{fmt(eigs['mujoco'][k]):>26} {fmt(eigs['analytic_exact'][k]):>26} "
                    f"{fmt(eigs['analytic_thesis_4_124'][k]):>26} {thesis['poles'][k]:>+22.6f}")
    text.append("")
    text.append(f"thesis omega_n0 (5.7) = {thesis['omega_n0']:.4f} rad/s; MuJoCo's unstable pole = "
                f"{np.max(eigs['mujoco'].real):.4f} rad/s (ratio sqrt(2): the gravity term of (4.111) is doubled, "
                "docs/errata.md E1)")
    return {"json": js, "text": "\n".join(text)}
