"""Write the tables of docs/cubli-contact.md: the contact model's convergence study (and, with --pivot-forces,
the pivot-force report over every Cubli experiment's runs). Thin over the library:

    python scripts/cubli_contact_report.py [--no-study] [--pivot-forces [--monte-carlo-runs N]] [--at-risk]
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "cubli-contact.md"


def replace_block(text: str, name: str, body: str) -> str:
    pattern = re.compile(rf"(<!-- {name}:begin -->\n).*?(<!-- {name}:end -->)", re.S)
    if not pattern.search(text):
        raise SystemExit(f"{DOC}: no <!-- {name}:begin --> ... <!-- {name}:end --> block")
    return pattern.sub(lambda m: m.group(1) + body.rstrip("\n") + "\n" + m.group(2), text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-study", action="store_true", help="leave the convergence study's table as it is")
    parser.add_argument("--pivot-forces", action="store_true", help="rerun every Cubli experiment (minutes) and "
                        "write the pivot-force report")
    parser.add_argument("--monte-carlo-runs", type=int, default=None, metavar="N",
                        help="with --pivot-forces: the Monte Carlo experiment's first N draws per controller "
                        "(default: all of them, pivot_report.MONTE_CARLO_RUNS)")
    parser.add_argument("--at-risk", action="store_true", help="run Mirante 4.5.2 from 10 deg with the motor "
                        "limits lifted on the contact model (seconds) and write its table")
    args = parser.parse_args()
    tables = {}  # block name -> table, written into the doc as it is at the end (the runs take minutes)
    if not args.no_study:
        from cubli_mj.robots.cubli_contact import crosscheck

        table = crosscheck.format_study(crosscheck.convergence_study())
        print(table)
        tables["study"] = table
    if args.pivot_forces:
        from cubli_mj.robots.cubli_contact import pivot_report

        runs = pivot_report.MONTE_CARLO_RUNS if args.monte_carlo_runs is None else args.monte_carlo_runs
        started = time.perf_counter()
        table = pivot_report.format_report(pivot_report.report(monte_carlo_runs=runs))
        print(table)
        print(f"pivot-force report: {time.perf_counter() - started:.0f} s")
        tables["pivot-forces"] = table
    if args.at_risk:
        from cubli_mj.robots.cubli_contact import pivot_report

        table = pivot_report.format_mirante_452(pivot_report.mirante_452_on_the_floor())
        print(table)
        tables["mirante-452-floor"] = table
    text = DOC.read_text()
    for name, table in tables.items():
        text = replace_block(text, name, table)
    DOC.write_text(text)


if __name__ == "__main__":
    main()
