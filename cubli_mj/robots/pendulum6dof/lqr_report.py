"""What ``cubli-mj lqr pendulum6dof --json`` prints: the LQR gain computed from the model next to the paper's
(20), the decoupled channels (21)-(23), the Routh-Hurwitz bounds (24) and the chosen wheel gains, and the
closed-loop eigenvalues of the linear design (``controllers.pendulum6dof.lqr`` explains the design).

Everything is in the paper's convention (``conventions.py``): x = [phi, theta, psi, phi', theta', psi'], u = v = -K x
with u the paper's torques (tau_paper = -tau_ours).
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj.controllers.linear_quadratic import lqr_gain
from cubli_mj.controllers.pendulum6dof import lqr
from cubli_mj.params import Params
from cubli_mj.robots.pendulum6dof.plant import PendulumPlant

STATE_NAMES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
INPUT_NAMES = ("tau_x", "tau_y", "tau_z")


def _eigs(values) -> list[list[float]]:
    """Eigenvalues as [re, im] pairs, sorted by real part then imaginary part (JSON has no complex)."""
    values = sorted(np.asarray(values, dtype=complex), key=lambda z: (round(z.real, 9), z.imag))
    return [[float(z.real), float(z.imag)] for z in values]


def channel_k_dot(mgz: float, J_x: float) -> float:
    """|k_phi_dot| of the LQR of one phi channel (phi'' = (mgz/J_x) phi - u/J_x, Q = diag(1, 0), R = 1),
    solved with the Riccati equation (not the closed form), for an inertia J_x about the pivot."""
    A = np.array([[0.0, 1.0], [mgz / J_x, 0.0]])
    B = np.array([[0.0], [-1.0 / J_x]])
    K = lqr_gain(A, B, np.diag([1.0, 0.0]), np.eye(1))
    return float(-K[0, 1])


def lqr_report(params: Params) -> dict:
    """The design as a JSON-ready dict (module docstring)."""
    gains = lqr.design(params)
    plant = PendulumPlant.from_params(params)
    K, paper = gains.K, lqr.PAPER_K
    entries = []
    for i in range(3):
        for j in range(6):
            if paper[i, j] == 0.0 and abs(K[i, j]) < 1e-12:
                continue
            diff = float(K[i, j] - paper[i, j])
            entries.append({
                "row": INPUT_NAMES[i], "column": STATE_NAMES[j], "computed": float(K[i, j]),
                "paper_20": float(paper[i, j]), "difference": diff,
                "reproduced": abs(diff) <= lqr.PAPER_K_PRECISION + 1e-12,
            })
    k_phi = gains.channels[0].k
    printed_k_dot = -float(paper[0, 3])
    lo = lqr.inertia_reproducing_k_dot(k_phi, printed_k_dot - lqr.PAPER_K_PRECISION)
    hi = lqr.inertia_reproducing_k_dot(k_phi, printed_k_dot + lqr.PAPER_K_PRECISION)
    p = params.pendulum
    mgz = plant.gravity_stiffness
    readings = [
        ("about G, J_x,O = J_x + m z_G^2 (the model, docs/errata.md P1)", plant.J_x),
        ("about O as printed, 2.28e-2 (impossible: < m z_G^2)", p.inertia_transverse),
        ("a point mass at G, J_x,O = m z_G^2 (the least possible about O)", p.mass * p.com_height**2),
    ]
    return {
        "robot": "pendulum6dof",
        "convention": "paper's (conventions.py): x = [phi, theta, psi, phi', theta', psi'], u = v = -K x, "
                      "tau_paper = -tau_ours, alpha' = -(omega_i + omega_wi)",
        "design": "standard linearization (9) of the EulerModel, LQR with Q = C^T C (angles), R = I (19)",
        "A": gains.A.tolist(),
        "B": gains.B.tolist(),
        "K": K.tolist(),
        "K_paper_20": paper.tolist(),
        "K_difference": (K - paper).tolist(),
        "K_entries": entries,
        "K_paper_precision": lqr.PAPER_K_PRECISION,
        "k_phi_dot_erratum": {
            "note": "k_phi = m g z_G + sqrt((m g z_G)^2 + 1) does not depend on J_x; k_phi_dot = sqrt(2 k_phi J_x) "
                    "does, and no reading of footnote 3 gives (20)'s 0.49",
            "computed": -float(K[0, 3]),
            "paper_20": printed_k_dot,
            "k_phi_dot_by_J_x_reading": [{"reading": name, "J_x": J, "k_phi_dot": channel_k_dot(mgz, J)}
                                         for name, J in readings],
            "J_x_reproducing_paper": lqr.inertia_reproducing_k_dot(k_phi, printed_k_dot),
            "J_x_interval_reproducing_paper_to_print_precision": [lo, hi],
        },
        "channels": {c.name: c.as_dict() for c in gains.channels},
        "wheel_feedback": {
            "law": "v = -K x + k_w alpha' per channel (Fig. 10); stable for 0 < k_w < k_dot (b k - a) / "
                   "(b_alpha k) (24, derived); the printed (24) has (a + b k)",
            "wheel_gain_fraction": gains.wheel_gain_fraction,
            "wheel_gains": list(gains.wheel_gains),
            "psi_channel": "a = 0: s = 0 is a root for every k_w (conserved yaw momentum); wheel gain 0",
        },
        "channel_poles_with_wheels": {c.name: _eigs(c.poles()) for c in gains.channels},
        "closed_loop_eigenvalues": {
            "without_wheel_feedback": _eigs(gains.closed_loop_eigenvalues(wheels=False)),
            "with_wheel_feedback": _eigs(gains.closed_loop_eigenvalues(wheels=True)),
        },
        "phi_sensor_offset_deg": math.degrees(gains.phi_sensor_offset),
    }


def format_report(report: dict) -> str:
    """The table ``cubli-mj lqr pendulum6dof`` prints (``--json`` prints ``report`` itself)."""
    lines = [f"pendulum6dof: {report['design']}", f"convention: {report['convention']}", "",
             f"{'gain':<22} {'computed':>11} {'(20)':>9} {'difference':>11}"]
    for e in report["K_entries"]:
        lines.append(f"{e['row'] + ' / ' + e['column']:<22} {e['computed']:>11.4f} {e['paper_20']:>9.2f} "
                     f"{e['difference']:>+11.4f}")
    lines += ["", f"{'channel':<8} {'a':>9} {'b':>9} {'bound (24)':>11} {'wheel gain':>11}"]
    for name, c in report["channels"].items():
        lines.append(f"{name:<8} {c['a']:>9.4g} {c['b']:>9.4g} {c['wheel_gain_bound_24_derived']:>11.4g} "
                     f"{c['wheel_gain']:>11.4g}")
    lines += ["", report["wheel_feedback"]["law"], "(--json for A, B, the closed-loop eigenvalues and more)"]
    return "\n".join(lines)
