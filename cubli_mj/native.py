"""C callbacks for MuJoCo, compiled on first use (:mod:`cubli_mj.ccompile`) against the MuJoCo the process runs.

Some physics must run at every evaluation of the dynamics (four times per RK4 step), where a Python callback
costs tens of microseconds and, in a fleet, would take the GIL on every one of MuJoCo's threads. Such code is
written in C (``cubli_mj/robots/*/*.c``) against MuJoCo's own headers, which the ``mujoco`` wheel ships, and
compiled with the system's C compiler into the project's cache folder, recompiled when the MuJoCo version changes.
The library links the ``libmujoco`` of the installed wheel, which the ``mujoco`` module has already loaded.

A machine without a C compiler still runs every model: :func:`library` then raises :class:`NativeUnavailable` and
the caller uses its Python implementation of the same equations (slower; a test holds the two equal).
"""

from __future__ import annotations

import ctypes
import functools
import glob
from pathlib import Path

from cubli_mj import ccompile
from cubli_mj.ccompile import NativeUnavailable, cache_dir

__all__ = ["NativeUnavailable", "cache_dir", "library", "function", "Callback", "BoundCallback"]


def _mujoco_paths() -> tuple[Path, Path]:
    """(the include folder, the libmujoco shared library) of the installed mujoco wheel."""
    import mujoco

    root = Path(mujoco.__file__).parent
    libs = sorted(glob.glob(str(root / "libmujoco.so*")) + glob.glob(str(root / "libmujoco*.dylib")))
    if not (root / "include" / "mujoco" / "mujoco.h").exists() or not libs:
        raise NativeUnavailable(f"the mujoco package at {str(root)!r} has no C headers or shared library")
    return root / "include", Path(libs[0])


@functools.lru_cache(maxsize=None)
def library(source: str) -> ctypes.CDLL:
    """The compiled shared library of the C file ``source``, against the installed MuJoCo's headers and linked to
    its libmujoco (:func:`cubli_mj.ccompile.library`; recompiled for another MuJoCo version). Raises
    :class:`NativeUnavailable` where it cannot be built."""
    import mujoco

    include, libmujoco = _mujoco_paths()
    return ccompile.library(source, (f"-I{include}",), (str(libmujoco), f"-Wl,-rpath,{libmujoco.parent}"),
                            depends_on=f"mujoco {mujoco.__version__}")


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
