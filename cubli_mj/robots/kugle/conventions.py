"""The Kugle's state conventions (``thesis`` variant): MuJoCo's layout and the thesis's state (5.97).

=========  ========================================================================================
``qpos``   ``[x, y, z, qk_w, qk_x, qk_y, qk_z, qr_w, qr_x, qr_y, qr_z]``: the ball's free joint ``ball`` (centre
           position, orientation), then the body's ball joint ``body``: its rotation relative to the ball
``qvel``   ``[vx, vy, vz, wk_x, wk_y, wk_z, w_x, w_y, w_z]``: the ball's linear and (ball-frame) angular velocity,
           then the body's angular velocity relative to the ball, in the body frame
``ctrl``   ``[tau_1, tau_2, tau_3]``: output-shaft torques of the three omniwheel motors [N m] (thesis's tau_0..2)
=========  ========================================================================================

The body's attitude in the world is qk o qr. The ``rollers`` variant has its own layout (``rollers.py``);
``builder.mujoco_state`` goes the other way (it needs the contact's rest height).
"""

from __future__ import annotations

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.elementwise import acos, clip
from cubli_mj.robots.kugle.analytic import pure_product

QPOS_LABELS = ("x", "y", "z", "qk_w", "qk_x", "qk_y", "qk_z", "qr_w", "qr_x", "qr_y", "qr_z")
QVEL_LABELS = ("vx", "vy", "vz", "wk_x", "wk_y", "wk_z", "w_x", "w_y", "w_z")
CTRL_LABELS = ("tau_1", "tau_2", "tau_3")


def body_quaternion(qpos) -> tuple[float, float, float, float]:
    """The body's attitude in the world (body -> world, [w, x, y, z]) in plain floats: qk o qr."""
    a0, a1, a2, a3 = qpos[3], qpos[4], qpos[5], qpos[6]
    b0, b1, b2, b3 = qpos[7], qpos[8], qpos[9], qpos[10]
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 + a2 * b0 + a3 * b1 - a1 * b3, a0 * b3 + a3 * b0 + a1 * b2 - a2 * b1)


def body_tilt(qpos) -> float:
    """Angle [rad] between the body's z axis and the world vertical; elementwise (``cubli_mj/elementwise.py``)."""
    _, x, y, _ = body_quaternion(qpos)
    return acos(clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))


def thesis_state_entries(qpos, qvel) -> list:
    """The 12 entries of the thesis's state (5.97) of MuJoCo's (qpos, qvel): ball position and velocity, the
    body's world attitude q = q_K' o q_rel and qd = 1/2 q o [0, ^B omega_B] (H.49), ^B omega_B = R_rel^T w_k +
    omega_rel. (The ball's own rotation is dropped.) Elementwise (``cubli_mj/elementwise.py``): floats for one
    state, or an (N,) array per entry for the transposed (nq, N), (nv, N) states of a fleet."""
    q = body_quaternion(qpos)
    w, x, y, z = qpos[7], qpos[8], qpos[9], qpos[10]  # q_rel
    v1, v2, v3 = qvel[3], qvel[4], qvel[5]  # w_k, in the ball's frame
    omega = (qvel[6] + (1.0 - 2.0 * (y * y + z * z)) * v1 + 2.0 * (x * y + w * z) * v2 + 2.0 * (x * z - w * y) * v3,
             qvel[7] + 2.0 * (x * y - w * z) * v1 + (1.0 - 2.0 * (x * x + z * z)) * v2 + 2.0 * (y * z + w * x) * v3,
             qvel[8] + 2.0 * (x * z + w * y) * v1 + 2.0 * (y * z - w * x) * v2 + (1.0 - 2.0 * (x * x + y * y)) * v3)
    return [qpos[0], qpos[1], *q, qvel[0], qvel[1], *(0.5 * v for v in pure_product(q, omega))]


def thesis_state(qpos, qvel) -> np.ndarray:
    """The thesis's state (5.97) of MuJoCo's (qpos, qvel) as an array (:func:`thesis_state_entries`)."""
    return np.array(thesis_state_entries(np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)))


def thesis_accelerations(qpos, qvel, qacc) -> np.ndarray:
    """chidd = [xdd, ydd, qdd] (5.98) of MuJoCo's qacc at (qpos, qvel).

    ^B omega_B = R_rel^T w_k + omega_rel with w_k the ball's angular velocity in its own frame (free-joint qvel) and
    d/dt R_rel^T = -[omega_rel]x R_rel^T, so ^B omega_B_dot = R_rel^T w_k_dot - omega_rel x (R_rel^T w_k) +
    omega_rel_dot, and qdd = 1/2 qd o [0, omega_B] + 1/2 q o [0, omega_B_dot].
    """
    qpos, qvel, qacc = (np.asarray(a, dtype=float) for a in (qpos, qvel, qacc))
    qb, q_rel = qpos[3:7], qpos[7:11]
    q = quat.multiply(qb, q_rel)
    conj = quat.conjugate(q_rel)
    w_k_b = quat.rotate(conj, qvel[3:6])
    omega_rel = qvel[6:9]
    omega_b = w_k_b + omega_rel
    domega_b = quat.rotate(conj, qacc[3:6]) - np.cross(omega_rel, w_k_b) + qacc[6:9]
    qd = 0.5 * quat.multiply(q, np.concatenate([[0.0], omega_b]))
    qdd = 0.5 * quat.multiply(qd, np.concatenate([[0.0], omega_b])) \
        + 0.5 * quat.multiply(q, np.concatenate([[0.0], domega_b]))
    return np.concatenate([qacc[0:2], qdd])


class OnThesisState:
    """A Kugle controller of ``controllers/kugle/`` (which work on the thesis's state (5.97)) fed from a MuJoCo
    model's (qpos, qvel) through that model's elementwise boundary conversion ``to_thesis_state``
    (:func:`thesis_state_entries` for the thesis variant, ``rollers.thesis_state_entries`` for the rollers variant).

    Elementwise when the controller is: it then gets the state's 12 entries (floats, or the fleet's (N,) arrays) and
    its output is passed on as it is; any other controller gets the state as an array and returns a list of
    floats."""

    def __init__(self, controller, to_thesis_state=thesis_state_entries):
        self.controller = controller
        self.to_thesis_state = to_thesis_state
        self.name = controller.name
        self.gains = getattr(controller, "gains", None)
        self.elementwise = getattr(controller, "elementwise", False)

    def reset(self) -> None:
        self.controller.reset()

    def __call__(self, t, qpos, qvel):
        x = self.to_thesis_state(qpos, qvel)
        if self.elementwise:
            return self.controller(t, x)
        return np.asarray(self.controller(t, np.array(x)), dtype=float).tolist()
