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
from cubli_mj.robots.cubli_contact import builder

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


def run_all(params: Params) -> list[CheckResult]:
    if any(params.structure.com_offset):
        raise ParamError("crosscheck: needs [structure] com_offset = [0, 0, 0] (the pivot model it is compared with "
                         "keeps the nominal plant)")
    return [check_rest_on_vertex(params), *check_convergence(params)]


def linearization_report(params: Params) -> dict:
    raise ParamError("linearize: the cubli-contact model has no linearization of its own (on its vertex it is the "
                     "pivot model: `cubli-mj linearize cubli`)")
