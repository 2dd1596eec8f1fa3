"""Bobrow Ch. 9 (seed 000), §9.1 and §9.4: disturbance rejection, and the linear against the nonlinear
controller, reproduced on the MuJoCo Cubli.

The hardware ran the firmware's gains (Ch. 9: zeta = sqrt(2)/2, omega_n = omega_n0, alpha = 0.2 as the numbers of
``parameters.h``), which ``controller.gain_model = "thesis"`` reproduces: they carry the doubled gravity stiffness
of erratum E1, so on the true plant their poles are not where (6.35) puts them. Since these are hardware results,
the thesis gains are the ones the experiments are judged with; the "exact" design (our default) is run alongside
where it changes the answer.

* ``bobrow-9.1-disturbance-rejection`` (Fig. 66): released 10 deg off upright, an inclination push at 4.7 s and
  a yaw push at 7.3 s; then the ~4 deg equilibrium offset, both as a centre-of-mass offset (``[structure]
  com_offset``, the "construction imperfections") and as a 4 deg attitude-sensor misalignment (the "sensor
  misalignment"), with wheel-velocity feedback (6.28) and with wheel-angle feedback (6.37), which the §9.1 text
  names ("the reaction wheels angular displacements and velocities are also being feed-backed").
* ``bobrow-9.4-linear-vs-nonlinear`` (Fig. 69): 0.2 N m for 0.2 s added to motors 1 and 2 at 1 s, the linear
  regulator (6.22) (``linear``, the firmware's ``linear_regulator``) against the nonlinear one (``nonlinear``).
* ``bobrow-9.4-threshold-sweep``: the torque of that disturbance swept and narrowed down (on the fleet engine:
  each grid and each narrowing round is one fleet of runs), per controller and gain model, for the critical
  value beyond which the Cubli no longer recovers.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from cubli_mj import experiments as ex
from cubli_mj import quaternion as quat
from cubli_mj import run as run_module
from cubli_mj.disturbances import Disturbances, MotorOffset, Push, SensorOffset
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.experiments.ch8 import panels, quaternion_tilt_deg, tilt_deg, yaw_deg

SOURCE = "Bobrow §9"
THESIS_GAINS = ("controller.gain_model=thesis",)
EXACT_GAINS = ("controller.gain_model=exact",)
#: 9.1 "released around 10 deg from its equilibrium position"
RELEASE_TILT_DEG = 10.0
#: the pushes' times (9.1); their sizes are not in the text: ASSUMED taps of 0.1 s, 0.3 N m about the world x axis
#: (horizontal: a few degrees of tilt) and 0.1 N m about the world vertical (a few degrees of yaw)
PUSH_TIMES_S = (4.7, 7.3)
PUSH_DURATION_S = 0.1
INCLINATION_PUSH_NM = (0.3, 0.0, 0.0)
YAW_PUSH_NM = (0.0, 0.0, 0.1)
#: 9.1 "did not stabilize at 0 deg inclination angle but around 4 deg"
OFFSET_DEG = 4.0
#: 9.1 "saturating the actuators, which would happen for torques above 0.5 N.m" (models/cubli.toml torque_limit)
TORQUE_LIMIT_NM = 0.5
#: "decayed to zero" / "rejected" on a plot: within 2 % of the curve's peak (the usual settling band)
BAND = 0.02
#: "quickly": the scale 9.1 itself gives, "stabilized in less than 1 second" after the 10 deg release
QUICK_S = 1.0
#: 9.4 "a constant torque of 0.2 N.m for 0.2 seconds on the x and y motors", "applied at 1 second"
MOTOR_DISTURBANCE = dict(torque_Nm=0.2, t_start_s=1.0, duration_s=0.2)
#: 9.4 "small disturbances, not shown": ASSUMED a tenth of the shown one
SMALL_TORQUE_NM = 0.02
#: 9.4 "the linear controller did not [recover] ... this only occurs for large disturbances, where the Cubli leaves
#: its equilibrium position": recovered = not fallen (past the divergence tilt, 45 deg) within RECOVERY_TIME_S of the
#: disturbance's start. A run that does not fall returns (every closed loop here is stable at q_u), only at its
#: own pace: how fast is reported as the 2 % settling time of the tilt, not judged. The failing runs fall well
#: inside the 5 s (details: fall_time_s)
RECOVERY_TIME_S = 5.0
SWEEP_TORQUES_NM = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2)
#: the threshold's k-section: 2 rounds of 7 torques narrow a grid step of 0.1 N m to 1.6 mN m
SECTION_ROUNDS, SECTION_POINTS = 2, 7




def _params(gains, extra=None):

    params = ex.base_params("cubli", gains)
    return params.with_overrides(extra) if extra else params


def settling_time(t, x) -> float | None:
    """The one settling time of this module: :func:`cubli_mj.run.settling_time` of ``|x|`` (``x`` (N,), or (N, k)
    with the norm over each row) in the band ``BAND`` x its peak: the earliest time after which it stays within
    2 % of its peak; None if it ends outside."""
    x = np.abs(x) if np.ndim(x) == 1 else np.linalg.norm(x, axis=1)
    return run_module.settling_time(t, x, BAND * float(x.max()))


def pole_ratio(params, controller: str = "nonlinear") -> dict:
    """The closed loop's poles at q_u (cubli_mj.robots.cubli.crosscheck.closed_loop_poles, MuJoCo's A + B K): the
    slowest tilt pole pair's real part, the slowest nonzero real (wheel) pole, their ratio, and the same of the
    designed poles (6.35) (-zeta omega_n and -alpha zeta omega_n: ratio 1 / alpha)."""
    from cubli_mj.robots.cubli.crosscheck import closed_loop_poles

    eig, designed = closed_loop_poles(params, controller)
    tilt = max(float(e.real) for e in eig if abs(e.imag) > 1e-6)
    wheel = max(float(e.real) for e in eig if abs(e.imag) <= 1e-6 and abs(e) > 1e-4)
    d_tilt, d_wheel = designed[0].real, designed[-1].real
    return {"tilt_re": tilt, "wheel_re": wheel, "ratio": tilt / wheel, "designed_tilt_re": d_tilt,
            "designed_wheel_re": d_wheel, "designed_ratio": d_tilt / d_wheel,
            "poles": sorted(eig, key=lambda e: (e.real, e.imag))}


def _lean(traj, t0: float) -> np.ndarray:
    """The signed lean [deg] along the direction of the largest tilt change after ``t0``: the horizontal
    displacement of the body diagonal (world frame) from its position at ``t0``, projected on that direction; a
    negative value is a swing to the other side."""
    k0 = int(np.searchsorted(traj.t, t0))
    d = np.array([quat.rotate(q[:4], conventions.DIAGONAL)[:2] for q in traj.qpos]) - \
        quat.rotate(traj.qpos[k0, :4], conventions.DIAGONAL)[:2]
    after = np.arange(len(d)) >= k0
    far = int(np.argmax(np.where(after, np.linalg.norm(d, axis=1), -1.0)))
    if not np.linalg.norm(d[far]) > 0.0:  # no motion after t0
        return np.zeros(len(d))
    u = d[far] / np.linalg.norm(d[far])
    return np.degrees(np.arcsin(np.clip(d @ u, -1.0, 1.0)))


def _overshoot(x) -> float:
    """The largest excursion opposite to the peak of ``x``, after the peak, as a fraction of the peak."""
    k = int(np.argmax(np.abs(x)))
    if x[k] == 0.0:
        return 0.0
    return float(max(0.0, -np.min(np.sign(x[k]) * x[k:])) / abs(x[k]))


def pushed_run(label, params, controller, state, pushes, duration, gains_overrides) -> ex.SimRun:
    """One run with ``pushes`` on the structure."""
    return ex.logged_run("cubli", label, duration, controller=controller, state=state, params=params,
                       overrides=gains_overrides, disturbances=Disturbances(pushes=tuple(pushes)), series=panels)


def _offset_run(label, gains, controller, kind):
    """Released from 10 deg, 10 s, with the 4 deg equilibrium offset of ``kind``: "com" (the structure's centre
    of mass moved so that the true equilibrium is q_ne at 4 deg, (4.139)) or "sensor" (the attitude sensor turned
    by 4 deg about e_u, so that the controller sees q_u 4 deg away from the truth)."""

    base = ex.base_params("cubli", gains)
    disturbances, sensor_q = None, None
    if kind == "com":
        params = base.with_overrides(
            {"structure.com_offset": conventions.com_offset_for_tilt(base, OFFSET_DEG).tolist()})
    else:
        params = base
        sensor = SensorOffset(rotation=tuple(-math.radians(OFFSET_DEG) * conventions.E_UP))
        disturbances, sensor_q = Disturbances(sensor=sensor), np.array(sensor.quaternion())
    run = ex.logged_run("cubli", label, 10.0, controller=controller, tilt_deg=RELEASE_TILT_DEG, params=params,
                      disturbances=disturbances, series=panels)
    true_tilt = tilt_deg(run.trajectory)
    seen = None if sensor_q is None else quaternion_tilt_deg(quat.multiply(run.trajectory.qpos[:, :4], sensor_q))
    return run, true_tilt, seen


def velocity_feedback_wheel_speed(params, tilt) -> float:
    """|omega_w| [rad/s] at which (6.28) balances a true equilibrium ``tilt`` [rad] off what the controller
    calls upright: u = 0 needs k_dw |omega_w| = 2 k_p tan(phi/2) + omega_n0^2 sin(phi), the second term the
    nominal gravity torque the feedback linearization adds at the attitude it sees (tests/test_cubli_com_offset.py;
    the same for a sensor offset)."""
    from cubli_mj.controllers.cubli import make_gains
    from cubli_mj.robots.cubli.plant import CubliPlant

    g = make_gains(params, "velocity")
    plant = CubliPlant.from_params(params)
    return (2.0 * g.kp * math.tan(tilt / 2.0) + plant.gravity_stiffness / plant.I_tilt * math.sin(tilt)) / g.kdw


def _decayed(o) -> bool:
    """A 10 s offset run that did not fall and ends with |omega_w| within 2 % of its peak."""
    return not o["fell"] and o["final_wheel_speed_rad_s"] < BAND * o["peak_wheel_norm_rad_s"]


def _fig66(run):
    traj = run.trajectory
    t = traj.t
    fig, axes = ex.figure(5, 1, "Bobrow Fig. 66: disturbance rejection (nonlinear (6.28), firmware gains)",
                          row_height_in=1.7)
    axes[0, 0].plot(t, tilt_deg(traj), label="tilt")
    axes[1, 0].plot(t, yaw_deg(traj), label="yaw")
    for k in range(3):
        axes[2, 0].plot(t, traj.qvel[:, k], label=f"omega_{'xyz'[k]}")
        axes[3, 0].plot(t, traj.qvel[:, 3 + k], label=f"omega_{k + 1}")
        axes[4, 0].plot(t, traj.ctrl[:, k], label=f"tau_{k + 1}")
    axes[4, 0].axhline(TORQUE_LIMIT_NM, color="0.5", linestyle=":")
    axes[4, 0].axhline(-TORQUE_LIMIT_NM, color="0.5", linestyle=":")
    for ax, name in zip(axes[:, 0], ("tilt [deg]", "yaw [deg]", "body rates [rad/s]", "wheel speeds [rad/s]",
                                     "torques [N m]")):
        ax.set_ylabel(name)
        for ts in PUSH_TIMES_S:
            ax.axvline(ts, color="r", linewidth=0.6, alpha=0.5)
        ax.legend(fontsize="x-small", loc="upper right")
    axes[4, 0].set_xlabel("time [s]")
    return fig


def _fig_offset(runs):
    fig, axes = ex.figure(2, 1, f"Bobrow 9.1: the {OFFSET_DEG:g} deg equilibrium offset (released from "
                                f"{RELEASE_TILT_DEG:g} deg)")
    for label, (run, true_tilt, seen_tilt) in runs.items():
        t = run.trajectory.t
        line, = axes[0, 0].plot(t, true_tilt, label=f"{label}: true")
        if seen_tilt is not None:  # a sensor offset: the controller sees another tilt
            axes[0, 0].plot(t, seen_tilt, "--", color=line.get_color(), label=f"{label}: as sensed")
        axes[1, 0].plot(t, np.linalg.norm(run.trajectory.qvel[:, 3:], axis=1), color=line.get_color(), label=label)
    axes[0, 0].set_ylabel("tilt [deg]")
    axes[0, 0].set_ylim(-1, 20)
    axes[1, 0].set_ylabel("|wheel speeds| [rad/s]")
    axes[1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize="x-small", ncol=2)
    return fig


def disturbance_rejection() -> ex.Outcome:
    """§9.1 / Fig. 66."""
    quiet = ex.logged_run("cubli", "released, no push", 10.0, controller="nonlinear", tilt_deg=RELEASE_TILT_DEG,
                        params=_params(THESIS_GAINS), overrides=THESIS_GAINS, series=panels)
    pushes = (Push(PUSH_TIMES_S[0], PUSH_DURATION_S, INCLINATION_PUSH_NM),
              Push(PUSH_TIMES_S[1], PUSH_DURATION_S, YAW_PUSH_NM))
    pushed = pushed_run("released, two pushes", _params(THESIS_GAINS), "nonlinear",
                        conventions.initial_state(RELEASE_TILT_DEG), pushes, 10.0, THESIS_GAINS)
    t, traj = quiet.trajectory.t, quiet.trajectory
    t_body = settling_time(t, traj.qvel[:, :3])
    t_wheels = settling_time(t, traj.qvel[:, 3:])
    settle_ratio = t_wheels / t_body if t_wheels and t_body else None
    poles = pole_ratio(_params(THESIS_GAINS))
    log_band = math.log(1.0 / BAND)  # a real pole p settles into the 2 % band after ln(50) / |p|

    tr = pushed.trajectory
    tilt, yaw = tilt_deg(tr), yaw_deg(tr)
    after = {}
    for name, ts, t_end in (("inclination", PUSH_TIMES_S[0], PUSH_TIMES_S[1]), ("yaw", PUSH_TIMES_S[1], tr.t[-1])):
        w = (tr.t >= ts) & (tr.t <= t_end)
        # the pushed angle, from its value at the push: the signed lean for the inclination, the yaw itself
        x = _lean(tr, ts)[w] if name == "inclination" else yaw[w] - yaw[w][0]
        after[name] = {"peak_tilt_deg": float(tilt[w].max()), "peak_yaw_deg": float(np.abs(yaw[w]).max()),
                       "peak_deviation_deg": float(np.abs(x).max()), "final_yaw_deg": float(yaw[w][-1]),
                       "max_asked_torque_Nm": float(np.abs(tr.controller_ctrl[w]).max()),
                       "settled_after_s": settling_time(tr.t[w] - ts, x), "overshoot": _overshoot(x),
                       "body_rates_settled_after_s": settling_time(tr.t[w] - ts, tr.qvel[w, :3])}
    inc, yw = after["inclination"], after["yaw"]

    def secs(v):
        return "not within the run" if v is None else f"{v:.2f} s"

    offsets = {
        "CoM offset, (6.28) velocity fb": _offset_run("CoM offset, nonlinear", THESIS_GAINS, "nonlinear", "com"),
        "CoM offset, (6.37) angle fb": _offset_run("CoM offset, nonlinear-angle", THESIS_GAINS,
                                                   "nonlinear-angle", "com"),
        "sensor offset, (6.28) velocity fb": _offset_run("sensor offset, nonlinear", THESIS_GAINS, "nonlinear",
                                                         "sensor"),
        "sensor offset, (6.37) angle fb": _offset_run("sensor offset, nonlinear-angle", THESIS_GAINS,
                                                      "nonlinear-angle", "sensor"),
        "CoM offset, (6.28), exact gains": _offset_run("CoM offset, nonlinear, exact gains", EXACT_GAINS,
                                                       "nonlinear", "com"),
    }
    off = {}
    for label, (run, true_tilt, seen_tilt) in offsets.items():
        tr_o = run.trajectory
        off[label] = {"fell": bool(tr_o.diverged), "end_s": float(tr_o.t[-1]),
                      "final_true_tilt_deg": float(true_tilt[-1]),
                      "final_sensed_tilt_deg": float((true_tilt if seen_tilt is None else seen_tilt)[-1]),
                      "final_wheel_speed_rad_s": float(np.linalg.norm(tr_o.qvel[-1, 3:])),
                      "max_wheel_speed_rad_s": float(np.abs(tr_o.qvel[:, 3:]).max()),
                      "peak_wheel_norm_rad_s": float(np.linalg.norm(tr_o.qvel[:, 3:], axis=1).max())}
    need = {gm: velocity_feedback_wheel_speed(_params(g), math.radians(OFFSET_DEG))
            for gm, g in (("thesis", THESIS_GAINS), ("exact", EXACT_GAINS))}
    no_load = quiet.params.motor.no_load_speed
    v_com, a_com = off["CoM offset, (6.28) velocity fb"], off["CoM offset, (6.37) angle fb"]
    v_sen, a_sen = off["sensor offset, (6.28) velocity fb"], off["sensor offset, (6.37) angle fb"]
    v_exact = off["CoM offset, (6.28), exact gains"]

    claims = [
        ex.within("9.1: released around 10 deg off, the Cubli was stabilized in less than 1 s, as its angular "
                  "velocities quickly decaying to zero show (Fig. 66)", "time for |omega| to stay within 2 % of its "
                  "peak, no push [s]", t_body, upper=1.0,
                  if_differs="the firmware gains on this plant stabilize the structure more slowly"),
        ex.close_to("9.1: the wheel speeds decayed to zero at a much slower rate of around 5 s (Fig. 66)",
                    "time for |omega_w| to stay within 2 % of its peak [s]", 5.0, t_wheels, 1.0,
                    if_agrees=f"'around' read as +-1 s; the firmware gains put the wheel pole at "
                              f"{poles['wheel_re']:.3f} rad/s on the true plant (E1; 2 % settling "
                              f"{log_band / abs(poles['wheel_re']):.1f} s), not at the designed "
                              f"{poles['designed_wheel_re']:.3f} ({log_band / abs(poles['designed_wheel_re']):.1f} s)",
                    if_differs="the wheel mode's pole on this plant (E1: the firmware gains carry twice the "
                               "gravity stiffness) does not give the thesis's decay time"),
        ex.close_to("9.1: 'this makes sense since alpha = 0.2, which means the Cubli dynamics should be 5 times "
                    "faster than the reaction wheel dynamics'", "closed-loop pole ratio: slowest tilt pair's real "
                    "part / the wheel pole (MuJoCo's A + B K at q_u, firmware gains, nonlinear (6.28))", 5.0,
                    poles["ratio"], 0.2, relative=True,
                    if_agrees=f"the designed poles (6.35) give {poles['designed_ratio']:.3f} = 1 / alpha. Tolerance "
                              "20 %: the relative width of 'around 5 s' read as +-1 s",
                    if_differs=f"the factor 5 is the design ratio 1 / alpha of the pole real parts (6.35), "
                               f"{poles['designed_ratio']:.3f}; the firmware's gains were computed for twice the "
                               f"true gravity stiffness (errata E1), which on the true plant puts the slowest tilt "
                               f"pair at {poles['tilt_re']:.2f} rad/s and the wheel pole at {poles['wheel_re']:.3f} "
                               f"rad/s: the wheels are slower than designed (the measured settling times' ratio is "
                               + (f"{settle_ratio:.2f})" if settle_ratio is not None else "not defined)")),
        *[ex.holds(f"9.1: 'two external disturbances were applied, one around 4.7 seconds in the inclination angle "
                   f"and another one around 7.3 seconds in the yaw angle. In both cases, the control system quickly "
                   f"rejected the disturbance without oscillating too much or saturating the actuators, which would "
                   f"happen for torques above 0.5 N.m' ({name} push; rejected and not saturated)",
                   f"the {name} back within 2 % of its peak deviation within {QUICK_S:g} s (9.1's 'less than 1 "
                   "second'), asked torque < 0.5 N m", a["settled_after_s"] is not None
                   and a["settled_after_s"] < QUICK_S and a["max_asked_torque_Nm"] < TORQUE_LIMIT_NM,
                   evidence=f"ASSUMED push {push:g} N m x {PUSH_DURATION_S:g} s {about}: peak deviation "
                            f"{a['peak_deviation_deg']:.2f} deg, within 2 % of it after {secs(a['settled_after_s'])}, "
                            f"max asked {a['max_asked_torque_Nm']:.3f} N m",
                   if_differs=f"{'not saturated' if a['max_asked_torque_Nm'] < TORQUE_LIMIT_NM else 'saturated'}, "
                              f"but slow: the body rates settle (2 %) {secs(a['body_rates_settled_after_s'])} after "
                              "the push, then the pushed angle returns with the slow wheel mode "
                              f"({poles['wheel_re']:.3f} rad/s with the firmware gains, E1: 2 % in "
                              f"{log_band / abs(poles['wheel_re']):.1f} s); the push's size is assumed")
          for name, a, push, about in (("inclination", inc, INCLINATION_PUSH_NM[0], "about world x"),
                                       ("yaw", yw, YAW_PUSH_NM[2], "about the vertical"))],
        ex.not_comparable("9.1: '... without oscillating too much' (both pushes)", "overshoot: the largest swing "
                          "past the start, opposite to the peak, / the peak deviation (inclination, yaw)", None,
                          [inc["overshoot"], yw["overshoot"]],
                          "'too much' has no number and Fig. 66 was lost; for scale, a second-order mode at the "
                          "design's zeta = sqrt(2)/2 overshoots by exp(-pi) = 4.3 %; the pushes are ASSUMED"),
        ex.close_to("9.1: the Cubli stabilized around 4 deg off upright (construction imperfections): with "
                    "wheel-velocity feedback (6.28) it finds the true equilibrium", "true tilt at 10 s, CoM offset "
                    "for a 4 deg equilibrium, (6.28), firmware gains [deg]", OFFSET_DEG,
                    None if v_com["fell"] else v_com["final_true_tilt_deg"], 0.1,
                    if_differs=f"it falls (at {v_com['end_s']:.2f} s): at a true equilibrium 4 deg off what the "
                               f"controller calls upright, u = 0 in (6.28) needs |omega_w| = "
                               f"{need['thesis']:.0f} rad/s with the firmware gains, about "
                               f"{need['thesis'] / math.sqrt(2):.0f} rad/s on each of wheels 1 and 2, at the "
                               f"{no_load:.0f} rad/s no-load speed, where the motors have no torque left (like "
                               f"E7; with the exact gains it needs {need['exact']:.0f} rad/s and settles at "
                               f"{v_exact['final_true_tilt_deg']:.3f} deg)"),
        ex.close_to("9.1: 'because the reaction wheels angular displacements and velocities are also being "
                    "feed-backed, the controller was able to find the real equilibrium position' (construction "
                    "imperfection)", "true tilt at 10 s, CoM offset, wheel-angle feedback (6.37) [deg]",
                    OFFSET_DEG, None if a_com["fell"] else a_com["final_true_tilt_deg"], 0.1,
                    if_agrees="the predicted equilibrium (the CoM straight above the pivot) is q_ne at 4 deg",
                    if_differs="the wheel-angle feedback does not settle at the CoM's equilibrium"),
        ex.close_to("9.1: the same with the thesis's other explanation, a sensor misalignment: the controller "
                    "reads ~4 deg while the Cubli balances at the true upright", "sensed tilt at 10 s, 4 deg sensor "
                    "offset, (6.37) [deg]", OFFSET_DEG, None if a_sen["fell"] else a_sen["final_sensed_tilt_deg"],
                    0.1, if_agrees=f"true tilt {a_sen['final_true_tilt_deg']:.3f} deg",
                    if_differs="the wheel-angle feedback does not find the true upright"),
        ex.holds("9.1: with the ~4 deg offset present the wheel speeds still decayed to zero (Fig. 66), "
                 "wheel-velocity feedback (6.28)", "|omega_w| at 10 s < 2 % of its peak, CoM or sensor offset, "
                 "firmware or exact gains", any(_decayed(o) for o in (v_com, v_sen, v_exact)),
                 evidence=f"firmware gains: falls (CoM at {v_com['end_s']:.2f} s, sensor at {v_sen['end_s']:.2f} "
                          f"s); exact gains: balances with the wheels at {v_exact['final_wheel_speed_rad_s']:.0f} "
                          f"rad/s for ever (predicted {need['exact']:.0f})",
                 if_differs="with wheel-velocity feedback only, an equilibrium off the controller's upright needs a "
                            "constant wheel speed (velocity_feedback_wheel_speed): the wheels cannot decay to zero "
                            "there (errata candidate: 9.1's run cannot have used (6.28) alone)"),
        ex.holds("9.1: ... and with wheel-angle feedback (6.37), which the 9.1 text names, the wheels decay to zero "
                 "while the Cubli holds the true equilibrium", "|omega_w| at 10 s < 2 % of its peak, (6.37), "
                 "CoM and sensor offsets", _decayed(a_com) and _decayed(a_sen),
                 evidence=f"final |omega_w|: CoM {a_com['final_wheel_speed_rad_s']:.2f}, sensor "
                          f"{a_sen['final_wheel_speed_rad_s']:.2f} rad/s (peaks {a_com['peak_wheel_norm_rad_s']:.0f}, "
                          f"{a_sen['peak_wheel_norm_rad_s']:.0f}); the wheel angles hold the offset's torque",
                 if_differs="the wheel-angle feedback does not bring the wheels to rest at the offset"),
    ]
    figures = {"fig66": _fig66(pushed), "fig66-offset": _fig_offset(
        {k: v for k, v in offsets.items() if "exact" not in k})}
    runs = [pushed.logged, quiet.logged] + [v[0].logged for v in offsets.values()]
    details = {"gain_model": "thesis (firmware numbers)", "body_settling_s": t_body, "wheel_settling_s": t_wheels,
               "settling_time_ratio": settle_ratio,
               "closed_loop_poles_firmware_gains": {k: v for k, v in poles.items() if k != "poles"},
               "pushes": {"inclination_Nm": INCLINATION_PUSH_NM, "yaw_Nm": YAW_PUSH_NM,
                          "duration_s": PUSH_DURATION_S, "times_s": PUSH_TIMES_S},
               "after_push": after, "offset_runs": off, "velocity_feedback_wheel_speed_needed_rad_s": need,
               "no_load_speed_rad_s": no_load}
    return ex.Outcome(claims, figures, runs, details)


# --- 9.4 ---------------------------------------------------------------------------------------------------------


def motor_disturbance_run(controller, gains, torque, duration=None, label=None, sim_duration=None):
    """From upright at rest, ``torque`` [N m] added to motors 1 and 2 for 0.2 s at 1 s (9.4); the run lasts
    until ``RECOVERY_TIME_S`` after the disturbance starts (or ``sim_duration``)."""
    d = MOTOR_DISTURBANCE
    duration = d["duration_s"] if duration is None else duration
    disturbances = Disturbances(motor_offsets=(MotorOffset((torque, torque, 0.0), d["t_start_s"], duration),))
    return ex.logged_run("cubli", label or f"{controller} {gains[0]} {torque:g}",
                       sim_duration or d["t_start_s"] + RECOVERY_TIME_S, controller=controller, tilt_deg=0.0,
                       params=_params(gains), overrides=gains, disturbances=disturbances, series=panels)


def recovery(run) -> dict:
    """Peak tilt, the tilt ``RECOVERY_TIME_S`` after the disturbance starts, whether it recovered (did not fall
    within that time), when it fell, the tilt's 2 % settling time after the start, and the largest applied motor
    torque [N m] (at TORQUE_LIMIT_NM: the request plus the disturbance was clipped)."""
    traj = run.trajectory
    tilt = tilt_deg(traj)
    t0 = MOTOR_DISTURBANCE["t_start_s"]
    t_check = t0 + RECOVERY_TIME_S
    k = min(np.searchsorted(traj.t, t_check - 1e-9), len(tilt) - 1)
    recovered = (not traj.diverged) and traj.t[-1] >= t_check - 1e-9
    after = traj.t >= t0
    return {"peak_tilt_deg": float(tilt.max()), "tilt_at_check_deg": float(tilt[k]), "recovered": bool(recovered),
            "fell": bool(traj.diverged), "fall_time_s": float(traj.t[-1] - t0) if traj.diverged else None,
            "settled_after_s": None if traj.diverged else settling_time(traj.t[after] - t0, tilt[after]),
            "max_applied_torque_Nm": float(np.abs(traj.ctrl).max()),
            "max_wheel_speed_rad_s": float(np.abs(traj.qvel[:, 3:]).max())}


def _fig69(runs, title):
    fig, axes = ex.figure(3, 2, title)
    for col, (name, run) in enumerate(runs.items()):
        traj = run.trajectory
        axes[0, col].set_title(name)
        axes[0, col].plot(traj.t, tilt_deg(traj), label="tilt")
        for k in range(3):
            axes[1, col].plot(traj.t, traj.qvel[:, 3 + k], label=f"omega_{k + 1}")
            axes[2, col].plot(traj.t, traj.ctrl[:, k], label=f"tau_{k + 1}")
        for row, unit in enumerate(("tilt [deg]", "wheel speeds [rad/s]", "torques [N m]")):
            axes[row, col].set_ylabel(unit)
            axes[row, col].axvspan(1.0, 1.2, color="r", alpha=0.15)
            axes[row, col].legend(fontsize="x-small")
        axes[2, col].set_xlabel("time [s]")
    return fig


def linear_vs_nonlinear() -> ex.Outcome:
    """§9.4 / Fig. 69."""
    T = MOTOR_DISTURBANCE["torque_Nm"]
    runs = {(c, gm): motor_disturbance_run(c, g, T, label=f"{c}, {gm} gains, {T:g} N m", sim_duration=8.0)
            for gm, g in (("thesis", THESIS_GAINS), ("exact", EXACT_GAINS)) for c in ("linear", "nonlinear")}
    small = {c: motor_disturbance_run(c, THESIS_GAINS, SMALL_TORQUE_NM, label=f"{c}, thesis gains, "
                                                                             f"{SMALL_TORQUE_NM:g} N m")
             for c in ("linear", "nonlinear")}
    rec = {k: recovery(r) for k, r in runs.items()}
    lin, non = rec[("linear", "thesis")], rec[("nonlinear", "thesis")]
    lin_x, non_x = rec[("linear", "exact")], rec[("nonlinear", "exact")]
    stiff = {gm: net_stiffness(_params(g)) for gm, g in (("thesis", THESIS_GAINS), ("exact", EXACT_GAINS))}

    def settled(r):
        return "not within the run" if r["settled_after_s"] is None else f"{r['settled_after_s']:.2f} s"
    small_tilt = {c: tilt_deg(r.trajectory) for c, r in small.items()}
    small_peak = {c: float(v.max()) for c, v in small_tilt.items()}
    small_diff = float(np.abs(small_tilt["linear"] - small_tilt["nonlinear"]).max() / small_peak["nonlinear"])
    gravity_note = ("the linear law (6.22) runs without the feedback linearization, so the gravity torque is left "
                    f"to k_p: with k_p = {stiff['exact'] + 1:.2f} omega_n^2 designed for the linearized plant, the net "
                    f"stiffness is k_p - omega_n0^2, {stiff['thesis']:.2f} omega_n0^2 with the firmware gains (E1) but "
                    f"{stiff['exact']:.2f} omega_n0^2 with the exact ones")
    claims = [
        ex.close_to("9.4: the forced input (0.2 N m for 0.2 s on the x and y motors) at 1 s caused an almost 10 deg "
                    "disturbance in the inclination angle (Fig. 69)", "peak tilt, linear, firmware gains [deg]",
                    10.0, lin["peak_tilt_deg"], 2.0,
                    if_differs=f"the impulse 0.2 N m x 0.2 s on two motors tilts this plant by "
                               f"{lin['peak_tilt_deg']:.1f} deg (nonlinear {non['peak_tilt_deg']:.1f}); with the "
                               f"exact gains {lin_x['peak_tilt_deg']:.1f} / {non_x['peak_tilt_deg']:.1f} deg. The "
                               "hardware's wheels, estimator and motor electronics are not modelled, and 'almost "
                               "10 deg' is read off a figure the text conversion lost"),
        ex.holds("9.4: 'while the nonlinear controller managed to recover, ...'", "nonlinear, firmware gains: not "
                 f"fallen (45 deg) within {RECOVERY_TIME_S:g} s of the disturbance", non["recovered"],
                 evidence=f"peak {non['peak_tilt_deg']:.2f} deg, {non['tilt_at_check_deg']:.3f} deg at 6 s, within "
                          f"2 % of the peak after {settled(non)}",
                 if_differs="the nonlinear controller falls from the thesis's disturbance here"),
        ex.holds("9.4: '... the linear controller did not. Note that this only occurs for large disturbances, where "
                 "the Cubli leaves its equilibrium position'", "linear, firmware gains: recovered (not fallen "
                 f"within {RECOVERY_TIME_S:g} s)", lin["recovered"], expected=False,
                 evidence=f"peak {lin['peak_tilt_deg']:.2f} deg, {lin['tilt_at_check_deg']:.3f} deg at 6 s, within 2 % "
                          f"of the peak after {settled(lin)}; with the exact gains peak {lin_x['peak_tilt_deg']:.2f} "
                          f"deg, {lin_x['tilt_at_check_deg']:.2f} deg at 6 s, settled after {settled(lin_x)}, fell: "
                          f"{lin_x['fell']}",
                 if_differs="in simulation the firmware's linear regulator does not fall from 0.2 N m x 0.2 s; it "
                            "falls only from a larger torque (bobrow-9.4-threshold-sweep). With the exact gains it "
                            "returns slowly: " + gravity_note),
        ex.holds("9.4: for small disturbances the performance of both controllers would be virtually identical",
                 f"max |tilt_linear - tilt_nonlinear| < 10 % of the nonlinear peak, {SMALL_TORQUE_NM:g} N m x 0.2 s "
                 "(ASSUMED small)", small_diff < 0.1,
                 evidence=f"difference {100 * small_diff:.0f} % of the peak; peaks {small_peak['linear']:.3f} "
                          f"(linear) and {small_peak['nonlinear']:.3f} deg (nonlinear), ratio "
                          f"{small_peak['linear'] / small_peak['nonlinear']:.3f}; at 0.2 N m "
                          f"{lin['peak_tilt_deg'] / non['peak_tilt_deg']:.3f}",
                 if_differs="the two differ even for small disturbances, by a ratio that does not vanish with the "
                            "size (the peaks scale linearly): " + gravity_note),
    ]
    figures = {"fig69": _fig69({"(a) linear (6.22)": runs[("linear", "thesis")],
                                "(b) nonlinear (6.19)/(6.28)": runs[("nonlinear", "thesis")]},
                               "Bobrow Fig. 69: 0.2 N m x 0.2 s on motors 1, 2 at 1 s (firmware gains)"),
               "fig69-exact-gains": _fig69({"(a) linear (6.22)": runs[("linear", "exact")],
                                            "(b) nonlinear (6.19)/(6.28)": runs[("nonlinear", "exact")]},
                                           "Fig. 69 with the exact gains")}
    details = {"recovery": {f"{c}, {gm} gains": v for (c, gm), v in rec.items()},
               "small_disturbance_peak_tilt_deg": small_peak, "small_disturbance_relative_difference": small_diff,
               "disturbance": MOTOR_DISTURBANCE}
    return ex.Outcome(claims, figures, [r.logged for r in runs.values()] + [r.logged for r in small.values()],
                      details)


def net_stiffness(params) -> float:
    """(k_p - omega_n0^2) / omega_n0^2 of the linear law (6.22) on the true plant (omega_n0^2 = m g |r_c| / I_o):
    the stiffness left once gravity, which (6.22) does not cancel, has taken its share."""
    from cubli_mj.controllers.cubli import make_gains
    from cubli_mj.robots.cubli.plant import CubliPlant

    plant = CubliPlant.from_params(params)
    return make_gains(params, "velocity").kp * plant.I_tilt / plant.gravity_stiffness - 1.0


def fleet_recoveries(controller, runs: list) -> list[dict]:
    """:func:`recovery` of :func:`motor_disturbance_run` for each (gains, torque [N m]) of ``runs``, the runs
    stepped together on the fleet engine (``cubli_mj/fleet.py``: each run's law from its own gains, the fleet
    reproducing the single runs bit for bit, tests/test_fleet.py), from their states recorded at the control
    ticks (the single path's samples at 1 kHz)."""
    from cubli_mj.fleet import Fleet

    d = MOTOR_DISTURBANCE
    fleet = Fleet("cubli", len(runs), controller=controller, params=_params(runs[0][0]),
                  controller_params=[_params(gains) for gains, _ in runs], nthread=1)
    shocks = [Disturbances(motor_offsets=(MotorOffset((T, T, 0.0), d["t_start_s"], d["duration_s"]),))
              for _, T in runs]
    result = fleet.run(d["t_start_s"] + RECOVERY_TIME_S, tilt_deg=0.0, disturbances=shocks,
                       record=("qpos", "qvel"))
    period = fleet.steps_per_tick * fleet.model.opt.timestep
    t = np.arange(result.trajectory_qpos.shape[1]) * period
    t0, t_check = d["t_start_s"], d["t_start_s"] + RECOVERY_TIME_S
    out = []
    for k in range(len(runs)):
        fell = bool(result.diverged[k])
        samples = int(round(result.divergence_time_s[k] / period)) + 1 if fell else len(t)  # as the single path
        tilt = quaternion_tilt_deg(result.trajectory_qpos[k, :samples])
        after = t[:samples] >= t0
        out.append({
            "peak_tilt_deg": float(tilt.max()), "tilt_at_check_deg": float(tilt[-1]),
            "recovered": not fell and t[samples - 1] >= t_check - 1e-9, "fell": fell,
            "fall_time_s": float(result.divergence_time_s[k] - t0) if fell else None,
            "settled_after_s": None if fell else settling_time(t[:samples][after] - t0, tilt[after]),
            "max_applied_torque_Nm": float(result.max_abs_torque_Nm[k]),
            "max_wheel_speed_rad_s": float(np.abs(result.trajectory_qvel[k, :samples, 3:]).max())})
    return out


def critical_torques(controller, gain_models: dict) -> dict:
    """Per gain model (name -> overrides): the grid ``SWEEP_TORQUES_NM`` [(torque, :func:`recovery`)] and the
    torque [N m] at which recovery turns false, as (critical, bracket width, the smallest failing torque found),
    None without a failure on the grid. The grid's first bracket is narrowed by ``SECTION_ROUNDS`` rounds of
    ``SECTION_POINTS`` torques (each round divides it by SECTION_POINTS + 1; two rounds of seven give the
    resolution of six bisections), the first failure of a round bounding the next; every gain model's grid, and
    then each round, is one fleet."""
    names, grid = list(gain_models), list(SWEEP_TORQUES_NM)
    outcomes = iter(fleet_recoveries(controller, [(gain_models[g], T) for g in names for T in grid]))
    grids = {g: [(T, next(outcomes)) for T in grid] for g in names}
    brackets = {}
    for g in names:
        bad = [T for T, r in grids[g] if not r["recovered"]]
        if bad:
            brackets[g] = (max([T for T, _ in grids[g] if T < min(bad)], default=0.0), min(bad))
    for _ in range(SECTION_ROUNDS if brackets else 0):
        inside = {g: list(np.linspace(lo, hi, SECTION_POINTS + 2)[1:-1]) for g, (lo, hi) in brackets.items()}
        outcomes = iter(fleet_recoveries(controller, [(gain_models[g], T) for g in inside for T in inside[g]]))
        for g, torques in inside.items():
            failing = [T for T in torques if not next(outcomes)["recovered"]]
            hi = min(failing) if failing else brackets[g][1]
            brackets[g] = (max([T for T in torques if T < hi], default=brackets[g][0]), hi)
    return {g: {"grid": grids[g], "found": None if g not in brackets else
                (0.5 * (brackets[g][0] + brackets[g][1]), brackets[g][1] - brackets[g][0], brackets[g][1])}
            for g in names}


def threshold_sweep() -> ex.Outcome:
    """§9.4's threshold: the torque of the 0.2 s disturbance at which each controller stops recovering."""
    T0 = MOTOR_DISTURBANCE["torque_Nm"]
    top = max(SWEEP_TORQUES_NM)
    sweeps, logged = {}, []
    gain_models = {"thesis": THESIS_GAINS, "exact": EXACT_GAINS}
    found = {c: critical_torques(c, gain_models) for c in ("linear", "nonlinear")}
    for gm, g in gain_models.items():
        for c in ("linear", "nonlinear"):
            grid = found[c][gm]["grid"]
            crit, width, top = found[c][gm]["found"] or (None, None, None)
            # the failing run at the bracket's top, on the single path for its log
            failing = None if top is None else motor_disturbance_run(c, g, top)
            sweeps[(c, gm)] = {"grid": grid, "critical_Nm": crit, "bracket_Nm": width,
                               "monotone": all(a["recovered"] >= b["recovered"] for (_, a), (_, b) in
                                               zip(grid, grid[1:])),
                               "failing_run": None if failing is None else recovery(failing)}
            if failing is not None:
                logged.append(dataclasses.replace(failing.logged, label=f"{c}, {gm} gains, first fall {crit:.3f} N m"))
    if not logged:  # no fall anywhere on the grids: log the largest disturbance's run
        logged.append(motor_disturbance_run("linear", THESIS_GAINS, top,
                                            label=f"linear, thesis gains, {top:g} N m").logged)
    crit = {k: v["critical_Nm"] for k, v in sweeps.items()}

    def text(v):
        return f"> {top:g} (no fall on the grid)" if v is None else f"{v:.3f}"

    def below(a, b):  # a < b, None standing for "beyond the grid"
        return b is None if a is None else (b is None or a < b)

    between = {gm: crit[("linear", gm)] is not None and crit[("linear", gm)] < T0 and below(T0, crit[("nonlinear", gm)])
               for gm in ("thesis", "exact")}
    clipped = [f"{c} {gm} ({text(v)} N m" + ("" if v is None else ", its failing run applies up to "
               f"{sweeps[(c, gm)]['failing_run']['max_applied_torque_Nm']:.2f} N m") + ")"
               for (c, gm), v in crit.items() if v is None or v > TORQUE_LIMIT_NM]
    clip_note = (f"above {TORQUE_LIMIT_NM:g} N m the disturbance alone exceeds the motors' torque limit, so the "
                 "request plus the disturbance is clipped there: a critical value beyond it ("
                 + (", ".join(clipped) or "none") + ") measures how much clipped push the closed loop survives, not "
                 "the control law alone")
    fig, axes = ex.figure(1, 2, "Bobrow 9.4: critical disturbance (torque on motors 1, 2 for 0.2 s)",
                          row_height_in=3.2)
    for (c, gm), v in sweeps.items():
        T = [x for x, _ in v["grid"]]
        style = "-" if gm == "thesis" else "--"
        axes[0, 0].plot(T, [min(r["peak_tilt_deg"], 45.0) for _, r in v["grid"]], style + "o", markersize=3,
                        label=f"{c}, {gm} gains")
        line, = axes[0, 1].plot(T, [min(r["tilt_at_check_deg"], 45.0) for _, r in v["grid"]], style + "o",
                                markersize=3, label=f"{c}, {gm}: falls from {text(v['critical_Nm'])} N m")
        if v["critical_Nm"] is not None:
            axes[0, 1].axvline(v["critical_Nm"], color=line.get_color(), linestyle=style, linewidth=0.8)
    axes[0, 0].set_ylabel("peak tilt [deg] (45: fell)")
    axes[0, 1].set_yscale("log")
    axes[0, 1].set_ylabel(f"tilt {RECOVERY_TIME_S:g} s after the start [deg] (45: fell)")
    for ax in axes[0]:
        ax.axvline(T0, color="k", linestyle=":", label="thesis 0.2 N m")
        ax.axvline(TORQUE_LIMIT_NM, color="0.5", linestyle=":", label="motor limit")
        ax.set_xlabel("disturbance torque on motors 1 and 2 [N m]")
        ax.legend(fontsize="x-small")
    reason_sim = ("with the firmware gains the simulated Cubli tolerates much more than 0.2 N m x 0.2 s with either "
                  "controller; the hardware's margins (estimator delay, wheel speeds, unmodelled friction) are not "
                  "in the model. " + clip_note)
    criterion = f"recovered = not fallen (45 deg) within {RECOVERY_TIME_S:g} s of the disturbance (9.4: 'leaves its " \
                "equilibrium position')"
    claims = [
        ex.holds("9.4 / Fig. 69: 0.2 N m x 0.2 s lies between the two controllers' critical disturbances (the "
                 "linear one does not recover, the nonlinear one does), firmware gains", "linear critical < 0.2 < "
                 "nonlinear critical [N m], " + criterion, between["thesis"],
                 evidence=f"critical: linear {text(crit[('linear', 'thesis')])}, nonlinear "
                          f"{text(crit[('nonlinear', 'thesis')])} N m", if_differs=reason_sim),
        ex.holds("the same with the exact gains", "linear critical < 0.2 < nonlinear critical [N m]",
                 between["exact"],
                 evidence=f"critical: linear {text(crit[('linear', 'exact')])}, nonlinear "
                          f"{text(crit[('nonlinear', 'exact')])} N m",
                 if_differs="with the exact gains too the linear controller falls only from a larger torque than "
                            "0.2 N m; it returns slowly (the stiffness left without the feedback linearization, "
                            f"{net_stiffness(_params(EXACT_GAINS)):.2f} omega_n0^2). " + clip_note),
        ex.holds("9.4: the nonlinear controller is the more robust (its critical disturbance is larger)",
                 "nonlinear critical > linear critical, both gain models",
                 all(below(crit[("linear", gm)], crit[("nonlinear", gm)]) for gm in ("thesis", "exact")),
                 evidence=", ".join(f"{c} {gm} {text(v)} N m" for (c, gm), v in crit.items()) + ". " + clip_note,
                 if_differs="the linear controller tolerates larger disturbances here. " + clip_note),
    ]
    details = {"critical_torque_Nm": {f"{c}, {gm} gains": v for (c, gm), v in crit.items()},
               "bracket_width_Nm": {f"{c}, {gm} gains": v["bracket_Nm"] for (c, gm), v in sweeps.items()},
               "monotone_grid": {f"{c}, {gm} gains": v["monotone"] for (c, gm), v in sweeps.items()},
               "failing_run": {f"{c}, {gm} gains": v["failing_run"] for (c, gm), v in sweeps.items()},
               "grid": {f"{c}, {gm} gains": [dict(r, torque_Nm=T) for T, r in v["grid"]]
                        for (c, gm), v in sweeps.items()},
               "criterion": criterion, "note": clip_note}
    return ex.Outcome(claims, {"threshold-sweep": fig}, logged, details)


EXPERIMENTS = [
    ex.Experiment("bobrow-9.1-disturbance-rejection", "cubli", f"{SOURCE}.1, Fig. 66",
                  "disturbance rejection and the ~4 deg equilibrium offset", disturbance_rejection),
    ex.Experiment("bobrow-9.4-linear-vs-nonlinear", "cubli", f"{SOURCE}.4, Fig. 69",
                  "linear (6.22) against nonlinear (6.19) under a 0.2 N m x 0.2 s motor disturbance",
                  linear_vs_nonlinear),
    ex.Experiment("bobrow-9.4-threshold-sweep", "cubli", f"{SOURCE}.4, Fig. 69",
                  "critical motor disturbance of the linear and the nonlinear controller", threshold_sweep),
]
