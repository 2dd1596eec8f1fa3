"""The few non-arithmetic operations the plain-float control laws use, for a float or a numpy array alike.

A law written with ``+ - * /`` and these functions runs unchanged on one state (floats, in the control
callback: no numpy overhead) and on a fleet of states (each variable a (N,) array, one entry per run): the
fleet engine (``cubli_mj/fleet.py``) hands it the transposed (nq, N) and (nv, N) arrays, so ``qpos[0]`` is every run's q_w. Laws that
are written this way say so with ``elementwise = True``. Each function gives the float and the array forms the
same bits, so that a fleet reproduces single runs exactly (even where the Coulomb friction's stick-slip makes
the closed loop sensitive to the last bit).
"""

from __future__ import annotations

import ctypes
import functools
import math
from pathlib import Path

import numpy as np

from cubli_mj import ccompile


def _is_float(x) -> bool:
    return isinstance(x, float)


def clip(x, lo: float, hi: float):
    """``x`` limited to [lo, hi]."""
    if _is_float(x):
        return lo if x < lo else (hi if x > hi else x)
    return np.clip(x, lo, hi)


def sqrt(x):
    """The square root (correctly rounded in both forms, so the float and the array give the same bits; ``x **
    0.5`` does not always)."""
    return math.sqrt(x) if _is_float(x) else np.sqrt(x)


@functools.lru_cache(maxsize=None)
def _libm():
    """libm's functions over arrays (``libm_arrays.c``: one C call for a fleet's values instead of a Python call
    per value), or None on a machine without a C compiler, which then loops in Python over the same functions."""
    try:
        lib = ccompile.library(str(Path(__file__).with_name("libm_arrays.c")), link=("-lm",))
    except ccompile.NativeUnavailable:
        return None
    for name in ("sin", "cos", "asin", "acos"):
        each = getattr(lib, f"each_{name}")
        each.argtypes, each.restype = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long], ctypes.c_long
    lib.each_atan2.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long]
    lib.each_sincos.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long]
    return lib


def _each(f, x):
    """``f`` (a function of the math module) of every entry of the array ``x``, as libm computes it (numpy's own
    sin, arcsin differ from libm's in the last bit); an infinite entry gives NaN, as in numpy (libm's Python
    wrappers raise), so the frozen rows of a fleet's runs that blew up cannot stop the others; a finite entry
    outside f's domain still raises ValueError, as the math module does."""
    lib = _libm()
    if lib is None:
        values = np.ravel(x).tolist()
        try:
            out = list(map(f, values))
        except ValueError:
            out = [f(v) if math.isfinite(v) else math.nan for v in values]
        return np.array(out, float).reshape(np.shape(x))
    x = np.ascontiguousarray(x, dtype=float)
    y = np.empty_like(x)
    if getattr(lib, f"each_{f.__name__}")(x.ctypes.data, y.ctypes.data, x.size):  # finite values outside the domain
        raise ValueError(f"math domain error ({f.__name__} of a value outside its domain)")
    return y


def asin(x):
    return math.asin(x) if _is_float(x) else _each(math.asin, x)


def sin(x):
    return math.sin(x) if _is_float(x) else _each(math.sin, x)


def cos(x):
    return math.cos(x) if _is_float(x) else _each(math.cos, x)


def sincos(x):
    """(sin x, cos x), the bits of :func:`sin` and :func:`cos`, in one pass over an array."""
    if _is_float(x):
        return math.sin(x), math.cos(x)
    lib = _libm()
    if lib is None:
        return _each(math.sin, x), _each(math.cos, x)
    x = np.ascontiguousarray(x, dtype=float)
    s, c = np.empty_like(x), np.empty_like(x)
    lib.each_sincos(x.ctypes.data, s.ctypes.data, c.ctypes.data, x.size)
    return s, c


def atan2(y, x):
    if _is_float(y) and _is_float(x):
        return math.atan2(y, x)
    y, x = np.broadcast_arrays(y, x)
    lib = _libm()
    if lib is None:
        return np.fromiter(map(math.atan2, y.ravel().tolist(), x.ravel().tolist()), float, y.size).reshape(y.shape)
    y, x = np.ascontiguousarray(y, dtype=float), np.ascontiguousarray(x, dtype=float)
    out = np.empty_like(y)
    lib.each_atan2(y.ctypes.data, x.ctypes.data, out.ctypes.data, y.size)
    return out


def acos(x):
    return math.acos(x) if _is_float(x) else _each(math.acos, x)


def away_from_zero(x, floor: float):
    """``x`` with its sign kept and its magnitude at least ``floor`` (a divisor kept off zero)."""
    if _is_float(x):
        return math.copysign(max(abs(x), floor), x)
    return np.copysign(np.maximum(np.abs(x), floor), x)


def where(condition, a, b):
    """``a`` where ``condition`` holds, else ``b``: a Python or numpy bool picks one, an array of them picks entry
    by entry."""
    if np.ndim(condition) == 0:
        return a if condition else b
    return np.where(condition, a, b)


def sign(x):
    """-1, 0 or 1 (as a float or an array of them)."""
    if _is_float(x):
        return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
    return np.sign(x)
