"""Bobrow (seed 000) §4.5: the model's validation simulations (Figs. 22-36) rerun on the MuJoCo Cubli.

The thesis validates its model (4.124) with friction neglected and, in most simulations, "the reaction wheels
assumed to be fixed": it keeps omega_w' = 0 in (4.124), which leaves the rigid body I_c-bar of (4.86) (the
structure with the wheels' transverse inertias, without their axial inertia I_w). In MuJoCo the wheels are
free, frictionless hinges driven by zero torque; no torque acts on a wheel about its axis, so its absolute spin
omega_i + omega_wi stays what it was. Starting the wheels at omega_w(0) = -omega(0) (relative to the structure)
therefore keeps them at rest in space, and the MuJoCo plant is exactly the thesis's rigid body I_c-bar (the
wheels' relative rates then follow -omega). (4.127), (4.136)-(4.137) start at rest, where both readings agree.
Where a run starts with the wheels at rest relative to the structure instead, its label says so.

Four experiments, one per group of figures:

* ``bobrow-4.5-invariants`` (Figs. 22-24): Simulations 1a and 2, energy (4.126), H_z and H_z' (4.129);
* ``bobrow-4.5-static-equilibria`` (Figs. 25-28): q_s and q_u (4.131)-(4.137), Simulations 3 and 4;
* ``bobrow-4.5-dynamic-equilibria`` (Figs. 29-35): single spin (4.138), precession-nutation-spin (4.139)-(4.143)
  against the top's equations (4.141), steady precession (4.144)-(4.146) (Simulations 5-8);
* ``bobrow-4.5-poinsot`` (Fig. 36): Simulations 9 and 10, gravity off, the momentum sphere and energy ellipsoid
  (4.147)-(4.149).

The printed numbers (precession rates, omega_c(0)) and the principal moments are those of
:mod:`cubli_mj.robots.cubli.crosscheck` (docs/errata.md E3, E4).
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import experiments as ex
from cubli_mj import quaternion as quat
from cubli_mj.mujoco_runs import to_gyrostat_state
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.analytic import CubliAnalytic
from cubli_mj.robots.cubli.crosscheck import THESIS_PRECESSION_OMEGA, THESIS_PRECESSION_RATES, steady_precession_rates
from cubli_mj.robots.cubli.plant import CubliPlant

SOURCE = "Bobrow §4.5"
#: friction neglected (§4.5), no motor torque; the divergence check is off (q_s is 180 deg from upright)
FREE = ("friction.enabled=false", "simulation.integrator=RK4", "simulation.divergence_tilt_deg=181")
#: Simulations 9-10 neglect gravity (§4.5.3)
NO_GRAVITY = FREE + ("environment.gravity=0",)
#: principal frame of I_c-bar (Fig. 34), body frame columns: at q_u axes 1, 2, 3 coincide with world x, y, z
#: (axis 3 is the diagonal d). Euler angles are those of this frame (precession psi, nutation theta, spin phi)
PRINCIPAL = quat.to_matrix(conventions.q_upright()).T
#: the thesis's nutation of (4.139)/(4.143) and spins of (4.138)/(4.140)
NUTATION = math.radians(10.0)
SPIN_5, SPIN_6 = 2 * math.pi, 20 * math.pi
#: RK4 at h = 1 ms: energy/momentum error ~ (omega h)^4 of the exchanged amount; with |omega| <= 15 rad/s (the swing
#: of Simulation 1a) that is 5e-8 of ~1.4 J, so 1e-6 J leaves a factor 10 of margin
ENERGY_TOL_J = 1e-6
MOMENTUM_TOL = 1e-8  # N m s
MOMENTUM_WHY = ("tolerance: RK4's relative error (omega h)^4 ~ 1e-11 at |omega| = 1.7 rad/s on |H| ~ 0.01 N m s; "
                "1e-8 is the cross-check's bound, set for 30 rad/s wheels")


# --- runs and measured quantities ----------------------------------------------------------------------
def _analytic(params) -> CubliAnalytic:
    return CubliAnalytic(CubliPlant.from_params(params, friction=False))


def _states(traj) -> np.ndarray:
    return np.array([to_gyrostat_state(p, v) for p, v in zip(traj.qpos, traj.qvel)])


def _energies(params, traj):
    """T, V, E = T + V of (4.126) along a trajectory [J]."""
    model = _analytic(params)
    x = _states(traj)
    E = np.array([model.energy(s) for s in x])
    V = np.array([model.m * model.g * float(model.up_in_body(s[0:4]) @ model.r_c) for s in x])
    return E - V, V, E


def _momenta(params, traj):
    """H_z (the vertical projection) and H_z' = sum(H) (4.129), H the total angular momentum (body frame)."""
    model = _analytic(params)
    x = _states(traj)
    return (np.array([model.momentum_vertical(s) for s in x]),
            np.array([float(np.sum(model.momentum_body(s))) for s in x]))


def euler_angles(q) -> tuple[float, float, float]:
    """(precession psi, nutation theta, spin phi) [rad]: z-x-z Euler angles of the principal frame, R(q) P =
    Rz(psi) Rx(theta) Rz(phi). At theta = 0 psi and phi turn about the same axis and only their sum is defined:
    it is given to phi (psi = 0)."""
    R = quat.to_matrix(q) @ PRINCIPAL
    theta = math.atan2(math.hypot(R[0, 2], R[1, 2]), R[2, 2])  # not acos: exact near theta = 0
    if math.sin(theta) < 1e-6:
        return 0.0, theta, math.atan2(R[1, 0], R[0, 0])
    return math.atan2(R[0, 2], -R[1, 2]), theta, math.atan2(R[2, 0], R[2, 1])


def _euler_series(traj) -> np.ndarray:
    """(N, 3) unwrapped psi, theta, phi, with psi and phi counted from their initial values ((4.143): 0)."""
    e = np.array([euler_angles(q[:4]) for q in traj.qpos])
    e[:, 0] = np.unwrap(e[:, 0])
    e[:, 2] = np.unwrap(e[:, 2])
    e[:, 0] -= e[0, 0]
    e[:, 2] -= e[0, 2]
    return e


def _rate(t, angle) -> float:
    """Mean rate [rad/s] of an unwrapped angle: its least-squares slope."""
    return float(np.polyfit(t, angle, 1)[0])


def _panels(params, traj):
    T, V, E = _energies(params, traj)
    Hz, Hd = _momenta(params, traj)
    e = np.degrees(_euler_series(traj))
    return {
        "quaternion": {f"q_{k}": traj.qpos[:, k] for k in range(4)},
        "energy (4.126) [J]": {"T": T, "V": V, "E": E},
        "momentum (4.129) [N m s]": {"H_z": Hz, "H_z'": Hd},
        "Euler angles [deg]": {"precession": e[:, 0], "nutation": e[:, 1], "spin": e[:, 2]},
        "body rates [rad/s]": {f"omega_{a}": traj.qvel[:, k] for k, a in enumerate("xyz")},
        "wheel speeds [rad/s]": {f"omega_{k + 1}": traj.qvel[:, 3 + k] for k in range(3)},
    }


def _run(label: str, duration: float, q, omega, wheels_still_in_space: bool = True, overrides=FREE):
    """An unforced run from attitude ``q`` and body rate ``omega``; the wheels at rest in space (omega_w = -omega,
    the thesis's "fixed" wheels, see the module docstring) or at rest relative to the structure."""
    omega = np.asarray(omega, float)
    qvel = np.concatenate([omega, -omega if wheels_still_in_space else np.zeros(3)])
    return ex.logged_run("cubli", label, duration, controller="none", overrides=overrides,
                       state=(np.concatenate([q, np.zeros(3)]), qvel), series=_panels)


def _drift(q0, traj) -> np.ndarray:
    """Rotation angle [rad] between q0 and each sample's attitude."""
    return np.array([quat.angle_between(q0, q[:4]) for q in traj.qpos])


# --- drawings of the lost schematic figures -------------------------------------------------------------
_CUBE_EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]


def _axes3d(fig, axes, k):
    """Replace the k-th axes of an ``ex.figure`` grid by a 3-D one."""
    rows, cols = axes.shape
    axes.flat[k].remove()
    ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    return ax


def _draw_cube(ax, q, l: float, colour="0.4", arrows=()):
    """The cube's edges at attitude q (world frame), and arrows ``(body vector, label, colour)`` from O."""
    corners = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], float) * l
    world = corners @ quat.to_matrix(q).T
    for a, b in _CUBE_EDGES:
        ax.plot(*world[[a, b]].T, color=colour, linewidth=0.8)
    R = quat.to_matrix(q)
    for v, label, c in arrows:
        w = R @ np.asarray(v, float)
        ax.quiver(0, 0, 0, *w, color=c, arrow_length_ratio=0.15)
        ax.text(*(1.08 * w), label, color=c, fontsize="small")
    ax.set_box_aspect((1, 1, 1))
    lim = 1.05 * l * math.sqrt(3)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_zlim(-lim, lim)


# --- 4.5.1 -------------------------------------------------------------------------------------------------
def _pendulum_period(params) -> float:
    """Period [s] of Simulation 1a: from q = identity at rest the Cubli swings as a plane pendulum about the
    horizontal principal axis (d x z), the free wheels staying at rest in space, with inertia I_o and amplitude
    pi - phi_u from the hanging position: 4 K(sin(amp/2)) / sqrt(m_c g |r_c| / I_o), K by the AGM."""
    plant = CubliPlant.from_params(params, friction=False)
    k = math.sin((math.pi - conventions.PHI_UP) / 2)
    a, b = 1.0, math.sqrt(1 - k * k)
    while abs(a - b) > 1e-15:
        a, b = (a + b) / 2, math.sqrt(a * b)
    return 4 * (math.pi / (2 * a)) / math.sqrt(plant.gravity_stiffness / plant.I_tilt)


def invariants() -> ex.Outcome:
    """Figs. 22-23 (Simulation 1a: from (4.127), quaternion and energy) and Fig. 24 (Simulation 2: (4.130),
    H_z and H_z' (4.129)); Simulation 2 is also run with the wheels at rest relative to the structure."""
    identity = np.array([1.0, 0, 0, 0])
    sim1 = _run("simulation 1a", 10.0, identity, np.zeros(3))
    sim2 = _run("simulation 2", 10.0, identity, np.ones(3))
    sim2r = _run("simulation 2, wheels at rest on the structure", 10.0, identity, np.ones(3), False)
    t1 = sim1.trajectory.t
    T, V, E = _energies(sim1.params, sim1.trajectory)
    dE = float(np.max(np.abs(E - E[0])))
    exchanged = float(np.max(T))
    # the period: the first return to q(0) after the swing (drift minimum past the half period)
    drift = _drift(identity, sim1.trajectory)
    predicted = _pendulum_period(sim1.params)
    later = t1 > predicted / 2
    k = int(np.argmin(np.where(later, drift, np.inf)))
    period = float(t1[k])
    if 0 < k < len(drift) - 1:  # refine the return time with a parabola through the three samples around it
        y0, y1, y2 = drift[k - 1:k + 2]
        if y0 - 2 * y1 + y2 > 0:
            period += (t1[1] - t1[0]) * (y0 - y2) / (2 * (y0 - 2 * y1 + y2))
    mom = {}
    for run in (sim2, sim2r):
        Hz, Hd = _momenta(run.params, run.trajectory)
        mom[run.label] = (Hz, Hd, float(np.max(np.abs(Hz - Hz[0]))), float(np.max(np.abs(Hd - Hd[0]))))
    Hz2, Hd2, dHz, dHd = mom["simulation 2"]
    _, _, dHz_r, dHd_r = mom["simulation 2, wheels at rest on the structure"]
    claims = [
        ex.within("Simulation 1a (4.127), Fig. 23: the mechanical energy E = T + V (4.126) remains unchanged",
                  "max |E(t) - E(0)| over 10 s [J]", dE, upper=ENERGY_TOL_J,
                  if_agrees=f"the kinetic energy reaches {exchanged:.3f} J and returns; tolerance: RK4 at h = 1 ms "
                            "with |omega| <= 15 rad/s errs by ~(omega h)^4 = 5e-8 of the 1.4 J exchanged",
                  if_differs="the MuJoCo plant dissipates or creates energy (friction left on, or integrator error)"),
        ex.holds("Simulation 1a, Figs. 22-23: the Cubli presents some kind of periodic motion",
                 "returns to q(0) after one period, period = plane pendulum's", drift[k] < 1e-4
                 and abs(period - predicted) < 1e-4 * predicted,
                 evidence=f"back at q(0) to {drift[k]:.2g} rad after {period:.5f} s; the plane pendulum of "
                          f"inertia I_o about d x z with amplitude pi - phi_u gives {predicted:.5f} s",
                 if_differs="the motion from (4.127) is not the periodic swing of a plane pendulum"),
        ex.within("Simulation 2 (4.130), Fig. 24: H_z, the momentum along gravity (4.129), remains unchanged",
                  "max |H_z(t) - H_z(0)| over 10 s [N m s]", dHz, upper=MOMENTUM_TOL, if_agrees=MOMENTUM_WHY,
                  if_differs="gravity (horizontal torque) changes the vertical momentum: a model error"),
        ex.within("Simulation 2, Fig. 24: H_z' = sum(I_c omega) (4.129), the momentum along the diagonal, remains "
                  "unchanged", "max |H_z'(t) - H_z'(0)| over 10 s [N m s]", dHd, upper=MOMENTUM_TOL,
                  if_agrees=MOMENTUM_WHY,
                  if_differs="a torque about the symmetry axis appears: a model error"),
        ex.within("(not in the thesis) with the wheels at rest on the structure instead, H_z and H_z' still remain "
                  "unchanged (the wheels' spins, equal, stay along the diagonal)", "max drift of H_z, H_z' [N m s]",
                  max(dHz_r, dHd_r), upper=MOMENTUM_TOL,
                  if_differs="the free wheels exchange momentum about the diagonal with the structure"),
        ex.not_comparable("Figs. 22-24 (the curves)", "E(0), H_z(0), H_z'(0) and the period",
                          None, {"E0_J": float(E[0]), "H_z0_Nms": float(Hz2[0]), "H_zp0_Nms": float(Hd2[0]),
                                 "period_s": period},
                          "the figures were lost in the text conversion; the thesis prints no value off them"),
    ]
    figs = {}
    fig, axes = ex.figure(1, 1, "Fig. 22: Simulation 1a - invariant analysis (quaternion)")
    for j in range(4):
        axes[0, 0].plot(t1, sim1.trajectory.qpos[:, j], label=f"q_{j}")
    axes[0, 0].set(xlabel="time [s]", ylabel="q")
    axes[0, 0].legend(fontsize="x-small")
    figs["fig22"] = fig
    fig, axes = ex.figure(1, 1, "Fig. 23: Simulation 1a - invariant analysis (energy)")
    for y, name in ((T, "kinetic T"), (V, "potential V"), (E, "total E")):
        axes[0, 0].plot(t1, y, label=name)
    axes[0, 0].set(xlabel="time [s]", ylabel="energy [J]")
    axes[0, 0].legend(fontsize="x-small")
    figs["fig23"] = fig
    fig, axes = ex.figure(2, 1, "Fig. 24: Simulation 2 - invariant analysis (angular momentum)")
    for run, style in ((sim2, "-"), (sim2r, "--")):
        Hz, Hd, *_ = mom[run.label]
        axes[0, 0].plot(run.trajectory.t, Hz, style, label=run.label)
        axes[1, 0].plot(run.trajectory.t, Hd, style, label=run.label)
    axes[0, 0].set(ylabel="H_z [N m s]")
    axes[1, 0].set(xlabel="time [s]", ylabel="H_z' [N m s]")
    axes[0, 0].legend(fontsize="x-small")
    figs["fig24"] = fig
    details = {"energy_drift_J": dE, "max_kinetic_energy_J": exchanged, "period_s": period,
               "pendulum_period_s": predicted, "H_z_drift_Nms": dHz, "H_zp_drift_Nms": dHd,
               "wheels_on_structure_drifts_Nms": [dHz_r, dHd_r]}
    return ex.Outcome(claims, figs, [sim1.logged, sim2.logged, sim2r.logged], details)


# --- 4.5.2.1 -----------------------------------------------------------------------------------------------
def _printed_q_s() -> np.ndarray:
    """q_s as printed in (4.135)."""
    a, b = math.sqrt(2 / 3 * (3 - math.sqrt(3))) / 2, math.sqrt(1 / 3 * (3 + math.sqrt(3))) / 2
    return np.array([a, -b, b, 0.0])


def _printed_q_u() -> np.ndarray:
    """q_u as printed in (4.135)."""
    a, b = math.sqrt(2 / 3 * (3 + math.sqrt(3))) / 2, math.sqrt(1 / 3 * (3 - math.sqrt(3))) / 2
    return np.array([a, b, -b, 0.0])


def static_equilibria() -> ex.Outcome:
    """Figs. 25-26 (the equilibrium positions and their quaternions (4.131)-(4.135), drawn) and Figs. 27-28
    (Simulations 3 and 4: at rest at q_s (4.136) and q_u (4.137))."""
    q_s, q_u = conventions.q_hanging(), conventions.q_upright()
    sim3 = _run("simulation 3 (q_s)", 10.0, q_s, np.zeros(3))
    sim4 = _run("simulation 4 (q_u)", 10.0, q_u, np.zeros(3))
    plant = CubliPlant.from_params(sim3.params, friction=False)
    d3, d4 = _drift(q_s, sim3.trajectory), _drift(q_u, sim4.trajectory)
    t = sim4.trajectory.t
    held_2s = float(np.max(d4[t <= 2.0]))
    held = float(np.max(d4))
    # the unstable pole: the drift grows as exp(lambda t) from well above the rounding floor until the fall
    # (the window stops at the first sample past 1e-3 rad: later the Cubli swings through q_s and back)
    fall = int(np.argmax(d4 > 1e-3)) if np.any(d4 > 1e-3) else len(d4)
    grow = np.nonzero(d4[:fall] > 1e-10)[0]
    rate = float(np.polyfit(t[grow], np.log(d4[grow]), 1)[0]) if len(grow) > 10 else None
    pole = math.sqrt(plant.gravity_stiffness / plant.I_tilt)
    t_1deg = round(float(t[np.argmax(d4 > math.radians(1.0))]), 3) if np.any(d4 > math.radians(1.0)) else None
    rate_text = f"{rate:.4f} 1/s" if rate is not None else "not measurable (fewer than 10 samples above 1e-10 rad)"
    printed_err = max(float(np.max(np.abs(_printed_q_s() - q_s))), float(np.max(np.abs(_printed_q_u() - q_u))))
    claims = [
        ex.within("(4.131)-(4.135): q_s and q_u as printed are the rotations by phi_s, phi_u about e_s, e_u",
                  "max |printed (4.135) - constructed quaternion|", printed_err, upper=1e-15,
                  if_differs="the closed forms of (4.135) do not follow from (4.132)-(4.134)"),
        ex.within("Simulation 3, Fig. 27: at rest at q_s the quaternion remains unchanged",
                  "max rotation from q_s over 10 s [rad]", float(np.max(d3)), upper=1e-12,
                  if_differs="the stable equilibrium drifts: the gravity torque at q_s is not zero"),
        ex.within("Simulation 4, Fig. 28: at rest at q_u the quaternion remains unchanged",
                  "max rotation from q_u over the 10 s run [rad]", held, upper=1e-6,
                  if_agrees="exactly unchanged: rounding has not grown past 1e-6 rad within the run",
                  if_differs=f"rounding (~1e-16) grows at the unstable pole {pole:.2f} 1/s (measured {rate_text}): "
                             f"the drift is {held_2s:.2g} rad over the first 2 s but passes 1 deg at t = {t_1deg} s "
                             "and the Cubli falls through q_s; the thesis's integrator may have kept the exact "
                             "zero longer, and its Fig. 28 (duration, scale) is lost"),
        ex.holds("q_u is the unstable equilibrium (§4.5.2.1)", "the drift from q_u grows as exp(lambda t) at the "
                 "open-loop pole sqrt(m_c g |r_c| / I_o), within 2 %", rate is not None and abs(rate / pole - 1) < 0.02,
                 evidence=f"growth rate {rate_text} against the pole {pole:.4f} rad/s (the thesis's (5.7) prints "
                          f"{pole * math.sqrt(2):.3f}, docs/errata.md E1); past 1 deg at t = {t_1deg} s, then it "
                          "swings through q_s and back",
                 if_differs="the drift from q_u does not grow at the linearized rate"),
    ]
    figs = {}
    l = plant.l
    r_c = 0.5 * l * np.ones(3)
    fig, axes = ex.figure(1, 2, "Fig. 25: Cubli static equilibrium positions", row_height_in=4.0)
    for k, (q, name) in enumerate(((q_s, "a) stable q_s"), (q_u, "b) unstable q_u"))):
        ax = _axes3d(fig, axes, k)
        _draw_cube(ax, q, l, arrows=((r_c, "r_c", "C3"),))
        ax.set_title(name)
    figs["fig25"] = fig
    fig, axes = ex.figure(1, 2, "Fig. 26: rotation quaternions of the equilibria (4.131)-(4.135)",
                          row_height_in=4.0)
    for k, (q, e, name) in enumerate(((q_s, -conventions.E_UP, "s"), (q_u, conventions.E_UP, "u"))):
        ax = _axes3d(fig, axes, k)
        _draw_cube(ax, np.array([1.0, 0, 0, 0]), l, colour="0.75", arrows=(
            (r_c, "r_s0", "C0"), (quat.rotate(q, r_c), f"r_s{name}", "C3"), (l * e, f"e_{name}", "C2")))
        ax.set_title(f"{'a) stable' if name == 's' else 'b) unstable'}: phi_{name} = "
                     f"{math.degrees(2 * math.acos(q[0])):.2f} deg")
    figs["fig26"] = fig
    for stem, run, title in (("fig27", sim3, "Fig. 27: Simulation 3 - static equilibrium stable (quaternion)"),
                             ("fig28", sim4, "Fig. 28: Simulation 4 - static equilibrium unstable (quaternion)")):
        fig, axes = ex.figure(1, 1, title)
        for j in range(4):
            axes[0, 0].plot(run.trajectory.t, run.trajectory.qpos[:, j], label=f"q_{j}")
        axes[0, 0].set(xlabel="time [s]", ylabel="q")
        axes[0, 0].legend(fontsize="x-small")
        figs[stem] = fig
    details = {"q_s": q_s, "q_u": q_u, "q_s_drift_rad": float(np.max(d3)), "q_u_drift_2s_rad": held_2s,
               "q_u_drift_rad": held, "q_u_growth_rate_per_s": rate, "open_loop_pole_rad_s": pole,
               "q_u_time_to_1_deg_s": t_1deg}
    return ex.Outcome(claims, figs, [sim3.logged, sim4.logged], details)


# --- 4.5.2.2 -----------------------------------------------------------------------------------------------
def top_equations(I_o: float, I: float, mgr: float, state0, t_eval, printed_third: bool = False) -> np.ndarray:
    """Integrate the symmetric top (4.141) from ``state0`` = (psi, theta, phi, psi', theta', phi'); returns
    (len(t_eval), 3) angles. The third equation, d/dt (phi' + psi' cos theta) = 0, is printed in (4.141) with
    psi' cos theta where psi'' cos theta belongs; ``printed_third`` integrates it as printed."""
    from scipy.integrate import solve_ivp

    def rhs(_, s):
        psi, th, phi, dpsi, dth, dphi = s
        w3 = dpsi * math.cos(th) + dphi
        ddth = dpsi ** 2 * math.sin(th) * math.cos(th) + (mgr * math.sin(th) - I * dpsi * w3 * math.sin(th)) / I_o
        ddpsi = (I * dth * w3 - 2 * I_o * dpsi * dth * math.cos(th)) / (I_o * math.sin(th))
        ddphi = (-dpsi if printed_third else -ddpsi) * math.cos(th) + dpsi * dth * math.sin(th)
        return [dpsi, dth, dphi, ddpsi, ddth, ddphi]

    sol = solve_ivp(rhs, (t_eval[0], t_eval[-1]), state0, method="DOP853", t_eval=t_eval, rtol=1e-11, atol=1e-12)
    return sol.y[:3].T


def _omega_precession(spin: float, rate: float, q) -> np.ndarray:
    """Body rate of the top spinning at ``spin`` about the diagonal and precessing at ``rate`` about the vertical:
    omega = phi' d + psi' up (4.143), up the vertical in the body frame."""
    return spin * conventions.DIAGONAL + rate * quat.to_matrix(q).T @ np.array([0.0, 0.0, 1.0])


def dynamic_equilibria() -> ex.Outcome:
    """Figs. 29 and 31 (the motions and q_ne (4.139), drawn), Fig. 30 (Simulation 5: spin (4.138)), Figs. 32-33
    (Simulation 6: (4.140), Euler angles and centre of mass; Simulation 7, the top's equations (4.141) from
    (4.143), drawn over Fig. 32), Fig. 34 (principal moments (4.142), drawn) and Fig. 35 (Simulation 8: steady
    precession (4.144)-(4.146))."""
    q_u = conventions.q_upright()
    q_ne = conventions.q_tilted(NUTATION)
    sim5 = _run("simulation 5 (spin)", 2.0, q_u, SPIN_5 * conventions.DIAGONAL)
    sim6 = _run("simulation 6 (precession, nutation, spin)", 5.0, q_ne, SPIN_6 * conventions.DIAGONAL)
    plant = CubliPlant.from_params(sim5.params, friction=False)
    I_o, I, mgr = plant.I_tilt, plant.I_spin, plant.gravity_stiffness
    psi1, psi2 = steady_precession_rates(I_o, I, mgr, SPIN_6, NUTATION)
    sim8 = _run("simulation 8 (psi_1 of (4.145))", 3.0, q_ne, _omega_precession(SPIN_6, psi1, q_ne))
    sim8b = _run("simulation 8b (psi_2 of (4.145))", 3.0, q_ne, _omega_precession(SPIN_6, psi2, q_ne))
    sim8t = _run("simulation 8, thesis omega_c(0)", 3.0, q_ne, np.array(THESIS_PRECESSION_OMEGA))

    # Simulation 5: the spin at upright
    e5 = _euler_series(sim5.trajectory)
    t5 = sim5.trajectory.t
    spin5 = _rate(t5, e5[:, 2])
    nut5 = float(np.max(e5[:, 1]))
    # Simulation 6 and 7
    e6 = _euler_series(sim6.trajectory)
    t6 = sim6.trajectory.t
    psi_rate6, phi_rate6 = _rate(t6, e6[:, 0]), _rate(t6, e6[:, 2])
    # the spin's mean rate against what conservation of omega_3 leaves of 20 pi once the precession takes its share
    spin_mean6 = float((e6[-1, 2] - e6[0, 2]) / (t6[-1] - t6[0]))
    spin_from_precession = float(np.mean(SPIN_6 - np.gradient(e6[:, 0], t6) * np.cos(e6[:, 1])))
    top = top_equations(I_o, I, mgr, [0.0, NUTATION, 0.0, 0.0, 0.0, SPIN_6], t6)
    top_printed = top_equations(I_o, I, mgr, [0.0, NUTATION, 0.0, 0.0, 0.0, SPIN_6], t6, printed_third=True)
    err7 = float(np.max(np.abs(top - e6)))
    err7_printed = float(np.max(np.abs(top_printed - e6)))
    nut6 = np.degrees(e6[:, 1])
    # nutation minima (the returns to the 10 deg cusp), skipping t = 0
    minima = np.nonzero((nut6[1:-1] < nut6[:-2]) & (nut6[1:-1] <= nut6[2:]))[0] + 1
    nutation_period = float(np.mean(np.diff(t6[minima]))) if len(minima) >= 2 else float("nan")
    # (4.146) at 10 deg, and the sleeping top's (theta = 0) critical spin I w > 2 sqrt(I_o m g r)
    phi_min = 2 / I * math.sqrt((I_o - I) * math.cos(NUTATION) * mgr)
    sleeping = 2 * math.sqrt(I_o * mgr) / I
    # Simulation 8
    nut_range = {}
    rates8 = {}
    for run in (sim8, sim8b, sim8t):
        e = _euler_series(run.trajectory)
        nut_range[run.label] = float(np.degrees(np.ptp(e[:, 1])))
        rates8[run.label] = _rate(run.trajectory.t, e[:, 0])
    omega_thesis = _omega_precession(SPIN_6, THESIS_PRECESSION_RATES[0], q_ne)
    locked = steady_precession_rates(I_o + plant.I_w, I + plant.I_w, mgr, SPIN_6, NUTATION)
    I_printed, I_o_printed = plant.I_bar_xx - plant.I_bar_xy, plant.I_bar_xx + 2 * plant.I_bar_xy  # (4.142)
    eig = np.linalg.eigvalsh(_analytic(sim5.params).I_bar)
    axial = float(conventions.DIAGONAL @ _analytic(sim5.params).I_bar @ conventions.DIAGONAL)
    rk4_phase = ("Tolerance: MuJoCo's RK4 (h = 1 ms) turns a rotation at omega with a phase error ~omega t "
                 "(omega h)^4 / 120 = 4e-5 rad at 63 rad/s over 5 s; (4.141) is integrated to 1e-11")
    e4 = (f"docs/errata.md E4: (4.145) with this model's principal moments (E3) gives {psi1:.3f}/{psi2:.3f} rad/s "
          f"(wheels at rest in space, the thesis's omega_w = 0) or {locked[0]:.3f}/{locked[1]:.3f} (wheels locked to "
          "the structure); the thesis's values lie between and match neither")
    claims = [
        ex.close_to("Simulation 5 (4.138), Fig. 30: the Cubli rotates at exactly 2 pi rad/s (1 Hz)",
                    "mean spin rate over 2 s [rad/s]", SPIN_5, spin5, 1e-6,
                    if_differs="the single spin about the diagonal changes its rate: a model error"),
        ex.within("Simulation 5, Fig. 30: precession and nutation remain unchanged (it only rotates about its "
                  "diagonal)", "max nutation over 2 s [rad]", nut5, upper=1e-6,
                  if_agrees=f"an unstable relative equilibrium, like q_u: the spin is below the sleeping top's "
                            f"critical {sleeping:.1f} rad/s, so rounding grows as from q_u; at theta = 0 the "
                            "precession is not defined apart from the spin",
                  if_differs="the Cubli leaves the vertical spin before rounding can explain it"),
        ex.holds("Simulation 6 (4.140), Fig. 32: the precession and spin angles keep increasing",
                 "psi and phi never decrease over 5 s", bool(np.min(np.diff(e6[:, 0])) > -1e-9
                                                             and np.min(np.diff(e6[:, 2])) > 0),
                 evidence=f"mean rates psi' = {psi_rate6:.3f}, phi' = {phi_rate6:.3f} rad/s",
                 if_differs="the precession or the spin reverses"),
        ex.holds("Simulation 6, Fig. 32: the nutation angle keeps oscillating", "the nutation returns to its "
                 "start (within 0.01 deg) at every minimum, at a constant period (within 1.5 ms: the 1 ms sampling)",
                 bool(len(minima) >= 3 and np.max(np.abs(nut6[minima] - 10.0)) < 0.01
                      and np.ptp(np.diff(t6[minima])) <= 1.5e-3),
                 evidence=f"{len(minima)} minima at {nut6[minima].min():.4f}-{nut6[minima].max():.4f} deg, period "
                          f"{nutation_period:.4f} s, maxima {nut6.max():.3f} deg",
                 if_differs="the nutation is not periodic"),
        ex.not_comparable("Simulation 6, Fig. 32: the nutation oscillates around 10 deg", "nutation min, mean, max "
                          "[deg]", 10.0, [float(nut6.min()), float(nut6.mean()), float(nut6.max())],
                          "10 deg, where the Cubli starts with theta' = psi' = 0 (a cusp of the top's path), is the "
                          "oscillation's minimum, not its centre; (4.141) (Simulation 7) gives the same range, so the "
                          "lost Fig. 32 presumably did too, and 'around' is loose wording"),
        ex.holds("Simulation 6, Fig. 32: the spin velocity is clearly higher than the precession velocity",
                 "mean phi' > 5 x mean psi'", phi_rate6 > 5 * psi_rate6,
                 evidence=f"{phi_rate6:.2f} vs {psi_rate6:.3f} rad/s",
                 if_differs="precession is as fast as the spin"),
        ex.close_to("Simulation 6: the initial spin is 10x that of Simulation 5, but the spin frequency is not 10x "
                    "higher: the spin is somewhat slower, because the Cubli also precesses (omega_3 = phi' + "
                    "psi' cos theta = 20 pi kept, so phi' = 20 pi - psi' cos theta)",
                    "mean phi' over 5 s [rad/s], against the mean of 20 pi - psi' cos theta (psi', theta of the "
                    "run)", spin_from_precession, spin_mean6, 1e-4, relative=True,
                    if_agrees=f"phi' / (10 x Simulation 5's spin) = {spin_mean6 / (10 * spin5):.4f}: the precession "
                              f"takes {SPIN_6 - spin_mean6:.3f} rad/s of the 20 pi. Tolerance 1e-4: psi' by central "
                              "differences of the 1 ms samples (error h^2 / 6 times the third derivative of psi) "
                              "and the RK4 phase error",
                    if_differs="the spin is not slowed by exactly the precession's share of omega_3"),
        ex.within("Simulation 7: the top's equations (4.141) from (4.143) give the same result as Fig. 32",
                  "max |Euler angles (4.141) - MuJoCo's| over 5 s [rad]", err7, upper=1e-4,
                  if_agrees="with the principal moments the right way round (E3) and the third equation as "
                            "d/dt(phi' + psi' cos theta) = 0; as printed (psi' cos theta for psi'' cos theta) it "
                            f"departs by {err7_printed:.2f} rad. " + rk4_phase,
                  if_differs="MuJoCo's Cubli is not the symmetric top of (4.141). " + rk4_phase),
        ex.holds("Fig. 34, (4.142): I_o, about axes 1 and 2, is the maximum principal moment and I, about the "
                 "diagonal axis 3, the minimum", "the diagonal's moment is the single smallest eigenvalue",
                 bool(abs(axial - eig[0]) < 1e-12 and abs(eig[1] - eig[2]) < 1e-12 and eig[0] < eig[1]),
                 evidence=f"eigenvalues of I_c-bar {eig[0]:.6g}, {eig[1]:.6g}, {eig[2]:.6g} kg m^2; diagonal "
                          f"{axial:.6g}", if_differs="the diagonal is not the minor axis"),
        ex.close_to("(4.142): I = I_xx - I_xy is the minimum principal moment (about the diagonal)",
                    "I_c-bar's moment about the diagonal [kg m^2]", I_printed, axial, 1e-9, relative=True,
                    if_differs=f"docs/errata.md E3: the formulas of (4.142) are swapped; I_xx - I_xy = "
                               f"{I_printed:.6g} is the double (maximum) moment, I_xx + 2 I_xy = {I_o_printed:.6g} "
                               "the minimum; the thesis's own (5.7) uses them the right way round"),
        ex.holds("(4.146): the spin 20 pi rad/s at 10 deg exceeds the minimum spin for steady precession",
                 "phi' = 20 pi >= (4.146)", SPIN_6 >= phi_min,
                 evidence=f"(4.146) gives {phi_min:.2f} rad/s with the moments of E3",
                 if_differs="no steady precession exists at this spin"),
        ex.close_to("§4.5.2.2: steady precession needs psi_1 = 4.40 rad/s (4.145)",
                    "psi_1 of (4.145), this model's moments [rad/s]", THESIS_PRECESSION_RATES[0], psi1, 0.005,
                    if_differs=e4),
        ex.close_to("§4.5.2.2: or psi_2 = 22.19 rad/s (4.145)", "psi_2 of (4.145) [rad/s]",
                    THESIS_PRECESSION_RATES[1], psi2, 0.005, if_differs=e4),
        *[ex.close_to(f"psi(0) = psi_1 means omega_c(0) = [38.47 38.47 39.40] (component {a})",
                      f"(phi' d + 4.40 up(q_ne))_{a} [rad/s]", THESIS_PRECESSION_OMEGA[j], float(omega_thesis[j]),
                      0.005, if_agrees="omega_c(0) is consistent with psi_1 = 4.40 (printed to 0.01)",
                      if_differs="omega_c(0) does not follow from psi_1 = 4.40")
          for j, a in enumerate("xyz")],
        ex.within(f"Simulation 8, Fig. 35: started at psi_1 the Cubli precesses steadily at psi_1 (here this "
                  f"model's psi_1 = {psi1:.4f} rad/s of (4.145))", "mean precession rate over 3 s [rad/s]",
                  rates8[sim8.label], lower=psi1 * (1 - 1e-4), upper=psi1 * (1 + 1e-4),
                  if_differs="MuJoCo does not keep the precession rate of (4.145)"),
        ex.within("Simulation 8, Fig. 35: the Cubli is clearly in steady precession (constant nutation), started at "
                  "this model's psi_1", "nutation range over 3 s [deg]", nut_range[sim8.label], upper=0.05,
                  if_agrees="0.05 deg is ~4x the range the printed rounding of psi (0.005 rad/s) leaves, scaling "
                            "the thesis-omega run's range linearly",
                  if_differs="no steady precession at psi_1 of (4.145)"),
        ex.within(f"(4.145)'s second root: started at psi_2 (this model's {psi2:.3f} rad/s) the Cubli also precesses "
                  "steadily", "nutation range over 3 s [deg]", nut_range[sim8b.label], upper=0.05,
                  if_agrees=f"at {rates8[sim8b.label]:.4f} rad/s",
                  if_differs="the fast steady precession is not reproduced"),
        ex.within("Simulation 8, Fig. 35: the Cubli is clearly in steady precession, started from the thesis's "
                  "omega_c(0) = [38.47 38.47 39.40]", "nutation range over 3 s [deg]", nut_range[sim8t.label],
                  upper=0.05,
                  if_differs=f"on this model omega_c(0) is off its psi_1 by {psi1 - THESIS_PRECESSION_RATES[0]:.3f} "
                             "rad/s (" + e4 + "); 0.05 deg "
                             "is ~4x the range left by the printed rounding of psi (0.005 rad/s, scaling the "
                             "measured range linearly)"),
        ex.not_comparable("Figs. 29, 33: the spinning-top motion of the centre of mass", "precession turns of "
                          "r_c in 5 s, nutation range [deg]", None,
                          [float(e6[-1, 0] / (2 * math.pi)), [float(nut6.min()), float(nut6.max())]],
                          "drawings and a plot 'not in scale' lost in the text conversion; the path is drawn in "
                          "fig33.png"),
    ]
    figs = {}
    l = plant.l
    r_c = 0.5 * l * np.ones(3)
    fig, axes = ex.figure(1, 2, "Fig. 29: Cubli dynamic equilibrium motions", row_height_in=4.0)
    com6 = np.array([quat.rotate(q[:4], r_c) for q in sim6.trajectory.qpos])
    for k, (q, name) in enumerate(((q_u, "a) single spin"), (q_ne, "b) precession, nutation, spin"))):
        ax = _axes3d(fig, axes, k)
        _draw_cube(ax, q, l, arrows=((0.6 * l * math.sqrt(3) * conventions.DIAGONAL, "spin", "C1"),))
        if k == 1:
            ax.plot(*com6.T, color="C3", linewidth=0.6)
        ax.set_title(name)
    figs["fig29"] = fig
    fig, axes = ex.figure(3, 1, "Fig. 30: Simulation 5 - dynamic equilibrium spin (Euler angles)")
    for j, name in enumerate(("precession psi", "nutation theta", "spin phi")):
        axes[j, 0].plot(t5, np.degrees(e5[:, j]))
        axes[j, 0].set(ylabel=f"{name} [deg]")
    axes[2, 0].set(xlabel="time [s]")
    figs["fig30"] = fig
    fig, axes = ex.figure(1, 1, "Fig. 31: non-equilibrium rotation quaternion q_ne (4.139)", row_height_in=4.0)
    ax = _axes3d(fig, axes, 0)
    _draw_cube(ax, np.array([1.0, 0, 0, 0]), l, colour="0.75", arrows=(
        (r_c, "r_s0", "C0"), (quat.rotate(q_u, r_c), "r_su", "C7"), (quat.rotate(q_ne, r_c), "r_ne", "C3"),
        (l * conventions.E_UP, "e_u", "C2")))
    figs["fig31"] = fig
    fig, axes = ex.figure(3, 1, "Fig. 32: Simulation 6 - precession, nutation and spin (Euler angles); "
                                "dashed: (4.141)")
    for j, name in enumerate(("precession psi", "nutation theta", "spin phi")):
        axes[j, 0].plot(t6, np.degrees(e6[:, j]), label="MuJoCo")
        axes[j, 0].plot(t6, np.degrees(top[:, j]), "--", label="(4.141), Simulation 7")
        axes[j, 0].set(ylabel=f"{name} [deg]")
    axes[0, 0].legend(fontsize="x-small")
    axes[2, 0].set(xlabel="time [s]")
    figs["fig32"] = fig
    fig, axes = ex.figure(1, 1, "Fig. 33: Simulation 6 - dynamic equilibrium (centre of mass)", row_height_in=4.0)
    ax = _axes3d(fig, axes, 0)
    ax.plot(*com6.T, color="C3", linewidth=0.7)
    ax.plot([0, 0], [0, 0], [0, float(com6[:, 2].max())], color="0.5", linewidth=0.6)
    ax.set_box_aspect((1, 1, 1))
    figs["fig33"] = fig
    fig, axes = ex.figure(1, 1, "Fig. 34: Cubli principal moments of inertia", row_height_in=4.0)
    ax = _axes3d(fig, axes, 0)
    _draw_cube(ax, q_u, l, arrows=tuple((0.8 * l * PRINCIPAL[:, j], f"{j + 1}: {m}", c) for j, m, c in
                                        ((0, f"I_o = {I_o * 1e3:.3f}e-3", "C0"), (1, "I_o", "C0"),
                                         (2, f"I = {I * 1e3:.3f}e-3", "C3"))))
    figs["fig34"] = fig
    fig, axes = ex.figure(3, 1, "Fig. 35: Simulation 8 - steady precession (Euler angles)")
    for run, style in ((sim8, "-"), (sim8t, "--")):
        e = _euler_series(run.trajectory)
        for j, name in enumerate(("precession psi", "nutation theta", "spin phi")):
            axes[j, 0].plot(run.trajectory.t, np.degrees(e[:, j]), style, label=run.label)
            axes[j, 0].set(ylabel=f"{name} [deg]")
    axes[0, 0].legend(fontsize="x-small")
    axes[2, 0].set(xlabel="time [s]")
    figs["fig35"] = fig
    details = {"spin_rate_sim5_rad_s": spin5, "nutation_sim5_rad": nut5,
               "sleeping_top_critical_spin_rad_s": sleeping, "psi_rate_sim6_rad_s": psi_rate6,
               "phi_rate_sim6_rad_s": phi_rate6, "nutation_range_sim6_deg": [float(nut6.min()), float(nut6.max())],
               "sim7_max_angle_error_rad": err7, "sim7_printed_third_equation_error_rad": err7_printed,
               "phi_min_4_146_rad_s": phi_min, "psi_dot_4_145_rad_s": [psi1, psi2],
               "psi_dot_wheels_locked_rad_s": locked, "thesis_psi_dot_rad_s": THESIS_PRECESSION_RATES,
               "omega_from_thesis_psi1": omega_thesis, "precession_rates_sim8_rad_s": rates8,
               "nutation_range_sim8_deg": nut_range, "principal_moments_kg_m2": {"I_o": I_o, "I": I},
               "printed_4_142_kg_m2": {"I": I_printed, "I_o": I_o_printed}}
    return ex.Outcome(claims, figs, [sim5.logged, sim6.logged, sim8.logged, sim8b.logged, sim8t.logged], details)


# --- 4.5.3 -------------------------------------------------------------------------------------------------
#: Simulations 9-10: initial directions of the momentum, polar angle from principal axis 3 [deg]
POINSOT_POLAR_DEG = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
#: the common |H| of Simulation 9 [N m s] and 2T of Simulation 10 [J] (the thesis gives neither)
POINSOT_H, POINSOT_2T = 0.05, 0.5
POINSOT_SECONDS = 3.0


def _principal_momentum(params, traj) -> tuple[np.ndarray, np.ndarray]:
    """H along the principal axes (N, 3) and the body rate along them (N, 3)."""
    model = _analytic(params)
    x = _states(traj)
    H = np.array([model.momentum_body(s) for s in x]) @ PRINCIPAL
    return H, traj.qvel[:, :3] @ PRINCIPAL


def poinsot() -> ex.Outcome:
    """Fig. 36 (Simulations 9 and 10): torque-free runs (gravity off, wheels at rest in space: the rigid body
    I_c-bar of (4.147)-(4.148)) from several initial momenta, a) all with the same |H|, b) all with the same T.
    The momentum H along the principal axes lies on the sphere |H| = const and on the energy ellipsoid
    H_1^2/I_o + H_2^2/I_o + H_3^2/I = 2T (4.149); fig36-polhode.png draws the angular velocity's tip, the
    polhode, on the energy ellipsoid I_o w_1^2 + I_o w_2^2 + I w_3^2 = 2T of omega-space."""

    params = ex.base_params("cubli", NO_GRAVITY)
    plant = CubliPlant.from_params(params, friction=False)
    I_p = np.array([plant.I_tilt, plant.I_tilt, plant.I_spin])
    sims = {"9": [], "10": []}
    for k, polar in enumerate(POINSOT_POLAR_DEG):
        a, b = math.radians(polar), math.radians(50.0 * k)
        u = np.array([math.sin(a) * math.cos(b), math.sin(a) * math.sin(b), math.cos(a)])  # H direction
        w_p = u / I_p
        w9 = POINSOT_H * w_p  # |I w| = |H|
        w10 = w_p * math.sqrt(POINSOT_2T / float(w_p @ (I_p * w_p)))  # w' I w = 2T
        for name, w in (("9", w9), ("10", w10)):
            sims[name].append(_run(f"simulation {name}, {polar:g} deg", POINSOT_SECONDS, conventions.q_upright(),
                                   PRINCIPAL @ w, overrides=NO_GRAVITY))
    worst = {"sphere": 0.0, "ellipsoid": 0.0, "H_3": 0.0, "wheel_spin": 0.0}
    traces = {}
    for name, runs in sims.items():
        traces[name] = []
        for run in runs:
            H, w = _principal_momentum(run.params, run.trajectory)
            n = np.linalg.norm(H, axis=1)
            two_T = np.sum(H * H / I_p, axis=1)
            worst["sphere"] = max(worst["sphere"], float(np.max(np.abs(n / n[0] - 1))))
            worst["ellipsoid"] = max(worst["ellipsoid"], float(np.max(np.abs(two_T / two_T[0] - 1))))
            worst["H_3"] = max(worst["H_3"], float(np.max(np.abs(H[:, 2] - H[0, 2]))))
            spin = run.trajectory.qvel[:, :3] + run.trajectory.qvel[:, 3:]
            worst["wheel_spin"] = max(worst["wheel_spin"], float(np.max(np.abs(spin))))
            traces[name].append((H, w, float(n[0]), float(two_T[0])))
    H_spread = float(np.ptp([tr[2] for tr in traces["9"]]) / POINSOT_H)
    T_spread = float(np.ptp([tr[3] for tr in traces["10"]]) / POINSOT_2T)
    # semi-axes of the energy surface: in H-space sqrt(2T I_i), in omega-space sqrt(2T / I_i)
    h_axes = np.sqrt(POINSOT_2T * I_p)
    w_axes = np.sqrt(POINSOT_2T / I_p)
    rk4 = ("RK4 at h = 1 ms, fastest rate 13 rad/s (the run along axis 3 in Simulation 9): (omega h)^4 ~ 3e-8 per "
           "unit time, so 1e-6 relative over 3 s")
    claims = [
        ex.within("Fig. 36a (Simulation 9): each run's momentum stays on the sphere |H| = const (4.149): the "
                  "surface is a sphere", "max | |H(t)| / |H(0)| - 1 | over the 14 runs of Simulations 9-10",
                  worst["sphere"], upper=1e-6,
                  if_agrees=f"all 7 runs start on the same sphere |H| = {POINSOT_H} N m s (spread {H_spread:.1g})",
                  if_differs="|H| is not conserved without torque: " + rk4),
        ex.within("Fig. 36 (Simulations 9-10): each run's momentum stays on its energy ellipsoid (4.149)",
                  "max | 2T(t) / 2T(0) - 1 | over 14 runs", worst["ellipsoid"], upper=1e-6,
                  if_agrees=f"Simulation 10's runs share 2T = {POINSOT_2T} J (spread {T_spread:.1g})",
                  if_differs="the kinetic energy is not conserved without torque: " + rk4),
        ex.within("Fig. 36a: each simulation has constant H_3 (the body is axisymmetric about axis 3)",
                  "max |H_3(t) - H_3(0)| over 14 runs [N m s]", worst["H_3"], upper=1e-9,
                  if_differs="H_3 changes: the body is not symmetric about its diagonal"),
        ex.within("(the thesis's fixed wheels) the wheels carry no momentum of their own", "max |omega + omega_w| "
                  "[rad/s]", worst["wheel_spin"], upper=1e-9,
                  if_differs="the free wheels gain absolute spin without a torque about their axes"),
        ex.holds("Fig. 36b: two moments are equal and the third smaller, so the energy surface is a prolate "
                 "spheroid", "the energy ellipsoid of (4.149), in H-space, is prolate (symmetric semi-axis the "
                 "longest)", bool(h_axes[2] > h_axes[0]),
                 evidence=f"semi-axes sqrt(2T I_i) = {h_axes[0]:.4f}, {h_axes[1]:.4f}, {h_axes[2]:.4f} N m s",
                 if_differs="with I (axis 3) the smallest moment, (4.149)'s surface in H-space has its symmetric "
                            "semi-axis sqrt(2T I) the shortest: an oblate spheroid. The omega-space energy "
                            f"ellipsoid (semi-axes sqrt(2T/I_i) = {w_axes[0]:.2f}, {w_axes[2]:.2f} rad/s) is the "
                            "prolate one, and so would (4.149)'s be with (4.142)'s swapped moments (E3); which "
                            "one Fig. 36b plotted is lost with the figure"),
        ex.not_comparable("Fig. 36: each line or dot is a different simulation", "runs that trace a dot "
                          "(polar angle 0 or 90 deg) / a circle", None,
                          {"dots": [p for p in POINSOT_POLAR_DEG if p in (0.0, 90.0)],
                           "circles": [p for p in POINSOT_POLAR_DEG if p not in (0.0, 90.0)]},
                          "the figure was lost; the thesis gives neither its initial velocities nor its |H| or T "
                          f"(here |H| = {POINSOT_H} N m s, 2T = {POINSOT_2T} J, polar angles {POINSOT_POLAR_DEG})"),
    ]
    figs = {}
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(0, np.pi, 20))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])

    def panel(fig, axes, k, radii, paths, labels, title):
        """One run per line (a dot where the vector is fixed in the body) on the wireframe surface of semi-axes
        ``radii``, the three axes to the same scale."""
        ax = _axes3d(fig, axes, k)
        ax.plot_wireframe(*(sphere * radii[:, None, None]), color="0.85", linewidth=0.4)
        for path, polar in zip(paths, POINSOT_POLAR_DEG):
            line, = ax.plot(*path.T, linewidth=1.5, label=f"{polar:g} deg")
            ax.scatter(*path[-1], s=14, color=line.get_color())
        lim = 1.05 * float(np.max(radii))
        ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(-lim, lim), xlabel=labels[0], ylabel=labels[1],
               zlabel=labels[2], title=title)
        ax.set_box_aspect((1, 1, 1))
        return ax

    fig, axes = ex.figure(1, 2, "Fig. 36: Simulations 9 and 10 - Poinsot trajectories (H along the principal axes)",
                          width_in=11.0, row_height_in=4.5)
    panel(fig, axes, 0, np.full(3, POINSOT_H), [tr[0] for tr in traces["9"]], ("H_1", "H_2", "H_3"),
          f"a) Simulation 9, same |H| = {POINSOT_H}: momentum sphere")
    ax = panel(fig, axes, 1, h_axes, [tr[0] for tr in traces["10"]], ("H_1", "H_2", "H_3"),
               f"b) Simulation 10, same 2T = {POINSOT_2T}: energy ellipsoid")
    ax.legend(fontsize="x-small", loc="upper left", title="polar angle of H(0)")
    figs["fig36"] = fig
    fig, axes = ex.figure(1, 2, "Fig. 36, omega-space: polhodes (the tip of omega along the principal axes)",
                          width_in=11.0, row_height_in=4.5)
    panel(fig, axes, 0, POINSOT_H / I_p, [tr[1] for tr in traces["9"]], ("w_1", "w_2", "w_3"),
          "a) Sim. 9: momentum ellipsoid sum I_i^2 w_i^2 = H^2")
    ax = panel(fig, axes, 1, w_axes, [tr[1] for tr in traces["10"]], ("w_1", "w_2", "w_3"),
               "b) Sim. 10: energy ellipsoid sum I_i w_i^2 = 2T")
    ax.legend(fontsize="x-small", loc="upper left", title="polar angle of H(0)")
    figs["fig36-polhode"] = fig
    details = {"max_relative_sphere_deviation": worst["sphere"], "max_relative_energy_deviation": worst["ellipsoid"],
               "max_H3_drift_Nms": worst["H_3"], "max_wheel_absolute_spin_rad_s": worst["wheel_spin"],
               "H_space_semi_axes_Nms": h_axes, "omega_space_semi_axes_rad_s": w_axes,
               "polar_angles_deg": POINSOT_POLAR_DEG, "H_Nms": POINSOT_H, "two_T_J": POINSOT_2T}
    return ex.Outcome(claims, figs, [run.logged for runs in sims.values() for run in runs], details)


EXPERIMENTS = [
    ex.Experiment("bobrow-4.5-invariants", "cubli", f"{SOURCE}.1, Figs. 22-24",
                  "invariants: energy (4.126), H_z and H_z' (4.129)", invariants),
    ex.Experiment("bobrow-4.5-static-equilibria", "cubli", f"{SOURCE}.2.1, Figs. 25-28",
                  "static equilibria q_s and q_u (4.135)-(4.137)", static_equilibria),
    ex.Experiment("bobrow-4.5-dynamic-equilibria", "cubli", f"{SOURCE}.2.2, Figs. 29-35",
                  "spin, precession-nutation-spin and steady precession (4.138)-(4.146)", dynamic_equilibria),
    ex.Experiment("bobrow-4.5-poinsot", "cubli", f"{SOURCE}.3, Fig. 36",
                  "Poinsot trajectories: momentum sphere and energy ellipsoid (4.147)-(4.149)", poinsot),
]
