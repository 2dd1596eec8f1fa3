"""Continuous-time linearization of a MuJoCo model at rest, by central finite differences of ``qacc``.

State in MuJoCo's tangent coordinates x = [dq (nv), qvel (nv)] (a ball joint's dq is the body-frame rotation
vector, as in ``mj_integratePos``), input u = ctrl. At rest the kinematic rows are exactly [0 I]; the
dynamic rows are d qacc / d(dq, qvel, ctrl). (``mjd_transitionFD`` gives the discrete-time map of one step
instead, and does not support RK4; the continuous form compares directly with an analytic Jacobian.)
"""

from __future__ import annotations

import mujoco
import numpy as np


def qacc_at(model, data, qpos, qvel, ctrl) -> np.ndarray:
    data.qpos[:] = qpos
    data.qvel[:] = qvel
    data.ctrl[:] = ctrl
    mujoco.mj_forward(model, data)
    return data.qacc.copy()


def _perturbed(model, qpos: np.ndarray, i: int, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """``qpos`` moved by +eps and -eps along tangent direction i (a ball joint's rotation vector component)."""
    dq = np.zeros(model.nv)
    dq[i] = eps
    plus, minus = qpos.copy(), qpos.copy()
    mujoco.mj_integratePos(model, plus, dq, 1.0)
    mujoco.mj_integratePos(model, minus, dq, -1.0)
    return plus, minus


def linearize_at_rest(model: mujoco.MjModel, qpos, ctrl=None, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of x_dot = A x + B u at ``qpos`` with zero velocity; no control callback may be installed."""
    if mujoco.get_mjcb_control() is not None:
        raise RuntimeError("linearize_at_rest needs the control callback cleared")
    nv, nu = model.nv, model.nu
    data = mujoco.MjData(model)
    qpos = np.asarray(qpos, dtype=float)
    ctrl = np.zeros(nu) if ctrl is None else np.asarray(ctrl, dtype=float)
    zero_v = np.zeros(nv)
    A = np.zeros((2 * nv, 2 * nv))
    B = np.zeros((2 * nv, nu))
    A[:nv, nv:] = np.eye(nv)
    for i in range(nv):
        plus, minus = _perturbed(model, qpos, i, eps)
        A[nv:, i] = (qacc_at(model, data, plus, zero_v, ctrl) - qacc_at(model, data, minus, zero_v, ctrl)) / (2 * eps)
        dv = np.zeros(nv)
        dv[i] = eps
        A[nv:, nv + i] = (qacc_at(model, data, qpos, dv, ctrl) - qacc_at(model, data, qpos, -dv, ctrl)) / (2 * eps)
    for j in range(nu):
        du = np.zeros(nu)
        du[j] = eps
        B[nv:, j] = (qacc_at(model, data, qpos, zero_v, ctrl + du) - qacc_at(model, data, qpos, zero_v, ctrl - du)) / (2 * eps)
    return A, B


def controller_jacobian(controller, model: mujoco.MjModel, qpos, eps: float = 1e-6) -> np.ndarray:
    """K = d tau / d x of ``controller(t, qpos, qvel)`` at rest at ``qpos``, in the tangent coordinates above,
    so that the closed loop is A + B K."""
    nv = model.nv
    qpos = np.asarray(qpos, dtype=float)
    zero_v = np.zeros(nv)

    def tau(qp, qv):
        controller.reset()
        return np.array(controller(0.0, list(qp), list(qv)), dtype=float)

    K = np.zeros((model.nu, 2 * nv))
    for i in range(nv):
        plus, minus = _perturbed(model, qpos, i, eps)
        K[:, i] = (tau(plus, zero_v) - tau(minus, zero_v)) / (2 * eps)
        dv = np.zeros(nv)
        dv[i] = eps
        K[:, nv + i] = (tau(qpos, dv) - tau(qpos, -dv)) / (2 * eps)
    return K
