"""Write the tables of docs/cubli-contact.md: the contact model's convergence study (and, with --pivot-forces,
the pivot-force report over every Cubli experiment's runs). Thin over the library:

    python scripts/cubli_contact_report.py [--no-study] [--pivot-forces]
"""

from __future__ import annotations

import argparse
import re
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
    args = parser.parse_args()
    text = DOC.read_text()
    if not args.no_study:
        from cubli_mj.robots.cubli_contact import crosscheck

        table = crosscheck.format_study(crosscheck.convergence_study())
        print(table)
        text = replace_block(text, "study", table)
    if args.pivot_forces:
        from cubli_mj.robots.cubli_contact import pivot_report

        table = pivot_report.format_report(pivot_report.report())
        print(table)
        text = replace_block(text, "pivot-forces", table)
    DOC.write_text(text)


if __name__ == "__main__":
    main()
