"""The classical fixed-step RK4, shared by the analytic models (numpy only)."""

from __future__ import annotations


def rk4_step(f, x, u, dt: float):
    """One RK4 step of x' = f(x, u) with the input ``u`` held over the step (a zero-order hold, like a MuJoCo
    ``ctrl``)."""
    k1 = f(x, u)
    k2 = f(x + 0.5 * dt * k1, u)
    k3 = f(x + 0.5 * dt * k2, u)
    k4 = f(x + dt * k3, u)
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
