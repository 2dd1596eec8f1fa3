"""MuJoCo helpers over runs: open-loop runs for the cross-checks of pivoted robots with three wheels (no control
callback), and the contacts along a recorded run (the plots and the rerun log of the Cubli on a floor).

State layout of :class:`cubli_mj.gyrostat.Gyrostat`: x = [q (4), theta_w (3), omega (3), omega_w (3)], which is
MuJoCo's qpos followed by its qvel for a ball joint and three wheel hinges.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


def to_gyrostat_state(qpos, qvel) -> np.ndarray:
    return np.concatenate([qpos[0:4], qpos[4:7], qvel[0:3], qvel[3:6]])


def simulate_open_loop(model, data, qpos, qvel, seconds: float, torque=None) -> np.ndarray:
    """Run ``model`` from (qpos, qvel) with ``torque(t, x)`` (default none) written to ctrl before each step,
    held over the step like the gyrostat's RK4 input. Returns (steps+1, 13) in the gyrostat layout."""
    mujoco.mj_resetData(model, data)
    data.qpos[:] = qpos
    data.qvel[:] = qvel
    steps = int(round(seconds / model.opt.timestep))
    out = np.empty((steps + 1, 13))
    out[0] = to_gyrostat_state(data.qpos, data.qvel)
    for k in range(steps):
        if torque is not None:
            data.ctrl[:] = torque(data.time, out[k])
        mujoco.mj_step(model, data)
        out[k + 1] = to_gyrostat_state(data.qpos, data.qvel)
    return out


@dataclass(frozen=True)
class Contacts:
    """The contacts along a recorded run (the floor's, of the Cubli on a floor), recomputed at each sample by MuJoCo's
    forward dynamics of the recorded state and inputs (the motors' ``ctrl``, the brakes' ``qfrc_applied``): the
    totals over the contact points (world frame) and, per sample, the points and the force on geom 2 at each."""

    normal: np.ndarray  # (N,) total normal force [N]
    tangential: np.ndarray  # (N,) magnitude of the total tangential (friction) force [N]
    count: np.ndarray  # (N,) number of contact points
    points: list  # per sample: (k, 3) contact positions [m]
    forces: list  # per sample: (k, 3) the force on geom 2 (the cube, from the floor) at each [N]


def contacts_along(model, qpos, qvel, ctrl, qfrc_applied=None) -> Contacts:
    """:class:`Contacts` of the samples (N rows of each array). ``mj_contactForce`` gives each contact's force in
    its contact frame (``contact.frame``: the rows are the normal, from geom 1 (the floor) towards geom 2 (the cube),
    and two tangents), which is rotated here into the world: at rest the normals add up to the weight."""
    data = mujoco.MjData(model)
    n = len(qpos)
    normal, tangential, count = np.zeros(n), np.zeros(n), np.zeros(n, dtype=int)
    points, forces = [], []
    f6 = np.zeros(6)
    for k in range(n):
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos[k], qvel[k], ctrl[k]
        data.qfrc_applied[:] = 0.0 if qfrc_applied is None else qfrc_applied[k]
        mujoco.mj_forward(model, data)
        p, f = np.zeros((data.ncon, 3)), np.zeros((data.ncon, 3))
        for i in range(data.ncon):
            contact = data.contact[i]
            mujoco.mj_contactForce(model, data, i, f6)
            frame = contact.frame.reshape(3, 3)  # rows: the normal and the two tangents, world frame
            p[i], f[i] = contact.pos, frame.T @ f6[:3]
        total = f.sum(axis=0)
        normal[k], tangential[k], count[k] = total[2], float(np.hypot(total[0], total[1])), data.ncon
        points.append(p)
        forces.append(f)
    return Contacts(normal, tangential, count, points, forces)
