"""The contact model's state layout and its conversion to the pivot model's (numpy only).

=========  ========================================================================================
``qpos``   ``[x, y, z, q_w, q_x, q_y, q_z, theta_1, theta_2, theta_3]``: the cube's free joint ``free`` (the
           world position [m] of the vertex O, the origin of Bobrow's body frame, and the attitude body -> world),
           then the wheel angles relative to the structure [rad]
``qvel``   ``[vx, vy, vz, omega_x, omega_y, omega_z, omega_1, omega_2, omega_3]``: the vertex's velocity in the
           world frame [m/s], the body angular velocity in the body frame [rad/s] (MuJoCo's free joint), then the
           wheel rates relative to the structure [rad/s]
``ctrl``   ``[tau_1, tau_2, tau_3]``: motor torque on wheel i about body axis i [N m], as in the pivot model
=========  ========================================================================================

Dropping the first three entries of each gives the pivot model's ``qpos``/``qvel`` (``cubli/conventions.py``),
which is what the Cubli's controllers read (:class:`OnPivotState`). On the vertex, the free joint's x, y, z is
where the pivot would be.
"""

from __future__ import annotations

import numpy as np

from cubli_mj.robots.cubli import conventions as pivot

QPOS_LABELS = ("x", "y", "z", "q_w", "q_x", "q_y", "q_z", "theta_1", "theta_2", "theta_3")
QVEL_LABELS = ("vx", "vy", "vz", "omega_x", "omega_y", "omega_z", "omega_1", "omega_2", "omega_3")
CTRL_LABELS = ("tau_1", "tau_2", "tau_3")
#: entries of the free joint's position in qpos and of its linear velocity in qvel, before the pivot layout
POSITION = 3


def pivot_qpos(qpos):
    """The pivot model's qpos (quaternion, wheel angles) of a contact qpos: a list slice for a list, a view for an
    array (rows of a fleet's transposed (nq, N) states)."""
    return qpos[POSITION:]


def pivot_qvel(qvel):
    """The pivot model's qvel (body rates, wheel rates) of a contact qvel."""
    return qvel[POSITION:]


def body_quaternion(qpos):
    return qpos[3], qpos[4], qpos[5], qpos[6]


def tilt_of(qpos) -> float:
    """The tilt [rad] of the body diagonal from the vertical (as the pivot model's); elementwise."""
    return pivot.tilt_of(body_quaternion(qpos))


def contact_state(pivot_qpos_, pivot_qvel_, position=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0)):
    """(qpos, qvel) of the contact model from a pivot state with the vertex at ``position`` moving at ``velocity``."""
    return (np.concatenate([np.asarray(position, float), np.asarray(pivot_qpos_, float)]),
            np.concatenate([np.asarray(velocity, float), np.asarray(pivot_qvel_, float)]))


class OnPivotState:
    """A Cubli controller of ``controllers/cubli/`` (which read the pivot model's layout) fed from the contact
    model's (qpos, qvel) by dropping the vertex's position and velocity: the boundary conversion, so the controllers
    stay as they are. Elementwise when the controller is (a fleet's transposed states slice the same way)."""

    def __init__(self, controller):
        self.controller = controller
        self.name = controller.name
        self.gains = getattr(controller, "gains", None)
        self.elementwise = getattr(controller, "elementwise", False)
        # a braking controller's commands (the same list, updated in place at each tick), for the wheel brakes
        self.brake = getattr(controller, "brake", None)

    def reset(self) -> None:
        self.controller.reset()

    def __call__(self, t, qpos, qvel):
        return self.controller(t, qpos[POSITION:], qvel[POSITION:])


class EstimatorOnContactState:
    """A Cubli estimator (pivot layout) for the contact model: it is reset with the pivot part of the initial qpos
    and its estimate is returned in the contact layout, the vertex's position and velocity (which the IMU cannot
    tell and the controllers do not read) as zeros."""

    def __init__(self, estimator):
        self.estimator = estimator

    def reset(self, held_reading, qpos0) -> None:
        self.estimator.reset(held_reading, list(qpos0)[POSITION:])

    def __call__(self, t, reading, applied_torque):
        qpos, qvel = self.estimator(t, reading, applied_torque)
        return [0.0, 0.0, 0.0, *qpos], [0.0, 0.0, 0.0, *qvel]
