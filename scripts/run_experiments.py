#!/usr/bin/env python3
"""Run the seed experiments and regenerate docs/experiments.md from their summaries.

    .venv/bin/python scripts/run_experiments.py                 # all of them, then docs/experiments.md
    .venv/bin/python scripts/run_experiments.py NAME [NAME ...] # only these (the doc is not rewritten)
    .venv/bin/python scripts/run_experiments.py --doc-only      # the doc from the summaries already in --out

Each experiment writes runs/experiments/NAME/{summary.json, *.png, run.rrd} (``--out`` changes the folder). The
experiments run in parallel processes, one per core (``--jobs``); the doc lists them in registry order.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cubli_mj
from cubli_mj.experiments import markdown_report
from cubli_mj.fileio import atomic_path

DOC = Path(__file__).resolve().parents[1] / "docs" / "experiments.md"


def _run_one(name: str, out: str) -> tuple[str, float]:
    t0 = time.perf_counter()
    cubli_mj.run_experiment(name, out=Path(out) / name)
    return name, time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="experiments to run (default: all)")
    parser.add_argument("--out", type=Path, default=Path("runs/experiments"), help="output folder")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel processes")
    parser.add_argument("--doc-only", action="store_true", help="only regenerate docs/experiments.md")
    args = parser.parse_args(argv)
    registry = cubli_mj.list_experiments()
    unknown = [n for n in args.names if n not in registry]
    if unknown:
        sys.stderr.write(f"unknown experiments: {', '.join(unknown)}; see `cubli-mj experiment --list`\n")
        return 2
    if not args.doc_only:
        names = args.names or list(registry)
        with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            for name, wall in pool.map(_run_one, names, [str(args.out)] * len(names)):
                print(f"{name:<40} {wall:6.1f} s")
        if args.names:
            return 0
    missing = [n for n in registry if not (args.out / n / "summary.json").is_file()]
    if missing:
        sys.stderr.write(f"no summary for {', '.join(missing)} in {args.out}: run them first\n")
        return 1
    summaries = [json.loads((args.out / n / "summary.json").read_text()) for n in registry]
    with atomic_path(DOC) as tmp:
        tmp.write_text(markdown_report(summaries))
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
