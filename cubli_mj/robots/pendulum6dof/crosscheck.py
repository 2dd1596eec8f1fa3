"""The 6-DOF pendulum's cross-check triangle: the generated MuJoCo model, the exact Newton-Euler model and the
paper's Euler-angle model (1)-(16) of ``analytic.py``. ``cubli-mj crosscheck pendulum6dof`` runs :func:`run_all`.

Conventions are converted explicitly at the boundary: MuJoCo's state goes to the paper's through
``conventions.paper_state`` (angles and Euler rates), MuJoCo's body acceleration omega' to Euler accelerations
through d/dt of omega = -E q' (``analytic.euler_accelerations_from_omega_dot``), motor torques through
tau_paper = -ctrl, and the wheels through alpha = -(absolute wheel angle). The model has no friction (the paper
has none, footnote 2). Each check states its tolerance and the reason for it.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.checks import CheckResult, match_poles
from cubli_mj.integrate import rk4_step
from cubli_mj.linearization import controller_jacobian, linearize_at_rest
from cubli_mj.mujoco_runs import simulate_open_loop, to_gyrostat_state
from cubli_mj.params import Params
from cubli_mj.robots.pendulum6dof import builder, conventions
from cubli_mj.robots.pendulum6dof.analytic import EulerModel, euler_accelerations_from_omega_dot, newton_euler
from cubli_mj.robots.pendulum6dof.plant import PendulumPlant

SEED = 20150  # fixed: the random states are the same on every run
N_STATES = 200
MAX_THETA = math.radians(80.0)  # keep |theta| away from the Euler singularity at +-90 deg
UPRIGHT_QPOS = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
TANGENT_LABELS = ["d_x", "d_y", "d_z", "theta_1", "theta_2", "theta_3", "omega_x", "omega_y", "omega_z",
                  "omega_1", "omega_2", "omega_3"]


def plant_of(params: Params) -> PendulumPlant:
    return PendulumPlant.from_params(params)


def _mujoco(params: Params, integrator: str = "RK4"):
    model = builder.compile_model(params.with_overrides({"simulation.integrator": integrator}))
    return model, mujoco.MjData(model)


def random_states(params: Params, n: int = N_STATES, seed: int = SEED):
    """Seeded states in MuJoCo's layout: (qpos, qvel, ctrl). Paper angles phi, psi uniform in (-pi, pi), theta
    uniform within +-80 deg; body rates N(0, 3 rad/s) (a fall from upright reaches ~11 rad/s); wheel rates
    uniform within +-[motor] no_load_speed; torques uniform within +-[motor] torque_limit."""
    rng = np.random.default_rng(seed)
    w_max, tau_max = params.motor.no_load_speed, params.motor.torque_limit
    for _ in range(n):
        angles = (rng.uniform(-math.pi, math.pi), rng.uniform(-MAX_THETA, MAX_THETA), rng.uniform(-math.pi, math.pi))
        qpos = np.concatenate([conventions.quaternion_from_euler(*angles), rng.uniform(-math.pi, math.pi, size=3)])
        qvel = np.concatenate([rng.normal(scale=3.0, size=3), rng.uniform(-w_max, w_max, size=3)])
        yield qpos, qvel, rng.uniform(-tau_max, tau_max, size=3)


def qacc_of(model, data, qpos, qvel, ctrl) -> np.ndarray:
    data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, ctrl
    mujoco.mj_forward(model, data)
    return data.qacc.copy()


def _block_error(a, b) -> float:
    """max |a - b| of the body rows and of the wheel rows, each relative to that block's max |b|."""
    a, b = np.asarray(a), np.asarray(b)
    return max(float(np.max(np.abs(a[:3] - b[:3])) / np.max(np.abs(b[:3]))),
               float(np.max(np.abs(a[3:] - b[3:])) / np.max(np.abs(b[3:]))))


# ---------------------------------------------------------------------------------------------------------
def check_inertia(params: Params) -> CheckResult:
    model, data = _mujoco(params)
    analytic = newton_euler(plant_of(params)).mass_matrix()
    M = np.zeros((model.nv, model.nv))
    worst = 0.0
    for qpos, *_ in random_states(params, 20, SEED + 10):
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M)
        worst = max(worst, float(np.max(np.abs(M - analytic)) / np.max(np.abs(analytic))))
    return CheckResult(
        "joint-space inertia = [[J, J_r], [J_r, J_r]] (J about O, footnote 3 + P1) at 20 random attitudes", worst,
        1e-12, "relative",
        "MuJoCo's composite rigid body of the solved structure plus three wheels against the lumped J_x,O, J_z, J_r "
        "directly: only rounding (~1e-16) and the 16-digit MJCF text can differ",
        {"mujoco": M.tolist(), "analytic": analytic.tolist()},
    )


def check_qacc(params: Params) -> CheckResult:
    model, data = _mujoco(params)
    exact = newton_euler(plant_of(params))
    worst = 0.0
    for qpos, qvel, ctrl in random_states(params):
        mj = qacc_of(model, data, qpos, qvel, ctrl)
        ne = np.concatenate(exact.accelerations(qpos[0:4], qvel[0:3], qvel[3:6], ctrl))
        worst = max(worst, _block_error(ne, mj))
    return CheckResult(
        f"qacc MuJoCo = Newton-Euler (gyrostat) at {N_STATES} random states", worst, 1e-10, "relative",
        "no constraint is active, so MuJoCo's qacc solves M qacc = ctrl - bias: the same mechanics in double "
        "precision. The joint-space inertia has cond ~ J_x / J_r ~ 4e3 and the wheel rows are ~2e3 times the body "
        "rows (torques up to the limit on J_r), so rounding of ~1e-16 x 4e3 x (a few) per block, measured ~5e-12; "
        "1e-10. Errors are relative to each block's largest entry (body rows, wheel rows), so that the small body "
        "accelerations are not judged on the wheels' scale",
    )


def euler_comparison(params: Params, plant: PendulumPlant | None = None) -> dict:
    """MuJoCo against the paper's (1) at the random states, in the paper's variables (see run_all)."""
    model, data = _mujoco(params)
    euler = EulerModel(plant if plant is not None else plant_of(params))
    identity = wheel_identity = 0.0
    rel, rel_rest, ratio, crossover = [], [], [], []
    for qpos, qvel, ctrl in random_states(params):
        x = conventions.paper_state(qpos, qvel)  # boundary: angles and Euler rates
        q, qd, u = x[0:3], x[3:6], -np.asarray(ctrl)  # boundary: tau_paper = -tau
        mj = qacc_of(model, data, qpos, qvel, ctrl)
        qdd_mj = euler_accelerations_from_omega_dot(q, qd, mj[0:3])
        qdd_1 = euler.accelerations(q, qd, u)
        inertia, gyro = euler.omitted_body_torque(qvel[0:3], mj[0:3], qvel[3:6])
        predicted = euler.omitted_euler_accelerations(q, inertia + gyro)
        scale = float(np.max(np.abs(qdd_mj)))
        identity = max(identity, float(np.max(np.abs(qdd_mj - qdd_1 - predicted))) / scale)
        # wheels: alpha = -(absolute angle), so alpha'' = -(omega' + omega_w')
        alpha_mj = -(mj[0:3] + mj[3:6])
        alpha_1 = euler.wheel_accelerations(u)
        wheel_identity = max(wheel_identity, float(np.max(np.abs(alpha_mj - alpha_1)) / np.max(np.abs(alpha_mj))))
        rel.append(float(np.max(np.abs(qdd_mj - qdd_1))) / scale)
        n_gyro, n_inertia = float(np.linalg.norm(gyro)), float(np.linalg.norm(inertia))
        ratio.append(n_gyro / n_inertia)
        # the gyroscopic part is linear in w_w: the relative wheel speed at which it equals the inertia part
        crossover.append(float(np.linalg.norm(qvel[3:6])) * n_inertia / n_gyro if n_gyro > 0 else math.inf)
        # the same state with the wheels at rest relative to the body: only J_r omega' remains
        qvel0 = np.concatenate([qvel[0:3], np.zeros(3)])
        mj0 = qacc_of(model, data, qpos, qvel0, ctrl)
        qdd0 = euler_accelerations_from_omega_dot(q, qd, mj0[0:3])
        rel_rest.append(float(np.max(np.abs(qdd0 - qdd_1)) / np.max(np.abs(qdd0))))
    return {"identity": identity, "wheel_identity": wheel_identity, "relative": np.array(rel),
            "relative_wheels_at_rest": np.array(rel_rest), "gyro_over_inertia": np.array(ratio),
            "crossover_wheel_speed": np.array(crossover),
            "J_r": euler.J_r, "J_bar_x": euler.plant.J_bar_x, "J_bar_z": euler.plant.J_bar_z}


def check_euler_model(params: Params) -> list[CheckResult]:
    c = euler_comparison(params)
    rel, rest, ratio = c["relative"], c["relative_wheels_at_rest"], c["gyro_over_inertia"]
    omission = {
        "omission_relative_median": float(np.median(rel)),
        "omission_relative_max": float(np.max(rel)),
        "wheels_at_rest_omission_relative_median": float(np.median(rest)),
        "wheels_at_rest_omission_relative_max": float(np.max(rest)),
        "J_r_over_J_bar_x": c["J_r"] / c["J_bar_x"],
        "J_r_over_J_bar_z": c["J_r"] / c["J_bar_z"],
        "gyroscopic_over_inertia_term_median": float(np.median(ratio)),
        "fraction_of_states_where_gyroscopic_term_dominates": float(np.mean(ratio > 1.0)),
        "crossover_wheel_speed_median_rad_s": float(np.median(c["crossover_wheel_speed"])),
        "wheel_rates": f"uniform within +-{params.motor.no_load_speed:g} rad/s ([motor] no_load_speed)",
    }
    # (5) as printed against the solution of (2): analytic against analytic, at the same paper states
    euler = EulerModel(plant_of(params))
    worst5 = 0.0
    for qpos, qvel, ctrl in random_states(params):
        x = conventions.paper_state(qpos, qvel)
        a2 = euler.accelerations(x[0:3], x[3:6], -ctrl)
        a5 = euler.explicit_form_5(x[0:3], x[3:6], -ctrl)
        worst5 = max(worst5, float(np.max(np.abs(a5 - a2)) / np.max(np.abs(a2))))
    return [
        CheckResult(
            f"(1) + its omitted terms = MuJoCo, in Euler accelerations, {N_STATES} random states", c["identity"],
            1e-10, "relative",
            "(1) is J w' + w x J w = tau_g - tau (ours); the exact body equation adds dtau = J_r w' - J_r w x w_w "
            "(J_r counted twice in J and in the motors' reaction; the wheels' gyroscopic torque), so q''_MuJoCo - "
            "q''_(1) = -E^-1 J^-1 dtau identically. Both sides use MuJoCo's w' (good to ~5e-12) mapped through E^-1 "
            "(|1/cos theta| <= 5.8) and M^-1 (cond ~ 1e3 at 80 deg): rounding ~1e-12; 1e-10",
            omission,
        ),
        CheckResult(
            f"(1)'s wheel rows J_r alpha'' = tau = MuJoCo's absolute wheel accelerations, {N_STATES} states",
            c["wheel_identity"], 1e-10, "relative",
            "alpha is minus the absolute wheel angle (conventions.py), and the axial Euler equation of a symmetric wheel "
            "J_r (w' + w_w') = tau is exact: MuJoCo's qacc rows added, rounding only",
        ),
        CheckResult(
            f"(5) as printed ('I_y' read as tau_y) = (2) solved, {N_STATES} random states", worst5, 1e-12, "relative",
            "(5) is (1) solved by hand: the same algebra, rounding ~1e-16 amplified by 1/cos(theta)^2 <= 33 and "
            "cond(M); 1e-12. The only slip in (5) is 'I_y' for tau_y in the theta row",
        ),
    ]


# --- linearization ----------------------------------------------------------------------------------------
def linearizations(params: Params):
    """(A, B) at upright in MuJoCo's tangent coordinates: MuJoCo (finite differences), Newton-Euler, (9) mapped,
    and (9) mapped with J_bar in place of J."""
    model = builder.compile_model(params)
    A_mj, B_mj = linearize_at_rest(model, UPRIGHT_QPOS)
    plant = plant_of(params)
    A_ne, B_ne = newton_euler(plant).linearization_upright()
    A_9, B_9 = EulerModel(plant).linearization_tangent()
    bar = dataclasses.replace(plant, J_x=plant.J_bar_x, J_z=plant.J_bar_z, J_r=plant.J_r)
    A_9b, B_9b = EulerModel(bar).linearization_tangent()
    return {"mujoco": (A_mj, B_mj), "newton_euler": (A_ne, B_ne), "paper_9": (A_9, B_9),
            "paper_9_with_J_bar": (A_9b, B_9b)}, plant


def sorted_eigs(A) -> np.ndarray:
    e = np.linalg.eigvals(A)
    return e[np.lexsort((e.imag, e.real))]


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _entrywise_rel(a, b) -> float:
    """largest |a - b| / |b| over the entries where b != 0 (and max |a| where b == 0)."""
    nz = b != 0
    return max(float(np.max(np.abs(a[nz] - b[nz]) / np.abs(b[nz]))), float(np.max(np.abs(a[~nz]), initial=0.0)))


def _fmt(z) -> str:
    return f"{z.real:+.6f}" + (f"{z.imag:+.6f}j" if abs(z.imag) > 1e-9 else "")


def check_linearization(params: Params) -> list[CheckResult]:
    lin, plant = linearizations(params)
    (A_mj, B_mj), (A_ne, B_ne) = lin["mujoco"], lin["newton_euler"]
    (A_9, B_9), (A_9b, B_9b) = lin["paper_9"], lin["paper_9_with_J_bar"]
    e_mj, e_ne, e_9 = sorted_eigs(A_mj), sorted_eigs(A_ne), sorted_eigs(A_9)
    lam_mj, lam_9 = float(np.max(e_mj.real)), float(np.max(e_9.real))
    fd = ("central differences of qacc with eps = 1e-6: truncation eps^2 |f'''| / 6 ~ 1e-12 relative, rounding "
          "~1e-16 / eps = 1e-10 of the quaternion perturbation; 1e-8")
    return [
        CheckResult("linearization at upright: MuJoCo finite differences = Newton-Euler A", _rel(A_mj, A_ne), 1e-8,
                    "relative", fd),
        CheckResult("linearization at upright: MuJoCo finite differences = Newton-Euler B", _rel(B_mj, B_ne), 1e-8,
                    "relative", "B is linear in ctrl: rounding only (" + fd + ")"),
        CheckResult(
            "open-loop eigenvalues: MuJoCo = Newton-Euler", float(np.max(np.abs(e_mj - e_ne))), 1e-6, "rad/s",
            "+-sqrt(m g z_G / J_bar_x) twice (semisimple: the roll and pitch blocks are decoupled) move by ~|dA| / "
            "(2 lambda) ~ 1e-8 x 31 / 11 ~ 3e-8; the eight zeros (yaw and wheels, 2x2 Jordan blocks) would split by "
            "sqrt(|dA|), but their finite-difference entries are exactly zero (no dependence on yaw or wheel angles, "
            "central differences of terms quadratic in the rates cancel exactly); 1e-6",
            {"mujoco": [_fmt(v) for v in e_mj], "newton_euler": [_fmt(v) for v in e_ne]},
        ),
        CheckResult(
            "(9) mapped to MuJoCo's coordinates, with J_bar for J = MuJoCo A, B",
            max(_rel(A_mj, A_9b), _rel(B_mj, B_9b)), 1e-8, "relative",
            "at upright delta = -q, omega = -q', theta_w = q - alpha, tau = -tau_paper; the gyroscopic term is "
            "quadratic, so the only linear omission of (1) is the double-counted J_r w': (9) with J_bar = J - J_r in "
            "its body rows must be MuJoCo's linearization up to the finite-difference error (" + fd + ")",
            {"paper_9_vs_mujoco_A_max_entry_relative": _entrywise_rel(A_9, A_mj),
             "paper_9_vs_mujoco_B_max_entry_relative": _entrywise_rel(B_9, B_mj),
             "predicted_A_J_r_over_J_x": plant.J_r / plant.J_x,
             "predicted_B_J_r_over_J_z": plant.J_r / plant.J_z},
        ),
        CheckResult(
            "unstable pole: MuJoCo / (9) = sqrt(J_x / J_bar_x)", abs(lam_mj / lam_9 - math.sqrt(plant.J_x / plant.J_bar_x)),
            1e-8, "",
            "(9) has +-sqrt(m g z_G / J_x), the true pole is +-sqrt(m g z_G / J_bar_x) (J_r counted twice in (1)); the "
            "ratio is off by the finite-difference error of the pole (~1e-9 relative)",
            {"mujoco": [_fmt(v) for v in e_mj], "paper_9": [_fmt(v) for v in e_9],
             "paper_9_unstable_pole": lam_9, "mujoco_unstable_pole": lam_mj,
             "sqrt_mgz_over_J_x": math.sqrt(plant.gravity_stiffness / plant.J_x),
             "relative_difference": lam_mj / lam_9 - 1.0},
        ),
    ]


# --- the exact linearization (12)-(16) --------------------------------------------------------------------
def check_exact_linearization(params: Params) -> list[CheckResult]:
    euler = EulerModel(plant_of(params))
    h = 1e-6
    du_dx, du_dv = np.zeros((3, 6)), np.zeros((3, 3))
    for i in range(6):
        dx = np.zeros(6)
        dx[i] = h
        du_dx[:, i] = (euler.exact_linearization(dx, np.zeros(3)) - euler.exact_linearization(-dx, np.zeros(3))) / (2 * h)
    for j in range(3):
        dv = np.zeros(3)
        dv[j] = h
        du_dv[:, j] = (euler.exact_linearization(np.zeros(6), dv) - euler.exact_linearization(np.zeros(6), -dv)) / (2 * h)
    # (14): with u of (12), (2) gives q'' = A_hat x + B_hat v exactly, anywhere away from the singularity
    rng = np.random.default_rng(SEED + 20)
    worst = 0.0
    for _ in range(N_STATES):
        x = np.concatenate([rng.uniform(-1, 1, 2) * [math.pi, MAX_THETA], [rng.uniform(-math.pi, math.pi)],
                            rng.normal(scale=3.0, size=3)])
        v = rng.normal(scale=1.0, size=3)
        u = euler.exact_linearization(x, v)
        want = euler.A_hat @ x + euler.B_hat @ v
        worst = max(worst, float(np.max(np.abs(euler.accelerations(x[0:3], x[3:6], u) - want)) / np.max(np.abs(want))))
    scale = euler.mgz  # |du/dx| entries of the parts that cancel in (15) are ~m g z_G
    return [
        CheckResult(
            "(15): du/dx of (12)-(13) at the origin = 0", float(np.max(np.abs(du_dx))) / scale, 1e-8, "relative",
            "relative to m g z_G, the size of the two terms that cancel (dK/dq and M A_hat); central differences of "
            "a smooth function with h = 1e-6: truncation ~h^2, rounding ~1e-16 / h",
        ),
        CheckResult("(16): du/dv of (12)-(13) at the origin = I", float(np.max(np.abs(du_dv - np.eye(3)))), 1e-8, "",
                    "u is affine in v, so the central difference is exact up to rounding ~1e-16 / h = 1e-10"),
        CheckResult(
            f"(14): (12)-(13) in (2) gives q'' = A_hat x + B_hat v, {N_STATES} random states", worst, 1e-10,
            "relative",
            "(12)-(13) is inverse dynamics; solving (2) back is the same algebra up to rounding amplified by cond(M) "
            "(~1e3 at 80 deg) and 1/cos(theta)",
        ),
    ]


# --- invariants ---------------------------------------------------------------------------------------------
def simulate_paper(euler: EulerModel, x0_mj: np.ndarray, dt: float, steps: int, torque) -> np.ndarray:
    """RK4 of the paper's (1) with its wheel rows, started from a gyrostat-layout state and returned in that
    layout (boundary conversions both ways); ``torque(t, x)`` in our convention, held over each step."""
    q0, omega, omega_w = x0_mj[0:4], x0_mj[7:10], x0_mj[10:13]
    angles = np.array(conventions.euler_from_quaternion(q0))
    s = np.concatenate([angles, conventions.euler_rates_from_omega(angles, omega), -(omega + omega_w)])  # [q, q', alpha']

    def f(s, u):
        return np.concatenate([s[3:6], euler.accelerations(s[0:3], s[3:6], u), euler.wheel_accelerations(u)])

    out = np.empty((steps + 1, 13))

    def to_mj(s):
        w = conventions.omega_from_euler_rates(s[0:3], s[3:6])
        return np.concatenate([conventions.quaternion_from_euler(*s[0:3]), np.zeros(3), w, -s[6:9] - w])

    out[0] = to_mj(s)
    for k in range(steps):
        u = -np.asarray(torque(k * dt, out[k]), dtype=float)
        s = rk4_step(f, s, u, dt)
        out[k + 1] = to_mj(s)
    return out


def check_invariants(params: Params) -> list[CheckResult]:
    """Energy over 10 s without torque (gravity on), total angular momentum under motor torques (gravity off)."""
    results = []
    model, data = _mujoco(params)
    exact = newton_euler(plant_of(params))
    dt, seconds = model.opt.timestep, 10.0
    # from ~25 deg of tilt with body rates and spinning wheels: it falls and swings through the hanging position
    qpos, qvel = conventions.initial_state((20.0, -15.0, 10.0), rates=(0.5, -0.3, 1.0), wheel_rates=(30.0, -20.0, 10.0))
    x0 = to_gyrostat_state(qpos, qvel)
    for label, traj in (("MuJoCo", simulate_open_loop(model, data, qpos, qvel, seconds)),
                        ("Newton-Euler", exact.simulate(x0, dt, int(round(seconds / dt))))):
        E = np.array([exact.energy(x) for x in traj])
        peak = float(np.max(np.abs(traj[:, 7:10])))
        results.append(CheckResult(
            f"{label} RK4: energy over 10 s, no torque", float(np.max(np.abs(E - E[0]))), 1e-7, "J",
            "RK4 at h = 1 ms: the fastest motion is the swing through the hanging position, |omega| up to 11 rad/s, "
            "so the local error is <= (omega h)^5 / 5! ~ 1e-12 of the ~1.5 J exchanged, <= 1e-8 J if it accumulated "
            "over all 1e4 steps; 1e-7 J. (The gyrostat's quaternion is renormalized after each step, MuJoCo's stays "
            "on the manifold.)",
            {"E0_J": float(E[0]), "peak_body_rate_rad_s": peak},
        ))
    # gravity off, motor torques: total angular momentum about O is constant in space
    p0 = params.with_overrides({"environment.gravity": 0.0, "simulation.integrator": "RK4"})
    zero_g = builder.compile_model(p0)
    zero_g_data = mujoco.MjData(zero_g)
    plant0 = plant_of(p0)
    ex0 = newton_euler(plant0)

    def torque(t, x):
        return 0.02 * np.array([math.sin(3 * t), math.cos(5 * t), math.sin(7 * t + 1)])

    q0 = quat.from_axis_angle([1, 2, 3], 0.7)
    qpos0 = np.concatenate([q0, np.zeros(3)])
    qvel0 = np.array([0.5, -0.3, 0.8, 50.0, -40.0, 20.0])
    x0 = to_gyrostat_state(qpos0, qvel0)
    seconds = 5.0
    steps = int(round(seconds / dt))
    trajs = {"MuJoCo": simulate_open_loop(zero_g, zero_g_data, qpos0, qvel0, seconds, torque),
             "Newton-Euler": ex0.simulate(x0, dt, steps, torque),
             "paper (1)": simulate_paper(EulerModel(plant0), x0, dt, steps, torque)}
    drift = {}
    for label, traj in trajs.items():
        H = np.array([ex0.momentum_world(x) for x in traj])
        drift[label] = float(np.max(np.linalg.norm(H - H[0], axis=1)))
    H0 = float(np.linalg.norm(ex0.momentum_world(x0)))
    peak_wheel = float(np.max(np.abs(trajs["MuJoCo"][:, 10:13])))
    for label in ("MuJoCo", "Newton-Euler"):
        results.append(CheckResult(
            f"{label} RK4: total angular momentum, gravity off, motor torques 0.02 N m, 5 s", drift[label], 1e-9,
            "N m s",
            "the motor torques are internal (held or not), so H about O is constant in space; RK4's error is set by "
            "the body dynamics (rates ~1 rad/s; the wheels' gyroscopic coupling J_r |w_w| / J_bar_z ~ 6 rad/s at "
            "575 rad/s): (6e-3)^5 / 5! x 5e3 steps x |H| (0.033) ~ 1e-11 N m s; 1e-9 N m s",
            {"H0_N_m_s": H0, "peak_wheel_rate_rad_s": peak_wheel,
             **({"paper_1_drift_N_m_s": drift["paper (1)"]} if label == "Newton-Euler" else {})},
        ))
    return results


def check_open_loop_trajectory(params: Params) -> list[CheckResult]:
    """MuJoCo against the Newton-Euler RK4 from 10 deg with spinning wheels and motor torques, 0.5 s; the paper's
    (1) from the same start, for comparison (details)."""
    model, data = _mujoco(params)
    plant = plant_of(params)
    exact = newton_euler(plant)
    qpos, qvel = conventions.initial_state((10.0, 5.0, 0.0), rates=(0.2, -0.1, 0.3), wheel_rates=(300.0, -200.0, 100.0))

    def torque(t, x):
        return 0.2 * np.array([math.sin(4 * t), math.cos(3 * t), -math.sin(5 * t)])

    seconds, dt = 0.5, model.opt.timestep
    steps = int(round(seconds / dt))
    x0 = to_gyrostat_state(qpos, qvel)
    mj = simulate_open_loop(model, data, qpos, qvel, seconds, torque)
    ne = exact.simulate(x0, dt, steps, torque)
    paper = simulate_paper(EulerModel(plant), x0, dt, steps, torque)
    att = max(quat.angle_between(a[0:4], b[0:4]) for a, b in zip(mj, ne))
    att_paper = max(quat.angle_between(a[0:4], b[0:4]) for a, b in zip(mj, paper))
    return [
        CheckResult(
            "open-loop trajectory 0.5 s: attitude, MuJoCo = Newton-Euler", att, 1e-8, "rad",
            "both RK4 at h = 1 ms with the same held torques; they differ by O(h^4) in how the quaternion is "
            "integrated (MuJoCo on the manifold, the gyrostat in R^4 and normalized), amplified by the fall "
            "(e^(5.6 x 0.5) ~ 16): (lambda h)^4 e^(lambda t) x 0.3 rad ~ 1e-9 x 16 x 0.3 ~ 5e-9 rad; 1e-8",
            {"paper_1_attitude_error_rad": att_paper},
        ),
        CheckResult(
            "open-loop trajectory 0.5 s: body rates, MuJoCo = Newton-Euler",
            float(np.max(np.abs(mj[:, 7:10] - ne[:, 7:10]))), 2e-7, "rad/s",
            "as for the attitude: (lambda h)^4 e^(lambda t) |omega| ~ 1e-9 x 16 x 2 rad/s ~ 3e-8 rad/s; 2e-7",
            {"paper_1_body_rate_error_rad_s": float(np.max(np.abs(mj[:, 7:10] - paper[:, 7:10])))},
        ),
        CheckResult(
            "open-loop trajectory 0.5 s: wheel rates, MuJoCo = Newton-Euler",
            float(np.max(np.abs(mj[:, 10:13] - ne[:, 10:13]))), 1e-6, "rad/s",
            "as for the body rates (the absolute wheel rates integrate the same held torques exactly in both, so the "
            "relative rates inherit the body-rate error), on wheel rates of ~300 rad/s",
        ),
    ]


def check_closed_loop(params: Params) -> list[CheckResult]:
    """MuJoCo linearized with each LQR controller in the loop (A + B K, finite differences of both) against the
    closed-loop poles the design places on the paper's (9)."""
    from cubli_mj.controllers.pendulum6dof.lqr import design
    from cubli_mj.robots.pendulum6dof.robot import ROBOT

    model = builder.compile_model(params)
    qpos = np.concatenate([[1.0, 0.0, 0.0, 0.0], np.zeros(3)])
    A, B = linearize_at_rest(model, qpos)
    gains = design(params)
    results = []
    for name, wheels in (("lqr", False), ("lqr-exact", False), ("lqr-exact-wheels", True)):
        K = controller_jacobian(ROBOT.make_controller(name, params), model, qpos)
        eig = np.linalg.eigvals(A + B @ K)
        designed = gains.closed_loop_eigenvalues(wheels)
        err, others = match_poles(eig, designed, floor=1.0)  # relative; absolute for poles within 1 rad/s of 0
        results.append(CheckResult(
            f"closed loop {name}: MuJoCo poles = the design's on (9)", max(err, others), 1.5e-2, "relative",
            "the design uses (9), whose 1/J the plant has as 1/J_bar (P4): poles move by up to J_r/J_z = 1.1 % "
            "(the psi channel), the wheels' coupling adds less; the remaining poles (wheel angles, and the wheel "
            "rates without wheel feedback) must not be unstable (error = larger of the relative mismatch and their "
            "max real part)",
            {"designed": [_fmt(z) for z in designed], "mujoco": [_fmt(z) for z in sorted(eig, key=lambda z: (z.real, z.imag))],
             "max_real_of_other_poles": others},
        ))
    return results


def run_all(params: Params) -> list[CheckResult]:
    return [
        check_inertia(params),
        check_qacc(params),
        *check_euler_model(params),
        *check_linearization(params),
        *check_exact_linearization(params),
        *check_invariants(params),
        *check_open_loop_trajectory(params),
        *check_closed_loop(params),
    ]


def linearization_report(params: Params) -> dict:
    """What ``cubli-mj linearize pendulum6dof`` prints: A, B and eigenvalues of MuJoCo, the Newton-Euler model
    and the paper's (9), in MuJoCo's tangent state [delta, theta_w, omega, omega_w], plus (9) in its own
    coordinates [phi, theta, psi, phi', theta', psi'] (paper's signs)."""
    lin, plant = linearizations(params)
    (A_mj, B_mj), (A_ne, B_ne), (A_9, B_9) = lin["mujoco"], lin["newton_euler"], lin["paper_9"]
    A6, B6 = EulerModel(plant).linearization()
    eigs = {"mujoco": sorted_eigs(A_mj), "newton_euler": sorted_eigs(A_ne), "paper_9": sorted_eigs(A_9)}
    js = {
        "state": TANGENT_LABELS, "input": ["tau_1", "tau_2", "tau_3"],
        "A": {"mujoco": A_mj.tolist(), "newton_euler": A_ne.tolist(), "paper_9_mapped": A_9.tolist()},
        "B": {"mujoco": B_mj.tolist(), "newton_euler": B_ne.tolist(), "paper_9_mapped": B_9.tolist()},
        "eigenvalues": {k: [_fmt(z) for z in v] for k, v in eigs.items()},
        "paper_9": {"state": ["phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot"],
                    "input": ["tau_x", "tau_y", "tau_z"], "A": A6.tolist(), "B": B6.tolist()},
        "plant": {"m": plant.m, "g": plant.g, "z_G": plant.z_G, "J_x_about_O": plant.J_x, "J_z": plant.J_z,
                  "J_r": plant.J_r, "J_bar_x": plant.J_bar_x, "J_bar_z": plant.J_bar_z},
    }
    np.set_printoptions(precision=5, suppress=False, linewidth=160)
    text = [
        "6-DOF pendulum linearized at rest upright; state [delta_xyz (body rotation vector), theta_1..3, omega_xyz, "
        "omega_1..3], input tau_1..3 (MuJoCo's ctrl)",
        f"J_x about O = {plant.J_x:.6g}, J_z = {plant.J_z:.6g}, J_r = {plant.J_r:.6g} kg m^2, "
        f"m g z_G = {plant.gravity_stiffness:.6g} N m/rad",
        "",
        "A (MuJoCo finite differences), rows omega and omega_w:",
        np.array2string(A_mj[6:], precision=5),
        "B (MuJoCo), rows omega and omega_w:",
        np.array2string(B_mj[6:], precision=5),
        f"max |A_mujoco - A_newton_euler| = {np.max(np.abs(A_mj - A_ne)):.3e},  "
        f"max |B_mujoco - B_newton_euler| = {np.max(np.abs(B_mj - B_ne)):.3e}",
        "",
        "paper (9), state [phi, theta, psi, phi', theta', psi'] (paper's signs), rows q'':",
        "A_hat =", np.array2string(A6[3:], precision=5),
        "B_hat =", np.array2string(B6[3:], precision=5),
        f"(9) vs MuJoCo: body rows use 1/J (J_r counted twice in (1)) where MuJoCo has 1/J_bar: B differs by "
        f"{plant.J_r / plant.J_bar_x:.3e} (x, y) and {plant.J_r / plant.J_bar_z:.3e} (z) relative",
        "",
        f"{'MuJoCo':>22} {'Newton-Euler':>22} {'paper (9)':>22}",
    ]
    for k in range(12):
        text.append(f"{_fmt(eigs['mujoco'][k]):>22} {_fmt(eigs['newton_euler'][k]):>22} {_fmt(eigs['paper_9'][k]):>22}")
    lam_mj, lam_9 = float(np.max(eigs["mujoco"].real)), float(np.max(eigs["paper_9"].real))
    text.append("")
    text.append(f"unstable pole: MuJoCo {lam_mj:.6f} rad/s = sqrt(m g z_G / J_bar_x); (9) {lam_9:.6f} rad/s = "
                f"sqrt(m g z_G / J_x) ({lam_mj / lam_9 - 1:+.3e} relative)")
    return {"json": js, "text": "\n".join(text)}
