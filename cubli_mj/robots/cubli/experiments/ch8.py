"""Bobrow (seed 000) Ch. 8: the controller simulations of Figs. 63-65, on the MuJoCo Cubli behind the motor
limits (controllers in the 1 kHz control callback, as ``cubli-mj simulate`` runs them).

The thesis's Simulink model (Fig. 62) uses zeta = sqrt(2)/2, omega_n = omega_n0, alpha = 0.2; so do we (with the
exact gain model of E1). Its figures were lost in the text conversion: the claims are the sentences of §8.1-8.3.
The runs start at rest tilted 10 deg from upright (q_ne of (4.139), the thesis's nearly-upright attitude),
except the 4 deg run of Fig. 64 (at its own q_ne) and the yaw-momentum run of Fig. 65 (with a yaw rate).

* Fig. 63 (§8.1), ``nonlinear-attitude`` (no wheel feedback): (a) q_r = q_u, (b) q_r = q_ne.
* Fig. 64 (§8.2), ``nonlinear`` (wheel-velocity feedback, q_r = q_ne): (a) short, (b) long.
* Fig. 65 (§8.3), ``nonlinear-angle`` (wheel-velocity and angle feedback, q_r = q_u): (a) first seconds, (b) 60 s.

The helpers here (runs, the yaw angle, the thesis-like figure) are shared with :mod:`.ch9_feedback`.
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import experiments as ex
from cubli_mj import quaternion as quat
from cubli_mj.controllers.cubli import make_gains
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.plant import CubliPlant

SOURCE = "Bobrow Ch. 8"
START_TILT_DEG = 10.0
Q_NE = ("controller.reference=q_ne",)
#: the motors' speed limit lifted (the torque limit kept), to see what the law does without it
NO_SPEED_LIMIT = ("motor.no_load_speed=1e6",)
#: the Simulink model cancels every nonlinearity (§8), wheel friction included: friction off is its plant
NO_FRICTION = ("friction.enabled=false",)
#: the yaw rate [rad/s] about the vertical that gives the Cubli yaw momentum H_z (E8; Fig. 65b's drift)
YAW_RATE = 0.05


def tilt_deg(traj) -> np.ndarray:
    """The inclination [deg]: the angle between the body diagonal and the vertical (conventions.tilt_of, for all
    samples at once)."""
    return quaternion_tilt_deg(traj.qpos)


def quaternion_tilt_deg(q) -> np.ndarray:
    """:func:`tilt_deg` of attitudes ``q`` (rows w, x, y, z, ...; extra columns ignored)."""
    w, x, y, z = np.asarray(q)[:, :4].T
    up_z = (2.0 * (x * z - w * y) + 2.0 * (y * z + w * x) + 1.0 - 2.0 * (x * x + y * y)) / math.sqrt(3.0)
    return np.degrees(np.arccos(np.clip(up_z, -1.0, 1.0)))


def yaw_deg(traj) -> np.ndarray:
    """The yaw angle [deg]: the component about the vertical at q_u (the body diagonal) of the body-frame
    rotation vector log(q_u^-1 q) (quat.log_body, for all samples at once)."""
    e = quat.multiply(quat.conjugate(conventions.q_upright()), traj.qpos[:, :4])
    e = e * np.where(e[:, :1] < 0.0, -1.0, 1.0)  # the shortest rotation
    s = np.linalg.norm(e[:, 1:], axis=1)
    scale = np.where(s > 1e-300, 2.0 * np.arctan2(s, e[:, 0]) / np.maximum(s, 1e-300), 2.0)
    return np.degrees(scale * (e[:, 1:] @ conventions.DIAGONAL))


def wheel_norm(traj) -> np.ndarray:
    return np.linalg.norm(traj.qvel[:, 3:], axis=1)


def window_max(traj, values, t0: float, t1: float) -> float:
    return float(np.max(np.abs(values[(traj.t >= t0) & (traj.t <= t1)])))


def panels(params, traj) -> dict:
    """The thesis's plot panels (Figs. 63-69): inclination, yaw, body rates, wheel speeds, torques."""
    w, tau = traj.qvel, traj.ctrl
    return {
        "inclination [deg]": {"tilt": tilt_deg(traj)},
        "yaw [deg]": {"yaw": yaw_deg(traj)},
        "body rates [rad/s]": {f"omega_{a}": w[:, k] for k, a in enumerate("xyz")},
        "wheel speeds [rad/s]": {f"omega_w{k + 1}": w[:, 3 + k] for k in range(3)},
        "motor torques [N m]": {f"tau_{k + 1}": tau[:, k] for k in range(3)},
    }


def run(label: str, controller: str | None, duration: float, overrides=(), *, tilt=START_TILT_DEG,
        omega=(0.0, 0.0, 0.0), disturbances=None, params=None, controller_object=None) -> ex.SimRun:
    """One simulation from rest at ``tilt`` deg (q_ne (4.139)), optionally with a body rate ``omega``; a
    controller object (``controller_object``, on ``params``) may stand for the named controller."""
    return ex.logged_run("cubli", label, duration, controller=controller, state=conventions.initial_state(tilt, omega),
                       overrides=overrides, disturbances=disturbances, series=panels, params=params,
                       controller_object=controller_object)


def attitude_error_deg(traj, q_ref) -> np.ndarray:
    """The angle [deg] between each sample's attitude and the fixed attitude ``q_ref``."""
    return np.degrees([quat.angle_between(q, q_ref) for q in traj.qpos[:, :4]])


def thesis_figure(title: str, columns, t_max=None):
    """A thesis-like figure: one column per (a)/(b) panel, rows inclination, yaw, body rates, wheel speeds and
    torques. ``columns`` = [(caption, [runs])]; ``t_max`` = per-column time range (None: the whole run). One
    colour per run (named in the top row's legend), one line style per axis / wheel (solid 1 or x, dashed 2 or y,
    dotted 3 or z)."""
    from matplotlib.lines import Line2D

    fig, axes = ex.figure(5, len(columns), title, width_in=5.0 * len(columns), row_height_in=1.9)
    t_max = t_max or [None] * len(columns)
    styles = ("-", "--", ":")
    colour = {}  # one colour per run label, the same in every column
    for _, runs in columns:
        for r in runs:
            colour.setdefault(r.label, f"C{len(colour)}")
    for col, ((caption, runs), t_end) in enumerate(zip(columns, t_max)):
        for r in runs:
            t = r.trajectory.t
            keep = t <= (t_end if t_end is not None else t[-1])
            for row, series in enumerate(r.logged.series.values()):
                for name, values, style in zip(series, series.values(), styles):
                    axes[row, col].plot(t[keep], values[keep], style, color=colour[r.label], linewidth=1.0,
                                        label=r.label if row < 2 else None)
        axes[0, col].set_title(caption, fontsize="small")
        axes[0, col].legend(fontsize="x-small", loc="upper right")
        for row, name in enumerate(("inclination [deg]", "yaw [deg]", "body rates [rad/s]", "wheel speeds [rad/s]",
                                    "torques [N m]")):
            axes[row, col].set_ylabel(name, fontsize="small")
            if row >= 2:
                keys = ("x", "y", "z") if row == 2 else ("1", "2", "3")
                axes[row, col].legend([Line2D([], [], color="0.3", linestyle=st) for st in styles], keys,
                                      fontsize="x-small", loc="upper right", ncol=3)
        axes[-1, col].set_xlabel("time [s]")
    return fig


def hold_lost_time(params) -> tuple[float, float]:
    """(per-wheel torque [N m], time [s]) for which the attitude-only law can hold q_ne: holding the tilt needs
    m_c g |r_c| sin(phi) about e_u, i.e. that over sqrt(2) on wheels 1 and 2, at a constant acceleration, until
    the motor envelope tau_max (1 - w / w_nl) falls below it (E7)."""
    P = CubliPlant.from_params(params)
    per_wheel = P.gravity_stiffness * math.sin(math.radians(params.controller.reference_tilt_deg)) / math.sqrt(2)
    w_lost = params.motor.no_load_speed * (1.0 - per_wheel / params.motor.torque_limit)
    return per_wheel, w_lost * P.I_w / per_wheel


def offset_for_hold_time(params, seconds: float) -> float:
    """The q_ne offset [deg] at which the attitude-only law would hold for ``seconds`` (inverse of
    :func:`hold_lost_time`): tau = w_nl I_w / (T + w_nl I_w / tau_max)."""
    P = CubliPlant.from_params(params)
    m = params.motor
    per_wheel = m.no_load_speed * P.I_w / (seconds + m.no_load_speed * P.I_w / m.torque_limit)
    return math.degrees(math.asin(per_wheel * math.sqrt(2) / P.gravity_stiffness))


def steady_wheel_speed(params, offset_deg: float) -> float:
    """|omega_w| [rad/s] at which the velocity-feedback law's attitude term and wheel term balance at a q_r that
    is ``offset_deg`` off the true upright: u = 0 in (6.28), 2 k_p tan(phi/2) = k_dw |omega_w| (E7)."""
    g = make_gains(params, "velocity")
    return 2.0 * g.kp * math.tan(math.radians(offset_deg) / 2.0) / g.kdw


def fig63() -> ex.Outcome:
    """§8.1: the attitude-only law, q_r = q_u then q_ne (10 deg off)."""
    a = run("q_r = q_u", "nonlinear-attitude", 5.0)
    b = run("q_r = q_ne", "nonlinear-attitude", 5.0, Q_NE)
    tilt_a = tilt_deg(a.trajectory)
    q_ne = conventions.q_tilted(math.radians(START_TILT_DEG))
    err_b = attitude_error_deg(b.trajectory, q_ne)
    off = np.nonzero(err_b > 1.0)[0]
    t_lost = float(b.trajectory.t[off[0]]) if len(off) else None  # when it leaves q_ne by more than 1 deg
    per_wheel, t_predicted = hold_lost_time(b.params)
    P = CubliPlant.from_params(b.params)
    held = b.trajectory.t < 0.9 * t_predicted
    accel = float(np.polyfit(b.trajectory.t[held], b.trajectory.qvel[held, 4], 1)[0])
    claims = [
        ex.holds("Fig. 63a (§8.1): with q_r = q_u the Cubli is controlled even without the reaction wheels' "
                 "feedback", "balanced after 5 s (tilt < 0.1 deg)",
                 (not a.trajectory.diverged) and tilt_a[-1] < 0.1,
                 evidence=f"final tilt {tilt_a[-1]:.2g} deg; wheels left at {wheel_norm(a.trajectory)[-1]:.1f} rad/s "
                          "(nothing brings them back)",
                 if_differs="the attitude-only law does not balance the ideal plant"),
        ex.holds("Fig. 63b (§8.1): with q_r = q_ne the motors at first hold the Cubli at the wrong attitude",
                 "held within 0.05 deg of q_ne until 0.9 x the predicted loss", bool(err_b[held].max() < 0.05),
                 evidence=f"max error {err_b[held].max():.3g} deg before {0.9 * t_predicted:.2f} s",
                 if_differs="the law does not hold q_ne at all"),
        ex.holds("Fig. 63b (§8.1): holding q_ne the wheels are constantly accelerating (torque = inertia x "
                 "acceleration)", "wheel 2's acceleration while held is within 2 % of the gravity torque over I_w, "
                 "m_c g |r_c| sin(10 deg) / (sqrt(2) I_w) (E7)", abs(accel / (per_wheel / P.I_w) - 1.0) < 0.02,
                 evidence=f"{accel:.1f} rad/s^2 (line fit while held) against {per_wheel / P.I_w:.1f}",
                 if_differs="the wheels do not absorb the gravity torque at a constant rate"),
        ex.close_to("Fig. 63b (§8.1): the wheels saturate and the system loses its controllability at around 5.5 s",
                    "time the attitude leaves q_ne by 1 deg [s]", 5.5, t_lost, 0.5,
                    if_differs=f"E7: the motors' speed-torque line stops delivering the {per_wheel:.3f} N m per "
                               f"wheel at {t_predicted:.2f} s; 5.5 s would need a q_ne offset of "
                               f"{offset_for_hold_time(b.params, 5.5):.2f} deg, not 10 deg (0.5 s: 'around', "
                               "read off a figure)"),
    ]
    fig = thesis_figure("Bobrow Fig. 63: without reaction-wheel feedback (nonlinear-attitude)",
                        [("(a) q_r = q_u", [a]), ("(b) q_r = q_ne (10 deg)", [b])])
    return ex.Outcome(claims, {"fig63": fig}, [a.logged, b.logged],
                      {"t_lost_s": t_lost, "t_lost_predicted_s": t_predicted, "per_wheel_torque_Nm": per_wheel,
                       "offset_for_5.5_s_deg": offset_for_hold_time(b.params, 5.5),
                       "wheel_accel_rad_s2": accel, "fig63a_final_tilt_deg": float(tilt_a[-1]),
                       "fig63a_final_wheel_speed_rad_s": float(wheel_norm(a.trajectory)[-1])})


def fig64() -> ex.Outcome:
    """§8.2: wheel-velocity feedback with q_r = q_ne: the 10 deg of the thesis behind the real motors and with
    their speed limit lifted, and the 4 deg misalignment of §9.1 behind the real motors."""
    real = run("q_ne 10 deg", "nonlinear", 5.0, Q_NE)
    free = run("q_ne 10 deg, no speed limit", "nonlinear", 20.0, Q_NE + NO_SPEED_LIMIT)
    four = run("q_ne 4 deg", "nonlinear", 15.0, Q_NE + ("controller.reference_tilt_deg=4",), tilt=4.0)
    w_free, w_four = wheel_norm(free.trajectory), wheel_norm(four.trajectory)
    w10, w4 = steady_wheel_speed(free.params, 10.0), steady_wheel_speed(four.params, 4.0)

    def last_2s(r, w):  # relative change of |omega_w| over the last 2 s
        return float(abs(w[-1] - w[r.trajectory.t >= r.trajectory.t[-1] - 2.0][0]) / w[-1])

    yaw_free, yaw_four = yaw_deg(free.trajectory), yaw_deg(four.trajectory)
    tilt_free, tilt_four = tilt_deg(free.trajectory), tilt_deg(four.trajectory)
    real_why = real.trajectory.divergence_reason or f"final tilt {real.summary['final_tilt_deg']:.3g} deg"
    claims = [
        ex.holds("Fig. 64a (§8.2): with the wheel velocities fed back the controller leads the Cubli from q_r = "
                 "q_ne (10 deg) to the true upright by itself", "at upright after 5 s behind the real motors",
                 (not real.trajectory.diverged) and real.summary["final_tilt_deg"] < 0.1,
                 evidence=f"{real_why}; peak |omega_w| {real.summary['max_abs_wheel_speed_rad_s']:.0f} rad/s",
                 if_differs=f"E7: at the true upright the law needs |omega_w| = {w10:.0f} rad/s "
                            f"({w10 / math.sqrt(2):.0f} on each of wheels 1 and 2), above the {real.params.motor.no_load_speed:.0f} rad/s "
                            "no-load speed: the motors lose their torque on the way and the Cubli falls"),
        ex.holds("Fig. 64a (§8.2): ... the same with the motors' speed limit lifted (the thesis's Simulink model "
                 "may have none)", "at upright after 20 s, speed limit lifted",
                 (not free.trajectory.diverged) and tilt_free[-1] < 0.01,
                 evidence=f"final tilt {tilt_free[-1]:.3g} deg", if_differs="the law does not find the true upright"),
        ex.holds("Fig. 64b (§8.2): inclination and yaw at zero, the reaction wheels rotating at a constant speed",
                 "tilt < 0.01 deg, |yaw| < 0.01 deg, |omega_w| changing < 0.1 % over the last 2 s (speed limit "
                 "lifted)", tilt_free[-1] < 0.01 and abs(yaw_free[-1]) < 0.01 and last_2s(free, w_free) < 1e-3,
                 evidence=f"tilt {tilt_free[-1]:.2g} deg, yaw {yaw_free[-1]:.2g} deg, |omega_w| = {w_free[-1]:.1f} "
                          f"rad/s (u = 0 balance {w10:.1f}), change {last_2s(free, w_free):.1e}",
                 if_differs="the wheels do not settle at a constant speed"),
        ex.holds("Fig. 64b (§8.2) at the 4 deg misalignment the real Cubli had (§9.1): upright, yaw zero, wheels "
                 "at a constant speed, behind the real motors",
                 "tilt < 0.01 deg, |yaw| < 0.01 deg, |omega_w| changing < 0.1 % over the last 2 s",
                 (not four.trajectory.diverged) and tilt_four[-1] < 0.01 and abs(yaw_four[-1]) < 0.01
                 and last_2s(four, w_four) < 1e-3,
                 evidence=f"tilt {tilt_four[-1]:.2g} deg, yaw {yaw_four[-1]:.2g} deg, |omega_w| = {w_four[-1]:.1f} "
                          f"rad/s (u = 0 balance {w4:.1f}), change {last_2s(four, w_four):.1e}",
                 if_differs="at 4 deg the wheels do not settle either"),
    ]
    fig = thesis_figure("Bobrow Fig. 64: reaction-wheel velocity feedback (nonlinear), q_r = q_ne",
                        [("(a) first 5 s", [real, free, four]), ("(b) longer period", [free, four])], [5.0, None])
    return ex.Outcome(claims, {"fig64": fig}, [real.logged, free.logged, four.logged],
                      {"steady_wheel_speed_10deg_rad_s": w10, "steady_wheel_speed_4deg_rad_s": w4,
                       "final_wheel_speed_10deg_no_limit_rad_s": float(w_free[-1]),
                       "final_wheel_speed_4deg_rad_s": float(w_four[-1]),
                       "real_motors_10deg_diverged": real.trajectory.diverged,
                       "real_motors_10deg_reason": real.trajectory.divergence_reason})


def yaw_momentum_rates(params, sim: ex.SimRun) -> tuple[float, float, float]:
    """(H_z [N m s], yaw rate [rad/s], diagonal wheel-angle rate [rad/s]) of the wheel-angle law's drift (E8):
    u = 0 on the yaw axis with H_z = (I_spin + I_w) psi_dot + I_w omega_wd conserved."""
    from cubli_mj.mujoco_runs import to_gyrostat_state
    from cubli_mj.robots.cubli.analytic import CubliAnalytic

    P = CubliPlant.from_params(params)
    traj = sim.trajectory
    H_z = float(CubliAnalytic(P).momentum_vertical(to_gyrostat_state(traj.qpos[0], traj.qvel[0])))
    g = make_gains(params, "angle")
    yaw_rate = H_z / (P.I_spin + P.I_w - P.I_w * g.kp / g.kpw)
    return H_z, yaw_rate, -g.kp * yaw_rate / g.kpw


def fig65() -> ex.Outcome:
    """§8.3: wheel-angle feedback over 60 s from a pure tilt (friction off, the Simulink plant; and on), and
    with a little yaw momentum (E8)."""
    ideal = run("pure tilt", "nonlinear-angle", 60.0, NO_FRICTION)
    rough = run("pure tilt, wheel friction", "nonlinear-angle", 60.0)
    spun = run(f"yaw rate {YAW_RATE:g} rad/s", "nonlinear-angle", 60.0, NO_FRICTION,
               omega=YAW_RATE * conventions.DIAGONAL)
    w_ideal, w_rough, w_spun = (wheel_norm(r.trajectory) for r in (ideal, rough, spun))
    peak = float(w_ideal.max())

    def mid(r, w):  # after the convergence of Fig. 65a
        return window_max(r.trajectory, w, 15.0, 25.0)

    def late(r, w):  # the end of Fig. 65b
        return window_max(r.trajectory, w, 50.0, 60.0)

    yaw_ideal, yaw_rough, yaw_spun = (yaw_deg(r.trajectory) for r in (ideal, rough, spun))
    H_z, yaw_rate, wheel_rate = yaw_momentum_rates(spun.params, spun)
    t = spun.trajectory.t
    tail = t >= 30.0
    yaw_rate_meas = float(np.polyfit(t[tail], np.radians(yaw_spun[tail]), 1)[0])
    wheel_rate_meas = float(np.polyfit(t[tail], spun.trajectory.qpos[tail, 4:] @ conventions.DIAGONAL, 1)[0])
    claims = [
        ex.holds("Fig. 65a (§8.3): with their angles fed back the wheel velocities converge to zero",
                 "max |omega_w| over 15-25 s < 1 % of its peak (friction off)", mid(ideal, w_ideal) < 0.01 * peak,
                 evidence=f"{mid(ideal, w_ideal):.2g} rad/s against a peak of {peak:.1f}; with the wheel friction "
                          f"{mid(rough, w_rough):.2g} rad/s (a Coulomb limit cycle)",
                 if_differs="the wheels do not converge"),
        ex.holds("Fig. 65b (§8.3): over time the wheel velocities begin to increase", "max |omega_w| over 50-60 s "
                 "> 2 x over 15-25 s, from a pure tilt (friction off)", late(ideal, w_ideal) > 2 * mid(ideal, w_ideal),
                 evidence=f"{late(ideal, w_ideal):.2g} vs {mid(ideal, w_ideal):.2g} rad/s; with the wheel friction "
                          f"{late(rough, w_rough):.2g} vs {mid(rough, w_rough):.2g} rad/s",
                 if_differs="E8: from a pure tilt the vertical momentum H_z is zero and stays zero (b = 0), and the "
                            "double root at zero of (6.41)'s yaw factor is not excited: nothing drifts"),
        ex.holds("Fig. 65b (§8.3): the yaw angle does not remain at zero", "|yaw| at 60 s > 0.5 deg, pure tilt "
                 "(friction off)", abs(yaw_ideal[-1]) > 0.5,
                 evidence=f"yaw {yaw_ideal[-1]:.2g} deg; with the wheel friction {yaw_rough[-1]:.2g} deg "
                          f"(max {np.abs(yaw_rough).max():.2g})", if_differs="E8, as above"),
        ex.close_to(f"Fig. 65b (§8.3) once the Cubli has yaw momentum (a yaw rate of {YAW_RATE:g} rad/s at the "
                    "start, not the thesis's stated start): the yaw angle does not remain at zero, it ramps at "
                    "E8's rate psi_dot = H_z / (I_spin + I_w - I_w k_p / k_pw)",
                    "yaw rate, least-squares slope over 30-60 s [rad/s]", yaw_rate, yaw_rate_meas, 0.01,
                    relative=True,
                    if_agrees=f"H_z = {H_z:.3g} N m s; the yaw reaches {yaw_spun[-1]:.3g} deg at 60 s. "
                              "Tolerance 1 %: "
                              "E8's rate is the linearized yaw dynamics at q_u, and the tilt transient has decayed "
                              "(to < 1e-3 of the wheels' peak) before 30 s, so only the slope fit's residue is left",
                    if_differs="the yaw momentum does not make the yaw ramp at E8's rate"),
        ex.holds("Fig. 65b (§8.3) with that yaw momentum: the wheel velocities, converged at first, grow again",
                 "max |omega_w| over 50-60 s > 2 x over 15-25 s", late(spun, w_spun) > 2 * mid(spun, w_spun),
                 evidence=f"{late(spun, w_spun):.3g} vs {mid(spun, w_spun):.3g} rad/s; the wheel angles ramp at "
                          f"{wheel_rate_meas:.4g} rad/s (E8: {wheel_rate:.4g})",
                 if_differs="with H_z != 0 the wheels settle at the constant speed of the yaw ramp, "
                            f"{abs(wheel_rate):.3g} rad/s in norm: they neither return to zero nor "
                            "grow without bound (E8)"),
    ]
    fig = thesis_figure("Bobrow Fig. 65: reaction-wheel velocity and angle feedback (nonlinear-angle), q_r = q_u",
                        [("(a) first 5 s", [ideal, rough, spun]), ("(b) 60 s", [ideal, rough, spun])], [5.0, None])
    return ex.Outcome(claims, {"fig65": fig}, [ideal.logged, rough.logged, spun.logged],
                      {"peak_wheel_speed_rad_s": peak,
                       "max_wheel_speed_15_25_s": {"ideal": mid(ideal, w_ideal), "friction": mid(rough, w_rough),
                                                   "yaw_momentum": mid(spun, w_spun)},
                       "max_wheel_speed_50_60_s": {"ideal": late(ideal, w_ideal), "friction": late(rough, w_rough),
                                                   "yaw_momentum": late(spun, w_spun)},
                       "final_yaw_deg": {"ideal": float(yaw_ideal[-1]), "friction": float(yaw_rough[-1]),
                                         "yaw_momentum": float(yaw_spun[-1])},
                       "H_z_Nms": H_z, "yaw_rate_predicted": yaw_rate, "yaw_rate_measured": yaw_rate_meas,
                       "wheel_angle_rate_predicted": wheel_rate, "wheel_angle_rate_measured": wheel_rate_meas})


EXPERIMENTS = [
    ex.Experiment("bobrow-fig63", "cubli", f"{SOURCE}, §8.1, Fig. 63", "without reaction-wheel feedback: q_r = q_u "
                  "and q_r = q_ne", fig63),
    ex.Experiment("bobrow-fig64", "cubli", f"{SOURCE}, §8.2, Fig. 64", "wheel-velocity feedback finds the true "
                  "upright from q_r = q_ne", fig64),
    ex.Experiment("bobrow-fig65", "cubli", f"{SOURCE}, §8.3, Fig. 65", "wheel-angle feedback over 60 s", fig65),
]
