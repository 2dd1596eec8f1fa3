"""Writing output files so that an interrupted run never leaves one that looks complete."""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: Path | str):
    """Yield a fresh hidden path next to ``path`` to write to; when the block succeeds, rename it onto
    ``path`` (atomic on one file system), otherwise delete it and leave ``path`` as it was."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.partial")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
