"""Open-loop MuJoCo runs for the cross-checks of pivoted robots with three wheels (no control callback).

State layout of :class:`cubli_mj.gyrostat.Gyrostat`: x = [q (4), theta_w (3), omega (3), omega_w (3)], which is
MuJoCo's qpos followed by its qvel for a ball joint and three wheel hinges.
"""

from __future__ import annotations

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
