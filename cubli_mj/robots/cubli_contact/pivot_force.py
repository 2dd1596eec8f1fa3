"""Where the ideal pivot would fail on a floor (issue 14 item 2): the force the pivot model's ball joint exerts on
the cube along a run, and whether a real cube standing on its vertex could have had it from a floor.

Newton for the whole robot (structure and wheels; a wheel's centre of mass lies on its axis, so the robot's centre
of mass c is fixed in the body frame at r_c from the vertex O, (4.95)): with O fixed,

    F = m_c (a_c - g),   a_c = R (omega_dot x r_c + omega x (omega x r_c)),

F the pivot's force on the cube (world frame), omega the body rates (body frame), g = (0, 0, -g). On a floor that
force is the contact's: its normal part F_n = F_z must be >= 0 (else the vertex lifts off) and its tangential part
|F_t| = |(F_x, F_y)| within mu F_n (else the vertex slips). The cube also stands on its vertex only while the three
edges at O point upwards (each body axis has a positive world z component): past that an edge touches the floor.

:func:`pivot_forces` computes F from a recorded trajectory by differentiating the centre of mass velocity (so that
whatever acted on the cube, pushes included, is in it); :func:`joint_reaction` is MuJoCo's own reaction of the ball
joint (``mj_rnePostConstraint``'s ``cfrc_int`` of the cube), which the tests compare it with.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from cubli_mj import quaternion as quat


def _cube_body(model) -> int:
    return model.body("cubli").id


def com_in_body(model) -> tuple[float, np.ndarray]:
    """(total mass m_c, r_c in the body frame from the vertex O) of a pivot model, from MuJoCo's own subtree."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    b = _cube_body(model)
    R = data.xmat[b].reshape(3, 3)
    return float(model.body_subtreemass[b]), R.T @ (data.subtree_com[b] - data.xpos[b])


def force_from_motion(q, omega, omega_dot, r_c, m_c: float, g: float) -> np.ndarray:
    """F (world) of Newton's law above, for one state (numpy)."""
    a_body = np.cross(omega_dot, r_c) + np.cross(omega, np.cross(omega, r_c))
    return m_c * (quat.rotate(q, a_body) + np.array([0.0, 0.0, g]))


def joint_reaction(model, data) -> np.ndarray:
    """MuJoCo's force (world frame) from the world on the cube through the ball joint at ``data``'s state (after
    ``mj_forward``): the force part of ``cfrc_int`` of the cube's body (its subtree carries the wheels)."""
    mujoco.mj_rnePostConstraint(model, data)
    return data.cfrc_int[_cube_body(model), 3:].copy()


@dataclass
class PivotForces:
    """The pivot's force along a run: ``t`` (N,), ``force`` (N, 3) world frame [N], ``normal`` F_n (N,),
    ``tangential`` |F_t| (N,), and ``on_vertex`` (N,) whether the edges at O all point upwards."""

    t: np.ndarray
    force: np.ndarray
    on_vertex: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        return self.force[:, 2]

    @property
    def tangential(self) -> np.ndarray:
        return np.hypot(self.force[:, 0], self.force[:, 1])

    def required_friction(self) -> np.ndarray:
        """|F_t| / F_n where F_n > 0 (inf where the normal force is not positive)."""
        n = self.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(n > 0.0, self.tangential / np.where(n > 0.0, n, 1.0), np.inf)

    def verdict(self, mu: float) -> dict:
        """Whether a real cube on its vertex, on a floor of friction ``mu``, would lift off, slip or leave its
        vertex at some time of the run (and when first), with the extreme values."""
        need = self.required_friction()
        lift = self.normal < 0.0
        slip = ~lift & (need > mu)
        off = ~self.on_vertex

        def first(mask):
            return float(self.t[np.argmax(mask)]) if mask.any() else None

        finite = need[np.isfinite(need)]
        return {
            "mu": float(mu),
            "min_normal_force_N": float(self.normal.min()),
            "max_normal_force_N": float(self.normal.max()),
            "max_required_friction": float(finite.max()) if finite.size else None,
            "lifts_off": bool(lift.any()), "first_lift_off_s": first(lift),
            "slips": bool(slip.any()), "first_slip_s": first(slip),
            "leaves_vertex": bool(off.any()), "first_off_vertex_s": first(off),
        }


def _rotate_all(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q_k) v_k for every row (scalar-first unit quaternions): v + 2 w (u x v) + 2 u x (u x v)."""
    w, u = q[:, :1], q[:, 1:]
    uv = np.cross(u, v)
    return v + 2.0 * (w * uv + np.cross(u, uv))


def pivot_forces(model, t, qpos, qvel, com: tuple[float, np.ndarray] | None = None) -> PivotForces:
    """The pivot's force along a pivot-model trajectory (``t`` (N,), ``qpos`` (N, 7), ``qvel`` (N, 6)), the
    centre of mass acceleration by central differences of its velocity R (omega x r_c) (one-sided at the ends;
    the error is O(dt^2): 1e-5 of the force at 1 ms, tests/test_cubli_pivot_force.py). ``com`` = (m_c, r_c) if
    known (else :func:`com_in_body` of ``model``)."""
    t = np.asarray(t, dtype=float)
    q = np.asarray(qpos, dtype=float)[:, :4]
    omega = np.asarray(qvel, dtype=float)[:, :3]
    m_c, r_c = com_in_body(model) if com is None else com
    g = -float(model.opt.gravity[2])
    v = _rotate_all(q, np.cross(omega, r_c))
    a = np.gradient(v, t, axis=0, edge_order=2) if len(t) > 2 else np.zeros_like(v)
    force = m_c * (a + np.array([0.0, 0.0, g]))
    # body axes' world z components: the third row of R(q)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    up = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)
    return PivotForces(t, force, (up > 0.0).all(axis=1))
