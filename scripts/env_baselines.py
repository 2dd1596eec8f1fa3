"""Every shipped controller as a policy on each environment (cubli_mj.envs.baselines): its return and success rate
over the same seeded episodes, as a markdown table; with --doc, written into docs/envs.md between its
``<!-- baselines -->`` markers.

    .venv/bin/python scripts/env_baselines.py                  # 10 episodes each
    .venv/bin/python scripts/env_baselines.py --episodes 20 --doc docs/envs.md
    .venv/bin/python scripts/env_baselines.py --env cubli_mj/CubliJumpUp-v0 --episodes 10 --doc docs/envs.md

A controller that does not apply to an environment (``ControllerPolicy`` refuses it: its runs start elsewhere, as
``edge-lqr``'s on the edge against the jump-up's face) has no row; the footer names it. With ``--env`` and
``--doc`` only those environments' rows are replaced: the other rows stay as they were, each part of the table
with its own footer line (``Rows of ...:``) saying how it was generated.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shlex
import time
from pathlib import Path

import mujoco

import cubli_mj
from cubli_mj.envs import ALL_ENV_IDS, get_task
from cubli_mj.envs.baselines import evaluate
from cubli_mj.params import ParamError

START, END = "<!-- baselines -->", "<!-- /baselines -->"
HEADER = ["| environment | controller | return (mean ± std) | of at most | success | fell | mean length [s] |",
          "|---|---|---|---|---|---|---|"]
ROW = re.compile(r"^\| `(?P<env>[^`]+)` \| `")
NOTE = re.compile(r"^Rows of (?P<ids>(?:`[^`]+`(?:, )?)+): ")


def row_line(r) -> str:
    return (f"| `{r['env']}` | `{r['controller']}` | {r['mean_return']:.1f} ± {r['std_return']:.1f} | "
            f"{r['max_return']:.0f} | {r['success_rate']:.0%} | {r['fell']:.0%} | {r['mean_length_s']:.2f} |")


def table(rows) -> str:
    return "\n".join([*HEADER, *(row_line(r) for r in rows)])


def ids_text(env_ids) -> str:
    return ", ".join(f"`{e}`" for e in env_ids)


def parse_block(block: str):
    """The rows (env, line) and the footer notes ({env ids}, body) of a generated block. A note without the
    ``Rows of ...:`` prefix (a whole-table run's, without --env) covers every row no other note covers, and says
    so once it is narrowed."""
    rows, notes = [], []
    for line in block.strip().splitlines():
        m = ROW.match(line)
        if m:
            rows.append((m["env"], line))
        elif line.strip() and not line.startswith("|"):
            n = NOTE.match(line)
            if n:
                notes.append((set(re.findall(r"`([^`]+)`", n["ids"])), line[n.end():]))
            else:
                notes.append((None, line))
    covered = set().union(*(ids for ids, _ in notes if ids is not None))
    rest = {env for env, _ in rows} - covered
    return rows, [(rest, "(a run of every id the script then had) " + body) if ids is None else (ids, body)
                  for ids, body in notes]


def merged_block(old_block: str, new_rows, new_note: str, env_ids) -> str:
    """``old_block`` with the rows of ``env_ids`` replaced by ``new_rows`` (the table in ALL_ENV_IDS order), the
    old notes narrowed to the rows they still describe, ``new_note`` appended."""
    rows, notes = parse_block(old_block)
    lines = {}
    for env, line in rows:
        if env not in env_ids:
            lines.setdefault(env, []).append(line)
    for r in new_rows:
        lines.setdefault(r["env"], []).append(row_line(r))
    order = [e for e in ALL_ENV_IDS if e in lines] + [e for e in lines if e not in ALL_ENV_IDS]
    out = [*HEADER, *(line for env in order for line in lines[env])]
    footer = []
    for ids, body in notes:
        kept = [e for e in order if e in ids and e not in env_ids]
        if kept:
            footer.append(f"Rows of {ids_text(kept)}: {body}")
    footer.append(new_note)
    return "\n".join(out) + "\n\n" + "\n\n".join(footer)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env", action="append", help="only these ids (repeatable); with --doc, only their rows "
                                                      "are replaced")
    parser.add_argument("--doc", type=Path, help="the markdown file whose baselines block to rewrite")
    args = parser.parse_args()
    env_ids = list(args.env or ALL_ENV_IDS)
    rows, skipped = [], []
    t0 = time.perf_counter()
    for env_id in env_ids:
        for controller in cubli_mj.list_controllers(get_task(env_id).robot):
            try:
                row = evaluate(env_id, controller, args.episodes, args.seed)
            except ParamError as e:
                if "does not apply" not in str(e):
                    raise
                skipped.append((env_id, controller))
                print(f"{env_id} {controller}: does not apply ({e})", flush=True)
                continue
            rows.append(row)
            print(f"{env_id} {controller}: return {row['mean_return']:.1f}, success {row['success_rate']:.0%}",
                  flush=True)
    command = "scripts/env_baselines.py" + f" --episodes {args.episodes}" + \
        (f" --seed {args.seed}" if args.seed else "") + "".join(f" --env {shlex.quote(e)}" for e in args.env or ())
    note = (f"{args.episodes} episodes each, reset seeds {args.seed}..{args.seed + args.episodes - 1} (the same "
            f"starts for every controller); generated by `{command}` in {time.perf_counter() - t0:.0f} s on "
            f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, MuJoCo "
            f"{mujoco.__version__}.")
    if skipped:
        note += " Not applicable (its runs start elsewhere than the episodes), so no row: " + \
            ", ".join(f"`{c}` on `{e}`" for e, c in skipped) + "."
    if args.env:
        note = f"Rows of {ids_text(env_ids)}: {note}"
    text = table(rows) + "\n\n" + note
    print(text)
    if args.doc:
        doc = args.doc.read_text()
        m = re.search(re.escape(START) + "(.*?)" + re.escape(END), doc, flags=re.S)
        if m is None:
            raise SystemExit(f"{args.doc}: no {START} ... {END} block")
        if args.env:
            text = merged_block(m[1], rows, note, set(env_ids))
        doc = doc[:m.start()] + f"{START}\n{text}\n{END}" + doc[m.end():]
        args.doc.write_text(doc)


if __name__ == "__main__":
    main()
