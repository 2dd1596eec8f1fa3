"""The few non-arithmetic operations the plain-float control laws use, for a float or a numpy array alike.

A law written with ``+ - * /`` and these functions runs unchanged on one state (floats, in the control
callback: no numpy overhead) and on a fleet of states (each variable a (N,) array, one entry per run): the
fleet engine (``cubli_mj/fleet.py``) hands it the transposed (nq, N) and (nv, N) arrays, so ``qpos[0]`` is every run's q_w. Laws that
are written this way say so with ``elementwise = True``. Each function gives the float and the array forms the
same bits, so that a fleet reproduces single runs exactly (even where the Coulomb friction's stick-slip makes
the closed loop sensitive to the last bit).
"""

from __future__ import annotations

import math

import numpy as np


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


def _each(f, x):
    """``f`` of every entry of the array ``x`` (numpy's own arcsin, arccos differ from libm's in the last bit); an
    infinite entry gives NaN, as in numpy (libm's Python wrappers raise), so the frozen rows of a fleet's runs that
    blew up cannot stop the others; a finite entry outside f's domain still raises."""
    values = np.ravel(x).tolist()
    try:
        out = list(map(f, values))
    except ValueError:
        out = [f(v) if math.isfinite(v) else math.nan for v in values]
    return np.array(out, float).reshape(np.shape(x))


def asin(x):
    return math.asin(x) if _is_float(x) else _each(math.asin, x)


def sin(x):
    return math.sin(x) if _is_float(x) else _each(math.sin, x)


def cos(x):
    return math.cos(x) if _is_float(x) else _each(math.cos, x)


def atan2(y, x):
    if _is_float(y) and _is_float(x):
        return math.atan2(y, x)
    y, x = np.broadcast_arrays(y, x)
    return np.fromiter(map(math.atan2, y.ravel().tolist(), x.ravel().tolist()), float, y.size).reshape(y.shape)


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
