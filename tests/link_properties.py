"""Test helpers: mass properties of MuJoCo bodies and URDF links in the root body's frame, for comparing a
robot's MJCF with its URDF (root body/link = the robot's body frame, children one level below it)."""

import mujoco
import numpy as np


def quat_mat(quat) -> np.ndarray:
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=float))
    return mat.reshape(3, 3)


def mujoco_frame(model, name, root):
    """Rotation and origin of MuJoCo body ``name``'s frame in the ``root`` body's frame."""
    if name == root:
        return np.eye(3), np.zeros(3)
    body = model.body(name).id
    assert model.body_parentid[body] == model.body(root).id
    return quat_mat(model.body_quat[body]), model.body_pos[body].copy()


def mujoco_mass_properties(model, name, root):
    """Mass, centre of mass and full inertia about it of MuJoCo body ``name``, in the ``root`` frame."""
    body = model.body(name).id
    rotation, origin = mujoco_frame(model, name, root)
    principal = rotation @ quat_mat(model.body_iquat[body])
    com = origin + rotation @ model.body_ipos[body]
    return model.body_mass[body], com, principal @ np.diag(model.body_inertia[body]) @ principal.T


def urdf_frame(robot, name, root) -> np.ndarray:
    """4x4 pose of URDF link ``name``'s frame in the root link's frame."""
    if name == root:
        return np.eye(4)
    joint = robot.joint_map[name]
    assert joint.parent == root and joint.child == name
    return joint.origin


def urdf_mass_properties(robot, name, root):
    """Mass, centre of mass and full inertia about it of URDF link ``name``, in the root link's frame."""
    inertial = robot.link_map[name].inertial
    pose = urdf_frame(robot, name, root) @ inertial.origin
    return inertial.mass, pose[:3, 3], pose[:3, :3] @ inertial.inertia @ pose[:3, :3].T
