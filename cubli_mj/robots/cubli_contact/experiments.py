"""The Cubli on a floor's experiments (see :mod:`cubli_mj.experiments`): the jump-up of issue 14 (items 4-5).

``cubli-contact-jump-up``: Bobrow's cube (Table 1) lying on a face rises onto its edge and then onto its vertex O
by braking spinning wheels (``controllers/cubli/jump.py``, the brakes of ``[brake]``), and balances there. Its
claims are the physics of docs/cubli-contact.md: the closed form's wheel speeds against the motor's no-load speed,
the contact model's smallest speeds that rise against the closed form corrected for the brake's duration, and the
run itself (up on the edge, balanced there, up on the corner, balanced within a stated time).
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import experiments as ex
from cubli_mj.robots.cubli.conventions import tilt_of
from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.robots.cubli_contact import analytic, conventions, crosscheck

ROBOT_NAME = "cubli-contact"
SOURCE = "issue 14 items 4-5"
#: the run's length [s]: the rises take 0.3 s and 0.15 s, the edge balance 1.5 s ([controller] jump_edge_balance_s)
DURATION_S = 8.0
#: "on the edge" / "on the corner": within this of the balance point [deg]
UP_DEG = 1.0
#: the edge balance: |phi| when the spin-up for the corner starts is below this [deg] (edge-lqr's slow pole,
#: -1.64 rad/s, returns wheel 3 to rest while phi decays with it)
EDGE_BALANCE_DEG = 0.25
#: the corner: the tilt stays within UP_DEG from at most this long after its brake [s]
CORNER_SETTLE_S = 1.5
#: the vertex's slide once balanced on it (issue 14's convergence criterion) [m]
SLIP_M = 1e-4


def _first(t, mask, after: float = -math.inf):
    """The first time of ``t`` where ``mask`` holds at or after ``after`` (None: never)."""
    k = np.nonzero(mask & (t >= after))[0]
    return float(t[k[0]]) if len(k) else None


def _fmt(value, digits: int = 3) -> str:
    """A time or a speed for a claim's text ("never" for None)."""
    return "never" if value is None else f"{value:.{digits}f}"


def _brake_onsets(t, brakes):
    """When each brake first acts (None: never)."""
    return [_first(t, np.abs(brakes[:, k]) > 0.0) for k in range(3)]


def _figure(run, contacts):
    tr = run.trajectory
    t = tr.t
    first = conventions.QVEL_LABELS.index("omega_1")
    fig, axes = ex.figure(5, 1, "The jump-up of the Cubli on a floor (Bobrow's Table 1, [brake])", row_height_in=1.9)
    ax = axes[:, 0]
    ax[0].plot(t, np.degrees([tilt_of(q[3:7]) for q in tr.qpos]), label="tilt of the diagonal (vertex)")
    ax[0].plot(t, np.degrees(analytic.phi_of(tr.qpos[:, 3:7].T)), "--", label="phi about the edge")
    ax[0].set_ylabel("angle [deg]")
    for k in range(3):
        ax[1].plot(t, tr.qvel[:, first + k], label=f"omega_{k + 1}")
        ax[2].plot(t, tr.qfrc_applied[:, first + k], label=f"brake {k + 1}")
        ax[3].plot(t, tr.ctrl[:, k], label=f"tau_{k + 1}")
    ax[1].set_ylabel("wheel speed [rad/s]")
    ax[2].set_ylabel("brake torque [N m]")
    ax[3].set_ylabel("motor torque [N m]")
    ax[4].plot(t, contacts.normal, label="normal")
    ax[4].plot(t, contacts.tangential, label="tangential")
    ax[4].set_ylabel("floor force [N]")
    ax[4].set_xlabel("time [s]")
    for a in ax:
        a.legend(loc="upper right", fontsize=7)
    return fig


def run_jump_up() -> ex.Outcome:
    from cubli_mj.mujoco_runs import contacts_along
    from cubli_mj.robots.cubli_contact.plant import BrakeSettings

    run = ex.logged_run(ROBOT_NAME, "jump-up", DURATION_S, controller="jump-up")
    params = ex.base_params(ROBOT_NAME)
    plant = CubliPlant.from_params(params)
    rises = (analytic.Rise.face_to_edge(plant), analytic.Rise.edge_to_corner(plant))
    speeds = crosscheck.jump_speeds(params)
    brake = BrakeSettings.from_params(params)
    tr = run.trajectory
    t = tr.t
    first = conventions.QVEL_LABELS.index("omega_1")
    brakes = tr.qfrc_applied[:, first:first + 3]
    onset = _brake_onsets(t, brakes)
    phi = np.degrees(np.abs(analytic.phi_of(tr.qpos[:, 3:7].T)))
    tilt = np.degrees([tilt_of(q[3:7]) for q in tr.qpos])
    on_edge = _first(t, phi < UP_DEG, after=onset[2] if onset[2] is not None else math.inf)
    corner_brake = onset[0]
    spin_up = _first(t, np.abs(tr.ctrl[:, 0]) > 0.0)  # wheel 1's motor starts the spin-up for the corner
    edge_phi = float(phi[np.searchsorted(t, spin_up)]) if spin_up is not None and on_edge is not None else None
    edge_max = float(phi[(t >= on_edge) & (t <= spin_up)].max()) if edge_phi is not None else None
    on_corner = _first(t, tilt < UP_DEG, after=corner_brake if corner_brake is not None else math.inf)
    outside = np.nonzero(tilt > UP_DEG)[0]
    settled = float(t[outside[-1] + 1]) if len(outside) and outside[-1] + 1 < len(t) else None
    settle_after = settled - corner_brake if settled is not None and corner_brake is not None else None
    braked_at = [float(abs(tr.qvel[np.searchsorted(t, onset[k]) - 1, first + k])) if onset[k] else None
                 for k in range(3)]
    slide = None
    if settled is not None:
        p = tr.qpos[t >= settled, :2]
        slide = float(np.hypot(*(p - p[0]).T).max())
    contacts = contacts_along(run.logged.model, tr.qpos, tr.qvel, tr.ctrl, tr.qfrc_applied)
    no_load = params.motor.no_load_speed
    face, corner = speeds["face to edge"], speeds["edge to corner"]
    soft = 0.5 * (1.0 - params.contact.solimp_d)
    claims = [
        ex.within("the closed form (docs/cubli-contact.md): the wheel speed that lifts Bobrow's cube from a face onto "
                  "its edge (wheel 3, momentum about the edge through an impulsive brake) is below the motor's "
                  "no-load speed", "omega* face to edge [rad/s]", rises[0].closed_form_speed, upper=no_load,
                  seed_value=no_load, if_differs="Bobrow's motor cannot spin wheel 3 fast enough to jump",
                  if_agrees=f"{no_load / rises[0].closed_form_speed:.2f}x margin; a wheel of "
                            f"{rises[0].wheel_inertia_for(no_load):.3g} kg m^2 would need all of 703 rad/s"),
        ex.within("the closed form: from the edge onto the vertex (wheels 1 and 2 in opposite senses, momentum about "
                  "the horizontal axis through O across the edge) each wheel's speed is below the no-load speed",
                  "omega* edge to corner [rad/s]", rises[1].closed_form_speed, upper=no_load, seed_value=no_load,
                  if_differs="Bobrow's motors cannot spin wheels 1 and 2 fast enough to jump",
                  if_agrees=f"{no_load / rises[1].closed_form_speed:.2f}x margin; a wheel of "
                            f"{rises[1].wheel_inertia_for(no_load):.3g} kg m^2 would need all of it"),
        ex.close_to("the contact model's smallest wheel speed that rises face to edge (bisection, pivot held: mu = "
                    f"{crosscheck.JUMP_FRICTION:g}) = the closed form + the brake's gravity impulse G t_bar / I_w",
                    "smallest speed face to edge [rad/s]", face["finite_brake_first_order_rad_s"],
                    face["contact_rad_s"], soft, relative=True,
                    if_agrees=f"closed form {face['closed_form_rad_s']:.1f} + {face['gravity_impulse_rad_s']:.1f} "
                              "rad/s for the brake's duration",
                    if_differs="the contact model does not hand the momentum over as the closed form says"),
        ex.close_to("the same, edge to corner", "smallest speed edge to corner [rad/s]",
                    corner["finite_brake_first_order_rad_s"], corner["contact_rad_s"], soft, relative=True,
                    if_agrees=f"closed form {corner['closed_form_rad_s']:.1f} + "
                              f"{corner['gravity_impulse_rad_s']:.1f} rad/s for the brake's duration",
                    if_differs="the contact model does not hand the momentum over as the closed form says"),
        ex.holds("the jump-up rises from the face onto the edge", f"|phi| < {UP_DEG:g} deg after brake 3", on_edge
                 is not None, if_differs="the brake did not lift the cube onto its edge",
                 evidence=f"brake 3 at {_fmt(onset[2])} s from {_fmt(braked_at[2], 1)} rad/s, on the edge at "
                          f"{_fmt(on_edge)} s"),
        ex.within("it balances on the edge (edge-lqr): |phi| decays on the edge and is small when the spin-up for the "
                  "corner starts ([controller] jump_edge_balance_s after the catch)",
                  "|phi| at the corner's spin-up [deg]", edge_phi, upper=EDGE_BALANCE_DEG,
                  if_differs="the edge controller did not hold the cube on its edge",
                  if_agrees=f"at most {_fmt(edge_max)} deg from reaching the edge to the spin-up at {_fmt(spin_up)} s"),
        ex.holds("it rises from the edge onto the vertex", f"tilt < {UP_DEG:g} deg after brakes 1 and 2",
                 on_corner is not None, if_differs="the brakes did not lift the cube onto its vertex",
                 evidence=f"brakes 1, 2 at {_fmt(corner_brake)} s from {_fmt(braked_at[0], 1)}, "
                          f"{_fmt(braked_at[1], 1)} rad/s, on the vertex at {_fmt(on_corner)} s"),
        ex.within(f"it balances on the vertex (nonlinear, (6.28)) within {CORNER_SETTLE_S:g} s of the corner's brake",
                  f"time from brakes 1 and 2 until the tilt stays < {UP_DEG:g} deg [s]", settle_after,
                  upper=CORNER_SETTLE_S, if_differs="the vertex law did not catch the cube in time"),
        ex.within("once balanced, the vertex stays where it is on the floor (issue 14's 0.1 mm)",
                  "vertex slide after settling [m]", slide, upper=SLIP_M,
                  if_differs="the vertex slides while balancing"),
        ex.within(f"it is still balanced at the end ({DURATION_S:g} s)", "final tilt [deg]",
                  float(tilt[-1]), upper=0.1, if_differs="the cube did not stay up"),
    ]
    details = {
        "closed_form_rad_s": {r.name: r.closed_form_speed for r in rises},
        "wheel_inertia_for_no_load_kg_m2": {r.name: r.wheel_inertia_for(no_load) for r in rises},
        "rate_after_impulsive_brake_rad_s": {r.name: r.rate_after_brake for r in rises},
        "height_gain_m": {r.name: r.height_gain for r in rises},
        "smallest_speeds": speeds,
        "brake": {"max_torque_Nm": brake.max_torque, "engagement_time_s": brake.engagement_time,
                  "stick_time_constant_s": brake.stick_time_constant, "slip_rate_rad_s": brake.slip_rate},
        "brake_onsets_s": onset, "braked_at_rad_s": braked_at, "on_edge_s": on_edge, "on_corner_s": on_corner,
        "corner_spin_up_s": spin_up,
        "settled_s": settled, "max_normal_force_N": float(contacts.normal.max()),
        "max_tangential_force_N": float(contacts.tangential.max()),
        "max_vertex_slip_m": run.summary["max_vertex_slip_m"], "summary": run.summary,
    }
    return ex.Outcome(claims, {"jump-up": _figure(run, contacts)}, [run.logged], details)


EXPERIMENTS = [
    ex.Experiment("cubli-contact-jump-up", ROBOT_NAME, SOURCE,
                  "the jump-up on a floor: face -> edge -> vertex by braking the wheels, against the closed form",
                  run_jump_up),
]
