"""URDF (yourdfpy) of the Cubli, built from its parameter file: what ``models/generated/cubli.urdf`` holds.

Frames and links (the same numbers as the MJCF of ``builder.py``):

- Root link ``cubli``, the structure. Its frame is the MJCF body frame, Bobrow's (Figs. 8, 17-19): origin at
  the pivot vertex O, axes along the three cube edges that meet there, the cube in the positive octant. Its
  inertial is the structure's (4.73): mass m_s at r_s = (l/2, l/2, l/2), isotropic inertia about G_s.
- ``wheel_1..3``, each on a ``continuous`` joint of the same name at r_wi (4.75), (4.77), (4.78), turning
  about body axis i, with its inertial at the joint origin: mass m_w and the principal inertia I_wiG of
  (4.75), (4.77), (4.78).

Moving these inertials to O by the parallel-axis theorem, (4.74), (4.76), (4.79), (4.80), and summing gives
I_c,O = I_c-bar + I_w of (4.86). The mass properties are ``builder.mass_properties``, the ones MuJoCo
integrates, so they include the wheel-inertia repair of ``plant.py`` (transverse wheel inertia I_wxx/2, taken
out of the structure) that keeps I_c-bar exactly as in (4.87)-(4.88).

What URDF cannot express:

- The pivot. URDF has no spherical joint, so the root link is left free: another engine should join the world
  to ``cubli`` with a spherical (ball) joint at the link's origin, the vertex O, as the MJCF's ``pivot`` does.
  The file says so in a comment before ``<robot>``.
- The aerodynamic drag c_d w|w| of (4.123) (URDF's damping is linear only) and the pivot's viscous friction b
  (4.124), which the simulation applies (``robot.PivotFriction``). The wheel joints do carry the viscous b_w
  and Coulomb tau_c
  of (4.123) as ``<dynamics damping friction>`` (zero when ``[friction] enabled`` is false, as in the MJCF)
  and the motor's torque limit and no-load speed as ``<limit effort velocity>``.

The visuals are the MJCF's geoms, taken from the compiled model with their poses, sizes and colours, so both
files draw the same Cubli (``cubli_mj.urdf_util``, shared with the other robots). Every number is written by
yourdfpy as ``str`` of a float64, the shortest string that reads back to the same double.
"""

from __future__ import annotations

import numpy as np
import yourdfpy

from cubli_mj.params import Params
from cubli_mj.robots.cubli import builder
from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.urdf_util import inertial, pose, to_string, visuals

PIVOT_COMMENT = (
    " The Cubli balances on the pivot vertex O, a spherical joint, which URDF cannot express. The root link"
    " 'cubli' is therefore free: join it to the world with a spherical (ball) joint at its origin, the vertex"
    " O. Frame: origin at O, axes along the three cube edges meeting there, wheel i about axis i (Bobrow Figs."
    " 8, 17-19). "
)

def build_urdf(params: Params) -> yourdfpy.URDF:
    """The Cubli as a ``yourdfpy.URDF`` (no scene graph, nothing to load)."""
    plant = CubliPlant.from_params(params)
    motor = params.motor
    model = builder.compile_model(params)
    props = builder.mass_properties(params)

    mass, com, diag = props["structure"]
    links = [yourdfpy.Link(name="cubli", inertial=inertial(mass, com, diag), visuals=visuals(model, "cubli"))]
    joints = []
    for i in range(3):
        name = f"wheel_{i + 1}"
        mass, com, diag = props[name]
        origin = builder.wheel_position(i, plant.l)
        links.append(yourdfpy.Link(name=name, inertial=inertial(mass, com - origin, diag),
                                   visuals=visuals(model, name)))
        joints.append(yourdfpy.Joint(
            name=name, type="continuous", parent="cubli", child=name,
            origin=pose(np.eye(3), origin), axis=builder.AXES[i].copy(),
            dynamics=yourdfpy.Dynamics(damping=plant.b_w, friction=plant.tau_c),
            limit=yourdfpy.Limit(effort=motor.torque_limit, velocity=motor.no_load_speed),
        ))
    robot = yourdfpy.Robot(name="cubli", links=links, joints=joints)
    return yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)


def to_urdf(params: Params) -> str:
    """The URDF text of the Cubli, with the comment on the missing pivot joint before ``<robot>``."""
    return to_string(build_urdf(params), PIVOT_COMMENT)
