"""The pendulum's Euler-angle conventions (conventions.py): the paper's E is that of a mirrored x-y-z sequence."""

import math

import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.robots.pendulum6dof import conventions


def body_rates_by_differentiation(angles, rates, h=1e-6):
    """omega from R^T R_dot of R(angles(t)) by central differences (no use of E)."""
    angles, rates = np.asarray(angles), np.asarray(rates)
    Rp = quat.to_matrix(conventions.quaternion_from_euler(*(angles + h * rates)))
    Rm = quat.to_matrix(conventions.quaternion_from_euler(*(angles - h * rates)))
    R = quat.to_matrix(conventions.quaternion_from_euler(*angles))
    W = R.T @ (Rp - Rm) / (2 * h)
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


@pytest.mark.parametrize("seed", range(5))
def test_paper_rates_are_minus_the_body_rates(seed):
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-1.2, 1.2, size=3)
    rates = rng.normal(size=3)
    omega = body_rates_by_differentiation(angles, rates)
    assert np.allclose(conventions.euler_rate_matrix(*angles) @ rates, -omega, atol=1e-8)
    assert np.allclose(conventions.omega_from_euler_rates(angles, rates), omega, atol=1e-8)
    assert np.allclose(conventions.euler_rates_from_omega(angles, omega), rates, atol=1e-7)


def test_euler_round_trip_and_tilt():
    rng = np.random.default_rng(7)
    for _ in range(20):
        angles = rng.uniform(-1.4, 1.4, size=3)
        q = conventions.quaternion_from_euler(*angles)
        assert np.allclose(conventions.euler_from_quaternion(q), angles, atol=1e-12)
        # the potential of (1): the rod's vertical component is cos(phi) cos(theta)
        up = quat.rotate(q, [0, 0, 1.0])[2]
        assert math.isclose(up, math.cos(angles[0]) * math.cos(angles[1]), abs_tol=1e-12)
        assert math.isclose(conventions.tilt_of(q), math.acos(up), abs_tol=1e-7)
