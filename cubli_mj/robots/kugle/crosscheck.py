"""The Kugle's cross-checks: the ``thesis`` MuJoCo model against the analytic model of Ch. 5 (``analytic.py``,
derived with sympy) and against the thesis's assumptions (§3.2), and the linearization at upright against
(J.7)/(J.8)/(J.14) (:func:`linearization_report`); the coupled linearization (J.10)-(J.13)
(:func:`coupled_linearization_checks`), the planar model of App. K and (S.10) (:func:`planar_checks`); and the
``exact`` model's three-way check and energy (``crosscheck_exact.py``).

The ball-floor contact is the only departure from the thesis in the ``thesis`` model: torsional
friction stops yaw spin and the noslip solver suppresses slip. At static states the two models agree to the
contact's softness; at moving states they agree when the wheel inertia is zero and differ by terms of order
J_w (r_k/r_w)^2 |omega|^2 when it is not: MuJoCo treats the wheels as inertia on the body's rotation relative to
the ball (d'Alembert on the nonholonomic omniwheel constraint), while Ch. 5 substitutes the wheel rates into the
Lagrangian before applying Euler-Lagrange, which adds a spurious velocity-dependent force (docs/errata.md K4:
d'Alembert is right, and the corrected Ch. 5 model of ``exact_analytic.py`` with ``cross_term=False`` equals the
``thesis`` MuJoCo model at moving states to the contact's precision).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.checks import CheckResult, match_poles, sorted_eigenvalues
from cubli_mj.integrate import rk4_step
from cubli_mj.params import Params
from cubli_mj.robots.kugle import builder, conventions
from cubli_mj.robots.kugle.analytic import STATE_NAMES, KugleAnalytic, upright_state
from cubli_mj.robots.kugle.exact_analytic import KugleExactAnalytic
from cubli_mj.robots.kugle.plant import KuglePlant

#: the parameters whose zeroing removes the wheels' inertia (J_ow, the rotor and the gear)
WHEEL_INERTIA_KEYS = ("wheels.inertia", "motor.rotor_inertia", "motor.gear_inertia")


def random_states(analytic: KugleAnalytic, n: int, seed: int, speed: float = 0.0, tilt: float = 0.3):
    """Seeded thesis states (ball anywhere, body tilted up to ``tilt`` rad, any yaw, velocities of size
    ``speed``), torques within the limit and a random ball orientation (which the thesis does not track)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yaw = quat.from_axis_angle([0, 0, 1], rng.uniform(-math.pi, math.pi))
        q = quat.multiply(yaw, quat.from_axis_angle(rng.normal(size=3), rng.uniform(0.0, tilt)))
        x = analytic.state(rng.normal(size=2), q, speed * rng.normal(size=2), speed * rng.normal(size=3))
        ball = quat.from_axis_angle(rng.normal(size=3), rng.uniform(-math.pi, math.pi))
        yield x, rng.uniform(-1.6, 1.6, 3), ball


def qacc_errors(plant: KuglePlant, model, states) -> list[tuple[float, float]]:
    """(max |MuJoCo - thesis|, max |thesis|) of the accelerations chidd (5.98) at each state."""
    analytic = KugleAnalytic(plant)
    data = mujoco.MjData(model)
    out = []
    for x, tau, ball in states:
        qpos, qvel = builder.mujoco_state(plant, x, ball)
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, tau
        mujoco.mj_forward(model, data)
        if data.ncon != 1 or not data.efc_force[0] > 0.0:
            raise RuntimeError("the ball must stay on the floor at the compared states")
        a_mj = conventions.thesis_accelerations(data.qpos, data.qvel, data.qacc)
        a_th = analytic.accelerations(x, tau)
        out.append((float(np.abs(a_mj - a_th).max()), float(np.abs(a_th).max())))
    return out


def rolling_under_random_torques(plant: KuglePlant, model, tilt: float, seconds: float = 1.0, seed: int = 2):
    """Largest contact-point slip [m/s] and ball yaw rate [rad/s] over a run with random torques."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[7:11] = quat.from_axis_angle([1.0, 0.5, 0.0], tilt)
    rng = np.random.default_rng(seed)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    slip = yaw = 0.0
    for _ in range(int(round(seconds / model.opt.timestep))):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
        w = quat.rotate(data.qpos[3:7], data.qvel[3:6])  # the ball's angular velocity in the world
        v_contact = data.qvel[0:3] + np.cross(w, [0.0, 0.0, -plant.r_k])
        slip = max(slip, float(np.linalg.norm(v_contact[:2])))
        yaw = max(yaw, abs(float(w[2])))
    return slip, yaw


# --- the linearization at upright, App. J -----------------------------------------------------------------------
#
# Coordinates: the thesis's state (5.97)/(J.1) x = [x, y, q0, q1, q2, q3, xd, yd, qd0, qd1, qd2, qd3] of the
# reduced (projected) model (5.91)-(5.99), input tau = [tau_0, tau_1, tau_2]; A = d(x_dot)/dx, B = d(x_dot)/dtau
# at upright, at rest, zero torque, aligned COM, no friction (J.1)/(J.9). The rows of A are [chid; chidd], so the
# first six are [0 I] exactly and only the acceleration rows 6..11 carry physics.
#
# MuJoCo's states are unit quaternions with q.qd = 0, so at upright it cannot move q0 or qd0 to first order (they
# are normal to the constraint manifold |q| = 1, q.qd = 0). Those two columns of its A are NaN; the analytic
# model's are exactly 0 there (its central differences leave the sphere as the thesis's (J.4)/(J.5) do), so they
# only add a double zero eigenvalue, and MuJoCo's eigenvalues are taken with them set to 0.

#: Perturbation of the finite differences of MuJoCo's qacc [quaternion component = rad/2, m, m/s, 1/s]. The
#: static residual of the soft normal contact (~6e-5 in qacc, relative ~4e-5) is smooth in the state: it shows
#: up in A as a relative -4e-5 of the gravity entries independent of the step (1e-5..1e-3 give the same A to
#: 3e-6), i.e. it is a property of the contact, not FD noise. Truncation: O(eps^2) relative, 4e-6 at 1e-3,
#: ~4e-7 at this step; rounding and the solver's tolerance (qacc at upright is 0 to 1e-15) divided by eps: < 1e-9.
FD_EPS = 3e-4
#: Torque step for B [N m]: qacc is affine in ctrl (the contact stays inside its cone), any step works.
FD_TORQUE = 0.1

#: (J.7), the nonzero acceleration-row entries (row, column) into x (5.97), to the printed two decimals
#: (digest §3.8; the conversion's column shift repaired). They use the Kugle-MATLAB labelling J_bx = 4.161,
#: J_by = 4.173, i.e. Table 2.1's x and y inertias swapped (digest §3.9/§10 item 1).
THESIS_J7 = {(6, 4): -9.60, (7, 3): 9.62, (9, 3): 14.05, (10, 4): 14.02}
#: (J.8), the acceleration rows of B (rows xdd, ydd, qdd0..qdd3; columns tau_0..tau_2), printed two decimals.
THESIS_J8 = np.array([[0.0, -1.04, 1.04], [1.20, -0.60, -0.60], [0.0, 0.0, 0.0], [0.70, -0.35, -0.35],
                      [0.0, 0.61, -0.61], [-6.90, -6.90, -6.90]])
#: (J.14) as printed: 11 values for 12 states (seven zeros; the text counts eight integrators), "-3.748" is a
#: truncation of -3.7484 (digest §10 item 18). Sorted by real part, descending; None marks the missing zero.
THESIS_J14 = [3.7484, 3.7442] + [0.0] * 7 + [None, -3.7442, -3.748]
#: The acceleration rows 6..11 of A and B.
ACCELERATION_ROWS = ("xdd", "ydd", "qdd0", "qdd1", "qdd2", "qdd3")
#: Half a unit of (J.7)'s last printed digit.
J7_PRINT_TOLERANCE = 0.005


def swapped_labelling(params: Params) -> Params:
    """``params`` with J_bx and J_by exchanged: the labelling the thesis's (J.7)/(J.12) numbers use."""
    return params.with_overrides({"body.inertia_x": params.body.inertia_y,
                                  "body.inertia_y": params.body.inertia_x})


def thesis_A() -> np.ndarray:
    """(J.7) as a 12 x 12 matrix: [0 I] kinematic rows and the printed acceleration entries."""
    A = np.zeros((12, 12))
    A[:6, 6:] = np.eye(6)
    for (i, j), value in THESIS_J7.items():
        A[i, j] = value
    return A


def thesis_B() -> np.ndarray:
    B = np.zeros((12, 3))
    B[6:] = THESIS_J8
    return B


def mujoco_accelerations(plant: KuglePlant, model, data, x, tau) -> np.ndarray:
    """chidd of MuJoCo's qacc (through :func:`conventions.thesis_accelerations`) at the thesis state ``x``."""
    data.qpos[:], data.qvel[:] = builder.mujoco_state(plant, x)
    data.ctrl[:] = tau
    data.qacc_warmstart[:] = 0.0  # every evaluation from the same solver start: no history in the differences
    mujoco.mj_forward(model, data)
    if data.ncon != 1 or not data.efc_force[0] > 0.0:
        raise RuntimeError("the ball must stay on the floor at the linearization states")
    return conventions.thesis_accelerations(data.qpos, data.qvel, data.qacc)


def mujoco_linearization(params: Params, eps: float = FD_EPS) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the ``thesis`` MuJoCo model at upright by central differences (coordinates above): 12 x 12 with
    NaN in the q0 and qd0 columns (not reachable by MuJoCo states), and 12 x 3."""
    plant = KuglePlant.from_params(params)
    model = builder.compile_model(params)
    data = mujoco.MjData(model)
    zero = np.zeros(3)
    A = np.zeros((12, 12))
    A[:6, 6:] = np.eye(6)  # x_dot = [chid; chidd]: the kinematic rows are exact
    A[6:, 2] = A[6:, 8] = np.nan
    for j in (0, 1, 3, 4, 5, 6, 7, 9, 10, 11):
        d = np.zeros(12)
        d[j] = eps
        A[6:, j] = (mujoco_accelerations(plant, model, data, upright_state(d), zero)
                    - mujoco_accelerations(plant, model, data, upright_state(-d), zero)) / (2.0 * eps)
    B = np.zeros((12, 3))
    x0 = upright_state()
    for j in range(3):
        d = np.zeros(3)
        d[j] = FD_TORQUE
        B[6:, j] = (mujoco_accelerations(plant, model, data, x0, d)
                    - mujoco_accelerations(plant, model, data, x0, -d)) / (2.0 * FD_TORQUE)
    return A, B


def tangent_columns() -> list[int]:
    return [j for j in range(12) if j not in (2, 8)]


def linearizations(params: Params) -> dict:
    """All the (A, B) of the report: MuJoCo (params as given), the analytic model (params as given and with the
    swapped labelling) and the thesis's printed (J.7)/(J.8)."""
    A_mj, B_mj = mujoco_linearization(params)
    A_an, B_an = KugleAnalytic(KuglePlant.from_params(params)).linearize()
    A_sw, B_sw = KugleAnalytic(KuglePlant.from_params(swapped_labelling(params))).linearize()
    return {"mujoco": (A_mj, B_mj), "analytic": (A_an, B_an), "analytic_swapped": (A_sw, B_sw),
            "thesis_J7_J8": (thesis_A(), thesis_B())}


def _nan_to_none(M) -> list:
    return [[None if not math.isfinite(v) else float(v) for v in row] for row in np.asarray(M, dtype=float)]


def _fmt(z) -> str:
    if z is None:
        return "(missing)"
    z = complex(z)
    re = 0.0 if abs(z.real) < 5e-6 else z.real  # the double zeros of Jordan blocks split by ~1e-8: print 0
    return f"{re:+.5f}" + (f"{z.imag:+.5f}j" if abs(z.imag) > 5e-6 else "")


def linearization_report(params: Params) -> dict:
    """A, B and the eigenvalues at upright (J.1) of MuJoCo's ``thesis`` model (finite differences of qacc), the
    analytic model of Ch. 5 (with the parameters as given and with J_bx/J_by swapped) and the thesis's printed
    (J.7)/(J.8)/(J.14), in the state (5.97) (coordinates above)."""
    lin = linearizations(params)
    A_mj, B_mj = lin["mujoco"]
    A_an, B_an = lin["analytic"]
    A_sw, B_sw = lin["analytic_swapped"]
    A_th, B_th = lin["thesis_J7_J8"]
    cols = tangent_columns()
    scale = float(np.abs(A_an[6:]).max())
    diff_A = float(np.abs(A_mj[6:, cols] - A_an[6:, cols]).max())
    diff_B = float(np.abs(B_mj - B_an).max())
    eigs = {"mujoco": sorted_eigenvalues(A_mj), "analytic": sorted_eigenvalues(A_an),
            "analytic_swapped": sorted_eigenvalues(A_sw)}
    J = KuglePlant.from_params(params).J_b
    labelling = ("Table 2.1 (J_bx = 4.173, J_by = 4.161)" if J[0, 0] > J[1, 1] else
                 "swapped (J_bx < J_by, the Kugle-MATLAB labelling of (J.7))")
    js = {
        "state": list(STATE_NAMES), "input": ["tau_0", "tau_1", "tau_2"],
        "point": "upright (J.1): q = [1, 0, 0, 0], zero velocity and torque, aligned COM (J.9), no friction",
        "coordinates": "the thesis's state (5.97) of the reduced model (5.91)-(5.99); A rows [chid; chidd]",
        "labelling": {"params": labelling, "analytic_swapped": "J_bx and J_by exchanged (params.with_overrides)",
                      "thesis_J7_J8": "J_bx = 4.161, J_by = 4.173 (the swapped one)"},
        "mujoco_fd": {"eps": FD_EPS, "torque_step": FD_TORQUE,
                      "not_reachable_columns": ["q0", "qd0"],
                      "expected_error": "relative ~4e-5 from the soft normal contact (systematic, step-independent), "
                                        "plus truncation ~4e-7 and rounding < 1e-9"},
        "A": {"mujoco": _nan_to_none(A_mj), "analytic": A_an.tolist(), "analytic_swapped": A_sw.tolist(),
              "thesis_J7": A_th.tolist()},
        "B": {"mujoco": B_mj.tolist(), "analytic": B_an.tolist(), "analytic_swapped": B_sw.tolist(),
              "thesis_J8": B_th.tolist()},
        "eigenvalues": {**{k: [_fmt(z) for z in v] for k, v in eigs.items()},
                        "thesis_J14": [_fmt(z) for z in THESIS_J14]},
        "differences": {
            "max_abs_A_mujoco_minus_analytic": diff_A, "relative_A_mujoco_minus_analytic": diff_A / scale,
            "max_abs_B_mujoco_minus_analytic": diff_B,
            "max_abs_A_swapped_minus_J7": float(np.abs(A_sw - A_th).max()),
            "max_abs_B_swapped_minus_J8": float(np.abs(B_sw - B_th).max()),
        },
    }
    rows = ACCELERATION_ROWS

    def block(title, M, columns):
        out = [title, "        " + "".join(f"{c:>10}" for c in columns)]
        for name, row in zip(rows, M):
            out.append(f"  {name:<6}" + "".join("       nan" if not math.isfinite(v) else f"{v:>10.4f}"
                                              for v in row))
        return out

    nz = [0, 1, 3, 4, 5]  # the columns that carry anything: x, y, q1, q2, q3 (velocity columns are 0 at rest)
    names = [STATE_NAMES[j] for j in nz]
    text = [
        "Kugle linearized at upright (J.1): q = [1, 0, 0, 0], at rest, zero torque, aligned COM (J.9), no friction.",
        "State (5.97) x = [x, y, q0..q3, xd, yd, qd0..qd3] of the reduced model (5.91)-(5.99), input tau_0..tau_2;",
        "A's rows are [chid; chidd]: the first six are [0 I], the acceleration rows follow. The velocity columns are",
        "0 at rest in all models; MuJoCo cannot move q0, qd0 off the unit sphere (NaN there, 0 in the analytic A).",
        f"Parameters' labelling: {labelling}. (J.7)/(J.8)/(J.14) use J_bx = 4.161, J_by = 4.173 (swapped).",
        f"MuJoCo: central differences of qacc (conventions.thesis_accelerations) with eps = {FD_EPS:g}, "
        f"torque step {FD_TORQUE:g} N m;",
        "expected error relative ~4e-5 (the soft normal contact, step-independent) + truncation ~4e-7.",
        "",
    ]
    text += block("A acceleration rows, MuJoCo (FD):", A_mj[6:, nz], names)
    text += block("A acceleration rows, analytic (Ch. 5), same parameters:", A_an[6:, nz], names)
    text += [f"  max |A_mujoco - A_analytic| = {diff_A:.3e} (relative {diff_A / scale:.2e});  "
             f"max |B_mujoco - B_analytic| = {diff_B:.3e}", ""]
    text += block("A acceleration rows, analytic with J_bx/J_by swapped:", A_sw[6:, nz], names)
    text += block("A acceleration rows, thesis (J.7) as printed:", A_th[6:, nz], names)
    text += [f"  max |A_swapped - (J.7)| = {js['differences']['max_abs_A_swapped_minus_J7']:.4f} "
             f"(printed to 2 decimals: tolerance {J7_PRINT_TOLERANCE})", ""]
    text += block("B acceleration rows, MuJoCo (FD):", B_mj[6:], js["input"])
    text += block("B acceleration rows, analytic, same parameters:", B_an[6:], js["input"])
    text += block("B acceleration rows, thesis (J.8) as printed:", B_th[6:], js["input"])
    text += [f"  max |B_swapped - (J.8)| = {js['differences']['max_abs_B_swapped_minus_J8']:.4f}: the qdd3 row "
             "-6.8948 (exact J_w = 3.1946e-3) vs -6.90 (Table 2.1's rounded J_w = 3.19e-3 gives -6.8973)", "",
             "Eigenvalues (the x/y labelling only exchanges which pole belongs to which axis):",
             f"{'MuJoCo':>14} {'analytic':>14} {'analytic swap':>14} {'thesis (J.14)':>14}"]
    for k in range(12):
        text.append(f"{_fmt(eigs['mujoco'][k]):>14} {_fmt(eigs['analytic'][k]):>14} "
                    f"{_fmt(eigs['analytic_swapped'][k]):>14} {_fmt(THESIS_J14[k]):>14}")
    text.append("(J.14) prints 11 values with 7 zeros; the text counts 8 integrators. Its 3.7442 is 4.3e-4 above "
                "the analytic 3.74377 (tests/test_kugle_analytic.py).")
    text += ["", *exact_comparison_text(params, js)]
    return {"json": js, "text": "\n".join(text)}


def exact_comparison_text(params: Params, js: dict) -> list[str]:
    """The exact model beside the thesis's at upright (crosscheck_exact.linearization_comparison), as lines of the
    report; its numbers go into ``js["exact_model"]``."""
    from cubli_mj.robots.kugle.crosscheck_exact import linearization_comparison

    c = linearization_comparison(params)
    (A_x, B_x), (A_xa, B_xa), (A_t, B_t) = (c["linearizations"][k] for k in
                                             ("exact_mujoco", "exact_analytic", "thesis_analytic"))
    cols = tangent_columns()
    js["exact_model"] = {
        "drivetrain": c["drivetrain"],
        "A": {"exact_mujoco": _nan_to_none(A_x), "exact_analytic": A_xa.tolist(), "thesis_analytic": A_t.tolist()},
        "B": {"exact_mujoco": B_x.tolist(), "exact_analytic": B_xa.tolist(), "thesis_analytic": B_t.tolist()},
        "eigenvalues": {k: [_fmt(z) for z in v] for k, v in c["eigenvalues"].items()},
        "yaw_inertia_kg_m2": c["yaw_inertia_kg_m2"],
        "max_abs_A_exact_mujoco_minus_analytic": float(np.abs(A_x[6:, cols] - A_xa[6:, cols]).max()),
        "max_abs_B_exact_mujoco_minus_analytic": float(np.abs(B_x - B_xa).max()),
    }
    e = js["exact_model"]
    out = [f"The exact model (model.variant = 'exact', drivetrain = {str(c['drivetrain']).lower()}: the wheels' "
           "spin includes the body's rotation, docs/errata.md K4)",
           "beside the thesis's (Ch. 5 as printed), same parameters. MuJoCo by the same central differences:",
           f"  max |A_mujoco - A_corrected_Ch5| = {e['max_abs_A_exact_mujoco_minus_analytic']:.2e}, "
           f"max |B_mujoco - B_corrected_Ch5| = {e['max_abs_B_exact_mujoco_minus_analytic']:.2e} (no contact here: "
           "FD truncation only)",
           "A acceleration rows (nonzero entries), exact / thesis:"]
    for i, j in ((6, 4), (7, 3), (9, 3), (10, 4)):
        out.append(f"  {ACCELERATION_ROWS[i - 6]}/{STATE_NAMES[j]:<4} {A_xa[i, j]:>10.4f} {A_t[i, j]:>10.4f}  "
                   f"({(A_xa[i, j] / A_t[i, j] - 1) * 100:+.2f} %)")
    out.append("B acceleration rows, exact / thesis:")
    for name, rx, rt in zip(ACCELERATION_ROWS, B_xa[6:], B_t[6:]):
        out.append(f"  {name:<6}" + "".join(f"{a:>9.4f}" for a in rx) + "   |" + "".join(f"{b:>9.4f}" for b in rt))
    ex_, th_ = c["eigenvalues"]["exact_analytic"], c["eigenvalues"]["thesis_analytic"]
    out.append("unstable poles, exact / thesis: " + ", ".join(f"{_fmt(a)} / {_fmt(b)}" for a, b in zip(ex_[:2], th_[:2]))
               + " rad/s (8 zeros and the mirrored stable poles in the JSON)")
    yi = c["yaw_inertia_kg_m2"]
    out.append(f"yaw inertia at rest (body and wheels through the constraint): exact {yi['exact']:.5f}, thesis "
               f"{yi['thesis']:.5f} kg m^2 ({(yi['exact'] / yi['thesis'] - 1) * 100:+.1f} %)")
    return out


def run_all(params: Params) -> list[CheckResult]:
    plant = KuglePlant.from_params(params)
    model = builder.compile_model(params)
    analytic = KugleAnalytic(plant)
    expected = plant.J_w * plant.ratio**2 * np.diag(plant.C.T @ plant.C)
    armature = builder.armature_from_model(model)
    data = mujoco.MjData(model)
    wheel_err = 0.0
    for x, tau, ball in random_states(analytic, 5, seed=1, speed=1.0):
        data.qpos[:], data.qvel[:] = builder.mujoco_state(plant, x, ball)
        mujoco.mj_forward(model, data)
        wheel_err = max(wheel_err, float(np.abs(data.actuator_velocity - analytic.wheel_rates(x)).max()))
    slip, yaw = rolling_under_random_torques(plant, model, tilt=0.1)
    static = qacc_errors(plant, model, random_states(analytic, 12, seed=5))
    params0 = params.with_overrides({key: 0.0 for key in WHEEL_INERTIA_KEYS})
    plant0 = KuglePlant.from_params(params0)
    moving0 = qacc_errors(plant0, builder.compile_model(params0), random_states(KugleAnalytic(plant0), 8, seed=6,
                                                                                 speed=0.7))
    moving = qacc_errors(plant, model, random_states(analytic, 8, seed=6, speed=0.7))
    lin = linearizations(params)
    (A_mj, B_mj), (A_an, B_an) = lin["mujoco"], lin["analytic"]
    A_sw, B_sw = lin["analytic_swapped"]
    cols = tangent_columns()
    scale = float(np.abs(A_an[6:]).max())
    eig_mj, eig_an, eig_sw = (sorted_eigenvalues(M) for M in (A_mj, A_an, A_sw))
    eig_gap, _ = match_poles(eig_mj, eig_an, floor=1.0)
    J7_gap = np.abs(A_sw - thesis_A())
    from cubli_mj.robots.kugle import crosscheck_exact

    return coupled_linearization_checks(params) + planar_checks(params) + crosscheck_exact.run_all(params) + [
        CheckResult("omniwheel inertia = armature J_w (r_k/r_w)^2 diag(C^T C) on the body joint",
                    float(np.abs(armature - expected).max() / expected.max()), 1e-12, "relative",
                    "the same numbers through the builder's custom numeric and mj_setConst: rounding only",
                    {"armature": armature.tolist()}),
        CheckResult("wheel rates: MuJoCo's actuator velocity = (r_k/r_w) C omega_rel of (4.32)-(4.35)", wheel_err,
                    1e-12, "rad/s", "a linear map evaluated twice (3-vector gears vs the analytic model): rounding"),
        CheckResult("ball-floor contact: slip over 1 s of random torques", slip, 1e-6, "m/s",
                    "the noslip solver makes the tangential contact hard; what is left is its iteration tolerance "
                    "(measured ~6e-8), far below the 1e-3 m/s that would show in a balance run"),
        CheckResult("ball-floor contact: yaw spin over 1 s of random torques", yaw, 1e-5, "rad/s",
                    "torsional friction (condim 4) with noslip stops the spin the thesis's ball cannot have (4.6)"),
        CheckResult("qacc MuJoCo = Ch. 5 model at 12 static states (tilts up to 17 deg, random torques)",
                    max(e for e, _ in static), 2e-4, "1/s^2, m/s^2",
                    "at rest only the soft normal contact (solimp 0.9999) separates the models: it leaves ~4e-4 of "
                    "the normal acceleration; measured 6e-5 against accelerations up to ~30",
                    {"largest_acceleration": max(s for _, s in static)}),
        CheckResult("qacc MuJoCo = Ch. 5 model at 8 moving states with the wheel inertia removed",
                    max(e for e, _ in moving0), 2e-4, "1/s^2, m/s^2",
                    "as at rest: with J_w = 0 the velocity terms of both models agree, so any difference with J_w "
                    "comes from how the omniwheel constraint enters (module docstring)",
                    {"with_wheel_inertia_max_difference": max(e for e, _ in moving),
                     "with_wheel_inertia_largest_acceleration": max(s for _, s in moving)}),
        CheckResult("linearization at upright: A of MuJoCo (FD of qacc) = analytic A, relative to max |A|",
                    float(np.abs(A_mj[6:, cols] - A_an[6:, cols]).max()) / scale, 2e-4, "relative",
                    f"central differences with eps = {FD_EPS:g} (truncation ~4e-7, rounding < 1e-9); what is "
                    "left is the soft normal contact's static residual, a uniform -4e-5 of the gravity entries "
                    "(the same at eps 1e-5..1e-3). q0, qd0 columns: normal to |q| = 1, not reachable by MuJoCo",
                    {"max_abs": float(np.abs(A_mj[6:, cols] - A_an[6:, cols]).max()), "max_abs_A": scale,
                     "B_max_abs": float(np.abs(B_mj - B_an).max()),
                     "gravity_entries_mujoco": [float(A_mj[i, j]) for (i, j) in ((6, 4), (7, 3), (9, 3), (10, 4))],
                     "gravity_entries_analytic": [float(A_an[i, j]) for (i, j) in ((6, 4), (7, 3), (9, 3), (10, 4))]}),
        CheckResult("linearization at upright: eigenvalues MuJoCo = analytic (relative, floor 1 rad/s)",
                    eig_gap, 1e-4, "relative",
                    "the poles are sqrt of the gravity entries, so half A's relative 4e-5; the 8 zeros come from "
                    "Jordan blocks; MuJoCo's zero entries are < 6e-6, which moves them by < 4e-6",
                    {"unstable_mujoco": [float(z.real) for z in eig_mj[:2]],
                     "unstable_analytic": [float(z.real) for z in eig_an[:2]],
                     "thesis_J14": THESIS_J14}),
        CheckResult("linearization at upright: analytic A with J_bx/J_by swapped = (J.7) as printed",
                    float(J7_gap.max()), J7_PRINT_TOLERANCE, "1/s^2, m/s^2",
                    "(J.7) is printed to two decimals (half a unit: 0.005) and uses the Kugle-MATLAB labelling "
                    "J_bx = 4.161, J_by = 4.173; with Table 2.1's it misses by 0.034. (J.8) holds to its print "
                    "except qdd3 (-6.8948 vs -6.90, Table 2.1's rounded J_w); (J.14)'s 3.7442 is 4.3e-4 off",
                    {"entries": {f"{ACCELERATION_ROWS[i - 6]}/{STATE_NAMES[j]}": float(A_sw[i, j])
                                 for (i, j) in THESIS_J7},
                     "J8_max_abs": float(np.abs(B_sw - thesis_B()).max()),
                     "J14_unstable_analytic": [float(z.real) for z in eig_sw[:2]],
                     "table_2_1_labelling_max_abs": float(np.abs(A_an - thesis_A()).max())}),
    ]


# --- the coupled linearization (J.10)-(J.13) ----------------------------------------------------------------------
#
# Point (J.10): roll 5 deg (q = [cos 2.5 deg, sin 2.5 deg, 0, 0]), xd = 0.1, yd = 0.2 m/s, the body not rotating
# (qd = 0), zero torque. Away from upright q0 is not normal to |q| = 1, so MuJoCo's columns are taken as directional
# derivatives along a basis T (12 x 10) of the tangent space of {|q| = 1, q.qd = 0}: x, y, xd, yd and body-frame
# rotations dq = 1/2 q o [0, e_k] (and the same for qd; tangent because qd = 0 at the point). The analytic model's
# A (elementwise central differences off the sphere, like the thesis's) is compared as A T.

#: (J.10) as the digest gives it.
J10_ROLL_DEG = 5.0
J10_VELOCITY = (0.1, 0.2)
#: (J.12), the printed nonzero acceleration-row entries (row, column) into x (5.97), two decimals (digest §3.8).
THESIS_J12 = {(6, 4): -9.52, (6, 5): -0.42, (6, 8): -0.03, (6, 11): -0.01,
              (7, 2): -0.56, (7, 3): 9.35, (7, 8): -0.07,
              (8, 2): 0.08, (8, 3): -1.21,
              (9, 2): -1.29, (9, 3): 13.76, (9, 8): -0.04, (9, 11): 0.01,
              (10, 4): 13.94, (10, 8): 0.01, (10, 9): 0.01, (10, 10): 0.02, (10, 11): 0.01,
              (11, 5): -0.03, (11, 8): -0.02, (11, 9): -0.19, (11, 10): 0.37, (11, 11): -0.02}
#: The entry whose printed sign differs (digest §3.9 and §10 item 19): qdd3/qd2 printed +0.37, the model gives
#: -0.373. Excluded from the elementwise check; its magnitude is pinned separately (|.| to the print).
J12_SIGN_EXCEPTION = (11, 10)
#: (J.13), acceleration rows of B in the row order of (J.8), two decimals.
THESIS_J13 = np.array([[-0.07, -1.11, 0.97], [1.20, -0.60, -0.60], [-0.03, 0.02, 0.02], [0.70, -0.35, -0.35],
                       [0.33, 0.93, -0.27], [-6.88, -6.77, -6.99]])
#: Tolerance for (J.12)/(J.13): one unit of the last printed digit. Half a unit (0.005) is what rounding allows; the
#: digest (§3.9) finds the <= 0.02 entries within +-0.01 and we measure two misses beyond 0.005: qdd2/qd0 0.0199
#: printed 0.01 (0.0099) and qdd2/q2 13.9454 printed 13.94 (0.0054, relative 4e-4, the size of (J.8)'s qdd3 gap
#: from the rounded J_w). The details list every gap above 0.005.
J12_TOLERANCE = 0.01
#: Tolerances MuJoCo FD vs analytic at (J.10) [1/s^2, m/s^2 per unit of the tangent coordinates].
#: - against the thesis's energy by d'Alembert (and, with the wheel inertia removed, against Ch. 5 as printed):
#:   the soft normal contact's residual, a relative 4e-5 of the largest entries (~14 -> ~6e-4) plus FD
#:   truncation; 2e-3.
#: - Ch. 5 as printed, with the wheel inertia: its substitution force (docs/errata.md K4) is O(J_w (r_k/r_w)^2 w^2);
#:   its velocity derivative O(J_w (r_k/r_w)^2 w) / J ~ 0.021 * 1.7 / 1.3..7 ~ 0.005..0.03 at |w| = |v| / r_k =
#:   1.7 rad/s. Reported in the details with that bound (0.05).
J10_TOLERANCE = 2e-3
J10_VELOCITY_TOLERANCE = 0.05


def j10_state(plant: KuglePlant | None = None) -> np.ndarray:
    r = math.radians(J10_ROLL_DEG)
    return KugleAnalytic.state((0.0, 0.0), (math.cos(r / 2), math.sin(r / 2), 0.0, 0.0), J10_VELOCITY)


def thesis_A12() -> np.ndarray:
    A = np.zeros((12, 12))
    A[:6, 6:] = np.eye(6)
    for (i, j), value in THESIS_J12.items():
        A[i, j] = value
    return A


def tangent_basis(x0) -> tuple[np.ndarray, list[str]]:
    """T (12 x 10) at a state with qd = 0: columns x, y, rot_x, rot_y, rot_z (dq = 1/2 q o e_k), xd, yd, and the
    same rotations for qd."""
    x0 = np.asarray(x0, dtype=float)
    if np.abs(x0[DQ := slice(8, 12)]).max() > 0.0:
        raise ValueError("tangent_basis: the body must not rotate at the point (qd = 0)")
    q = x0[2:6]
    T = np.zeros((12, 10))
    T[0, 0] = T[1, 1] = T[6, 5] = T[7, 6] = 1.0
    for k in range(3):
        e = np.zeros(4)
        e[k + 1] = 1.0
        t = 0.5 * quat.multiply(q, e)
        T[2:6, 2 + k] = t
        T[DQ, 7 + k] = t
    return T, ["x", "y", "rot_x", "rot_y", "rot_z", "xd", "yd", "rotd_x", "rotd_y", "rotd_z"]


def _on_sphere(x) -> np.ndarray:
    x = np.array(x, dtype=float)
    x[2:6] /= np.linalg.norm(x[2:6])
    q = x[2:6]
    x[8:12] -= q * float(q @ x[8:12])
    return x


def mujoco_directional_linearization(params: Params, x0, eps: float = FD_EPS) -> tuple[np.ndarray, np.ndarray]:
    """(D, B): MuJoCo's chidd differentiated along :func:`tangent_basis` (6 x 10) and in tau (6 x 3) at ``x0``
    (zero torque), central differences, the perturbed states put back on {|q| = 1, q.qd = 0} (an O(eps^2) change,
    symmetric, so it cancels in the central difference)."""
    plant = KuglePlant.from_params(params)
    model = builder.compile_model(params)
    data = mujoco.MjData(model)
    T, _ = tangent_basis(x0)
    zero = np.zeros(3)
    D = np.zeros((6, T.shape[1]))
    for j in range(T.shape[1]):
        D[:, j] = (mujoco_accelerations(plant, model, data, _on_sphere(x0 + eps * T[:, j]), zero)
                   - mujoco_accelerations(plant, model, data, _on_sphere(x0 - eps * T[:, j]), zero)) / (2.0 * eps)
    B = np.zeros((6, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = FD_TORQUE
        B[:, j] = (mujoco_accelerations(plant, model, data, x0, d)
                   - mujoco_accelerations(plant, model, data, x0, -d)) / (2.0 * FD_TORQUE)
    return D, B


def coupled_linearization_checks(params: Params) -> list[CheckResult]:
    """(J.10)-(J.13): MuJoCo FD vs the analytic model (with and without the wheel inertia), and the analytic model
    with the swapped labelling vs the printed (J.12)/(J.13)."""
    x0 = j10_state()
    T, tnames = tangent_basis(x0)
    pos, vel = [0, 1, 2, 3, 4], [5, 6, 7, 8, 9]
    out = {}
    for label, p in (("nominal", params), ("no_wheel_inertia",
                                           params.with_overrides({k: 0.0 for k in WHEEL_INERTIA_KEYS}))):
        A_an, B_an = KugleAnalytic(KuglePlant.from_params(p)).linearize(x0)
        D_mj, B_mj = mujoco_directional_linearization(p, x0)
        G = np.abs(D_mj - A_an[6:] @ T)
        out[label] = {"pos": float(G[:, pos].max()), "vel": float(G[:, vel].max()),
                      "B": float(np.abs(B_mj - B_an[6:]).max()), "D_mujoco": D_mj, "D_analytic": A_an[6:] @ T}
    nom, zero = out["nominal"], out["no_wheel_inertia"]
    # the thesis's energy by d'Alembert (docs/errata.md K4): what MuJoCo's armature is
    A_da, _ = KugleExactAnalytic(KuglePlant.from_params(params), cross_term=False).linearize(x0)
    dalembert = float(np.abs(nom["D_mujoco"] - A_da[6:] @ T).max())
    A_sw, B_sw = KugleAnalytic(KuglePlant.from_params(swapped_labelling(params))).linearize(x0)
    gap = np.abs(A_sw - thesis_A12())
    i, j = J12_SIGN_EXCEPTION
    sign_entry = float(A_sw[i, j])
    gap[i, j] = 0.0
    gapB = np.abs(B_sw[6:] - THESIS_J13)
    big = {f"{ACCELERATION_ROWS[r - 6]}/{STATE_NAMES[c]}": [float(A_sw[r, c]), float(thesis_A12()[r, c])]
           for r, c in zip(*np.nonzero(gap > 0.005))}
    G = np.abs(nom["D_mujoco"] - nom["D_analytic"])
    differing = {f"{ACCELERATION_ROWS[r]}/{tnames[c]}": [float(nom["D_mujoco"][r, c]), float(nom["D_analytic"][r, c])]
                 for r, c in zip(*np.nonzero(G > J10_TOLERANCE))}
    return [
        CheckResult("coupled linearization (J.10): MuJoCo FD = analytic, all columns and B, wheel inertia removed",
                    max(zero["pos"], zero["vel"], zero["B"]), J10_TOLERANCE, "1/s^2, m/s^2",
                    "directional central differences along the tangent space of |q| = 1 (rotations 1/2 q o e_k); "
                    "with J_w = 0 the two models' velocity terms agree (module docstring), so only the soft normal "
                    "contact separates them: a relative ~4e-5 of the entries (<= 7 per unit rotation)",
                    {"position_columns": zero["pos"], "velocity_columns": zero["vel"], "B": zero["B"],
                     "columns": tnames}),
        CheckResult("coupled linearization (J.10): MuJoCo FD = analytic B with the wheel inertia",
                    nom["B"], 1e-5, "m/s^2 per N m",
                    "the torque enters both models through the same input map (5.57); qacc is affine in ctrl, "
                    "so only the contact softness (relative 4e-5 of the accelerations, ~1e-6 here) is left"),
        CheckResult("coupled linearization (J.10): MuJoCo FD = Ch. 5 by d'Alembert, all columns, with the wheel "
                    "inertia", dalembert, J10_TOLERANCE, "1/s^2, m/s^2",
                    "at this moving state Ch. 5 as printed differs from MuJoCo by its substitution force's "
                    "derivatives (docs/errata.md K4; up to the details' Ch. 5 value, the entries listed); the "
                    "thesis's energy treated by d'Alembert (exact_analytic.py, no cross term) is what MuJoCo's "
                    "armature is, so only the soft contact is left, as with J_w = 0 above",
                    {"ch5_as_printed_position_columns": nom["pos"], "ch5_as_printed_velocity_columns": nom["vel"],
                     "ch5_as_printed_bound": J10_VELOCITY_TOLERANCE,
                     "differing_entries_mujoco_ch5_as_printed": differing}),
        CheckResult("coupled linearization (J.10): analytic with J_bx/J_by swapped = (J.12)/(J.13) as printed",
                    max(float(gap.max()), float(gapB.max())), J12_TOLERANCE, "1/s^2, m/s^2",
                    "two printed decimals: one unit (0.01; digest §3.9: the small entries within +-0.01). "
                    "Excluded: qdd3/qd2, printed +0.37, the model -0.373 (sign, digest §10 item 19), its magnitude "
                    "pinned in the details",
                    {"A_max_abs": float(gap.max()), "B_max_abs": float(gapB.max()),
                     "entries_beyond_half_unit": big,
                     "sign_exception_qdd3_qd2": {"model": sign_entry, "printed": 0.37,
                                                 "magnitude_gap": abs(abs(sign_entry) - 0.37)}}),
    ]


# --- the planar model of App. K and the steady tilt-to-acceleration coefficient (S.10) ---------------------------
#
# Soundness: the x-z plane is a mirror plane of the robot (wheel 0 at gamma = 0, wheels 1 and 2 mirror images, COM
# aligned, diagonal inertia), so a pitch motion with mirror-symmetric torques (tau_0 = 0, tau_1 = -tau_2: the
# wheel axes are mirrored) stays exactly planar in the full model, and (K.46)-(K.51) are its exact equations there
# once the virtual wheel is the three real ones lumped: J_w,planar = J_w r_w^2 sum v_i^2 with v = the wheel rates
# per unit xd (body still). Nothing is small-angle except the absence of out-of-plane motion; the check uses a
# 1.5 deg start so the 0.3 s run stays within a few degrees. The inclination theta is the pitch (about +y).

PLANAR_START_DEG = 1.5
PLANAR_SECONDS = 0.3
PLANAR_TORQUE = 0.3   # [N m] of the virtual wheel, constant, open loop


def planar_parameters(plant: KuglePlant) -> dict:
    """The constants of (K.46)-(K.51) from the full plant, with the kinematic check that the planar virtual wheel
    rate psi_dot = xd / r_w - (r_k / r_w) theta_dot is what the real wheels see (up to the lumping)."""
    an = KugleAnalytic(plant)
    v = an.wheel_rates(an.state(velocity=(1.0, 0.0)))              # per unit xd, body still
    w = an.wheel_rates(an.state(omega=(0.0, 1.0, 0.0)))            # per unit pitch rate, ball still
    if not np.allclose(w, -plant.r_k * v, atol=1e-12 * max(1.0, np.abs(v).max())):
        raise RuntimeError("the wheels do not see xd / r_w - (r_k / r_w) theta_dot (K.11)")
    s = float(v @ v)
    return {"M_k": plant.M_k, "J_k": plant.J_k, "r_k": plant.r_k, "M_b": plant.M_b, "l": plant.l, "g": plant.g,
            "J_b": plant.J_by, "r_w": plant.r_w, "J_w": plant.J_w * plant.r_w**2 * s,
            "torque_pattern": v / (plant.r_w * s)}   # tau_i = pattern_i tau_planar: the same power tau psi_dot


def planar_derivative(pp: dict, z, tau: float) -> np.ndarray:
    """(K.46)-(K.51): z = [x, theta, xd, theta_d]."""
    x, th, xd, thd = z
    rk, rw, Jw, Mb, l = pp["r_k"], pp["r_w"], pp["J_w"], pp["M_b"], pp["l"]
    m12 = Mb * l * math.cos(th) - Jw * rk / rw**2
    M = np.array([[pp["J_k"] / rk**2 + Jw / rw**2 + pp["M_k"] + Mb, m12],
                  [m12, pp["J_b"] + Mb * l**2 + Jw * rk**2 / rw**2]])
    rhs = np.array([Mb * l * math.sin(th) * thd**2 + tau / rw, Mb * pp["g"] * l * math.sin(th) - rk / rw * tau])
    return np.concatenate([[xd, thd], np.linalg.solve(M, rhs)])


def planar_simulate(pp: dict, z0, tau: float, dt: float, steps: int) -> np.ndarray:
    out = np.empty((steps + 1, 4))
    z = np.array(z0, dtype=float)
    out[0] = z
    for k in range(steps):
        z = rk4_step(lambda z_, u: planar_derivative(pp, z_, u), z, tau, dt)
        out[k + 1] = z
    return out


def planar_steady_coefficient(pp: dict) -> float:
    """K2 of docs/errata.md: at constant tilt, a / theta = M_b g l / (M_b l + r_k (M_k + J_k / r_k^2 + M_b))
    [m/s^2 per rad] (the J_w terms cancel); (S.10)'s c_q per unit q2 is twice this (q2 = sin(theta / 2))."""
    return pp["M_b"] * pp["g"] * pp["l"] / (pp["M_b"] * pp["l"] + pp["r_k"] * (pp["M_k"] + pp["J_k"] / pp["r_k"]**2
                                                                               + pp["M_b"]))


def planar_checks(params: Params) -> list[CheckResult]:
    plant = KuglePlant.from_params(params)
    pp = planar_parameters(plant)
    model = builder.compile_model(params)
    data = mujoco.MjData(model)
    th0 = math.radians(PLANAR_START_DEG)
    x = KugleAnalytic.state(q=quat.from_axis_angle([0.0, 1.0, 0.0], th0))
    data.qpos[:], data.qvel[:] = builder.mujoco_state(plant, x)
    tau = pp["torque_pattern"] * PLANAR_TORQUE
    dt = model.opt.timestep
    steps = int(round(PLANAR_SECONDS / dt))
    mj = np.empty((steps + 1, 4))
    out_of_plane = 0.0
    for k in range(steps + 1):
        xs = conventions.thesis_state(data.qpos, data.qvel)
        q = xs[2:6]
        omega = KugleAnalytic.body_angular_velocity(xs)
        mj[k] = [xs[0], 2.0 * math.atan2(q[2], q[0]), xs[6], omega[1]]
        out_of_plane = max(out_of_plane, abs(xs[1]), abs(q[1]), abs(q[3]), abs(xs[7]), abs(omega[0]), abs(omega[2]))
        if k < steps:
            data.ctrl[:] = tau
            mujoco.mj_step(model, data)
    pl = planar_simulate(pp, [0.0, th0, 0.0, 0.0], PLANAR_TORQUE, dt, steps)
    err_th = float(np.abs(mj[:, 1] - pl[:, 1]).max())
    err_x = float(np.abs(mj[:, 0] - pl[:, 0]).max())
    # (S.10): MuJoCo's linearization at upright, the tilt held (qdd2 = 0) by the planar torque pattern
    A_mj, B_mj = mujoco_linearization(params)
    u = pp["torque_pattern"]
    cq_mj = float(A_mj[6, 4] - (B_mj[6] @ u) * A_mj[10, 4] / (B_mj[10] @ u))
    cq_planar = 2.0 * planar_steady_coefficient(pp)
    return [
        CheckResult("planar model (K.46)-(K.51) = MuJoCo thesis: 0.3 s from 1.5 deg pitch, planar torque, pitch",
                    err_th, 1e-6, "rad",
                    "the x-z plane is a mirror plane, so the motion is exactly planar (out-of-plane states in the "
                    "details) and App. K is exact there with the lumped wheel; both integrate with RK4 at "
                    f"dt = {dt:g} and the soft contact's residual is normal to the plane of motion: measured "
                    "3e-9; 1e-6 allows for the integrators' different stage structure, over a pitch of up to "
                    f"{math.degrees(float(np.abs(pl[:, 1]).max())):.2f} deg",
                    {"x_max_abs_error_m": err_x, "out_of_plane_max": float(out_of_plane),
                     "final_mujoco": mj[-1].tolist(), "final_planar": pl[-1].tolist(),
                     "J_w_planar": pp["J_w"], "torques": tau.tolist()}),
        CheckResult("planar model (K.46)-(K.51) = MuJoCo thesis: the same run, ball position x", err_x, 1e-6, "m",
                    "as for the pitch"),
        CheckResult("(S.10) c_q: MuJoCo (xdd / q2 at constant tilt, from its linearization) = 2 x planar K2 formula",
                    abs(cq_mj - cq_planar) / cq_planar, 2e-4, "relative",
                    "eliminating the torque that holds qdd2 = 0 from MuJoCo's FD linearization at upright "
                    "(J_b and J_w drop out); the contact's relative 4e-5 remains",
                    {"c_q_mujoco": cq_mj, "c_q_planar_2x": cq_planar, "planar_per_rad": cq_planar / 2.0}),
        CheckResult("(S.10) c_q: MuJoCo = 14.53 as printed", abs(cq_mj - 14.53), 0.005, "m/s^2",
                    "printed to two decimals: half a unit", {"c_q_mujoco": cq_mj}),
    ]
