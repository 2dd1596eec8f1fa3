"""Bobrow & Pereira da Silva, *6 DOF reaction wheel pendulum* (ABCM 2015, seed 003), section 4: the closed-loop
simulations of Figs. 7, 8 and 11, and the domain of stability the abstract claims, on the MuJoCo pendulum.

Every comparison is in the paper's convention (``conventions.py``, docs/errata.md P3): x = [phi, theta, psi,
phi', theta', psi'], tau_paper = -ctrl, and the wheels' rates alpha' = -(omega_i + omega_wi) (absolute, the
paper's sign). The paper's figures were lost in the text conversion, so only what its text says about them is
checked; the curves' shapes are reported as measured.

The 1 deg error on the phi measurement (Figs. 8 and 11) is applied as a misaligned sensor
(:class:`cubli_mj.disturbances.SensorOffset`, a body-frame rotation of -1 deg about x: the paper's phi is minus
our angle about x). The controller's own ``controller.phi_sensor_offset_deg`` adds 1 deg to the Euler angle
phi instead; the two agree exactly once theta = psi = 0 (the steady states are identical) and differ in the
transient only by the Euler-angle vs rotation-vector difference: Fig. 8 reports it (:func:`offset_comparison`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg
import scipy.optimize

from cubli_mj import experiments as ex
from cubli_mj.disturbances import Disturbances, SensorOffset
from cubli_mj.robots.pendulum6dof import conventions
from cubli_mj.run import settling_time

ROBOT_NAME = "pendulum6dof"
SOURCE = "Bobrow & Pereira da Silva"
#: Figs. 7, 8, 11: phi = theta = psi = 5 deg at rest, reference zero
START_DEG = 5.0
#: Figs. 8 and 11: "a small additive error of 1 deg" on the phi measurement
PHI_ERROR_DEG = 1.0
#: the paper models no motors (section 1 disregards the wheels' dynamics): the speed limit lifted
NO_SPEED_LIMIT = ("motor.no_load_speed=1e9",)
#: the same 1 deg error through the controller's own parameter (added to the Euler angle phi)
PHI_OFFSET_PARAMETER = (f"controller.phi_sensor_offset_deg={PHI_ERROR_DEG:g}",)
#: settling band: 2 % of the 5 deg start
BAND_DEG = 0.1
ANGLES = ("phi", "theta", "psi")


def phi_error() -> Disturbances:
    """The 1 deg phi measurement error as a misaligned sensor (module docstring)."""
    return Disturbances(sensor=SensorOffset(rotation=(-math.radians(PHI_ERROR_DEG), 0.0, 0.0)))


def paper_series(traj) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x (N, 6), tau (N, 3), alpha' (N, 3)) of a trajectory, in the paper's convention (module docstring)."""
    x = np.array([conventions.paper_state(qp, qv) for qp, qv in zip(traj.qpos, traj.qvel)])
    return x, -traj.ctrl, -(traj.qvel[:, :3] + traj.qvel[:, 3:])


def settling_times(traj, x) -> list[float | None]:
    """Per angle phi, theta, psi: the first time after which |angle| stays within the band (None: it ends
    outside)."""
    return [settling_time(traj.t, np.abs(x[:, k]), math.radians(BAND_DEG)) for k in range(3)]


def run(label, controller, duration, *, tilt_deg=START_DEG, overrides=(), disturbances=None, params=None,
        controller_object=None) -> ex.SimRun:
    """One pendulum run from phi = theta = psi = ``tilt_deg`` at rest."""
    return ex.logged_run(ROBOT_NAME, label, duration, controller=controller, tilt_deg=tilt_deg,
                       overrides=overrides, disturbances=disturbances, params=params,
                       controller_object=controller_object)


def trajectory(params, controller: str, duration: float, tilt_deg: float = START_DEG):
    """The bare MuJoCo trajectory (no log, no summary) of ``controller`` from phi = theta = psi = ``tilt_deg`` at
    rest: what :func:`recovers` bisects over and the controller tests measure."""
    from cubli_mj.robots.pendulum6dof.robot import ROBOT

    sim = ROBOT.make_simulation(params, ROBOT.make_controller(controller, params))
    sim.set_state(*ROBOT.initial_state(params, tilt_deg, None))
    return sim.run(duration)


def design(params):
    from cubli_mj.controllers.pendulum6dof import lqr

    return lqr.design(params)


def gravity_stiffness(params) -> float:
    from cubli_mj.robots.pendulum6dof.plant import PendulumPlant

    return PendulumPlant.from_params(params).gravity_stiffness


def fig8_steady_state(k: float, mgz: float, delta: float) -> float:
    """The true phi [rad] where the exact linearization (12)-(13) holds the pendulum when it measures
    phi + delta (theta = psi = 0, at rest): its torque u = k phi_m + m g z_G (sin phi_m - phi_m) balances
    gravity, m g z_G sin phi. Linear: phi = -k delta / (k - m g z_G)."""

    def residual(phi):
        pm = phi + delta
        return k * pm + mgz * (math.sin(pm) - pm) - mgz * math.sin(phi)

    return scipy.optimize.brentq(residual, -10 * delta, 0.0, xtol=1e-15)


def fig11_wheel_speed(k: float, k_w: float, mgz: float, delta: float) -> float:
    """The x wheel's final absolute rate [rad/s, paper's sign] with wheel-speed feedback: at rest upright v = 0,
    k delta + k_w alpha' = m g z_G (delta - sin delta) (the exact linearization's j(x) at phi_m = delta)."""
    return -(k * delta - mgz * (delta - math.sin(delta))) / k_w


def torque_lost_time(traj, params, tau: float) -> tuple[float, float]:
    """(w_lost [rad/s], t [s]): the x wheel speed at which the motors' speed-torque line can no longer give
    ``|tau|``, w_nl (1 - |tau| / tau_max), and when ``traj``'s x wheel first exceeds it (Fig. 8's runaway)."""
    w_lost = params.motor.no_load_speed * (1 - abs(tau) / params.motor.torque_limit)
    return w_lost, float(traj.t[np.argmax(np.abs(traj.qvel[:, 3]) > w_lost)])


def momentum_capacity_limit_deg(params) -> float:
    """The largest phi = theta = psi [deg] the linear loop recovers from behind the wheels' momentum capacity
    J_r w_nl: it needs m g z_G (2 zeta / omega_n) X per tilt axis (the integral of the gravity torque;
    b k_dot / (b k - a) = 2 zeta / omega_n)."""
    gains = design(params)
    phi = gains.channels[0]
    capacity = gains.J_r * params.motor.no_load_speed
    return math.degrees(capacity / (gravity_stiffness(params) * phi.b * phi.k_dot / (phi.b * phi.k - phi.a)))


def linear_response(gains, x0, t) -> np.ndarray:
    """exp((A - B K) t) x0 of the design's linear closed loop (14) at the sample times ``t`` (uniform)."""
    step = scipy.linalg.expm((gains.A - gains.B @ gains.K) * (t[1] - t[0]))
    out = [np.asarray(x0, float)]
    for _ in range(len(t) - 1):
        out.append(step @ out[-1])
    return np.array(out)


def paper_figure(title: str, runs):
    """The paper's layout: angles, angle rates, the wheels' rates and the torques against time, one line
    style per run."""
    fig, axes = ex.figure(2, 2, title)
    for r, style in zip(runs, ("-", "--", ":")):
        x, tau, wheel = paper_series(r.trajectory)
        t = r.trajectory.t
        suffix = f" ({r.label})" if len(runs) > 1 else ""
        for k, (a, w) in enumerate(zip(ANGLES, ("alpha", "beta", "gamma"))):
            axes[0, 0].plot(t, np.degrees(x[:, k]), style, label=f"{a}{suffix}")
            axes[0, 1].plot(t, x[:, 3 + k], style, label=f"{a}'")
            axes[1, 0].plot(t, wheel[:, k], style, label=f"{w}'")
            axes[1, 1].plot(t, tau[:, k], style, label=f"tau_{'xyz'[k]}{suffix}")
    label_axes(axes, ("angles [deg]", "angle rates [rad/s]", "wheel rates [rad/s]", "torques [N m]"))
    return fig


def label_axes(axes, names) -> None:
    """y labels ``names`` (row by row), time on x, a small legend on every panel."""
    for ax, name in zip(axes.flat, names):
        ax.set_ylabel(name)
        ax.set_xlabel("time [s]")
        ax.legend(fontsize="x-small")


def _times(times) -> str:
    """Settling times [s] for a claim's text ("never": the run ends outside the band)."""
    return ", ".join("never" if t is None else f"{t:.2f}" for t in times)


def _late(traj, t_from):
    return traj.t >= t_from


# --- Fig. 7 ------------------------------------------------------------------------------------------------------
def fig7() -> ex.Outcome:
    """Fig. 7: lqr-exact from phi = theta = psi = 5 deg at rest; and, for the conclusion's "virtually nothing",
    lqr against lqr-exact from 1 and 2 deg."""
    main = run("lqr-exact from 5 deg", "lqr-exact", 5.0)
    traj = main.trajectory
    x, tau, wheel = paper_series(traj)
    gains = design(main.params)
    times = settling_times(traj, x)
    peaks = np.abs(tau).max(axis=0)
    final = float(np.degrees(np.abs(x[_late(traj, 4.0), :3]).max()))
    linear = linear_response(gains, x[0], traj.t)
    off_linear = float(np.degrees(np.abs(linear[:, :3] - x[:, :3]).max()))
    mgz = gravity_stiffness(main.params)

    near = {}
    for tilt in (1.0, 2.0):
        a = run(f"lqr from {tilt:g} deg", "lqr", 3.0, tilt_deg=tilt)
        b = run(f"lqr-exact from {tilt:g} deg", "lqr-exact", 3.0, tilt_deg=tilt)
        xa, ta, _ = paper_series(a.trajectory)
        xb, tb, _ = paper_series(b.trajectory)
        near[tilt] = {"angles_over_tilt": float(np.abs(xa[:, :3] - xb[:, :3]).max() / math.radians(tilt)),
                      "torques_over_peak": float(np.abs(ta - tb).max() / np.abs(ta).max()), "runs": (a, b)}
    growth = near[2.0]["torques_over_peak"] / near[1.0]["torques_over_peak"]

    claims = [
        ex.holds("Fig. 7 (section 4): from phi = theta = psi = 5 deg at rest, 'the system is stable'",
                 "not fallen, max |phi|, |theta|, |psi| over 4-5 s < 1e-3 deg",
                 (not traj.diverged) and final < 1e-3,
                 evidence=f"max |angle| over 4-5 s = {final:.2g} deg",
                 if_differs="the exact linearization around the LQR does not bring this plant back from 5 deg"),
        ex.not_comparable("Fig. 7: 'the response time is low'", "settling time of phi, theta, psi "
                          f"({BAND_DEG} deg = 2 % band) [s]", None, times,
                          "the paper gives no number and its figure was lost in the text conversion; the design's "
                          "linear loop settles in 0.91, 0.91, 0.29 s"),
        ex.not_comparable("Fig. 7: 'the control efforts are not high'", "peak |tau_x|, |tau_y|, |tau_z| [N m]",
                          None, peaks.tolist(),
                          "no number and no reference given, figure lost; for scale, gravity at 5 deg is "
                          f"m g z_G sin 5 deg = {mgz * math.sin(math.radians(5.0)):.3f} N m per axis and the "
                          "assumed motors give 2 N m"),
        ex.within("(14): with the exact linearization (12)-(13) the closed loop is the linear system "
                  "q'' = A_hat x + B_hat v, so the response is exp((A - B K) t) x0",
                  "max |angle - linear prediction| over 5 s [deg]", off_linear, upper=0.05 * START_DEG,
                  if_agrees="(12)-(13) cancel the nonlinearity of the paper's model (1), not the wheels' "
                            "gyroscopic torque (1) omits (docs/errata.md P4), which is what is left; the tolerance "
                            "allows that residue up to 5 % of the start",
                  if_differs="the plant departs from the linear loop by more than the terms (1) omits (P4) "
                             "should give"),
        ex.within("section 5: 'when the system is close to its equilibrium point the non-linear state feedback "
                  "from the exact linearization virtually do nothing'", "max |tau_lqr-exact - tau_lqr| / peak "
                  "|tau_lqr|, from 1 deg", near[1.0]["torques_over_peak"], upper=0.05,
                  if_agrees="'virtually nothing' read as under 5 % of the torque; the angles differ by "
                            f"{100 * near[1.0]['angles_over_tilt']:.2f} % of the tilt",
                  if_differs="the two laws part already at 1 deg"),
        ex.close_to("(15)-(16): the exact linearization's feedback has zero derivative at the equilibrium, so "
                    "its difference from the LQR is second order: the relative difference doubles from 1 to "
                    "2 deg", "(relative torque difference from 2 deg) / (from 1 deg)", 2.0, growth, 0.1,
                    if_differs="the difference is not second order in the tilt, so (15)-(16) do not hold for "
                               "the implemented law"),
    ]
    runs = [main] + [r for tilt in (1.0, 2.0) for r in near[tilt]["runs"]]
    return ex.Outcome(
        claims, {"fig7": paper_figure("Fig. 7: closed loop from 5 deg (lqr-exact)", [main])},
        [r.logged for r in runs],
        {"settling_time_s": dict(zip(ANGLES, times)), "peak_abs_torque_Nm": dict(zip("xyz", peaks.tolist())),
         "max_deviation_from_linear_loop_deg": off_linear,
         "final_wheel_rates_paper_rad_s": wheel[-1].tolist(),
         "final_wheel_speed_ours_rad_s": traj.qvel[-1, 3:].tolist(),
         "lqr_vs_lqr_exact": {f"{t:g} deg": {k: v for k, v in d.items() if k != "runs"} for t, d in near.items()}})


# --- Fig. 8 ------------------------------------------------------------------------------------------------------
def offset_comparison(sensor_run: ex.SimRun, parameter_run: ex.SimRun) -> dict:
    """How the SensorOffset run differs from the one with the controller's phi_sensor_offset_deg."""
    xs, ts, ws = paper_series(sensor_run.trajectory)
    xp, tp, wp = paper_series(parameter_run.trajectory)
    return {
        "max_angle_difference_deg": dict(zip(ANGLES, np.degrees(np.abs(xs[:, :3] - xp[:, :3]).max(axis=0)).tolist())),
        "final_phi_difference_deg": float(np.degrees(abs(xs[-1, 0] - xp[-1, 0]))),
        "max_torque_difference_Nm": float(np.abs(ts - tp).max()),
        "final_torque_difference_Nm": float(np.abs(ts[-1] - tp[-1]).max()),
    }


def fig8() -> ex.Outcome:
    """Fig. 8: Fig. 7's run with a 1 deg error on the phi measurement, lqr-exact, the speed limit lifted (the
    paper models no motors); behind the assumed motors too, and with the controller's own offset parameter."""
    free = run("phi error, speed limit lifted", "lqr-exact", 5.0, overrides=NO_SPEED_LIMIT,
               disturbances=phi_error())
    param_overrides = NO_SPEED_LIMIT + PHI_OFFSET_PARAMETER
    by_param = run("phi_sensor_offset_deg, speed limit lifted", "lqr-exact", 5.0, overrides=param_overrides)
    motors = run("phi error, assumed motors", "lqr-exact", 5.0, disturbances=phi_error())
    traj = free.trajectory
    x, tau, wheel = paper_series(traj)
    gains = design(free.params)
    mgz, J_r, delta = gravity_stiffness(free.params), gains.J_r, math.radians(PHI_ERROR_DEG)
    k = gains.channels[0].k
    phi_ss = fig8_steady_state(k, mgz, delta)
    # the same balance with (20)'s printed k_phi, and the spread its printed precision gives
    from cubli_mj.controllers.pendulum6dof.lqr import PAPER_K, PAPER_K_PRECISION

    k20 = -PAPER_K[0, 0]
    phi_20 = fig8_steady_state(k20, mgz, delta)
    spread = max(abs(fig8_steady_state(k20 + s, mgz, delta) - phi_20) for s in (-PAPER_K_PRECISION, PAPER_K_PRECISION))
    late = _late(traj, 3.0)
    phi_late = x[late, 0]
    tau_late = tau[late]
    tau_pred = mgz * math.sin(phi_ss)  # the paper's tau_x holding gravity at phi_ss
    slopes = [float(np.polyfit(traj.t[late], wheel[late, i], 1)[0]) for i in range(3)]
    slope_pred = tau_pred / J_r  # (23): alpha'' = tau_x / J_r
    others = float(np.degrees(np.abs(x[late, 1:3]).max()))
    settled_off = bool(np.all(np.abs(phi_late - phi_late.mean()) <= math.radians(BAND_DEG))
                       and abs(phi_late.mean()) > math.radians(BAND_DEG))
    fit = np.polyval(np.polyfit(traj.t[late], wheel[late, 0], 1), traj.t[late])
    residual = float(np.abs(fit - wheel[late, 0]).max())
    others_wheels = float(np.abs(wheel[late, 1:]).max())
    accelerates = residual < 0.01 * abs(wheel[-1, 0]) and max(abs(a) for a in slopes[1:]) < 0.01 * abs(slopes[0])
    mt = motors.trajectory
    w_lost, t_lost = torque_lost_time(traj, motors.params, tau_pred)
    compare = offset_comparison(free, by_param)

    claims = [
        ex.holds("Fig. 8: with the 1 deg error on phi 'the system is still stable'", "not fallen, theta and psi "
                 "back to zero (max |theta|, |psi| over 3-5 s < 1e-3 deg), speed limit lifted",
                 (not traj.diverged) and others < 1e-3, evidence=f"max |theta|, |psi| over 3-5 s = {others:.2g} deg",
                 if_differs="the measurement error destabilizes the loop on this plant"),
        ex.holds("Fig. 8: 'the angle phi stabilizes out of its equilibrium point'", f"phi over 3-5 s stays "
                 f"within {BAND_DEG} deg (the settling band) of its mean, and the mean is off zero by more than "
                 "the band", settled_off,
                 evidence=f"phi over 3-5 s: mean {math.degrees(float(phi_late.mean())):.5f} deg, spread "
                          f"{math.degrees(float(np.ptp(phi_late))):.1e} deg; the balance of (12)-(13) against "
                          f"gravity predicts {math.degrees(phi_ss):.5f} deg with our k_phi = {k:.4f} (linear: "
                          f"{math.degrees(-k * delta / (k - mgz)):.4f} deg)",
                 if_differs="phi returns to zero or does not settle"),
        ex.close_to("where phi settles, from the paper's printed numbers only: the balance of (12)-(13) with "
                    "(20)'s k_phi = 3.64, footnote 3's m and z_G and section 4's 1 deg error, phi_m = phi + 1 deg",
                    "phi over 3-5 s (mean) [deg]", math.degrees(phi_20), math.degrees(float(phi_late.mean())),
                    math.degrees(spread),
                    if_agrees=f"tolerance: what (20)'s printed precision (+-{PAPER_K_PRECISION}) moves the "
                              "balance (the paper prints no phi)",
                    if_differs=f"phi settles where our k_phi = {k:.4f} balances ({math.degrees(phi_ss):.5f} deg), "
                               "farther from (20)'s than its printed digits allow"),
        ex.holds("Fig. 8: 'the control effort tau_x never goes to zero'", "tau_x over 3-5 s stays within 1 % of "
                 "m g z_G sin(phi_ss) (the torque that holds gravity there)",
                 bool(np.all(np.abs(tau_late[:, 0] - tau_pred) < 0.01 * abs(tau_pred))),
                 evidence=f"tau_x over 3-5 s in [{tau_late[:, 0].min():.5f}, {tau_late[:, 0].max():.5f}] N m, "
                          f"predicted {tau_pred:.5f}; |tau_y|, |tau_z| <= {np.abs(tau_late[:, 1:]).max():.1g}",
                 if_differs="tau_x decays: something else holds the pendulum at phi_ss"),
        ex.holds("Fig. 8: 'the reaction wheel corresponding to tau_x will accelerate independently'", "over "
                 "3-5 s the x wheel's rate is linear in t (fit residual < 1 % of its rate at 5 s) and the y and z "
                 "wheels do not accelerate (|alpha''| < 1 % of the x wheel's)", accelerates,
                 evidence=f"x wheel alpha'' = {slopes[0]:.2f} rad/s^2 (fit residual {residual:.2g} rad/s, "
                          f"{abs(wheel[-1, 0]):.0f} rad/s at 5 s; (23) with the holding torque, tau_x / J_r, "
                          f"predicts {slope_pred:.2f}); y, z wheels alpha'' {slopes[1]:.3g}, {slopes[2]:.3g} rad/s^2, "
                          f"holding the rates the recovery left (at most {others_wheels:.0f} rad/s)",
                 if_differs="the x wheel does not take up the holding torque alone"),
        ex.not_comparable("Fig. 8: 'the system is still stable', behind real motors", "fallen behind the "
                          "assumed motors (2000 rad/s no-load)", None, bool(mt.diverged),
                          "the paper models no motors; with the parameter file's ASSUMED motors the runaway wheel "
                          f"reaches {w_lost:.0f} rad/s, where the speed-torque line no longer gives |tau_x|, at "
                          f"{t_lost:.2f} s, and the pendulum falls: {mt.divergence_reason or 'it did not'}"),
    ]
    return ex.Outcome(
        claims, {"fig8": paper_figure("Fig. 8: 1 deg error on phi (lqr-exact, speed limit lifted)", [free]),
                 "fig8-assumed-motors": paper_figure("Fig. 8 behind the assumed motors: the pendulum falls",
                                                     [motors])},
        [free.logged, motors.logged, by_param.logged],
        {"phi_steady_deg": math.degrees(float(phi_late.mean())), "phi_predicted_deg": math.degrees(phi_ss),
         "phi_predicted_with_20_deg": math.degrees(phi_20), "tau_x_Nm": float(tau_late[:, 0].mean()),
         "tau_x_predicted_Nm": tau_pred, "wheel_accelerations_rad_s2": slopes,
         "wheel_acceleration_predicted_rad_s2": slope_pred, "x_wheel_fit_residual_rad_s": residual,
         "y_z_wheel_max_rate_rad_s": others_wheels, "phi_predicted_spread_with_20_deg": math.degrees(spread),
         "assumed_motors_lose_torque_at_s": t_lost,
         "assumed_motors_fall": mt.divergence_reason,
         "sensor_offset_vs_controller_parameter": compare})


# --- Fig. 11 -----------------------------------------------------------------------------------------------------
def printed_bound_controller(params, fraction: float = 0.5):
    """lqr-exact-wheels with k_w = ``fraction`` x the bound (24) as printed (with (22)'s positive gains), on
    phi and theta (docs/errata.md P6: 2.72 x the derived bound)."""
    from cubli_mj.controllers.pendulum6dof import lqr

    model = lqr.euler_model(params)
    gains = lqr.design(params, model)
    channels = tuple(dataclasses.replace(
        c, k_w=fraction * lqr.wheel_gain_bound_printed(c.a, c.b, c.k, c.k_dot, c.b_alpha) if c.k_w else 0.0)
        for c in gains.channels)
    return lqr.PendulumLQR("lqr-exact-wheels", dataclasses.replace(gains, channels=channels), model)


def fig11() -> ex.Outcome:
    """Fig. 11: Fig. 8's error with wheel-speed feedback (lqr-exact-wheels at half the derived bound (24)),
    behind the assumed motors; Fig. 7's run for the comparison of response times; and k_w at half the
    printed bound."""
    main = run("wheel feedback, phi error", "lqr-exact-wheels", 10.0, disturbances=phi_error())
    ref = run("Fig. 7 (lqr-exact, no error)", "lqr-exact", 5.0)
    printed = run("k_w = half the printed (24)", None, 5.0, disturbances=phi_error(),
                  controller_object=printed_bound_controller(main.params))
    traj = main.trajectory
    x, tau, wheel = paper_series(traj)
    x7, _, _ = paper_series(ref.trajectory)
    gains = design(main.params)
    phi = gains.channels[0]
    mgz, delta = gravity_stiffness(main.params), math.radians(PHI_ERROR_DEG)
    late = _late(traj, 8.0)
    times, times7 = settling_times(traj, x), settling_times(ref.trajectory, x7)
    both_settle = times[0] is not None and times7[0] is not None
    phi_late = float(np.degrees(np.abs(x[late, 0]).max()))
    peak = float(np.abs(tau[:, 0]).max())
    tau_late = float(np.abs(tau[late]).max())
    w_pred = fig11_wheel_speed(phi.k, phi.k_w, mgz, delta)
    w_slope = float(np.polyfit(traj.t[late], wheel[late, 0], 1)[0])
    undershoot = float(np.degrees(x[:, 0].min()))
    overshoot = float(np.degrees(x[traj.t > 1.0, 0].max()))
    undershoot7 = float(np.degrees(min(x7[:, 0].min(), x7[:, 1].min())))
    pt = printed.trajectory
    xp, _, _ = paper_series(pt)
    fraction = main.params.controller.wheel_gain_fraction

    claims = [
        ex.within("Fig. 11: with the wheel-speed feedback 'the angle phi now stabilizes on its equilibrium "
                  "point'", "max |phi| over 8-10 s [deg]", phi_late, upper=0.01 * PHI_ERROR_DEG,
                  if_agrees="tolerance: 1 % of the 1 deg error; the wheel term finds the true upright, not the "
                            "measured one",
                  if_differs="phi still settles off the upright"),
        ex.within("Fig. 11: 'the control effort tau_x goes to zero'", "max |tau| over 8-10 s / peak |tau_x|",
                  tau_late / peak, upper=1e-3,
                  if_differs="a torque is still needed at the end of the run"),
        ex.within("Fig. 11: 'the problem with the additive measurement error have been solved': the x wheel no "
                  "longer accelerates", "|x wheel acceleration| over 8-10 s (fit) [rad/s^2]", abs(w_slope),
                  upper=1.0,
                  if_agrees=f"tolerance: 0.05 % of Fig. 8's runaway; it settles at {wheel[-1, 0]:.2f} rad/s "
                            f"(ours {traj.qvel[-1, 3]:.2f}), predicted {w_pred:.2f} from v = 0 (the paper gives no "
                            "number: its k_w is not printed)",
                  if_differs="the wheel still runs away"),
        ex.holds("Fig. 11: 'the response time is a little higher' than in Fig. 7", "phi settling time Fig. 11 > "
                 "Fig. 7", both_settle and times[0] > times7[0],
                 evidence=f"settling (0.1 deg) phi, theta, psi: {_times(times)} s against {_times(times7)} s",
                 if_differs="the wheel feedback did not slow the response"),
        ex.not_comparable("Fig. 11: the response time is only 'a little' higher", "phi settling time ratio "
                          "Fig. 11 / Fig. 7", None, times[0] / times7[0] if both_settle else None,
                          f"the paper does not print its k_w, and its printed (24) is 2.7 x the derived bound "
                          f"(docs/errata.md P6); ours is {fraction:g} x the derived bound, and the ratio depends "
                          "on that choice"),
        ex.holds("Fig. 11: 'a small overshoot that was not present now appear'", "phi crosses zero (Fig. 11) "
                 "where phi and theta do not in Fig. 7", undershoot < -0.01 and undershoot7 > -0.01,
                 evidence=f"Fig. 11: phi swings to {undershoot:.2f} deg and back to {overshoot:+.2f} deg; Fig. 7: "
                          f"lowest phi, theta {undershoot7:+.3g} deg (its psi, the yaw channel the error does not "
                          f"touch, dips to {np.degrees(x7[:, 2].min()):.2f} deg)",
                 if_differs="no overshoot appears"),
        ex.not_comparable("Fig. 11: the overshoot is 'small'", "largest swing past zero [deg]", None, undershoot,
                          f"no number, figure lost; from 5 deg a swing to {undershoot:.2f} deg is "
                          f"{abs(undershoot) / START_DEG:.0%} of the start, hardly small; it depends on k_w, which "
                          "the paper does not print (P6: 0.25 x the bound gives -2.76 deg)"),
        ex.holds("(24), section 4: k_w 'that satisfies this condition with a good margin' keeps the loop "
                 "stable; k_w = half of the bound as printed", "stable with k_w = 0.5 x printed (24)",
                 (not pt.diverged) and float(np.degrees(np.abs(xp[-1, :3]).max())) < 0.1,
                 evidence=pt.divergence_reason or f"final max |angle| {np.degrees(np.abs(xp[-1, :3]).max()):.3g} deg",
                 if_differs="the printed (24) has (a + b k) where the Routh-Hurwitz criterion gives (b k - a): it "
                            "is 2.72 x the true bound, so half of it is already unstable (docs/errata.md P6)"),
    ]
    return ex.Outcome(
        claims, {"fig11": paper_figure("Fig. 11: wheel-speed feedback, 1 deg error on phi", [main])},
        [main.logged, ref.logged, printed.logged],
        {"settling_time_s": dict(zip(ANGLES, times)), "fig7_settling_time_s": dict(zip(ANGLES, times7)),
         "phi_min_deg": undershoot, "phi_max_after_1s_deg": overshoot,
         "wheel_gains": list(gains.wheel_gains), "wheel_gain_bound_24_derived": phi.bound,
         "final_x_wheel_rate_paper_rad_s": float(wheel[-1, 0]), "final_x_wheel_speed_ours_rad_s": float(traj.qvel[-1, 3]),
         "final_x_wheel_predicted_paper_rad_s": w_pred, "printed_bound_run": pt.divergence_reason})


# --- the domain of stability ---------------------------------------------------------------------------------
#: the limit sets of the recovery sweep: (overrides, search bracket [deg]: recovers at lo, fails at hi)
RECOVERY_LIMITS = {
    # the paper's model: no motors at all; the divergence check just short of the horizontal
    "no limits": (("motor.no_load_speed=1e9", "motor.torque_limit=1e9", "simulation.divergence_tilt_deg=89.99"),
                  (40.0, 89.5)),
    # the assumed 2 N m torque limit only (> m g z_G = 1.68 N m: holding is always possible)
    "torque only": (("motor.no_load_speed=1e9", "simulation.divergence_tilt_deg=89.9"), (40.0, 88.0)),
    # the parameter file's assumed motors: the wheels' momentum capacity J_r w_nl binds
    "assumed motors": ((), (4.0, 7.0)),
}
#: the k-section of each limit (cubli_mj/regions.py): RECOVERY_POINTS starts per round inside the bracket (the
#: first round also runs the bracket's ends), RECOVERY_ROUNDS rounds: the bracket narrows (7 + 1)^2 = 64 times,
#: as the six bisection steps this experiment ran before did
RECOVERY_POINTS, RECOVERY_ROUNDS = 7, 2
RECOVERY_DURATION_S = 10.0
#: the criteria of a recovery: "settled" (not fallen, and within 0.1 deg of upright in all three angles over
#: the last second) and "no falls" (not fallen: a slow recovery is still inside the domain)
CRITERIA = ("settled", "no falls")


def recovers(params, controller: str, tilt_deg: float, duration: float = RECOVERY_DURATION_S,
             settle: bool = True) -> bool:
    """The run from phi = theta = psi = ``tilt_deg`` at rest does not fall and (with ``settle``) ends, over its
    last second, within 0.1 deg of the upright in all three angles."""
    traj = trajectory(params, controller, duration, tilt_deg)
    if traj.diverged or not settle:
        return not traj.diverged
    last = traj.t >= traj.t[-1] - 1.0
    angles = np.array([conventions.euler_from_quaternion(q) for q in traj.qpos[last, :4]])
    return bool(np.abs(angles).max() < math.radians(BAND_DEG))


def largest_recovered_tilt(params, controller: str, lo: float, hi: float, steps: int = 6,
                           duration: float = RECOVERY_DURATION_S, settle: bool = True) -> tuple[float, float | None]:
    """(lo, hi) after ``steps`` bisections of single runs (:func:`recovers`): recovers from lo, not from hi; hi
    None when it recovers from the whole bracket. (The experiment searches on fleets instead:
    :func:`recovery_searches`.)"""
    def ok(tilt):
        return recovers(params, controller, tilt, duration, settle)

    if not ok(lo):
        raise ValueError(f"{controller} does not recover from the lower bracket {lo} deg")
    if ok(hi):
        return hi, None
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo, hi


def settled_at_the_end(qpos, period: float, window: float = 1.0) -> np.ndarray:
    """Per run, whether phi, theta and psi stay within the 0.1 deg band over the last ``window`` seconds of the
    recorded ``qpos`` (runs, samples, nq), sampled every ``period`` s: :func:`recovers`'s criterion."""
    last = qpos[:, qpos.shape[1] - 1 - int(round(window / period)):, :4]
    angles = np.array([[conventions.euler_from_quaternion(q) for q in run] for run in last]).reshape(len(qpos), -1)
    return np.abs(angles).max(axis=1) < math.radians(BAND_DEG)


def fleet_recovers(controller: str, starts, duration: float = RECOVERY_DURATION_S, *,
                   nthread: int | None = None) -> dict:
    """:func:`recovers` for many starts at once, as one fleet (cubli_mj/fleet.py): ``starts`` are (limit set,
    X) pairs, phi = theta = psi = X at rest behind that :data:`RECOVERY_LIMITS` set's motors (each run on its own
    plant, the controller designed from the same physical parameters); returns {criterion: (k,) bool} for
    :data:`CRITERIA`, each run judged by its own set's divergence limit."""
    from cubli_mj.fleet import Fleet
    from cubli_mj.regions import NTHREAD

    names = sorted({name for name, _ in starts})
    params = {name: ex.base_params(ROBOT_NAME, RECOVERY_LIMITS[name][0]) for name in names}
    widest = max(names, key=lambda name: params[name].simulation.divergence_tilt_deg)
    fleet = Fleet(ROBOT_NAME, len(starts), controller=controller, params=params[widest],
                  plant_params=[params[name] for name, _ in starts], nthread=NTHREAD if nthread is None else nthread)
    # the robot's own starts, unchecked: a bracket's end may start past the divergence limit (then it has fallen)
    states = [fleet.robot.initial_state(fleet.params, float(x), None) for _, x in starts]
    result = fleet.run(duration, states=(np.array([q for q, _ in states]), np.array([v for _, v in states])),
                       record=("qpos",))
    limit = np.array([params[name].simulation.divergence_tilt_deg for name, _ in starts])
    up = ~result.diverged & (result.max_tilt_deg <= limit)
    settled = np.zeros(len(starts), bool)
    if up.any():
        ticks = result.trajectory_qpos.shape[1] - 1
        settled[up] = settled_at_the_end(result.trajectory_qpos[up], result.t_end / ticks)
    return {"settled": settled, "no falls": up}


def recovery_searches(limit_sets=None, controllers=("lqr", "lqr-exact"), *, points: int = RECOVERY_POINTS,
                      rounds: int = RECOVERY_ROUNDS, duration: float = RECOVERY_DURATION_S) -> dict:
    """The largest phi = theta = psi = X each controller recovers from under each limit set (names of
    :data:`RECOVERY_LIMITS`; default all), by k-section on fleets: {(limit set, controller, criterion):
    :class:`cubli_mj.regions.KSection`}, both :data:`CRITERIA` under "no limits", "settled" elsewhere. Each
    round is one fleet per controller holding every search's starts (a start two searches share runs once)."""
    from cubli_mj.regions import KSection, run_searches

    limit_sets = list(RECOVERY_LIMITS) if limit_sets is None else list(limit_sets)
    searches = {(name, c, crit): KSection(*RECOVERY_LIMITS[name][1], points=points)
                for name in limit_sets for c in controllers
                for crit in (CRITERIA if name == "no limits" else CRITERIA[:1])}

    def evaluate(pending):
        out = {}
        for c in dict.fromkeys(c for _, c, _ in pending):
            keys = [k for k in pending if k[1] == c]
            starts = list(dict.fromkeys((k[0], float(x)) for k in keys for x in pending[k]))
            outcome = fleet_recovers(c, starts, duration)
            index = {start: i for i, start in enumerate(starts)}
            for k in keys:
                out[k] = outcome[k[2]][[index[k[0], float(x)] for x in pending[k]]]
        return out

    run_searches(searches, evaluate, rounds)
    return searches


def recovery_limit() -> ex.Outcome:
    """The largest phi = theta = psi = X (at rest, wheels at rest) lqr and lqr-exact recover from under three sets
    of limits (:data:`RECOVERY_LIMITS`), by k-section on fleets (:func:`recovery_searches`)."""

    base = ex.base_params("pendulum6dof")
    searches = recovery_searches()
    for key, search in searches.items():
        if search.lo is None:
            raise ValueError(f"{key}: no recovery from the bracket's bottom {search.hi} deg")
    limits = {name: {c: (searches[name, c, "settled"].lo, searches[name, c, "settled"].hi)
                     for c in ("lqr", "lqr-exact")} for name in RECOVERY_LIMITS}
    # the paper's idealization again, counting only falls: a slow recovery is still inside the domain
    free = ex.base_params("pendulum6dof", RECOVERY_LIMITS["no limits"][0])
    no_fall = {c: (searches["no limits", c, "no falls"].lo, searches["no limits", c, "no falls"].hi)
               for c in ("lqr", "lqr-exact")}
    # one run at each controller's last recovered tilt under the paper's idealization, for the log and figure
    runs = [run(f"{c} from {limits['no limits'][c][0]:.2f} deg, no limits", c, RECOVERY_DURATION_S,
                tilt_deg=limits["no limits"][c][0], params=free, overrides=RECOVERY_LIMITS["no limits"][0])
            for c in ("lqr", "lqr-exact")]
    predicted = momentum_capacity_limit_deg(base)

    def text(name, c):
        lo, hi = no_fall[c] if name == "no falls" else limits[name][c]
        return f"{lo:.2f} deg (beyond the bracket)" if hi is None else f"{lo:.2f} deg (fails at {hi:.2f})"

    def summary(name):
        return f"lqr recovers up to {text(name, 'lqr')}, lqr-exact up to {text(name, 'lqr-exact')}"

    free_lqr, free_exact = no_fall["lqr"][0], no_fall["lqr-exact"][0]
    claims = [
        ex.holds("abstract, section 1: the standard and the exact linearization 'are combined for obtaining a "
                 "sufficiently large domain of stability' (the exact linearization around the LQR recovers "
                 "from more than the LQR alone); the paper's model: no motor limits",
                 "largest X not fallen from in 10 s: lqr-exact > lqr (no limits)", free_exact > free_lqr,
                 evidence=f"not falling: {summary('no falls')}; within 0.1 deg after 10 s: {summary('no limits')}",
                 if_differs="from large starts lqr-exact spins the x and y wheels to 2-3e4 rad/s and leaves a "
                            "slowly decaying yaw oscillation (from 80 deg psi is still 0.24 deg at 10 s); from "
                            "about 81 deg it falls within 0.1 s. A probable cause, not isolated here: the wheels' "
                            "gyroscopic torque, which the paper's model (1) omits (docs/errata.md P4) and so the "
                            "exact linearization does not cancel, is large at those wheel speeds"),
        ex.not_comparable("abstract: 'asymptotic stabilization of the system in a large domain', behind motors",
                          "largest X recovered by lqr-exact: torque-only, assumed motors [deg]", None,
                          [limits["torque only"]["lqr-exact"][0], limits["assumed motors"]["lqr-exact"][0]],
                          "the paper has no motors; behind the ASSUMED 2 N m: " + summary("torque only")
                          + "; behind the assumed motors (2000 rad/s no-load): " + summary("assumed motors")
                          + f", where the wheels' momentum capacity predicts {predicted:.2f} deg for the linear "
                            "loop"),
    ]
    fig, axes = ex.figure(1, 2, "Recovery from phi = theta = psi = X at rest (no motor limits)")
    for r, style in zip(runs, ("-", "--")):
        x, tau, _ = paper_series(r.trajectory)
        for k, a in enumerate(ANGLES):
            axes[0, 0].plot(r.trajectory.t, np.degrees(x[:, k]), style, label=f"{a} ({r.label})")
            axes[0, 1].plot(r.trajectory.t, tau[:, k], style, label=f"tau_{'xyz'[k]}")
    label_axes(axes, ("angles [deg]", "torques [N m]"))
    return ex.Outcome(claims, {"recovery-limit": fig}, [r.logged for r in runs],
                      {"limits_deg": {n: {c: {"recovers": lo, "fails": hi} for c, (lo, hi) in d.items()}
                                      for n, d in limits.items()},
                       "no_limits_not_falling_deg": {c: {"recovers": lo, "fails": hi}
                                                      for c, (lo, hi) in no_fall.items()},
                       "momentum_capacity_limit_predicted_deg": predicted,
                       "k_section": {"points_per_round": RECOVERY_POINTS, "rounds": RECOVERY_ROUNDS,
                                     "runs": {" / ".join(k): s.as_dict()["runs"] for k, s in searches.items()},
                                     "bracket_deg": {n: list(b) for n, (_, b) in RECOVERY_LIMITS.items()}},
                       "run_duration_s": RECOVERY_DURATION_S})


# --- the region of attraction -----------------------------------------------------------------------------
#: the starts: Fig. 7's phi = theta = psi = X at rest, that rotation from upright turned about the vertical by
#: the direction (cubli_mj/regions.py; direction 0 is Fig. 7's own); 12 directions 30 deg apart; behind the
#: assumed motors (the parameter file's), 0-3 deg in 1 deg steps, then to 8 deg in 0.5 deg steps: the limits lie
#: between 3.5 and 6.5 deg (the diagonal's is 5.4 deg). (On the paper's model without motor limits every law
#: recovers from every direction out to 80 deg: the limits there lie beyond, along the diagonal, where
#: pendulum-recovery-limit finds them.)
ROA_DIRECTIONS_DEG = np.arange(0.0, 360.0, 30.0)
ROA_TILTS_DEG = np.concatenate([np.arange(0.0, 3.0 + 1e-9, 1.0), np.arange(3.5, 8.0 + 1e-9, 0.5)])
#: 5 s runs: the slowest recovered run (lqr-exact-wheels, its wheel loop) settles in ~4 s
ROA_DURATION_S = 5.0
ROA_CONTROLLERS = ("lqr-exact-wheels", "lqr-exact", "lqr", "none")


def capacity_limits_by_direction(params, directions_deg) -> dict[float, float]:
    """Per direction, the linear loop's limit behind the wheels' momentum capacity (:func:`momentum_capacity_limit_deg`,
    the x and y channels each needing m g z_G (2 zeta / omega_n) of their own angle): X_cap / max(|phi|, |theta|)
    of the turned start per degree of X (linear in X for small X)."""
    from cubli_mj import regions
    from cubli_mj.robots.pendulum6dof.robot import ROBOT

    x_cap = momentum_capacity_limit_deg(params)
    unit = 1e-3  # deg: small enough for the angles to be linear in X
    q1 = ROBOT.initial_state(params, unit, None)[0][:4]
    up = np.array([1.0, 0.0, 0.0, 0.0])
    out = {}
    for d in directions_deg:
        phi, theta, _ = np.degrees(conventions.euler_from_quaternion(regions.turned_attitude(q1, up, math.radians(d))))
        out[float(d)] = x_cap * unit / max(abs(phi), abs(theta))
    return out


def region_of_attraction() -> ex.Outcome:
    """Every controller's region of attraction from rest behind the assumed motors."""
    from cubli_mj import regions

    motors = ex.base_params(ROBOT_NAME)
    found = {c: regions.pivot_region(ROBOT_NAME, c, ROA_TILTS_DEG, ROA_DIRECTIONS_DEG, duration=ROA_DURATION_S,
                                     params=motors) for c in ROA_CONTROLLERS}
    predicted = capacity_limits_by_direction(motors, ROA_DIRECTIONS_DEG)
    step = float(ROA_TILTS_DEG[-1] - ROA_TILTS_DEG[-2])

    def off(c):
        per = found[c].largest_by_direction()
        return max(abs((per[d] or 0.0) - predicted[d]) for d in predicted)

    laws = ROA_CONTROLLERS[:3]
    claims = [
        ex.not_comparable("abstract: 'asymptotic stabilization of the system in a large domain', behind motors, in "
                          "every direction", "largest X recovered in every direction behind the assumed motors, "
                          + ", ".join(laws) + " [deg]", None, [found[c].largest_in_every_direction() for c in laws],
                          "the paper has no motors; behind the ASSUMED ones (2 N m, 2000 rad/s): "
                          + "; ".join(f"{c}: {found[c].describe()}" for c in laws)
                          + f". The wheels' momentum capacity, each tilt channel spending its own, predicts the "
                            f"linear loop's limit as {min(predicted.values()):.2f}-{max(predicted.values()):.2f} deg "
                            f"by direction ({predicted[0.0]:.2f} along Fig. 7's diagonal): lqr's grid limits lie "
                            f"within {off('lqr'):.2f} deg of it, lqr-exact's within {off('lqr-exact'):.2f} (grid step "
                            f"{step:g} deg); the wheel-speed feedback (lqr-exact-wheels) reaches further, as it "
                            "spends less of the wheels' speed; grid X = 0-3 deg in 1 deg steps, then to "
                            f"{ROA_TILTS_DEG[-1]:g} deg in {step:g} deg steps x {len(ROA_DIRECTIONS_DEG)} directions, "
                            f"{ROA_DURATION_S:g} s, recovered = back within max(2 % of the tilt, 0.1 deg) of upright"),
        ex.not_comparable("(no seed claim) the uncontrolled pendulum ('none')", "starts recovered behind the "
                          "assumed motors [fraction]", None, found["none"].fraction,
                          f"a baseline: {found['none'].describe()} (only the upright itself)"),
    ]
    fig = regions.region_figure("6-DOF pendulum, assumed motors: regions of attraction from phi = theta = psi = X\n"
                                "at rest (X [deg] outwards, the direction it is turned to around)", found,
                                columns=2, tilt_max=ROA_TILTS_DEG[-1])
    worst = found["lqr"]
    logged = []
    for row, kind in zip(worst.boundary(worst.worst_direction()), ("last recovered", "first failed")):
        if row is not None:
            logged.append(ex.logged_run(ROBOT_NAME, f"lqr, assumed motors: {kind}, X = {worst.tilt_deg[row]:g} deg "
                                        f"turned {worst.direction_deg[row]:g} deg", ROA_DURATION_S, controller="lqr",
                                        state=(worst.start[0][row], worst.start[1][row]), params=motors).logged)
    return ex.Outcome(claims, {"region-of-attraction": fig}, logged,
                      {"controllers": {c: r.summary() for c, r in found.items()},
                       "capacity_limit_by_direction_deg": {f"{d:g}": v for d, v in predicted.items()},
                       "grid": {"tilts_deg": ROA_TILTS_DEG.tolist(), "directions_deg": ROA_DIRECTIONS_DEG.tolist(),
                                "duration_s": ROA_DURATION_S}})


EXPERIMENTS = [
    ex.Experiment("pendulum-fig7", ROBOT_NAME, f"{SOURCE} Fig. 7, (14)-(16)", "closed loop from 5 deg", fig7),
    ex.Experiment("pendulum-fig8", ROBOT_NAME, f"{SOURCE} Fig. 8", "1 deg error on the phi measurement", fig8),
    ex.Experiment("pendulum-fig11", ROBOT_NAME, f"{SOURCE} Fig. 11, (24)", "wheel-speed feedback against the "
                  "phi measurement error", fig11),
    ex.Experiment("pendulum-recovery-limit", ROBOT_NAME, f"{SOURCE} abstract, sections 1 and 5",
                  "the largest start lqr and lqr-exact recover from", recovery_limit),
    ex.Experiment("pendulum-region-of-attraction", ROBOT_NAME, f"{SOURCE} abstract",
                  "every controller's region of attraction from rest", region_of_attraction),
]
