#!/usr/bin/env python3
"""Bobrow's Ch. 8 simulations on the MuJoCo Cubli, one run each, with their artefacts and a table.

    .venv/bin/python scripts/reproduce_bobrow_ch8.py [--out runs/bobrow-ch8]

Each run writes summary.json, trajectory.npz, plots.png and run.rrd into its own folder (see the README for
what the thesis claims and docs/errata.md where it cannot be reproduced).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cubli_mj import run
from cubli_mj.robots import get_robot

#: (folder, what the figure shows, controller, duration [s], initial tilt [deg], overrides)
RUNS = [
    ("fig63a", "q_r = q_u, no wheel feedback", "nonlinear-attitude", 5.0, 10.0, []),
    ("fig63b", "q_r = q_ne (10 deg), no wheel feedback: wheels run into their limit",
     "nonlinear-attitude", 5.0, 10.0, ["controller.reference=q_ne"]),
    ("fig64-4deg", "q_r = q_ne at the 4 deg offset of 9.1, wheel-velocity feedback",
     "nonlinear", 20.0, 4.0, ["controller.reference=q_ne", "controller.reference_tilt_deg=4"]),
    ("fig64-10deg", "q_r = q_ne (10 deg), wheel-velocity feedback (needs more wheel speed than the motors have)",
     "nonlinear", 5.0, 10.0, ["controller.reference=q_ne"]),
    ("fig65", "q_r = q_u, wheel-angle feedback, 60 s", "nonlinear-angle", 60.0, 10.0, []),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/bobrow-ch8"), help="output folder")
    args = parser.parse_args()
    cubli = get_robot("cubli")
    print(f"{'run':<12} {'diverged':>8} {'final tilt [deg]':>17} {'max |w| [rad/s]':>16}  what")
    for folder, what, controller, duration, tilt, sets in RUNS:
        params = cubli.load_params(None, sets)
        s = run.simulate(cubli, params, controller, duration, tilt, 0, sets, args.out / folder).summary
        print(f"{folder:<12} {str(s['diverged']):>8} {s['final_tilt_deg']:>17.4f} "
              f"{s['max_abs_wheel_speed_rad_s']:>16.1f}  {what}")


if __name__ == "__main__":
    main()
