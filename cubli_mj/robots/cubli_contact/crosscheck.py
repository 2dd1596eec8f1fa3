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
from cubli_mj.mujoco_runs import contacts_along
from cubli_mj.params import ParamError, Params
from cubli_mj.robots.cubli import conventions as pivot_conventions
from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.robots.cubli_contact import analytic, builder, conventions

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


# --- the floor itself (issue 14 item 6): free fall, rest on a face, a swing on the edge ------------------------

#: the free fall: from this height of the vertex O [m], for this long [s] (the cube's lowest point stays above the
#: floor), tumbling at these body rates [rad/s] with wheel 3 spinning [rad/s]
FALL_HEIGHT_M = 1.0
FALL_DURATION_S = 0.3
FALL_BODY_RATES = (1.0, -2.0, 3.0)
FALL_WHEEL_RATE = 200.0
#: the rest on a face: this long [s], the force compared after the contact settles (25 solref time constants)
FACE_REST_S = 1.0
FACE_SETTLE_S = 0.05
#: the swing on the edge: from phi = -35 deg at +5.5 rad/s it goes over the top (it needs 5.15 rad/s) and is followed
#: until phi = +40 deg, before the face at 45 deg
SWING_START_DEG, SWING_RATE, SWING_END_DEG = -35.0, 5.5, 40.0


def _cube_com(model, data) -> np.ndarray:
    return data.subtree_com[model.body("cubli").id].copy()


def check_free_fall(params: Params) -> list[CheckResult]:
    """Well above the floor (no contact), tumbling with a spinning wheel: the centre of mass falls as g t^2 / 2 and
    the angular momentum about it stays what it was (no external torque)."""
    model = builder.compile_model(params, friction=False)
    data = mujoco.MjData(model)
    qpos, qvel = conventions.contact_state(*pivot_conventions.initial_state(
        20.0, omega=FALL_BODY_RATES, wheel_rates=(0.0, 0.0, FALL_WHEEL_RATE)), position=(0.0, 0.0, FALL_HEIGHT_M))
    data.qpos[:], data.qvel[:] = qpos, qvel
    data.qvel[:3] = 0.0
    mujoco.mj_forward(model, data)
    # the vertex's velocity that leaves the centre of mass at rest: v_O = -omega x (c - O), world frame
    omega_world = data.xmat[model.body("cubli").id].reshape(3, 3) @ np.array(FALL_BODY_RATES)
    data.qvel[:3] = -np.cross(omega_world, _cube_com(model, data) - data.qpos[:3])
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    c0 = _cube_com(model, data)
    cube = model.body("cubli").id
    L0 = data.subtree_angmom[cube].copy()
    g = -model.opt.gravity[2]
    steps = int(round(FALL_DURATION_S / model.opt.timestep))
    worst_position, worst_momentum, contacts = 0.0, 0.0, 0
    for _ in range(steps):
        mujoco.mj_step(model, data)
        mujoco.mj_subtreeVel(model, data)
        t = data.time
        expected = c0 - np.array([0.0, 0.0, 0.5 * g * t * t])
        worst_position = max(worst_position, float(np.linalg.norm(_cube_com(model, data) - expected)))
        worst_momentum = max(worst_momentum, float(np.linalg.norm(data.subtree_angmom[cube] - L0)))
        contacts = max(contacts, int(data.ncon))
    L = float(np.linalg.norm(L0))
    fallen = 0.5 * g * FALL_DURATION_S ** 2
    return [
        CheckResult(
            f"free fall from {FALL_HEIGHT_M:g} m, tumbling, {FALL_DURATION_S:g} s: centre of mass = g t^2 / 2",
            worst_position, 1e-8, "m",
            "no contact (the cube stays above the floor: details.contacts = 0): the only force is the weight; the free joint's position "
            "is the vertex O, not the centre of mass, so the centre of mass's path comes through the rotation, which "
            "RK4 integrates with a global error of order |r_c| (omega dt)^4 N = 0.107 m x (3.7e-3)^4 x 300 = 6e-9 m (measured "
            "1.4e-9 m, 1.8e-10 m at half the step: truncation, not physics)",
            {"fallen_m": fallen, "max_error_m": worst_position, "contacts": contacts}),
        CheckResult(
            "the same fall: angular momentum about the centre of mass conserved",
            worst_momentum / L, 5e-8, "relative",
            "torque-free about the centre of mass (the weight acts there); the body tumbles at 3.7 rad/s with wheel 3 "
            "at 200 rad/s, so the gyroscopic terms work; RK4's global error (omega dt)^4 N = (3.7e-3)^4 x 300 = 6e-8",
            {"L0_N_m_s": L, "max_change_N_m_s": worst_momentum}),
    ]


def check_rest_on_face(params: Params) -> list[CheckResult]:
    """Lying on a face (the jump-up's start) at rest, no torques: the floor carries the weight, vertically, and the
    cube does not move."""
    model = builder.compile_model(params, friction=False)
    data = mujoco.MjData(model)
    qpos, qvel = analytic.contact_state(analytic.FACE_ANGLE)
    qpos[2] = builder.rest_height(model, qpos, qvel)
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, data)
    weight = float(model.body_subtreemass[model.body("cubli").id] * -model.opt.gravity[2])
    c0 = _cube_com(model, data)
    steps = int(round(FACE_REST_S / model.opt.timestep))
    worst_force, first_force, worst_motion = 0.0, 0.0, 0.0
    for _ in range(steps):
        contacts = contacts_along(model, data.qpos[None], data.qvel[None], data.ctrl[None])
        error = float(np.linalg.norm(contacts.forces[0].sum(axis=0) - [0.0, 0.0, weight])) / weight
        if data.time >= FACE_SETTLE_S - 1e-9:
            worst_force = max(worst_force, error)
        else:
            first_force = max(first_force, error)
        worst_motion = max(worst_motion, float(np.linalg.norm(_cube_com(model, data) - c0)))
        mujoco.mj_step(model, data)
    penetration = float(-qpos[2])
    loads = [float(f[2]) for f in contacts.forces[0]]
    return [
        CheckResult(
            f"at rest on a face, {FACE_SETTLE_S:g} to {FACE_REST_S:g} s: floor force = m_c g, vertical", worst_force, 1e-8,
            "relative",
            "the face's four corners in the floor at the rest depth (builder.rest_height), which leaves no vertical "
            "acceleration; the corners share the load unevenly (the centre of mass is 13 mm off the face's centre: "
            "2.82, 2.08, 2.08, 1.35 N), so the face settles by a tilt of 1e-6 rad within a few solref time constants "
            "(the total is off by 1e-3 of the weight in the first step); after 25 of them (0.05 s) it carries the "
            "weight to the solver's tolerance (1e-8), as on the vertex",
            {"contacts": int(contacts.count[0]), "weight_N": weight, "corner_loads_N": loads,
             "first_steps_error": first_force}),
        CheckResult(
            f"the same rest, {FACE_REST_S:g} s: the centre of mass stays within the rest penetration", worst_motion,
            penetration, "m",
            "settling the uneven corner loads moves the cube by less than the contact's rest penetration (the "
            "tolerance); a real mat would let it sink 0.1 mm",
            {"penetration_m": penetration}),
    ]


def _edge_energy(edge: analytic.EdgeModel, qpos, qvel) -> float:
    """T + V of the edge reduction (analytic.py) at a contact model state on the edge (wheels 1 and 2 at rest)."""
    phi, phi_dot, wheel = analytic.edge_state(qpos, qvel)
    return (0.5 * edge.I_bar * phi_dot ** 2 + 0.5 * edge.I_w * (phi_dot + wheel) ** 2
            + edge.gravity_stiffness * math.cos(phi))


def check_edge_swing_energy(params: Params) -> CheckResult:
    """A frictionless, brake-free swing over the top of the edge: T + V of the edge reduction conserved."""
    model = builder.compile_model(params, friction=False)
    data = mujoco.MjData(model)
    edge = analytic.EdgeModel.from_plant(CubliPlant.from_params(params, friction=False))
    _on_edge(model, data, math.radians(SWING_START_DEG), SWING_RATE)
    E0 = _edge_energy(edge, data.qpos, data.qvel)
    worst, phi_max = 0.0, -math.inf
    while analytic.phi_of(data.qpos[3:7]) < math.radians(SWING_END_DEG) and data.time < 1.0:
        mujoco.mj_step(model, data)
        worst = max(worst, abs(_edge_energy(edge, data.qpos, data.qvel) - E0))
        phi_max = max(phi_max, analytic.phi_of(data.qpos[3:7]))
    scale = edge.gravity_stiffness
    return CheckResult(
        f"swing over the edge from {SWING_START_DEG:g} deg at {SWING_RATE:g} rad/s, frictionless: T + V conserved",
        worst / scale, 1e-4, "of m_c g d",
        "T = 1/2 I_bar_xx phi_dot^2 + 1/2 I_w (phi_dot + theta_dot_3)^2, V = m_c g d cos(phi) (analytic.py) along the "
        "contact model's swing; the edge's load changes with the swing (centripetal and gravity), so the soft contact's "
        "penetration (0.4 um at rest) changes and its damping works: of order the weight x the penetration, 8.3 N x "
        "0.4 um = 4e-6 of m_c g d (measured 4.3e-6, and 4.3e-7 at solimp d = 0.999: it scales with 1 - d); the "
        "tolerance leaves 25x",
        {"E0_J": E0, "max_change_J": worst, "duration_s": float(data.time), "phi_max_deg": math.degrees(phi_max)})


# --- the jump (issue 14 item 4): the smallest wheel speed that rises, contact model against the closed form ------

#: the floor's friction of the jump checks: the closed form's pivot holds only if the floor gives the impulse that
#: turns the cube about it, whose tangential part is cot(theta_0) of the normal one (the centre of mass starts
#: moving at right angles to the line from the pivot, theta_0 from the vertical): 1 for face -> edge, sqrt(2) for
#: edge -> corner; above both
JUMP_FRICTION = 1.5
#: the bisection's resolution [rad/s]
JUMP_RESOLUTION = 0.05
#: the horizontal world direction towards which the centre of mass leans at each rise's start (its swing angle
#: is atan2(h . (c - O), (c - O)_z)): on the face at phi = +45 deg towards -y; on the edge towards +x (along it)
JUMP_LEAN = {"face to edge": (0.0, -1.0, 0.0), "edge to corner": (1.0, 0.0, 0.0)}


class _Applied:
    """The brake commands of a jump check: all the rise's brakes applied from the start."""

    def __init__(self, brakes):
        self.brake = list(brakes)


def _jump_start(rise: analytic.Rise, speed: float):
    """(qpos, qvel, brake commands) at rest at the rise's start, the braked wheels at ``speed`` towards the rise."""
    if rise.name == "face to edge":
        qpos, qvel = analytic.contact_state(analytic.FACE_ANGLE, theta_dot_3=-speed)
        return qpos, qvel, (0.0, 0.0, 1.0)
    qpos, qvel = analytic.contact_state(0.0)
    qvel[6], qvel[7] = -speed, speed  # omega_1 = -omega, omega_2 = +omega: momentum along -u_1 (Rise.edge_to_corner)
    return qpos, qvel, (1.0, 1.0, 0.0)


def contact_swing(params: Params, rise: analytic.Rise, speed: float, model=None) -> dict:
    """The contact model (``params``, friction off) from the rise's start with its brakes applied at t = 0 (the
    robot's own :class:`~cubli_mj.robots.cubli_contact.brakes.WheelBrakes`): the smallest swing angle of the centre
    of mass about the vertex O reached [rad] (below zero: it went over), the pivot's slide [m]."""
    from cubli_mj.robots.cubli_contact.brakes import WheelBrakes
    from cubli_mj.robots.cubli_contact.plant import BrakeSettings
    from cubli_mj.simulation import control_callback

    model = builder.compile_model(params, friction=False) if model is None else model
    data = mujoco.MjData(model)
    qpos, qvel, commands = _jump_start(rise, speed)
    qpos[2] = builder.rest_height(model, qpos, qvel)
    data.qpos[:], data.qvel[:] = qpos, qvel
    brakes = WheelBrakes(BrakeSettings.from_params(params), model, _Applied(commands))
    lean = np.array(JUMP_LEAN[rise.name])
    lowest, slide = math.inf, 0.0
    with control_callback(brakes):
        mujoco.mj_forward(model, data)
        for _ in range(int(round(1.0 / model.opt.timestep))):
            arm = _cube_com(model, data) - data.qpos[:3]
            angle = math.atan2(float(lean @ arm), float(arm[2]))
            slide = max(slide, math.hypot(data.qpos[0] - qpos[0], data.qpos[1] - qpos[1]))
            if angle < 0.0 or angle > lowest + 1e-3:
                lowest = min(lowest, angle)
                break  # over the top, or falling back
            lowest = min(lowest, angle)
            mujoco.mj_step(model, data)
    return {"lowest_rad": lowest, "slide_m": slide}


def contact_smallest_speed(params: Params, rise: analytic.Rise, lo: float, hi: float,
                           resolution: float = JUMP_RESOLUTION) -> float:
    """The smallest wheel speed [rad/s] in [lo, hi] whose :func:`contact_swing` goes over, by bisection."""
    model = builder.compile_model(params, friction=False)
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if contact_swing(params, rise, mid, model)["lowest_rad"] < 0.0:
            hi = mid
        else:
            lo = mid
    return hi


def jump_speeds(params: Params) -> dict:
    """For each rise: the closed form, its first-order finite-brake correction, the analytic swing's smallest speed
    with the same brake, and the contact model's, with the pivot held (``JUMP_FRICTION``) and at ``params``'s own
    floor (where the pivot slides during the brake)."""
    from cubli_mj.robots.cubli_contact.plant import BrakeSettings

    plant = CubliPlant.from_params(params, friction=False)
    brake = BrakeSettings.from_params(params)
    held = params.with_overrides({"contact.floor_friction": JUMP_FRICTION})
    out = {}
    for rise in (analytic.Rise.face_to_edge(plant), analytic.Rise.edge_to_corner(plant)):
        closed = rise.closed_form_speed
        corrected = rise.finite_brake_speed(brake)
        contact = contact_smallest_speed(held, rise, closed, 1.1 * corrected)
        own = contact_smallest_speed(params, rise, 0.9 * closed, 1.1 * corrected)
        out[rise.name] = {
            "closed_form_rad_s": closed, "finite_brake_first_order_rad_s": corrected,
            "gravity_impulse_rad_s": corrected - closed,
            "transfer_centroid_s": rise.transfer_centroid(corrected, brake),
            "analytic_swing_rad_s": rise.smallest_speed(brake, closed, 1.1 * corrected),
            "contact_rad_s": contact, f"contact_mu_{params.contact.floor_friction:g}_rad_s": own,
            f"slide_mu_{params.contact.floor_friction:g}_m": contact_swing(params, rise, own)["slide_m"],
            "slide_held_m": contact_swing(held, rise, contact)["slide_m"],
            "no_load_speed_rad_s": params.motor.no_load_speed,
        }
    return out


def check_jump(params: Params, speeds: dict | None = None) -> list[CheckResult]:
    speeds = jump_speeds(params) if speeds is None else speeds
    tolerance = 0.5 * (1.0 - params.contact.solimp_d)
    out = []
    for name, v in speeds.items():
        error = abs(v["contact_rad_s"] - v["finite_brake_first_order_rad_s"]) / v["finite_brake_first_order_rad_s"]
        out.append(CheckResult(
            f"jump {name}: contact model's smallest wheel speed that rises = closed form + the brake's gravity impulse",
            error, tolerance, "relative",
            f"closed form {v['closed_form_rad_s']:.1f} rad/s (momentum about the pivot conserved through an impulsive "
            "brake, then the energy to lift the centre of mass); the [brake] takes milliseconds, while gravity's "
            f"torque G takes G t_bar of the momentum (t_bar = {1e3 * v['transfer_centroid_s']:.2f} ms, the centroid "
            f"of the brake torque): +{v['gravity_impulse_rad_s']:.1f} rad/s to first order; bisection on the contact "
            f"model to {JUMP_RESOLUTION:g} rad/s with mu = {JUMP_FRICTION:g} (the pivot holds: the brake's impulse "
            "needs mu >= cot(theta_0)); tolerance (1 - d)/2, the soft contact's unresolved fraction of the "
            "accelerations (0.45 (1 - d), the edge qacc check)", v))
    return out


def run_all(params: Params) -> list[CheckResult]:
    if any(params.structure.com_offset):
        raise ParamError("crosscheck: needs [structure] com_offset = [0, 0, 0] (the pivot model it is compared with "
                         "keeps the nominal plant)")
    return [check_rest_on_vertex(params), *check_convergence(params), *check_edge(params), *check_free_fall(params),
            *check_rest_on_face(params), check_edge_swing_energy(params), *check_jump(params)]


def linearization_report(params: Params) -> dict:
    raise ParamError("linearize: the cubli-contact model has no linearization of its own (on its vertex it is the "
                     "pivot model: `cubli-mj linearize cubli`)")
