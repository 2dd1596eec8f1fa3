"""The docs and the code name only files that are in the repository (a reader can open every path cited)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: a path or file name of the kinds the docs cite (source, docs, parameter files)
REFERENCE = re.compile(r"(?<![\w/.-])((?:[\w.-]+/)*[\w-]+\.(?:py|md|toml))(?!\w)")
#: where to look; tests/ is left out (its file names are of temporary files it writes)
SCANNED = ("README.md", "docs", "cubli_mj", "controllers", "scripts", "models", "pyproject.toml", ".ci")


def repository_files() -> list[str]:
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                            capture_output=True, text=True, check=True).stdout.split()
    return [f for f in listed if (ROOT / f).is_file()]


def test_every_cited_file_exists():
    files = repository_files()
    assert len(files) > 100  # the listing itself works
    names = {Path(f).name for f in files}
    missing = []
    for f in files:
        if not f.startswith(SCANNED) or f.startswith("models/generated") or not f.endswith((".py", ".md", ".toml")):
            continue
        for number, line in enumerate((ROOT / f).read_text(encoding="utf-8").splitlines(), 1):
            for ref in REFERENCE.findall(line):
                if Path(ref).stem.isupper():  # a placeholder of the CLI's usage (SPEC.toml), not a file
                    continue
                found = any(g == ref or g.endswith("/" + ref) for g in files) if "/" in ref else ref in names
                if not found:
                    missing.append(f"{f}:{number}: {ref}")
    assert not missing, "references to files that are not in the repository:\n" + "\n".join(missing)
