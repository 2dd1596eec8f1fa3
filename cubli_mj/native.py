"""C callbacks for MuJoCo, compiled on first use against the MuJoCo the process runs.

Some physics must run at every evaluation of the dynamics (four times per RK4 step), where a Python callback
costs tens of microseconds and, in a fleet, would take the GIL on every one of MuJoCo's threads. Such code is
written in C (``cubli_mj/**/*.c``, the only C in the project) against MuJoCo's own headers, which the ``mujoco``
wheel ships, and compiled here with the system's C compiler (``$CC``, else ``cc``) into a shared library in a
cache folder (``$CUBLI_MJ_CACHE``, else ``$XDG_CACHE_HOME/cubli-mj`` or ``~/.cache/cubli-mj``), named by a hash of
the source, the compiler command and the MuJoCo version, so a change of any of them recompiles. The library links
the ``libmujoco`` of the installed wheel, which the ``mujoco`` module has already loaded.

A machine without a C compiler still runs every model: :func:`load` then returns None and the caller uses its
Python implementation of the same equations (slower; a test holds the two equal).
"""

from __future__ import annotations

import ctypes
import functools
import glob
import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path


class NativeUnavailable(RuntimeError):
    """The C code could not be compiled on this machine (no compiler, or it failed); the message says why."""


def cache_dir() -> Path:
    if os.environ.get("CUBLI_MJ_CACHE"):
        return Path(os.environ["CUBLI_MJ_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cubli-mj"


def _mujoco_paths() -> tuple[Path, Path]:
    """(the include folder, the libmujoco shared library) of the installed mujoco wheel."""
    import mujoco

    root = Path(mujoco.__file__).parent
    libs = sorted(glob.glob(str(root / "libmujoco.so*")) + glob.glob(str(root / "libmujoco*.dylib")))
    if not (root / "include" / "mujoco" / "mujoco.h").exists() or not libs:
        raise NativeUnavailable(f"the mujoco package at {str(root)!r} has no C headers or shared library")
    return root / "include", Path(libs[0])


def _compiler() -> list[str]:
    cc = shlex.split(os.environ.get("CC", "cc"))
    if not cc or shutil.which(cc[0]) is None:
        raise NativeUnavailable(f"no C compiler ({os.environ.get('CC', 'cc')!r} is not on PATH)")
    return cc


@functools.lru_cache(maxsize=None)
def library(source: str) -> ctypes.CDLL:
    """The compiled shared library of the C file ``source`` (compiled once per source, compiler and MuJoCo
    version; cached on disk). Raises :class:`NativeUnavailable` where it cannot be built."""
    import mujoco

    if sys.platform == "win32":
        raise NativeUnavailable("compiling the C callbacks is not supported on Windows")
    src = Path(source)
    include, libmujoco = _mujoco_paths()
    cc = _compiler()
    flags = ["-O2", "-std=c99", "-shared", "-fPIC", f"-I{include}"]
    link = [str(libmujoco), f"-Wl,-rpath,{libmujoco.parent}"]
    key = hashlib.sha256("\0".join([src.read_text(), *cc, *flags, *link, mujoco.__version__]).encode()).hexdigest()
    target = cache_dir() / "native" / f"{src.stem}-{key[:16]}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        # compiled beside the target under a temporary name and renamed into place: a concurrent process or an
        # interrupted compile never leaves a half-written library under the final name
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
        os.close(fd)
        try:
            done = subprocess.run([*cc, *flags, str(src), "-o", tmp, *link], capture_output=True, text=True)
            if done.returncode != 0:
                first = (done.stderr.strip().splitlines() or ["(no message)"])[0]
                raise NativeUnavailable(f"compiling {str(src)!r} failed: {first}")
            os.replace(tmp, target)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
    return ctypes.CDLL(str(target))


def function(source: str, name: str):
    """The C function ``name`` of ``source`` with MuJoCo's callback signature ``void (const mjModel*, mjData*)``,
    as a ctypes function: ``mujoco.set_mjcb_control`` takes it as a native callback (no Python, no GIL), and
    Python calls it as ``f(model._address, data._address)``."""
    fn = getattr(library(source), name)
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    fn.restype = None
    return fn


class Callback:
    """A C callback as the runners take it: ``cb(model, data)`` from Python (the single path's control callback
    calls it at every dynamics evaluation), and ``cb.native``, the ctypes function MuJoCo's own threads call
    directly when it is installed as the control callback (a fleet)."""

    def __init__(self, native_function):
        self.native = native_function

    def __call__(self, model, data) -> None:
        self.native(model._address, data._address)

    def bind(self, model, data) -> "BoundCallback":
        """This callback for one (model, data) pair: the addresses taken once, not at every call."""
        return BoundCallback(self.native, model._address, data._address)


class BoundCallback:
    """A :class:`Callback` bound to one model and data: called as ``cb(model, data)`` by the runner, it ignores
    the arguments (they are the bound pair) and passes the stored addresses; ``native`` as in Callback."""

    def __init__(self, native_function, model_address: int, data_address: int):
        self.native = native_function
        self._args = (model_address, data_address)

    def __call__(self, model, data) -> None:
        self.native(*self._args)
