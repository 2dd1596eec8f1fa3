"""C code compiled on first use with the system's C compiler, cached on disk (stdlib only, no MuJoCo).

The project's few C files are compiled here with ``$CC`` (else ``cc``) into shared libraries in a cache folder
(``$CUBLI_MJ_CACHE``, else ``$XDG_CACHE_HOME/cubli-mj`` or ``~/.cache/cubli-mj``), named by a hash of the source,
the compiler command, the flags and whatever else the caller says the library depends on, so that a change of any
of them recompiles. Every caller has a Python implementation of the same function for a machine without a compiler.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

from cubli_mj.fileio import atomic_path


class NativeUnavailable(RuntimeError):
    """The C code could not be compiled on this machine (no compiler, or it failed); the message says why."""


def cache_dir() -> Path:
    if os.environ.get("CUBLI_MJ_CACHE"):
        return Path(os.environ["CUBLI_MJ_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cubli-mj"


def _compiler() -> list[str]:
    cc = shlex.split(os.environ.get("CC", "cc"))
    if not cc or shutil.which(cc[0]) is None:
        raise NativeUnavailable(f"no C compiler ({os.environ.get('CC', 'cc')!r} is not on PATH)")
    return cc


@functools.lru_cache(maxsize=None)
def library(source: str, flags: tuple[str, ...] = (), link: tuple[str, ...] = (), depends_on: str = "") -> ctypes.CDLL:
    """The shared library compiled from the C file ``source`` with ``-O2 -std=c99`` and ``flags``, linked with
    ``link`` (compiled once per source, compiler, flags and ``depends_on``; cached on disk). Raises
    :class:`NativeUnavailable` where it cannot be built."""
    if sys.platform == "win32":
        raise NativeUnavailable("compiling the project's C code is not supported on Windows")
    src = Path(source)
    cc = _compiler()
    # -fno-fast-math: libm's own functions, called one by one, so that C and Python's math module give the same bits
    all_flags = ["-O2", "-std=c99", "-fno-fast-math", "-shared", "-fPIC", *flags]
    key = hashlib.sha256("\0".join([src.read_text(), *cc, *all_flags, *link, depends_on]).encode()).hexdigest()
    target = cache_dir() / "native" / f"{src.stem}-{key[:16]}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        # compiled beside the target under a temporary name and renamed into place (fileio.atomic_path): a concurrent
        # process or an interrupted compile never leaves a half-written library under the final name, and what a
        # killed compile left the next compile removes
        with atomic_path(target) as tmp:
            done = subprocess.run([*cc, *all_flags, str(src), "-o", str(tmp), *link], capture_output=True, text=True)
            if done.returncode != 0:
                first = (done.stderr.strip().splitlines() or ["(no message)"])[0]
                raise NativeUnavailable(f"compiling {str(src)!r} failed: {first}")
    return ctypes.CDLL(str(target))
