"""The Cubli's state conventions: its layout, named orientations and initial states (Bobrow 4.5.2), numpy only.

State layout everywhere (MuJoCo and every controller): ``qpos = [q_w, q_x, q_y, q_z, theta_1, theta_2,
theta_3]`` (the pivot's quaternion, body -> world, then the wheel angles relative to the structure [rad]),
``qvel = [omega_x, omega_y, omega_z, omega_1, omega_2, omega_3]`` (body angular velocity in the body frame,
then the wheel rates relative to the structure [rad/s]) and ``ctrl = [tau_1, tau_2, tau_3]`` (motor torque on
wheel i about body axis i [N m]; the reaction acts on the structure).
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.elementwise import acos, clip

#: the body diagonal, along which the centre of mass lies (4.95)
DIAGONAL = np.ones(3) / math.sqrt(3.0)
_INV_SQRT3 = 1.0 / math.sqrt(3.0)
#: eigenaxis e_u of the upright rotation (4.132)
E_UP = np.array([math.sqrt(2.0) / 2.0, -math.sqrt(2.0) / 2.0, 0.0])
#: rotation angle phi_u = acos(sqrt(3)/3) from the identity to upright (4.134)
PHI_UP = math.acos(math.sqrt(3.0) / 3.0)


def q_upright() -> np.ndarray:
    """q_u (4.135): centre of mass straight above the pivot (unstable equilibrium)."""
    return quat.from_axis_angle(E_UP, PHI_UP)


def q_hanging() -> np.ndarray:
    """q_s (4.135): centre of mass straight below the pivot (stable equilibrium)."""
    return quat.from_axis_angle(-E_UP, math.pi - PHI_UP)


def q_tilted(tilt_rad: float) -> np.ndarray:
    """q_ne (4.139): q_u with the nutation reduced by ``tilt_rad``, i.e. tilted about the horizontal axis
    e_u by ``tilt_rad`` (10 deg in the thesis)."""
    return quat.from_axis_angle(E_UP, PHI_UP - tilt_rad)


def tilt_of(q) -> float:
    """Angle [rad] between the body diagonal (pivot -> centre of mass) and the world vertical, for a
    quaternion or a qpos (its first four entries); plain floats, as it runs at every recorded sample, and
    elementwise (``cubli_mj/elementwise.py``: a fleet's transposed qpos gives every run's tilt)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    # (R(q) d)_z with d = (1, 1, 1)/sqrt(3): the third row of R summed, over sqrt(3)
    up_z = (2.0 * (x * z - w * y) + 2.0 * (y * z + w * x) + 1.0 - 2.0 * (x * x + y * y)) * _INV_SQRT3
    return acos(clip(up_z, -1.0, 1.0))


def initial_state(tilt_deg: float = 0.0, omega=(0.0, 0.0, 0.0), wheel_rates=(0.0, 0.0, 0.0)):
    """(qpos, qvel) at rest tilted by ``tilt_deg`` from upright as in (4.139)."""
    qpos = np.concatenate([q_tilted(math.radians(tilt_deg)), np.zeros(3)])
    qvel = np.concatenate([np.asarray(omega, float), np.asarray(wheel_rates, float)])
    return qpos, qvel


def com_offset_for_tilt(params, tilt_deg: float, azimuth_deg: float = 0.0) -> np.ndarray:
    """``[structure] com_offset`` [m] (body frame) that moves the Cubli's upright equilibrium ``tilt_deg`` off
    q_u, as the construction imperfections of Bobrow 9.1 did (~4 deg).

    The offset delta of the structure's centre of mass is normal to the body diagonal, so the total centre of
    mass moves from r_c = |r_c| d (4.95) to r_c + (m_s / m_c) delta: |delta| = (m_c / m_s) |r_c| tan(tilt). At
    ``azimuth_deg`` = 0 the new equilibrium (centre of mass straight above the pivot, at rest) is exactly q_ne
    = ``q_tilted(tilt)`` (4.139); other azimuths turn delta about the diagonal by that angle (right-handed).
    """
    from cubli_mj.robots.cubli.plant import CubliPlant

    plant = CubliPlant.from_params(params)
    tilt = math.radians(tilt_deg)
    if not abs(tilt) < math.pi / 2:
        raise ValueError("tilt_deg must be within (-90, 90) deg")
    # the world vertical in the body frame at q_tilted(tilt): where the centre of mass must point
    w, x, y, z = q_tilted(tilt)
    up = np.array([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)])
    e = up - (up @ DIAGONAL) * DIAGONAL
    norm = np.linalg.norm(e)
    if tilt == 0.0 or norm == 0.0:
        return np.zeros(3)
    e = e / norm
    a = math.radians(azimuth_deg)
    e = math.cos(a) * e + math.sin(a) * np.cross(DIAGONAL, e)
    return (plant.m_c / plant.m_s) * plant.r_c * math.tan(abs(tilt)) * e
