"""URDF (yourdfpy) of the 6-DOF reaction-wheel pendulum, built from its parameter file: what
``models/generated/pendulum6dof.urdf`` holds.

Frames and links (the same numbers as the MJCF of ``builder.py``):

- Root link ``pendulum``, the structure. Its frame is the MJCF body frame: origin at the ball joint O, z along
  the rod towards P. Its inertial is the structure's (``plant.structure_properties``): mass m_s at
  (0, 0, z_s) with a diagonal inertia about that point.
- ``wheel_1..3``, each on a ``continuous`` joint of the same name at P = (0, 0, wheel_height), turning about
  body axis x, y, z, with its inertial at the joint origin: mass m_r, axial inertia J_r (footnote 3) about
  axis i and the ASSUMED transverse inertia about the other two.

Moving these inertials to O by the parallel-axis theorem and summing gives the paper's lumped inertia
diag(J_x,O, J_x,O, J_z) about O and its m and z_G (footnote 3, docs/errata.md P1).

What URDF cannot express:

- The ball joint. URDF has no spherical joint, so the root link is left free: another engine should join the
  world to ``pendulum`` with a spherical (ball) joint at the link's origin O, as the MJCF's ``pivot`` does.
  The file says so in a comment before ``<robot>``.
- Nothing else is missing: the wheel joints have no damping or friction (the paper models none, footnote 2;
  written as zero ``<dynamics>``, as in the MJCF), and carry the ASSUMED motor torque limit and no-load speed
  as ``<limit effort velocity>``.

The visuals are the MJCF's geoms, taken from the compiled model with their poses, sizes and colours
(``cubli_mj.urdf_util``), so both files draw the same pendulum.
"""

from __future__ import annotations

import numpy as np
import yourdfpy

from cubli_mj.params import Params
from cubli_mj.robots.pendulum6dof import builder
from cubli_mj.urdf_util import inertial, pose, to_string, visuals

PIVOT_COMMENT = (
    " The pendulum stands on a ball joint at O, a spherical joint, which URDF cannot express. The root link"
    " 'pendulum' is therefore free: join it to the world with a spherical (ball) joint at its origin, the point"
    " O. Frame: origin at O, z along the rod towards the wheels at P, wheel i about axis i (x, y, z). "
)


def build_urdf(params: Params) -> yourdfpy.URDF:
    """The pendulum as a ``yourdfpy.URDF`` (no scene graph, nothing to load)."""
    motor = params.motor
    model = builder.compile_model(params)
    props = builder.mass_properties(params)

    mass, com, diag = props["pendulum"]
    links = [yourdfpy.Link(name="pendulum", inertial=inertial(mass, com, diag),
                           visuals=visuals(model, "pendulum"))]
    joints = []
    origin = builder.wheel_position(params)
    for i in range(3):
        name = f"wheel_{i + 1}"
        mass, com, diag = props[name]
        links.append(yourdfpy.Link(name=name, inertial=inertial(mass, com - origin, diag),
                                   visuals=visuals(model, name)))
        joints.append(yourdfpy.Joint(
            name=name, type="continuous", parent="pendulum", child=name,
            origin=pose(np.eye(3), origin), axis=builder.AXES[i].copy(),
            dynamics=yourdfpy.Dynamics(damping=0.0, friction=0.0),  # none in the paper (footnote 2)
            limit=yourdfpy.Limit(effort=motor.torque_limit, velocity=motor.no_load_speed),
        ))
    robot = yourdfpy.Robot(name="pendulum6dof", links=links, joints=joints)
    return yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)


def to_urdf(params: Params) -> str:
    """The URDF text of the pendulum, with the comment on the missing ball joint before ``<robot>``."""
    return to_string(build_urdf(params), PIVOT_COMMENT)
