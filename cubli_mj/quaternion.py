"""Unit quaternions, scalar first ``[w, x, y, z]``, rotating body vectors into the world frame (MuJoCo's
``qpos`` convention, and Bobrow's: r = q o r' o q-bar (4.50)). Numpy only."""

from __future__ import annotations

import numpy as np


def multiply(p, q) -> np.ndarray:
    """Hamilton product p o q (Bobrow (4.34)); either argument may be an (..., 4) array of quaternions."""
    p0, p1, p2, p3 = np.moveaxis(np.asarray(p, dtype=float), -1, 0)
    q0, q1, q2, q3 = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack(
        [
            p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
            p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
            p0 * q2 + p2 * q0 + p3 * q1 - p1 * q3,
            p0 * q3 + p3 * q0 + p1 * q2 - p2 * q1,
        ],
        axis=-1,
    )


def conjugate(q) -> np.ndarray:
    """q-bar (4.30), for one quaternion or an (..., 4) array."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def from_axis_angle(axis, angle: float) -> np.ndarray:
    """Rotation by ``angle`` [rad] about ``axis`` (normalized here) (Bobrow (4.45))."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2.0)], np.sin(angle / 2.0) * axis])


def to_matrix(q) -> np.ndarray:
    """Rotation matrix R with v_world = R v_body."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotate(q, v) -> np.ndarray:
    """v expressed in the world frame, given v in the body frame."""
    return to_matrix(q) @ np.asarray(v, dtype=float)


def log_body(q_from, q_to) -> np.ndarray:
    """Body-frame rotation vector delta with q_to = q_from o exp(delta/2) (shortest rotation)."""
    e = multiply(conjugate(q_from), q_to)
    if e[0] < 0:
        e = -e
    s = float(np.linalg.norm(e[1:]))
    if s < 1e-300:
        return np.zeros(3)
    return 2.0 * np.arctan2(s, e[0]) * e[1:] / s


def angle_between(q1, q2) -> float:
    """Rotation angle [rad] between two orientations (0..pi)."""
    return float(np.linalg.norm(log_body(q1, q2)))
