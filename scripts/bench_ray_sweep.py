#!/usr/bin/env python3
"""Benchmark: one sweep on a local Ray with 1 worker and with 2 workers (one MuJoCo thread each), and in this
process on one thread; prints the wall times, the speed-up (target: 2 workers >= 1.6x one worker), whether the
tables are identical, the load average and the machine. Needs the ray extra (pip install -e '.[ray]').

    .venv/bin/python scripts/bench_ray_sweep.py                  # 4,000 Cubli runs of 0.5 s, chunks of 250
    .venv/bin/python scripts/bench_ray_sweep.py --runs 1000 --duration 1 --json

The runs are short (0.5 s by default) so that the benchmark takes minutes; what it measures is how the chunks
spread over the workers, which the run length does not change much. Ray's start and a warm-up chunk per worker
(its imports) are outside the timings. Other work on the machine skews the ratio: run it on an idle machine
and read the load average it prints.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import platform
import sys
import time

import numpy as np

from cubli_mj.sweeps import load_spec, sweep

TARGET_SPEEDUP = 1.6


def ray_sweep(robot: str = "cubli", controller: str | None = None, runs: int = 4000, duration: float = 0.5,
              chunk: int = 250, workers: tuple[int, ...] = (1, 2), baseline: bool = True) -> dict:
    """The sweep of ``runs`` starts (tilts 0-40 deg by directions about the vertical, ``duration`` s each, in
    chunks of ``chunk``) on a local Ray of each number of ``workers``, and with ``baseline`` in this process on
    one thread; a dict of the timings, the speed-up of the most workers over the fewest and the machine."""
    import mujoco
    import ray

    # a grid of tilts by directions, about 2.5 directions per tilt (4,000 runs: 40 tilts by 100 directions)
    tilts = min((d for d in range(1, runs + 1) if runs % d == 0), key=lambda d: abs(d - math.sqrt(runs / 2.5)))
    directions = runs // tilts
    axes = {"tilt_deg": {"from": 0.0, "to": 40.0, "steps": tilts},
            "direction_deg": {"from": 0.0, "to": 360.0 * (directions - 1) / directions, "steps": directions}}
    settings = {"duration_s": duration, "chunk": chunk, **({"controller": controller} if controller else {})}
    spec = load_spec({"sweep": settings, "axes": axes})
    warm = load_spec({"sweep": {**settings, "duration_s": min(duration, 0.1)},
                      "axes": {"tilt_deg": {"from": 0.0, "to": 10.0, "steps": chunk * max(workers)}}})
    load = [os.getloadavg()]
    timings, tables = {}, {}
    for count in workers:
        ray.init(num_cpus=count, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
        try:
            sweep(robot, warm, ray=True, threads=1, worst=0)  # every worker imports and builds its model once
            t0 = time.perf_counter()
            result = sweep(robot, spec, ray=True, threads=1, worst=0)
            timings[count] = time.perf_counter() - t0
        finally:
            ray.shutdown()
        tables[f"ray {count}"] = result.columns
        load.append(os.getloadavg())
    one_thread = None
    if baseline:
        t0 = time.perf_counter()
        result = sweep(robot, spec, threads=1, worst=0)
        one_thread = time.perf_counter() - t0
        tables["threads 1"] = result.columns
        load.append(os.getloadavg())
    first = next(iter(tables.values()))
    identical = all(list(t) == list(first) and all(np.array_equal(t[k], first[k], equal_nan=True) for k in first)
                    for t in tables.values())
    low, high = min(workers), max(workers)
    speedup = timings[low] / timings[high]
    return {
        "robot": robot, "controller": result.controller, "runs": spec.runs, "duration_s": duration, "chunk": chunk,
        "chunks": math.ceil(spec.runs / chunk), "ray_s": timings, "one_thread_s": one_thread,
        "speedup": speedup, "speedup_workers": [low, high], "tables_identical": identical,
        "recovered": int(first["recovered"].sum()),
        "target": {"speedup_min": TARGET_SPEEDUP, "met": speedup >= TARGET_SPEEDUP},
        "load_average_1_5_15": {"before": list(load[0]), "after": list(load[-1])},
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                    "python": platform.python_version(), "mujoco": mujoco.__version__, "ray": ray.__version__},
    }


def format_report(r: dict) -> str:
    low, high = r["speedup_workers"]
    load = r["load_average_1_5_15"]
    lines = [f"{r['robot']} / {r['controller']} sweep: {r['runs']} runs x {r['duration_s']:g} s (short runs, to "
             f"keep the benchmark to minutes), {r['chunks']} chunks of {r['chunk']}, one MuJoCo thread per worker"]
    for count, seconds in r["ray_s"].items():
        label = f"local Ray, {count} worker{'s' if int(count) > 1 else ''}"
        lines.append(f"  {label:<26}{seconds:7.2f} s  ({r['runs'] / seconds:.0f} runs/s)")
    if r["one_thread_s"] is not None:
        lines.append(f"  {'no Ray, 1 thread':<26}{r['one_thread_s']:7.2f} s  ({r['runs'] / r['one_thread_s']:.0f} "
                     "runs/s)")
    lines += [
        f"  {f'speed-up {high} vs {low} worker':<26}{r['speedup']:7.2f}x  (target >= {r['target']['speedup_min']}: "
        f"{'met' if r['target']['met'] else 'NOT met'})",
        f"  {'tables identical':<26}{'yes' if r['tables_identical'] else 'NO'}  ({r['recovered']} of {r['runs']} "
        "recovered)",
        f"  {'load average 1/5/15 min':<26}" + " before, ".join("/".join(f"{x:.2f}" for x in load[k])
                                                               for k in ("before", "after")) + " after",
        f"  {'machine':<26}{r['machine']['cores']} cores, {r['machine']['cpu']}, Python {r['machine']['python']}, "
        f"MuJoCo {r['machine']['mujoco']}, Ray {r['machine']['ray']}",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--robot", default="cubli", help="robot name (default cubli)")
    p.add_argument("--controller", help="control law (default: the robot's first)")
    p.add_argument("--runs", type=int, default=4000, help="runs in the sweep (default 4000)")
    p.add_argument("--duration", type=float, default=0.5, metavar="S", help="simulated time per run [s] (0.5)")
    p.add_argument("--chunk", type=int, default=250, help="runs per chunk (one Ray task; default 250)")
    p.add_argument("--no-baseline", action="store_true", help="skip the run in this process on one thread")
    p.add_argument("--json", action="store_true", help="print JSON")
    args = p.parse_args(argv)
    try:
        import ray  # noqa: F401
    except ImportError:
        sys.stderr.write("bench_ray_sweep: needs Ray: pip install -e '.[ray]'\n")
        return 2
    report = ray_sweep(args.robot, args.controller, args.runs, args.duration, args.chunk,
                       baseline=not args.no_baseline)
    print(json.dumps(report, indent=2) if args.json else format_report(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
