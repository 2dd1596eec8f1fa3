"""MJCF (dm_control.mjcf) model of the 6-DOF reaction-wheel pendulum, built from its parameter file.

The model is the paper's (Bobrow & Pereira da Silva, ABCM 2015, Fig. 1 and (1)): a pendulum on an ideal ball
joint at O carrying three orthogonal reaction wheels at P, wheel i spinning about body axis i. Body frame:
origin at O, z along the rod towards P, so that upright is the identity quaternion.

Bodies (every mass property an explicit inertial, ``inertiafromgeom="false"``; geoms are drawing only, density
0, no collisions):

- ``pendulum``: the structure (rod, frame, motors) of ``plant.structure_properties``, whose mass, centre of
  mass (0, 0, z_s) and diagonal inertia are solved so that the assembly's lumped m, z_G, J_x,O and J_z are
  exactly the paper's (footnote 3, read as in docs/errata.md P1). Joint ``pivot`` (ball) at O.
- ``wheel_1..3`` at P = (0, 0, wheel_height) on hinges ``wheel_1..3`` about x, y, z: mass m_r at P, axial
  inertia J_r (footnote 3) about axis i and the ASSUMED transverse inertia about the other two. No damping and
  no friction: the paper models none (footnote 2).

Actuators ``motor_1..3``: a ``motor`` on wheel_i, gear 1, ``ctrlrange`` +-``[motor] torque_limit``; positive
ctrl accelerates wheel i positively about axis i and the body the other way. Keyframe ``upright``: identity
quaternion, wheel angles 0.

The three discs are drawn pushed out from P along their own axes, just beyond the disc radius, on short mounts,
so that they do not intersect; the wheels' mass stays at P as the paper has it.
"""

from __future__ import annotations

import numpy as np

from cubli_mj.mjcf_util import mjcf, scene_root
from cubli_mj.params import Params
from cubli_mj.robots.pendulum6dof.plant import structure_properties

AXES = np.eye(3)
WHEEL_RGBA = (0.85, 0.45, 0.10, 1.0)  # ASSUMED: orange discs
SPOKE_RGBA = (0.95, 0.95, 0.95, 1.0)
STRUCTURE_RGBA = (0.55, 0.56, 0.60, 1.0)  # grey rod and mounts
JOINT_RGBA = (0.10, 0.10, 0.10, 1.0)


def wheel_position(params: Params) -> np.ndarray:
    """P = (0, 0, wheel_height): where all three wheels are, on the rod's axis (ASSUMED geometry)."""
    return np.array([0.0, 0.0, params.geometry.wheel_height])


def disc_offset(params: Params) -> float:
    """Distance from P, along its own axis, at which each disc is drawn: just beyond the radius, so that the
    three orthogonal discs cannot intersect (drawing only)."""
    w = params.wheel
    return w.visual_radius + w.visual_thickness / 2.0 + 0.005


def mass_properties(params: Params) -> dict:
    """Mass, centre of mass (body frame) and diagonal inertia about the centre of mass of each link, as
    built: ``{"pendulum": (m, com, diag), "wheel_1": ..., ...}``. Shared by the MJCF and URDF builders.

    Raises ParamError (one line) when no rigid structure realizes the parameter file.
    """
    m_s, z_s, diag_s = structure_properties(params)
    w = params.wheel
    props = {"pendulum": (m_s, np.array([0.0, 0.0, z_s]), np.asarray(diag_s, dtype=float).copy())}
    P = wheel_position(params)
    for i in range(3):
        diag = np.full(3, w.inertia_transverse)
        diag[i] = w.inertia_axial  # J_r, footnote 3
        props[f"wheel_{i + 1}"] = (w.mass, P.copy(), diag)
    return props


def build_mjcf(params: Params) -> mjcf.RootElement:
    """The pendulum as an ``mjcf.RootElement``."""
    sim, motor, geo = params.simulation, params.motor, params.geometry
    props = mass_properties(params)
    P = wheel_position(params)
    rod = geo.rod_radius

    root = scene_root("pendulum6dof", sim.timestep, sim.integrator, params.environment.gravity,  # g, footnote 3
                      floor_tiles=8)
    root.worldbody.add("light", name="sun", pos=[0.5, -0.5, 1.5], dir=[-0.3, 0.3, -1.0])
    root.worldbody.add("geom", name="floor", type="plane", size=[0.8, 0.8, 0.01], material="floor",
                       contype=0, conaffinity=0)

    pendulum = root.worldbody.add("body", name="pendulum")
    pendulum.add("joint", name="pivot", type="ball", damping=0.0)
    mass, com, diag = props["pendulum"]
    pendulum.add("inertial", pos=com, mass=mass, diaginertia=diag)
    drawing = dict(density=0, contype=0, conaffinity=0)
    pendulum.add("geom", name="rod", type="cylinder", pos=P / 2.0, size=[rod, P[2] / 2.0],  # from O to P
                 rgba=STRUCTURE_RGBA, group=1, **drawing)
    pendulum.add("geom", name="ball_joint", type="sphere", size=[2.0 * rod], rgba=JOINT_RGBA, group=1, **drawing)
    pendulum.add("geom", name="hub", type="sphere", pos=P, size=[1.5 * rod], rgba=STRUCTURE_RGBA, group=1,
                 **drawing)

    radius, thick = params.wheel.visual_radius, params.wheel.visual_thickness
    offset = disc_offset(params)
    for i in range(3):
        name = f"wheel_{i + 1}"
        axis = AXES[i]
        # the motor mount from the hub to the disc (drawing only)
        half = (offset - thick / 2.0) / 2.0
        pendulum.add("geom", name=f"mount_{i + 1}", type="cylinder", pos=P + axis * half, zaxis=axis,
                     size=[0.6 * rod, half], rgba=STRUCTURE_RGBA, group=1, **drawing)
        mass, pos, diag = props[name]
        wheel = pendulum.add("body", name=name, pos=pos)
        joint = wheel.add("joint", name=name, type="hinge", axis=axis, damping=0.0, frictionloss=0.0)
        wheel.add("inertial", pos=[0, 0, 0], mass=mass, diaginertia=diag)
        wheel.add("geom", name=f"{name}_disc", type="cylinder", pos=axis * offset, zaxis=axis,
                  size=[radius, thick / 2.0], rgba=WHEEL_RGBA, **drawing)
        spoke = np.zeros(3)
        spoke[(i + 1) % 3] = 0.9 * radius
        spoke_size = np.full(3, 0.004)
        spoke_size[(i + 1) % 3] = 0.9 * radius
        wheel.add("geom", name=f"{name}_spoke", type="box", pos=axis * (offset + thick), size=spoke_size,
                  rgba=SPOKE_RGBA, **drawing)
        root.actuator.add("motor", name=f"motor_{i + 1}", joint=joint,
                          gear=[1.0], ctrllimited=True, ctrlrange=[-motor.torque_limit, motor.torque_limit])
    root.keyframe.add("key", name="upright", qpos=[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    return root


def to_xml(params: Params) -> str:
    """The MJCF text of ``build_mjcf(params)`` (what ``models/generated/pendulum6dof.xml`` holds)."""
    return build_mjcf(params).to_xml_string(precision=16, zero_threshold=1e-300)


def compile_model(params: Params):
    """A compiled ``mujoco.MjModel`` of the pendulum."""
    import mujoco

    return mujoco.MjModel.from_xml_string(to_xml(params))
