"""The pendulum's state conventions, the paper's Euler angles, and initial states (numpy only).

MuJoCo layout: ``qpos = [q_w, q_x, q_y, q_z, theta_1, theta_2, theta_3]`` (the ball joint's quaternion, body
-> world, then the wheel angles relative to the body) and ``qvel = [omega_x, omega_y, omega_z, omega_1,
omega_2, omega_3]`` (body angular velocity in the body frame, then wheel rates relative to the body);
``ctrl = [tau_1, tau_2, tau_3]`` the motor torques on wheels x, y, z (the reaction acts on the body).

The paper's x-y-z Euler angles (phi, theta, psi) (Fig. 2). Its equations (1) are the Lagrange equations of
T = 1/2 J_x (phi'^2 cos^2 theta + theta'^2) + 1/2 J_z (psi' - phi' sin theta)^2, V = m g z_G cos phi cos theta
with generalized forces Q = -E^T tau, where (reading off (1))

    E(phi, theta, psi) = [[cos th cos psi, -sin psi, 0], [cos th sin psi, cos psi, 0], [-sin th, 0, 1]]

maps the angle rates to the paper's body rates. This E is the *space-frame* angular velocity of the fixed-axis
rotation Rz(psi) Ry(theta) Rx(phi) (Fig. 2(a) rotates "around the X axis", a fixed axis), used in (1) as if
it were the body-frame one; equivalently, it is minus the body-frame E of R_bw = Rx(-phi) Ry(-theta) Rz(-psi)
(checked numerically in tests/test_pendulum_conventions.py). So the paper's convention is ours mirrored, every
sign reversed: its angles are minus the right-handed intrinsic x-y-z angles of the body, its body rates are
-omega, its torques act on the body with the opposite sign to ours, and its wheel angles are minus the wheels'
absolute angles. The functions below convert at the boundary; nothing else in the project uses the paper's
signs.
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.elementwise import acos, clip

AXES = np.eye(3)


def euler_rate_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """E of the module docstring: the paper's body rates = E (phi', theta', psi')."""
    ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    return np.array([[ct * cp, -sp, 0.0], [ct * sp, cp, 0.0], [-st, 0.0, 1.0]])


def quaternion_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body -> world quaternion of the paper's angles: R = Rx(-phi) Ry(-theta) Rz(-psi)."""
    q = quat.from_axis_angle(AXES[0], -phi)
    q = quat.multiply(q, quat.from_axis_angle(AXES[1], -theta))
    return quat.multiply(q, quat.from_axis_angle(AXES[2], -psi))


def euler_from_quaternion(q) -> tuple[float, float, float]:
    """The paper's (phi, theta, psi) of a body -> world quaternion (singular at theta = +-90 deg)."""
    R = quat.to_matrix(q)  # = Rx(a) Ry(b) Rz(c) with (a, b, c) = -(phi, theta, psi)
    b = math.asin(max(-1.0, min(1.0, R[0, 2])))
    a = math.atan2(-R[1, 2], R[2, 2])
    c = math.atan2(-R[0, 1], R[0, 0])
    return -a, -b, -c


def euler_rates_from_omega(angles, omega) -> np.ndarray:
    """(phi', theta', psi') from MuJoCo's body angular velocity: the paper's rates E q' are -omega."""
    return np.linalg.solve(euler_rate_matrix(*angles), -np.asarray(omega, dtype=float))


def omega_from_euler_rates(angles, rates) -> np.ndarray:
    return -euler_rate_matrix(*angles) @ np.asarray(rates, dtype=float)


def paper_state(qpos, qvel) -> np.ndarray:
    """x = [phi, theta, psi, phi', theta', psi'] of (7), from MuJoCo's qpos and qvel."""
    angles = euler_from_quaternion(qpos[0:4])
    return np.concatenate([angles, euler_rates_from_omega(angles, qvel[0:3])])


def tilt_of(q) -> float:
    """Angle [rad] between the rod (body z) and the world vertical, plain floats (runs at every sample);
    elementwise (``cubli_mj/elementwise.py``)."""
    x, y = q[1], q[2]
    return acos(clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))


def initial_state(angles_deg=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0), wheel_rates=(0.0, 0.0, 0.0)):
    """(qpos, qvel) at the paper's angles [deg] and angle rates [rad/s] (Fig. 7: all angles 5 deg, at rest)."""
    angles = [math.radians(a) for a in angles_deg]
    qpos = np.concatenate([quaternion_from_euler(*angles), np.zeros(3)])
    qvel = np.concatenate([omega_from_euler_rates(angles, rates), np.asarray(wheel_rates, dtype=float)])
    return qpos, qvel
