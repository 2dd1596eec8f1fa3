"""Cross-checks of the Cubli on a floor (``cubli-mj crosscheck cubli-contact``) and the convergence study that chose
its contact settings (docs/cubli-contact.md).

The reference is the pivot model (robot ``cubli``): an ideal ball joint at the vertex, cross-checked against
Bobrow's equations to rounding (``cubli/crosscheck.py``). On its vertex, with friction enough and a positive normal
force, the cube on the floor must do what the pivot model does, and the softer MuJoCo's contact the further it is
from that: the study measures how far, setting by setting.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from cubli_mj.checks import CheckResult
from cubli_mj.params import ParamError, Params
from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.robots.cubli_contact import analytic, builder

#: the convergence criterion of issue 14: tilt within 0.05 deg of the pivot model over 5 s, vertex slip < 0.1 mm
TILT_TOLERANCE_DEG = 0.05
SLIP_TOLERANCE_M = 1e-4
STUDY_TILT_DEG = 10.0
STUDY_DURATION_S = 5.0
STUDY_CONTROLLER = "nonlinear"

#: the rows of the study: (label, ``--set`` overrides of the contact model), from MuJoCo's default contact to
#: stiffer contacts and shorter steps, then the shipped settings with one choice changed at a time
STUDY = (
    ("MuJoCo default contact (solref 0.02, d 0.9), pyramidal",
     ("contact.solref_timeconst=0.02", "contact.solimp_d=0.9", "contact.cone=pyramidal")),
    ("solref 0.02, d 0.9, elliptic", ("contact.solref_timeconst=0.02", "contact.solimp_d=0.9")),
    ("solref 0.01, d 0.95", ("contact.solref_timeconst=0.01", "contact.solimp_d=0.95")),
    ("solref 0.005, d 0.99", ("contact.solref_timeconst=0.005",)),
    ("shipped: dt 1 ms, solref 0.002, d 0.99", ()),
    ("dt 1 ms, solref 0.002, d 0.999", ("contact.solimp_d=0.999",)),
    ("dt 0.5 ms, solref 0.001, d 0.99", ("simulation.timestep=0.0005", "contact.solref_timeconst=0.001")),
    ("dt 0.25 ms, solref 0.0005, d 0.99", ("simulation.timestep=0.00025", "contact.solref_timeconst=0.0005")),
    ("dt 0.25 ms, solref 0.0005, d 0.999",
     ("simulation.timestep=0.00025", "contact.solref_timeconst=0.0005", "contact.solimp_d=0.999")),
    ("shipped, pyramidal cone", ("contact.cone=pyramidal",)),
    ("shipped, noslip 10 iterations", ("contact.noslip_iterations=10",)),
    ("shipped, implicitfast", ("simulation.integrator=implicitfast",)),
    ("shipped, 5 solver iterations", ("contact.solver_iterations=5",)),
    ("shipped, mu 0.4", ("contact.floor_friction=0.4",)),
)


@dataclass(frozen=True)
class StudyRow:
    label: str
    overrides: tuple[str, ...]
    tilt_difference_deg: float  # max over the run of |tilt(contact) - tilt(pivot)|
    vertex_slip_m: float  # max horizontal distance of the vertex from where it started
    penetration_m: float  # deepest the vertex went into the floor
    realtime_factor: float
    diverged: bool

    @property
    def converged(self) -> bool:
        return (not self.diverged and self.tilt_difference_deg <= TILT_TOLERANCE_DEG
                and self.vertex_slip_m <= SLIP_TOLERANCE_M)

    def as_dict(self) -> dict:
        return {"label": self.label, "overrides": list(self.overrides), "tilt_difference_deg": self.tilt_difference_deg,
                "vertex_slip_m": self.vertex_slip_m, "penetration_m": self.penetration_m,
                "realtime_factor": self.realtime_factor, "diverged": self.diverged, "converged": self.converged}


def pivot_reference(params: Params | None = None, controller: str = STUDY_CONTROLLER,
                    tilt_deg: float = STUDY_TILT_DEG, duration: float = STUDY_DURATION_S):
    """The pivot model's run the contact model is compared with (the same parameter values)."""
    from cubli_mj.sim import make

    values = None if params is None else {s: v for s, v in params.as_dict().items()}
    return make("cubli", controller=controller, params=values).run(duration, tilt_deg=tilt_deg)


def study_row(label: str, overrides=(), reference=None, params: Params | None = None,
              controller: str = STUDY_CONTROLLER, tilt_deg: float = STUDY_TILT_DEG,
              duration: float = STUDY_DURATION_S) -> StudyRow:
    """One row of the study: the contact model with ``overrides`` against the pivot model's ``reference`` run."""
    from cubli_mj.sim import make

    reference = pivot_reference(params, controller, tilt_deg, duration) if reference is None else reference
    values = None if params is None else {s: v for s, v in params.as_dict().items()}
    wall = time.perf_counter()
    run = make("cubli-contact", controller=controller, params=values, overrides=tuple(overrides)).run(
        duration, tilt_deg=tilt_deg)
    wall = time.perf_counter() - wall
    t_ref, tilt_ref = reference["t"], reference["tilt_deg"]
    t, tilt = run["t"], run["tilt_deg"]
    # the two records share the 1 kHz record grid; compare at the pivot model's sample times
    tilt_at = np.interp(t_ref, t, tilt) if len(t) > 1 else np.full_like(t_ref, np.nan)
    n = int(np.searchsorted(t_ref, t[-1] + 1e-9, side="right"))  # (the step count's rounding in t)
    difference = float(np.max(np.abs(tilt_at[:n] - tilt_ref[:n])))
    if n < len(t_ref):
        difference = math.inf  # stopped early (fell): not converged
    p = run["qpos"][:, :3]
    slip = float(np.max(np.hypot(p[:, 0] - p[0, 0], p[:, 1] - p[0, 1])))
    return StudyRow(label, tuple(overrides), difference, slip, float(max(0.0, -p[:, 2].min())),
                    duration / wall, bool(run.summary["diverged"]))


def convergence_study(rows=STUDY, params: Params | None = None) -> list[StudyRow]:
    """Every row of ``rows`` ((label, overrides) pairs) against one pivot run."""
    reference = pivot_reference(params)
    return [study_row(label, overrides, reference, params) for label, overrides in rows]


def format_study(rows: list[StudyRow]) -> str:
    """The study as a Markdown table (docs/cubli-contact.md)."""
    lines = ["| settings | max abs tilt difference [deg] | max vertex slip [mm] | penetration [um] | "
             "realtime factor | within 0.05 deg and 0.1 mm |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.label} | {r.tilt_difference_deg:.2g} | {1e3 * r.vertex_slip_m:.2g} | "
                     f"{1e6 * r.penetration_m:.3g} | {r.realtime_factor:.0f} | {'yes' if r.converged else 'no'} |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------------
def check_rest_on_vertex(params: Params) -> CheckResult:
    """Resting upright on its vertex, the floor carries the weight m_c g and nothing else."""
    model = builder.compile_model(params, friction=False)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    plant = CubliPlant.from_params(params, friction=False)
    weight = plant.m_c * plant.g
    force = np.zeros(6)
    total = np.zeros(3)
    for k in range(data.ncon):
        mujoco.mj_contactForce(model, data, k, force)
        frame = data.contact[k].frame.reshape(3, 3)  # rows: normal, tangent 1, tangent 2 (world)
        total += frame.T @ force[:3]
    error = float(np.linalg.norm(total - [0.0, 0.0, weight]) / weight)
    return CheckResult(
        "upright at rest on the vertex: floor force = m_c g, vertical", error, 1e-8, "relative",
        "at the keyframe (the rest penetration of builder.rest_height) the vertex's vertical acceleration is zero, so "
        "the one contact carries the weight; upright, gravity has no torque about the vertex and no friction is "
        "needed; the constraint solver stops at its tolerance (MuJoCo's default 1e-8: 7e-10 here; at 1e-10, 7e-12)",
        {"contacts": int(data.ncon), "force_N": total.tolist(), "weight_N": weight,
         "penetration_m": float(-data.qpos[2])})


def check_convergence(params: Params) -> list[CheckResult]:
    row = study_row("shipped settings", params=params)
    return [
        CheckResult(
            f"{STUDY_CONTROLLER} from {STUDY_TILT_DEG:g} deg, {STUDY_DURATION_S:g} s: tilt = pivot model's",
            row.tilt_difference_deg, TILT_TOLERANCE_DEG, "deg",
            "issue 14's convergence criterion: on its vertex the cube must move as on the ideal pivot; the soft "
            "contact's compliance is the only difference (docs/cubli-contact.md, the study)",
            row.as_dict()),
        CheckResult(
            "the same run: vertex slip on the floor", row.vertex_slip_m, SLIP_TOLERANCE_M, "m",
            "issue 14's criterion: the vertex stays where it is (0.1 mm); the friction needed stays inside the cone "
            "(docs/cubli-contact.md, the pivot-force report)", row.as_dict()),
    ]


# --- on the edge (issue 14 item 3): the edge reduction of analytic.py against the contact model ----------------

#: the near-hard contact of the qacc check: solimp d (the shipped 0.99 leaves 0.45 (1 - d) = 4.5e-3 of the
#: accelerations unresolved)
EDGE_HARD_D = 0.9999
#: edge states of the qacc check: (phi [deg], phi_dot [rad/s], theta_dot_3 [rad/s], tau_3 [N m])
EDGE_STATES = ((5.0, 0.0, 0.0, 0.0), (-10.0, 1.0, 50.0, 0.1), (20.0, -2.0, -100.0, -0.3), (2.0, 0.5, 300.0, 0.5),
               (-35.0, 3.0, -400.0, 0.2))
EDGE_FALL_START_DEG = 1.0
#: the fall is compared while the analytic phi stays below this [deg] (a face reaches the floor at 45 deg)
EDGE_FALL_END_DEG = 30.0
#: the growth rate is read while phi stays below this [deg] (sin(phi)/phi >= 1 - 2e-4: linear to 1e-4 in the rate)
EDGE_LINEAR_DEG = 2.0


def _on_edge(model, data, phi, phi_dot=0.0, theta_dot_3=0.0, tau_3=0.0):
    """Put the contact model on its edge at rest depth (``builder.rest_height``) in that state."""
    qpos, qvel = analytic.contact_state(phi, phi_dot, theta_dot_3)
    qpos[2] = builder.rest_height(model, qpos, qvel)
    data.qpos[:], data.qvel[:] = qpos, qvel
    data.ctrl[:] = [0.0, 0.0, tau_3]
    mujoco.mj_forward(model, data)


def check_edge_qacc(params: Params, edge: analytic.EdgeModel | None = None) -> CheckResult:
    """MuJoCo's (phi_ddot, theta_ddot_3) on the edge = the edge reduction's (``edge``, default the one of
    ``params``), with a near-hard contact."""
    hard = params.with_overrides({"contact.solimp_d": EDGE_HARD_D})
    model = builder.compile_model(hard, friction=False)
    data = mujoco.MjData(model)
    if edge is None:
        edge = analytic.EdgeModel.from_plant(CubliPlant.from_params(params, friction=False))
    rows, worst = [], 0.0
    for phi_deg, phi_dot, wheel, tau in EDGE_STATES:
        _on_edge(model, data, math.radians(phi_deg), phi_dot, wheel, tau)
        expected = np.array(edge.accelerations(math.radians(phi_deg), phi_dot, wheel, tau))
        got = np.array([data.qacc[5], data.qacc[8]])
        error = float(np.linalg.norm(got - expected) / np.linalg.norm(expected))
        worst = max(worst, error)
        rows.append({"phi_deg": phi_deg, "phi_dot": phi_dot, "theta_dot_3": wheel, "tau_3": tau,
                     "analytic": expected.tolist(), "mujoco": got.tolist(), "relative_error": error,
                     "contacts": int(data.ncon), "off_edge_qacc": [float(data.qacc[k]) for k in (0, 1, 2, 3, 4)]})
    return CheckResult(
        f"on the edge, solimp d = {EDGE_HARD_D:g}: qacc (phi, theta_3) = edge reduction's", worst, 1.0 - EDGE_HARD_D,
        "relative",
        "the contact model on its edge (both vertices in the floor at rest depth) at states moving and driven, "
        "against I_bar_xx phi_ddot = m_c g d sin(phi) - tau_3 (analytic.py); MuJoCo's soft contact leaves a fraction "
        "of order 1 - d of the acceleration the edge must stop unresolved (its regularizer is (1 - d)/d of the "
        "constraint's inertia; measured 0.45 (1 - d) at d = 0.99 and 0.9999 alike), so the tolerance is 1 - d",
        {"states": rows})


def edge_fall(params: Params, start_deg: float = EDGE_FALL_START_DEG, end_deg: float = EDGE_FALL_END_DEG) -> dict:
    """The open-loop fall from ``start_deg`` on the edge, no friction, zero torques: the contact model (its
    ``[contact]`` and timestep) against the edge reduction's RK4 at the same step, up to where the analytic phi
    reaches ``end_deg``."""
    model = builder.compile_model(params, friction=False)
    data = mujoco.MjData(model)
    dt = model.opt.timestep
    edge = analytic.EdgeModel.from_plant(CubliPlant.from_params(params, friction=False))
    phi0 = math.radians(start_deg)
    t_end = math.acosh(math.radians(end_deg) / phi0) / edge.pole + 0.1  # past end_deg (cosh is the linear fall)
    t, x = edge.simulate([phi0, 0.0, 0.0], t_end, dt)
    n = int(np.searchsorted(np.abs(x[:, 0]), math.radians(end_deg)))  # x[:, 0] rises monotonically
    _on_edge(model, data, phi0)
    phi = np.empty(n)
    heights = np.empty((n, 2))
    slip = 0.0
    l = params.structure.side_length
    for k in range(n):
        phi[k] = analytic.phi_of(data.qpos[3:7])
        heights[k] = analytic.edge_vertex_heights(data.qpos, l)[0]
        slip = max(slip, math.hypot(data.qpos[0], data.qpos[1]))
        mujoco.mj_step(model, data)
    return {"t": t[:n], "phi": phi, "phi_analytic": x[:n, 0], "pole": edge.pole, "slip_m": slip,
            "max_vertex_height_m": float(heights.max()), "dt": dt}


def check_edge_fall(params: Params, fall: dict | None = None) -> CheckResult:
    fall = edge_fall(params) if fall is None else fall
    error = float(np.degrees(np.max(np.abs(fall["phi"] - fall["phi_analytic"]))))
    return CheckResult(
        f"open-loop fall on the edge from {EDGE_FALL_START_DEG:g} deg to {EDGE_FALL_END_DEG:g} deg: phi = edge "
        "reduction's RK4", error, TILT_TOLERANCE_DEG, "deg",
        "the shipped contact, friction off, zero torques, against the analytic RK4 at the same step; the tolerance is "
        "issue 14's convergence criterion on the vertex (0.05 deg): a pole wrong by 1e-3 would miss it by 0.1 deg at "
        "30 deg; both vertices stay in the floor",
        {"duration_s": float(fall["t"][-1]), "vertex_slip_m": fall["slip_m"],
         "max_vertex_height_m": fall["max_vertex_height_m"]})


def check_edge_growth(params: Params, fall: dict | None = None) -> CheckResult:
    fall = edge_fall(params) if fall is None else fall
    t, phi = fall["t"], fall["phi"]
    linear = (np.abs(phi) < math.radians(EDGE_LINEAR_DEG)) & (t > 10 * fall["dt"])
    rate = np.arccosh(phi[linear] / phi[0]) / t[linear]  # phi = phi_0 cosh(lambda t) from rest
    error = float(np.max(np.abs(rate - fall["pole"])) / fall["pole"])
    return CheckResult(
        f"linearization: the fall's growth rate below {EDGE_LINEAR_DEG:g} deg = the open-loop pole", error, 1e-3,
        "relative",
        "released at rest, the linearized edge falls as phi_0 cosh(lambda t): lambda = acosh(phi/phi_0)/t at every "
        "sample below 2 deg (sin(phi)/phi >= 1 - 2e-4 there, a rate bias under 1e-4) against sqrt(m_c g d / I_bar_xx) "
        "= the pole of analytic.EdgeModel.linearization",
        {"pole_rad_s": fall["pole"], "rate_min": float(rate.min()), "rate_max": float(rate.max()),
         "samples": int(linear.sum())})


def check_edge_pole(params: Params) -> CheckResult:
    """The pole from MuJoCo's own mass matrix and centre of mass at the upright edge, against the analytic one."""
    model = builder.compile_model(params, friction=False)
    data = mujoco.MjData(model)
    _on_edge(model, data, 0.0)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    cube = model.body("cubli").id
    # rotation about e_3 with wheel 3 free: the wheel's axial inertia drops out (M_55 - M_58^2 / M_88)
    inertia = M[5, 5] - M[5, 8] ** 2 / M[8, 8]
    com = data.xmat[cube].reshape(3, 3).T @ (data.subtree_com[cube] - data.xpos[cube])
    distance = math.hypot(com[0], com[1])
    pole_mj = math.sqrt(model.body_subtreemass[cube] * -model.opt.gravity[2] * distance / inertia)
    edge = analytic.EdgeModel.from_plant(CubliPlant.from_params(params, friction=False))
    return CheckResult(
        "edge pole from MuJoCo's mass matrix and centre of mass = sqrt(m_c g d / I_bar_xx)",
        abs(pole_mj - edge.pole) / edge.pole, 1e-9, "relative",
        "the inertia about the edge with wheel 3 free and the centre of mass's distance from it, read from the built "
        "model (its bodies' inertials), against I_bar_xx (4.87) and d = m_bar l / (sqrt(2) m_c) (4.95): rounding only",
        {"pole_mujoco_rad_s": pole_mj, "pole_analytic_rad_s": edge.pole, "inertia_mujoco": inertia,
         "I_bar_xx": edge.I_bar, "distance_mujoco_m": distance, "d_m": edge.d})


def check_edge(params: Params) -> list[CheckResult]:
    fall = edge_fall(params)
    return [check_edge_pole(params), check_edge_qacc(params), check_edge_fall(params, fall),
            check_edge_growth(params, fall)]


def run_all(params: Params) -> list[CheckResult]:
    if any(params.structure.com_offset):
        raise ParamError("crosscheck: needs [structure] com_offset = [0, 0, 0] (the pivot model it is compared with "
                         "keeps the nominal plant)")
    return [check_rest_on_vertex(params), *check_convergence(params), *check_edge(params)]


def linearization_report(params: Params) -> dict:
    raise ParamError("linearize: the cubli-contact model has no linearization of its own (on its vertex it is the "
                     "pivot model: `cubli-mj linearize cubli`)")
