"""``cubli-mj view DIR``: open a saved run (or experiment) in the rerun viewer, or say how to.

The viewer is the ``rerun`` executable that the pinned ``rerun-sdk`` installs next to the Python interpreter.
It needs a display; on a headless machine (no ``DISPLAY`` / ``WAYLAND_DISPLAY`` on Linux) this prints the
commands that open the file elsewhere instead of failing obscurely, each path quoted for the shell (safe to
paste, whatever the path holds).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from cubli_mj.fileio import shell_quote, show
from cubli_mj.params import ParamError


def recording_of(target: Path) -> Path:
    """The ``.rrd`` of a run directory (``DIR/run.rrd``) or the file itself; ParamError naming what is missing."""
    target = Path(target)
    path = target / "run.rrd" if target.is_dir() else target
    if not path.is_file():
        if target.is_dir():
            raise ParamError(f"{show(target)}: no run.rrd in this directory (was the run made with --no-rerun?)")
        raise ParamError(f"{show(target)}: no such run directory or .rrd file")
    if path.suffix != ".rrd":
        raise ParamError(f"{show(path)}: not a rerun recording (expected a .rrd file or a run directory)")
    return path


def viewer_executable() -> str | None:
    """The ``rerun`` executable of this environment, if there is one."""
    beside = Path(sys.executable).with_name("rerun")
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("rerun")


def has_display() -> bool:
    """Whether a native viewer window can open here (always assumed on macOS and Windows)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def view(target: Path, *, dry_run: bool = False) -> tuple[int, str]:
    """Open ``target`` in the viewer (exit status of the viewer, "") or, when that cannot work here, return
    (0, the instructions). ``dry_run`` returns the command it would run instead of running it."""
    path = recording_of(target)
    viewer = viewer_executable()
    quoted = shell_quote(path)
    if viewer is None:
        return 0, (f"no rerun viewer is installed in this environment; install the pinned one with "
                   f"`pip install rerun-sdk==0.41.0`, then run `rerun {quoted}`")
    if not has_display():
        return 0, (f"no display here (DISPLAY and WAYLAND_DISPLAY are unset), so no viewer window can open.\n"
                   f"  on a machine with a display:  rerun {quoted}\n"
                   f"  in a browser from here:       {shell_quote(viewer)} --web-viewer {quoted}  (then open the "
                   "printed URL)")
    command = [viewer, str(path)]
    if dry_run:
        return 0, " ".join(shell_quote(c) for c in command)
    return subprocess.call(command), ""
