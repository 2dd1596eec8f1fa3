#!/usr/bin/env python3
"""Figs. 7, 8 and 11 of Bobrow & Pereira da Silva on the MuJoCo pendulum, one run each, with a table.

    .venv/bin/python scripts/reproduce_pendulum_figs.py [--out runs/pendulum-figs]

Each run writes summary.json, trajectory.npz, plots.png and run.rrd into its own folder. Fig. 8's runaway wheel
reaches the assumed motors' speed limit after ~2 s and the pendulum then falls; fig8-unlimited lifts that
limit to show the unbounded ramp the paper describes. docs/errata.md P1-P6 lists what differs from the paper.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cubli_mj import run
from cubli_mj.robots import get_robot

OFFSET = "controller.phi_sensor_offset_deg=1"
#: (folder, what the figure shows, controller, duration [s], overrides)
RUNS = [
    ("fig7", "5 deg on all angles, reference zero", "lqr-exact", 5.0, []),
    ("fig8", "+ 1 deg error on the phi measurement", "lqr-exact", 5.0, [OFFSET]),
    ("fig8-unlimited", "the same with the motors' speed limit lifted", "lqr-exact", 5.0,
     [OFFSET, "motor.no_load_speed=1e9"]),
    ("fig11", "+ wheel-speed feedback (half the Routh-Hurwitz bound)", "lqr-exact-wheels", 10.0, [OFFSET]),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/pendulum-figs"), help="output folder")
    args = parser.parse_args()
    robot = get_robot("pendulum6dof")
    print(f"{'run':<15} {'diverged':>8} {'final phi/theta/psi [deg]':>27} {'max |tau| [N m]':>18}  what")
    for folder, what, controller, duration, sets in RUNS:
        params = robot.load_params(None, sets)
        s = run.simulate(robot, params, controller, duration, 5.0, 0, sets, args.out / folder).summary
        e = s["final_euler_deg"]
        angles = f"{e['phi']:+.3f} {e['theta']:+.3f} {e['psi']:+.3f}"
        print(f"{folder:<15} {str(s['diverged']):>8} {angles:>27} {s['max_abs_torque_Nm']:>18.4f}  {what}")


if __name__ == "__main__":
    main()
