"""Print how far the corrected Kugle model (cubli_mj/robots/kugle/exact_analytic.py) is from the thesis's
(KugleAnalytic): accelerations at random moving states, the linearization at upright and the yaw inertia.

    .venv/bin/python scripts/kugle_exact_report.py [--states 300] [--seed 0]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.robots.kugle import plant as kugle_plant
from cubli_mj.robots.kugle.analytic import KugleAnalytic, phi
from cubli_mj.robots.kugle.exact_analytic import KugleExactAnalytic, yaw_inertia


def moving_states(n: int, seed: int, tilt_deg: float = 20.0):
    """Body tilted up to ``tilt_deg``, any yaw, ball velocity and roll/pitch rates ~N(0, 1) (m/s, rad/s), yaw
    rate uniform in +-2 rad/s, torques uniform in +-1.6 N m."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yaw = quat.from_axis_angle([0, 0, 1], rng.uniform(-math.pi, math.pi))
        axis = np.array([*rng.normal(size=2), 0.0])
        q = quat.multiply(yaw, quat.from_axis_angle(axis, math.radians(rng.uniform(0.0, tilt_deg))))
        omega = np.array([*rng.normal(size=2), rng.uniform(-2.0, 2.0)])
        yield KugleAnalytic.state(rng.normal(size=2), q, rng.normal(size=2), omega), rng.uniform(-1.6, 1.6, 3)


def body_angular_acceleration(x, chidd) -> np.ndarray:
    """^B omega_dot = 2 vee(q* o qdd) (the qd* o qd part is a pure scalar for unit q)."""
    return 2.0 * (phi(x[2:6]).T @ chidd[2:6])[1:]


def relative(a, b) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    P = kugle_plant.KuglePlant.from_params(kugle_plant.load())
    thesis = KugleAnalytic(P)
    exact = KugleExactAnalytic(P)
    no_cross = KugleExactAnalytic(P, cross_term=False)
    drive = KugleExactAnalytic(P, drivetrain=True)
    pairs = {"(a) exact vs thesis": (exact, thesis), "(b) cross_term=False vs thesis": (no_cross, thesis),
             "(c) exact vs cross_term=False": (exact, no_cross),
             "(a') exact drivetrain vs thesis": (drive, thesis), "(c') drivetrain vs cross_term=False": (drive, no_cross)}
    rel = {k: [] for k in pairs}
    axes = {k: [] for k in pairs}  # |d omega_dot| per body axis, relative to |omega_dot| of the reference
    for x, tau in moving_states(args.states, args.seed):
        acc = {m: m.accelerations(x, tau) for m in (thesis, exact, no_cross, drive)}
        for k, (a, b) in pairs.items():
            rel[k].append(relative(acc[a], acc[b]))
            wa, wb = body_angular_acceleration(x, acc[a]), body_angular_acceleration(x, acc[b])
            axes[k].append(np.abs(wa - wb) / np.abs(wb).max())
    print(f"{args.states} moving states (tilt <= 20 deg, ~1 m/s and rad/s, yaw rate <= 2 rad/s, |tau| <= 1.6 N m)")
    print("relative difference max|a - b| / max|b| of chidd:")
    for k in pairs:
        r = np.array(rel[k])
        ax = np.median(np.array(axes[k]), axis=0)
        print(f"  {k:36s} median {np.median(r):.3e}  p95 {np.percentile(r, 95):.3e}  max {r.max():.3e}   "
              f"median |d omega_dot| x, y, z / max|omega_dot|: {ax[0]:.2e} {ax[1]:.2e} {ax[2]:.2e}")

    print("\nlinearization at upright rest (J.1), acceleration rows 6..11 (xdd, ydd, qdd0..qdd3):")
    lin = {name: m.linearize() for name, m in (("thesis", thesis), ("no_cross", no_cross), ("exact", exact),
                                                ("drivetrain", drive))}
    for name, (A, _) in lin.items():
        ev = np.linalg.eigvals(A)
        ev = ev[np.argsort(-ev.real)]
        print(f"  poles {name:10s}: " + " ".join(f"{v.real:+.5f}" + (f"{v.imag:+.5f}j" if abs(v.imag) > 1e-9 else "")
                                                for v in ev))
    names = ("xdd", "ydd", "qdd0", "qdd1", "qdd2", "qdd3")
    print("  B rows (columns tau_0, tau_1, tau_2):   thesis | exact | drivetrain")
    for i, n in enumerate(names):
        row = [lin[k][1][6 + i] for k in ("thesis", "exact", "drivetrain")]
        print(f"    {n:5s} " + " | ".join(" ".join(f"{v:+.5f}" for v in r) for r in row))
    print("  nonzero A entries (acceleration rows):   thesis | exact | drivetrain")
    A_t = lin["thesis"][0]
    for i, j in zip(*np.nonzero(np.abs(A_t[6:]) > 1e-6)):
        print(f"    {names[i]:5s}/x[{j:2d}] " + " | ".join(f"{lin[k][0][6 + i, j]:+.5f}"
                                                     for k in ("thesis", "exact", "drivetrain")))
    print(f"  max |A_no_cross - A_thesis| = {np.abs(lin['no_cross'][0] - A_t).max():.2e}, "
          f"|B_no_cross - B_thesis| = {np.abs(lin['no_cross'][1] - lin['thesis'][1]).max():.2e}")

    print("\nyaw inertia at upright rest [kg m^2] (N_zz with the ball held; 1/inv(N)_zz with the rest free):")
    for name, m in (("thesis", thesis), ("cross_term=False", no_cross), ("exact, lumped", exact),
                    ("exact, drivetrain", drive)):
        print(f"  {name:18s} {yaw_inertia(m)[0]:.6f}  {yaw_inertia(m)[1]:.6f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
