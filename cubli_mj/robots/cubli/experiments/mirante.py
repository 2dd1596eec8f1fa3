"""Mirante et al. (seed 001) §4.5: the ETH backstepping controller (47)-(48) in the seed's three simulation
scenarios, on the MuJoCo Cubli (Bobrow's Table 1 plant, not ETH's: the seed's figures carry no plant numbers).

The seed's scenarios start "at rest ... as it is laying on a table" with the body frame aligned to the inertial
frame: our identity quaternion, 54.7 deg from upright. Gravity then pulls with m g l sin(54.7 deg) = 0.73 N m,
more than the 0.5 N m motors (the seed notes "a physical implementation needs motors that are able to reach
those torques"), so each scenario is run twice: behind the real motor limits, and with the limits lifted as in
the seed's simulator (which has none).
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import experiments as ex
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.eth_model import CubliETH
from cubli_mj.robots.cubli.plant import CubliPlant

SOURCE = "Mirante et al. §4.5"
#: limits lifted and friction off: the seed's simulator has neither a motor model nor friction
UNLIMITED = ("motor.max_current=1e6", "motor.torque_limit=1e4", "motor.no_load_speed=1e6", "friction.enabled=false",
             "simulation.divergence_tilt_deg=90")
REAL_MOTORS = ("simulation.divergence_tilt_deg=90",)
#: "near the point of equilibrium" (4.5.2) gives no angle; 10 deg from upright, our default start
NEAR_TILT_DEG = 10.0
#: the 2 % band of |g - g_upright| defines settling (the seed reads its settling time off the g plot)
BAND = 0.02


def _g_series(params, traj):
    """g (body frame) and the momenta p_wh, p_ww of the seed's state along a trajectory."""
    eth = CubliETH(CubliPlant.from_params(params))
    x = np.array([eth.from_bobrow(q[:4], v[:3], v[3:]) for q, v in zip(traj.qpos, traj.qvel)])
    return eth, x


def _panels(params, traj):
    eth, x = _g_series(params, traj)
    return {
        "tilt [deg]": {"tilt": np.degrees([conventions.tilt_of(q) for q in traj.qpos])},
        "g body frame [m/s^2]": {f"g_{a}": x[:, k] for k, a in enumerate("xyz")},
        "p_wh [N m s]": {f"p_wh_{a}": x[:, 3 + k] for k, a in enumerate("xyz")},
        "p_ww [N m s]": {f"p_ww_{a}": x[:, 6 + k] for k, a in enumerate("xyz")},
        "wheel speeds [rad/s]": {f"omega_{k + 1}": traj.qvel[:, 3 + k] for k in range(3)},
        "motor torques [N m]": {f"tau_{k + 1}": traj.ctrl[:, k] for k in range(3)},
    }


def _settling(params, traj) -> float | None:
    """Last time |g - g_upright| leaves 2 % of its initial value (None if it ends outside)."""
    eth, x = _g_series(params, traj)
    err = np.linalg.norm(x[:, :3] + eth.g * conventions.DIAGONAL, axis=1)
    outside = np.nonzero(err > BAND * err[0])[0]
    if len(outside) and outside[-1] == len(err) - 1:
        return None
    return round(float(traj.t[outside[-1] + 1]), 6) if len(outside) else 0.0


def _turning_points(params, traj) -> int:
    """How many times the components of g reverse direction (extrema of g_x, g_y, g_z, summed)."""
    _, x = _g_series(params, traj)
    slope = np.sign(np.diff(x[:, :3], axis=0))
    slope = slope[np.all(slope != 0, axis=1)]  # ignore exactly flat samples (at rest after settling)
    return int(np.sum(slope[1:] != slope[:-1]))


def _run(label, overrides, qvel, duration):

    params = ex.base_params("cubli", overrides)
    state = (np.concatenate([[1.0, 0.0, 0.0, 0.0], np.zeros(3)]), np.asarray(qvel, float))
    return ex.logged_run("cubli", label, duration, controller="backstepping", state=state, params=params,
                       overrides=overrides, series=_panels)


def _figure(title, runs):
    fig, axes = ex.figure(2, 2, title)
    for run, style in zip(runs, ("-", "--")):
        eth, x = _g_series(run.params, run.trajectory)
        t = run.trajectory.t
        for k, a in enumerate("xyz"):
            axes[0, 0].plot(t, x[:, k], style, label=f"g_{a} ({run.label})")
            axes[0, 1].plot(t, x[:, 6 + k], style, label=f"p_ww_{a}")
            axes[1, 0].plot(t, run.trajectory.qvel[:, 3 + k], style, label=f"omega_{k + 1}")
            axes[1, 1].plot(t, run.trajectory.ctrl[:, k], style, label=f"T_{k + 1}")
    for ax, name in zip(axes.flat, ("g, body frame [m/s^2]", "wheel momentum p_ww [N m s]",
                                    "wheel speed [rad/s]", "torque T [N m] (symmetric log)")):
        ax.set_ylabel(name)
        ax.set_xlabel("time [s]")
    axes[1, 1].set_yscale("symlog", linthresh=0.1)  # 100 N m from a face and 0.1 N m near upright on one axis
    axes[0, 0].legend(fontsize="x-small")
    return fig


def scenario_451() -> ex.Outcome:
    free = _run("limits lifted", UNLIMITED, np.zeros(6), 3.0)
    real = _run("real motors", REAL_MOTORS, np.zeros(6), 3.0)
    t_free = _settling(free.params, free.trajectory)
    peak = float(np.abs(free.trajectory.ctrl).max())
    eth, x = _g_series(free.params, free.trajectory)
    g_end = x[-1, :3]
    g_angle = math.degrees(math.acos(min(1.0, float(-g_end @ conventions.DIAGONAL) / float(np.linalg.norm(g_end)))))
    z_torque = float(np.abs(free.trajectory.ctrl[:, 2]).max())
    claims = [
        ex.holds("the backstepping controller brings the Cubli from rest on a face to balance on its vertex "
                 "(the seed's simulator has no motor limit)", "balanced within 3 s, limits lifted",
                 (not free.trajectory.diverged) and free.summary["final_tilt_deg"] < 0.2,
                 evidence=f"final tilt {free.summary['final_tilt_deg']:.3g} deg, settled (2 % of g) at {t_free} s",
                 if_differs="the law does not reach the vertex on this plant"),
        ex.within("at the equilibrium g is parallel to m: its three components are equal", "angle between -g and "
                  "m after 3 s [deg]", g_angle, upper=0.1,
                  if_agrees=f"the law leaves a small lean ({g_angle:.2f} deg) while it slowly brakes the wheels' "
                            "momentum (the delta = 1e-4 term), which vanishes with it",
                  if_differs="the final attitude is not the upright one"),
        ex.within("the action on the z axis is 0 in this initial condition", "max |T_3| [N m]", z_torque,
                  upper=1e-6, if_differs="the start is not symmetric in x and y, or the law couples z in"),
        ex.holds("torques are very high at the beginning: a physical implementation needs motors able to reach "
                 "them", "the real 0.5 N m motors cannot lift it (it falls)", real.trajectory.diverged or
                 real.summary["final_tilt_deg"] > 10.0,
                 evidence=f"peak torque asked with the limits lifted {peak:.1f} N m; behind the real motors: "
                          f"{real.summary['divergence_reason'] or 'final tilt %.1f deg' % real.summary['final_tilt_deg']}",
                 if_differs="the real motors were enough, contrary to the seed's warning"),
    ]
    return ex.Outcome(claims, {"scenario-4.5.1": _figure("Mirante 4.5.1: from rest on a face", [free, real])},
                      [free.logged, real.logged],
                      {"settling_time_s": t_free, "peak_torque_Nm": peak, "final_g": g_end,
                       "real_motors_diverged": real.trajectory.diverged})


def _near(label, overrides) -> ex.SimRun:

    return ex.logged_run("cubli", label, 3.0, controller="backstepping", tilt_deg=NEAR_TILT_DEG,
                       params=ex.base_params("cubli", overrides), overrides=overrides, series=_panels)


def scenario_452() -> ex.Outcome:
    """Torques and wheel speeds from near the equilibrium against those from a face, both with the limits
    lifted (the seed's simulator); then the near start behind the real motors."""
    far = _run("from a face", UNLIMITED, np.zeros(6), 3.0)
    near = _near(f"from {NEAR_TILT_DEG:g} deg", UNLIMITED)
    real = _near(f"from {NEAR_TILT_DEG:g} deg, real motors", REAL_MOTORS)
    peak_far = float(np.abs(far.trajectory.ctrl).max())
    peak_near = float(np.abs(near.trajectory.ctrl).max())
    wheel_far = far.summary["max_abs_wheel_speed_rad_s"]
    wheel_near = near.summary["max_abs_wheel_speed_rad_s"]
    claims = [
        ex.holds("near the equilibrium the torques needed are lower than from a face", "peak torque near < "
                 "peak torque from a face (limits lifted)", peak_near < peak_far,
                 evidence=f"{peak_near:.3f} N m from {NEAR_TILT_DEG:g} deg vs {peak_far:.1f} N m",
                 if_differs="starting near upright needed more torque"),
        ex.holds("lower torques go with lower wheel momentum and speeds", "peak wheel speed near < from a face "
                 "(limits lifted)", wheel_near < wheel_far, evidence=f"{wheel_near:.0f} vs {wheel_far:.0f} rad/s",
                 if_differs="the wheels spun faster from near upright"),
        ex.holds("from near the equilibrium the real motors suffice", "balanced behind the 0.5 N m limit",
                 (not real.trajectory.diverged) and real.summary["final_tilt_deg"] < 0.2,
                 evidence=f"final tilt {real.summary['final_tilt_deg']:.3g} deg, peak torque asked "
                          f"{np.abs(real.trajectory.controller_ctrl).max():.3f} N m",
                 if_differs="the backstepping law saturates the real motors even from near upright"),
    ]
    return ex.Outcome(claims, {"scenario-4.5.2": _figure("Mirante 4.5.2: near the equilibrium", [near, far])},
                      [near.logged, far.logged, real.logged],
                      {"peak_torque_near_Nm": peak_near, "peak_torque_face_Nm": peak_far,
                       "peak_wheel_speed_near_rad_s": wheel_near, "peak_wheel_speed_face_rad_s": wheel_far,
                       "near_tilt_deg": NEAR_TILT_DEG, "real_motors_final_tilt_deg": real.summary["final_tilt_deg"]})


def scenario_453() -> ex.Outcome:

    params = ex.base_params("cubli", UNLIMITED)
    eth = CubliETH(CubliPlant.from_params(params))
    # "an initial high angular momentum to the vertex acting around x": p_wh = (0.1, 0, 0) N m s with the wheels
    # at rest in the inertial sense (p_ww = 0); the seed gives no number (0.1 N m s is 16.6 rad/s of body spin)
    w = eth.Theta_hat_inv @ np.array([0.1, 0.0, 0.0])
    spun = _run("p_wh = 0.1 N m s about x", UNLIMITED, np.concatenate([w, -w]), 3.0)
    rest = _run("at rest (4.5.1)", UNLIMITED, np.zeros(6), 3.0)
    t_spun = _settling(spun.params, spun.trajectory)
    t_rest = _settling(rest.params, rest.trajectory)
    turns_spun, turns_rest = (_turning_points(r.params, r.trajectory) for r in (spun, rest))
    claims = [
        ex.close_to("settling time about 0.7 s (read off the g plot), less than 1 s", "2 % settling of g [s]",
                    0.7, t_spun, 0.2,
                    if_differs="the seed's plant is ETH's Cubli (other inertias and mass), ours Bobrow's, and its "
                               "initial momentum is not given (0.1 N m s assumed); the law's gains are the same"),
        ex.within("settling is less than 1 second", "2 % settling of g [s]", t_spun, upper=1.0,
                  if_differs="the spin slows the convergence past 1 s on this plant"),
        ex.holds("the exponential convergence of g is kept with the spin", "g settles to upright within 3 s",
                 t_spun is not None and spun.summary["final_tilt_deg"] < 0.2,
                 evidence=f"settled at {t_spun} s (at rest {t_rest} s)", if_differs="the spin prevents convergence"),
        ex.not_comparable("the shape of g's convergence is waved by the spin", "turning points of g's components "
                          "(spun, at rest)", None, [turns_spun, turns_rest],
                          "'waved' is read off a figure the text conversion lost; both runs have a few turning "
                          "points, which by themselves do not say which curve the seed calls waved"),
    ]
    return ex.Outcome(claims, {"scenario-4.5.3": _figure("Mirante 4.5.3: initial vertex momentum", [spun, rest])},
                      [spun.logged, rest.logged],
                      {"settling_time_s": t_spun, "settling_time_at_rest_s": t_rest,
                       "initial_p_wh_Nms": [0.1, 0.0, 0.0]})


EXPERIMENTS = [
    ex.Experiment("mirante-4.5.1", "cubli", f"{SOURCE}.1", "backstepping from rest on a face to the vertex",
                  scenario_451),
    ex.Experiment("mirante-4.5.2", "cubli", f"{SOURCE}.2", "backstepping from near the equilibrium", scenario_452),
    ex.Experiment("mirante-4.5.3", "cubli", f"{SOURCE}.3", "backstepping with an initial vertex momentum",
                  scenario_453),
]
