#!/usr/bin/env python3
"""The largest initial tilt the pendulum's ``lqr`` and ``lqr-exact`` recover from, found by bisection.

    .venv/bin/python scripts/pendulum_recovery_sweep.py [--steps N] [--duration S] [--json]

Start: phi = theta = psi = X (the paper's angles), at rest, wheels at rest; a run *recovers* when it has not
diverged and all three angles stay within 0.1 deg over its last second. Two sets of limits:

``motors``       the parameter file's motors (torque limit and speed-torque line up to the no-load speed). The
                 wheels' momentum capacity J_r * no_load_speed is what binds: recovering from X needs about
                 m g z_G * (2 zeta / omega_n) * X of angular momentum per tilt axis (the integral of the
                 gravity torque), so both limits sit near 5 deg;
``torque-only``  the speed limit lifted (no_load_speed = 1e9 rad/s) and the divergence check moved to 89.9 deg:
                 only the 2 N m torque limit binds (> m g z_G = 1.68 N m, so holding is always possible), and
                 the two laws part far from the upright, where the exact linearization's J(q)^-1 ~ 1/cos(theta)
                 demands more than the motors give.

tests/test_pendulum_controllers.py checks the ``motors`` bisection and brackets the ``torque-only`` limits.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from cubli_mj.robots.pendulum6dof import scenarios
from cubli_mj.robots.pendulum6dof.robot import ROBOT

LIMITS = {
    "motors": {},
    "torque-only": {"motor.no_load_speed": 1e9, "simulation.divergence_tilt_deg": 89.9},
}
#: where each bisection starts (recovers at lo, fails at hi) [deg]
BRACKETS = {"motors": (4.0, 7.0), "torque-only": (40.0, 88.0)}


def recovers(params, controller: str, tilt_deg: float, duration: float = 10.0, band_deg: float = 0.1) -> bool:
    """True when the run from phi = theta = psi = tilt_deg does not diverge and ends (last second) within
    ``band_deg`` of the upright in all three angles."""
    sim = ROBOT.make_simulation(params, ROBOT.make_controller(controller, params))
    sim.set_state(*ROBOT.initial_state(params, tilt_deg, None))
    traj = sim.run(duration)
    if traj.diverged:
        return False
    last = traj.t >= traj.t[-1] - 1.0
    angles = np.array([scenarios.euler_from_quaternion(q) for q in traj.qpos[last, :4]])
    return bool(np.abs(angles).max() < math.radians(band_deg))


def largest_recovered_tilt(params, controller: str, lo: float, hi: float, steps: int,
                           duration: float = 10.0) -> tuple[float, float]:
    """(lo, hi) after ``steps`` bisections: recovers from lo, not from hi (checked at both ends first)."""
    if not recovers(params, controller, lo, duration):
        raise ValueError(f"{controller} does not recover from the lower bracket {lo} deg")
    if recovers(params, controller, hi, duration):
        raise ValueError(f"{controller} recovers from the upper bracket {hi} deg")
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if recovers(params, controller, mid, duration):
            lo = mid
        else:
            hi = mid
    return lo, hi


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10, help="bisection steps per controller and limit set")
    parser.add_argument("--duration", type=float, default=10.0, help="length of each run [s]")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    args = parser.parse_args()
    base = ROBOT.load_params()
    result = {}
    for limits, overrides in LIMITS.items():
        params = base.with_overrides(overrides) if overrides else base
        for controller in ("lqr", "lqr-exact"):
            lo, hi = largest_recovered_tilt(params, controller, *BRACKETS[limits], args.steps, args.duration)
            result.setdefault(limits, {})[controller] = {"recovers_deg": lo, "fails_deg": hi}
            if not args.json:
                print(f"{limits:<12} {controller:<10} recovers from {lo:8.4f} deg, not from {hi:8.4f} deg",
                      flush=True)
    if args.json:
        print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
