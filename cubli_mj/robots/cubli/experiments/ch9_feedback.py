"""Bobrow (seed 000) §9.2-9.3: the hardware experiments on wheel-velocity against wheel-angle feedback (Fig. 67)
and the sinusoidal yaw reference (Fig. 68), rerun on the MuJoCo Cubli.

The hardware ran "for nearly 1 minute" with q_r = q_u; the thesis gives no start, so every run is released from
rest at 10 deg, as in §9.1. The real Cubli had imperfections the ideal plant has not: it balanced ~4 deg off q_u
(§9.1, "construction imperfections or sensor misalignment"). Each scenario therefore runs on the nominal plant
(wheel friction on, as on hardware) and with the structure's centre of mass moved so that the true equilibrium is
4 deg off q_u (``structure.com_offset``, from ``conventions.com_offset_for_tilt``), which the controllers do not
know. §9.3 also runs with a little yaw momentum (E8): the one ingredient that makes the wheel-angle law drift.

The figures were lost in the text conversion; the claims are the sentences of §9.2-9.3.
"""

from __future__ import annotations

import numpy as np

from cubli_mj import experiments as ex
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.experiments.ch8 import (
    YAW_RATE,
    run,
    thesis_figure,
    tilt_deg,
    wheel_norm,
    window_max,
    yaw_deg,
)

SOURCE = "Bobrow §9"
DURATION = 60.0
#: the ~4 deg of §9.1 as a centre-of-mass offset of the structure (the controllers keep the nominal plant)
OFFSET_DEG = 4.0
SINE = ("controller.reference=sine_yaw",)
#: "converged at first" and "in the long run": the windows the growth is judged over
MID, LATE = (15.0, 25.0), (50.0, 60.0)


def com_offset(tilt_deg_: float = OFFSET_DEG) -> tuple[str, ...]:
    """The override that moves the Cubli's upright equilibrium ``tilt_deg_`` off q_u."""

    d = conventions.com_offset_for_tilt(ex.base_params("cubli", ()), tilt_deg_)
    return ("structure.com_offset=[" + ", ".join(repr(float(x)) for x in d) + "]",)


def _growth(r, values) -> tuple[float, float]:
    """(max |values| over MID, over LATE): bounded when the second is not much larger than the first."""
    return window_max(r.trajectory, values, *MID), window_max(r.trajectory, values, *LATE)


def _drift(r, values) -> tuple[float, float]:
    """(change of |mean level| from MID to LATE, the oscillation about it: the two windows' standard
    deviations summed). A quantity drifts ("increases in modulus", "diverges") when the change is more than
    three times the oscillation; a linear ramp from the start gives about 6 times."""
    t = r.trajectory.t
    mid, late = (values[(t >= a) & (t <= b)] for a, b in (MID, LATE))
    return float(abs(late.mean()) - abs(mid.mean())), float(mid.std() + late.std())


def _drifts(r, values) -> bool:
    change, spread = _drift(r, values)
    return change > 3.0 * spread


def _stable(r, equilibrium: float) -> bool:
    """Balanced for the whole run: never diverged and, at the end, within 1 deg of its own ``equilibrium`` tilt
    [deg] (0 at q_u, OFFSET_DEG when the centre of mass is moved)."""
    return (not r.trajectory.diverged) and abs(tilt_deg(r.trajectory)[-1] - equilibrium) < 1.0


def wheel_feedback() -> ex.Outcome:
    """§9.2, Fig. 67: (a) wheel-velocity feedback (``nonlinear``), (b) wheel-angle feedback (``nonlinear-angle``)."""
    offset = com_offset()
    vel = run("velocity", "nonlinear", DURATION)
    vel_off = run(f"velocity, CoM offset {OFFSET_DEG:g} deg", "nonlinear", DURATION, offset)
    ang = run("angle", "nonlinear-angle", DURATION)
    ang_off = run(f"angle, CoM offset {OFFSET_DEG:g} deg", "nonlinear-angle", DURATION, offset)
    runs = (vel, vel_off, ang, ang_off)
    equilibrium = {vel.label: 0.0, vel_off.label: OFFSET_DEG, ang.label: 0.0, ang_off.label: OFFSET_DEG}
    w = {r.label: wheel_norm(r.trajectory) for r in runs}
    yaw = {r.label: yaw_deg(r.trajectory) for r in runs}
    tail = {r.label: r.trajectory.t >= DURATION - 10.0 for r in runs}
    turning = {r.label: float(w[r.label][tail[r.label]].min()) for r in (vel, vel_off)}
    stable_text = ", ".join(f"{r.label}: final tilt {tilt_deg(r.trajectory)[-1]:.2f} deg" for r in runs)
    growth = {r.label: {"wheels": _growth(r, w[r.label]), "yaw": _growth(r, yaw[r.label])} for r in runs}
    drift = {r.label: {"wheels": _drift(r, w[r.label]), "yaw": _drift(r, yaw[r.label])} for r in (ang, ang_off)}

    def drift_text(r, what, unit):
        change, spread = drift[r.label][what]
        return f"{r.label}: level change {change:.3g} {unit}, oscillation {spread:.3g} {unit}"

    e8 = ("E8: from rest the vertical angular momentum H_z is zero and stays zero (b = 0; the wheels' torques and "
          "friction are internal, and a centre-of-mass offset adds no vertical torque), so (6.41)'s double root at "
          "zero is not excited; the hardware's drift points at yaw momentum from outside (pivot and floor)")
    claims = [
        ex.holds("§9.2: in both cases the Cubli remained stable for the whole ~1 minute", "balanced for 60 s "
                 "(never past the divergence limit, within 1 deg of its equilibrium at the end), all four runs",
                 all(_stable(r, equilibrium[r.label]) for r in runs), evidence=stable_text,
                 if_differs="a run lost its balance within the minute"),
        ex.holds("§9.2, Fig. 67a: with wheel-velocity feedback the reaction wheels did not stop turning (nominal "
                 "plant)", "min |omega_w| over the last 10 s > 10 rad/s", turning[vel.label] > 10.0,
                 evidence=f"{turning[vel.label]:.3g} rad/s",
                 if_differs="on the nominal plant the true upright is q_r itself: the wheel-velocity term brings "
                            "the wheels down to the Coulomb friction's limit cycle of a few rad/s; only an offset "
                            "between q_r and the true upright leaves them turning (Fig. 64, E7)"),
        ex.holds(f"§9.2, Fig. 67a: ... did not stop turning (equilibrium {OFFSET_DEG:g} deg off q_u, §9.1)",
                 "min |omega_w| over the last 10 s > 10 rad/s", turning[vel_off.label] > 10.0,
                 evidence=f"{turning[vel_off.label]:.4g} rad/s, constant: the Cubli balances at its true upright "
                          "with the wheels holding the attitude term against the wheel-velocity term",
                 if_differs="the offset does not leave the wheels turning"),
        ex.holds("§9.2, Fig. 67a: ... but the yaw angle remained stable", "max |yaw| over the last 30 s < 1 deg, "
                 "both plants",
                 all(window_max(r.trajectory, yaw[r.label], 30.0, DURATION) < 1.0 for r in (vel, vel_off)),
                 evidence=", ".join(f"{r.label}: {window_max(r.trajectory, yaw[r.label], 30.0, DURATION):.2g} deg"
                                    for r in (vel, vel_off)),
                 if_differs="the yaw angle wandered"),
        ex.holds("§9.2, Fig. 67b: with wheel-angle feedback the reaction wheels converged to zero initially",
                 "max |omega_w| over 15-25 s < 5 % of its peak, both plants",
                 all(growth[r.label]["wheels"][0] < 0.05 * w[r.label].max() for r in (ang, ang_off)),
                 evidence=", ".join(f"{r.label}: {growth[r.label]['wheels'][0]:.3g} of {w[r.label].max():.0f} rad/s"
                                    for r in (ang, ang_off)),
                 if_differs="the wheels did not come down"),
        ex.holds("§9.2, Fig. 67b: in the long run the reaction wheels diverged", "mean |omega_w| moves from 15-25 s "
                 "to 50-60 s by more than 3 x its oscillation, on either plant",
                 any(_drifts(r, w[r.label]) for r in (ang, ang_off)),
                 evidence="; ".join(drift_text(r, "wheels", "rad/s") for r in (ang, ang_off)), if_differs=e8),
        ex.holds("§9.2, Fig. 67b: in the long run the yaw angle diverged", "mean |yaw| moves from 15-25 s to "
                 "50-60 s by more than 3 x its oscillation, on either plant",
                 any(_drifts(r, yaw[r.label]) for r in (ang, ang_off)),
                 evidence="; ".join(drift_text(r, "yaw", "deg") for r in (ang, ang_off)), if_differs=e8),
    ]
    fig = thesis_figure("Bobrow Fig. 67: wheel-velocity against wheel-angle feedback, q_r = q_u, 60 s",
                        [("(a) wheel-velocity feedback (nonlinear)", [vel, vel_off]),
                         ("(b) wheel-angle feedback (nonlinear-angle)", [ang, ang_off])])
    return ex.Outcome(claims, {"fig67": fig}, [r.logged for r in runs],
                      {"com_offset_override": offset[0], "min_wheel_speed_last_10_s": turning,
                       "max_mid_late": growth, "drift_change_oscillation": drift,
                       "final_wheel_angles_rad": {r.label: r.trajectory.qpos[-1, 4:] for r in runs}})


def sine_yaw() -> ex.Outcome:
    """§9.3, Fig. 68: wheel-angle feedback (``nonlinear-angle``) tracking the firmware's sinusoidal yaw reference
    (``controller.reference = sine_yaw``: A_traj = 0.05 deg, T_traj = 0.1 s as controllers/cubli/references.py
    reads parameters.h). The same law at q_r = q_u is Fig. 67b (bobrow-9.2-wheel-feedback)."""
    sine = run("sine", "nonlinear-angle", DURATION, SINE)
    sine_off = run(f"sine, CoM offset {OFFSET_DEG:g} deg", "nonlinear-angle", DURATION, SINE + com_offset())
    sine_spun = run(f"sine, yaw rate {YAW_RATE:g} rad/s", "nonlinear-angle", DURATION, SINE,
                    omega=YAW_RATE * conventions.DIAGONAL)
    runs = (sine, sine_off, sine_spun)
    equilibrium = {sine.label: 0.0, sine_off.label: OFFSET_DEG, sine_spun.label: 0.0}
    series = {r.label: {"yaw": yaw_deg(r.trajectory), "wheel_angles": r.trajectory.qpos[:, 4:] @ conventions.DIAGONAL,
                        "wheels": wheel_norm(r.trajectory)} for r in runs}
    drift = {r.label: {k: _drift(r, v) for k, v in series[r.label].items()} for r in runs}
    bound = {r.label: _growth(r, series[r.label]["wheels"]) for r in runs}

    def drifts(r, what):
        return _drifts(r, series[r.label][what])

    def text(rs, what, unit):
        return "; ".join(f"{r.label}: level change {drift[r.label][what][0]:.3g} {unit}, oscillation "
                         f"{drift[r.label][what][1]:.3g} {unit}" for r in rs)

    tail = sine.trajectory.t >= DURATION - 10.0
    speeds = sine.trajectory.qvel[tail, 3:]
    crossings = [int(np.sum(np.diff(np.sign(speeds[:, k])) != 0)) for k in range(3)]
    means = speeds.mean(axis=0)
    e8 = ("E8: from rest H_z = 0 and stays 0, and the zero-mean sinusoid injects none: yaw and wheel angles "
          "oscillate about a constant; the growth the thesis saw needs yaw momentum (the run with a 0.05 rad/s yaw "
          "rate shows it)")
    claims = [
        ex.holds("§9.3, Fig. 68: with the sinusoidal reference the yaw angle still increases in modulus",
                 "mean |yaw| moves from 15-25 s to 50-60 s by more than 3 x its oscillation (nominal or offset "
                 "plant)", drifts(sine, "yaw") or drifts(sine_off, "yaw"),
                 evidence=text((sine, sine_off), "yaw", "deg"),
                 if_differs=e8),
        ex.holds("§9.3, Fig. 68: ... and so do the reaction wheels' angular displacements", "mean |theta_w . d| "
                 "(about the vertical) moves by more than 3 x its oscillation (nominal or offset plant)",
                 drifts(sine, "wheel_angles") or drifts(sine_off, "wheel_angles"),
                 evidence=text((sine, sine_off), "wheel_angles", "rad"), if_differs=e8),
        ex.holds("§9.3, Fig. 68 with yaw momentum (a 0.05 rad/s yaw rate at the start, not the thesis's stated "
                 "start): yaw and wheel angles increase in modulus", "both drift by more than 3 x their oscillation",
                 drifts(sine_spun, "yaw") and drifts(sine_spun, "wheel_angles"),
                 evidence=text((sine_spun,), "yaw", "deg") + "; " + text((sine_spun,), "wheel_angles", "rad"),
                 if_differs="the yaw momentum does not make the angles ramp under the sinusoid"),
        ex.not_comparable("§9.3, Fig. 68: the reaction wheels' angular velocities stay bounded (the sinusoid "
                          "mitigates the growth of Fig. 67b)", "max |omega_w| over 15-25 s and 50-60 s, each run "
                          "[rad/s]", None, {label: [mid, late] for label, (mid, late) in bound.items()},
                          "nothing grows here with or without the sinusoid: from rest H_z = 0 and the wheel-angle "
                          "law does not drift (bobrow-9.2-wheel-feedback, E8), and with yaw momentum the wheels "
                          "settle at the yaw ramp's constant speed, sinusoid or not (bobrow-fig65); so bounded "
                          "wheels under the sinusoid cannot show that it mitigates a growth"),
        ex.holds("§9.3: the Cubli stays stable, not led to the inclination instability", "balanced for 60 s, "
                 "every run", all(_stable(r, equilibrium[r.label]) for r in runs),
                 evidence=", ".join(f"{r.label}: final tilt {tilt_deg(r.trajectory)[-1]:.2f} deg" for r in runs),
                 if_differs="a run fell within the minute"),
        ex.holds("§9.3: in practice the wheel velocities oscillate above and below zero", "each wheel changes sign "
                 "> 10 times in the last 10 s and its mean is under a tenth of its peak (nominal plant)",
                 min(crossings) > 10 and bool(np.all(np.abs(means) < 0.1 * np.abs(speeds).max(axis=0))),
                 evidence=f"sign changes {crossings}, means {np.round(means, 3).tolist()} rad/s, peaks "
                          f"{np.round(np.abs(speeds).max(axis=0), 2).tolist()} rad/s",
                 if_differs="the wheels do not change direction"),
    ]
    fig = thesis_figure("Bobrow Fig. 68: sinusoidal yaw reference, wheel-angle feedback (nonlinear-angle)",
                        [("first 5 s", list(runs)), ("60 s", list(runs))], [5.0, None])
    return ex.Outcome(claims, {"fig68": fig}, [r.logged for r in runs],
                      {"drift_change_oscillation": drift, "wheel_speed_max_mid_late": bound,
                       "wheel_sign_changes_last_10_s": crossings, "wheel_mean_last_10_s_rad_s": means,
                       "sine_amplitude_rad": sine.params.controller.sine_yaw_amplitude,
                       "sine_period_s": sine.params.controller.sine_yaw_period})


EXPERIMENTS = [
    ex.Experiment("bobrow-9.2-wheel-feedback", "cubli", f"{SOURCE}.2, Fig. 67", "wheel-velocity against "
                  "wheel-angle feedback over 60 s", wheel_feedback),
    ex.Experiment("bobrow-9.3-sine-yaw", "cubli", f"{SOURCE}.3, Fig. 68", "the sinusoidal yaw reference with "
                  "wheel-angle feedback", sine_yaw),
]
