"""The continuous-time infinite-horizon LQR, shared by the robots' linear designs."""

from __future__ import annotations

import numpy as np
import scipy.linalg


def lqr_gain(A, B, Q, R) -> np.ndarray:
    """K minimizing the integral of x'Qx + u'Ru for x' = Ax + Bu under u = -Kx: K = R^-1 B' P, P the
    stabilizing solution of the continuous algebraic Riccati equation."""
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)
