"""MJCF (dm_control.mjcf) and URDF (yourdfpy) models of the Cubli, built from its parameter file.

The model is Bobrow's (Ch. 4): a structure on an ideal pivot (a ball joint at the vertex O) carrying three
reaction wheels on hinges, wheel i at r_wi (4.75), (4.77), (4.78) spinning about body axis i. Geoms are
drawing only (density 0, no collisions); all mass properties are explicit inertials, so what MuJoCo
integrates is exactly what the parameter file says (after the wheel-inertia repair, see ``plant.py``).
"""

from __future__ import annotations

import numpy as np

from cubli_mj.mjcf_util import mjcf, scene_root
from cubli_mj.params import Params
from cubli_mj.robots.cubli.conventions import q_upright
from cubli_mj.robots.cubli.plant import CubliPlant, physical_wheel_transverse, structure_inertia_cm

AXES = np.eye(3)
WHEEL_RGBA = (0.20, 0.65, 0.30, 1.0)  # anodized green, Bobrow App. A.2.1
STRUCTURE_RGBA = (0.55, 0.56, 0.60, 0.30)  # grey faces, drawn translucent so the wheels show


def wheel_position(i: int, l: float) -> np.ndarray:
    """r_wi: wheel i sits on the face through O normal to axis i, at that face's centre (4.75), (4.77), (4.78)."""
    return (np.ones(3) - AXES[i]) * l / 2.0


def mass_properties(params: Params) -> dict:
    """Mass, centre of mass (body frame) and diagonal inertia about the centre of mass of each link, as
    built: ``{"structure": (m, com, diag), "wheel_1": ..., ...}``. Shared by the MJCF and URDF builders.

    The structure's centre of mass is the cube centre l/2 (1, 1, 1) plus ``[structure] com_offset`` (the
    construction imperfection of Bobrow 9.1; zero by default). Only the built model sees the offset: the
    controllers' and the analytic model's constants (``CubliPlant.from_params``) stay nominal."""
    l = params.structure.side_length
    ax, tr = params.wheel.inertia_axial, physical_wheel_transverse(params)
    com = np.full(3, l / 2.0) + np.asarray(params.structure.com_offset, dtype=float)
    props = {"structure": (params.structure.mass, com, np.full(3, structure_inertia_cm(params)))}
    for i in range(3):
        diag = np.full(3, tr)
        diag[i] = ax
        props[f"wheel_{i + 1}"] = (params.wheel.mass, wheel_position(i, l), diag)
    return props


def build_mjcf(params: Params, friction: bool | None = None, coulomb: bool = True) -> mjcf.RootElement:
    """The Cubli as an ``mjcf.RootElement``.

    ``friction`` overrides ``[friction] enabled``; ``coulomb=False`` drops the Coulomb term (used for the
    linearization, where sign(omega) has no derivative). The wheel friction (4.123) is the hinges': Coulomb
    tau_c as ``frictionloss``, the viscous b_w and the aerodynamic drag c_d omega|omega| as the damping
    polynomial ``damping="b_w c_d"`` (MuJoCo's linear and quadratic joint damping), evaluated inside every
    dynamics evaluation, RK4 stage by stage.
    """
    plant = CubliPlant.from_params(params, friction=friction)
    sim, motor = params.simulation, params.motor
    l = plant.l
    root = scene_root("cubli", sim.timestep, sim.integrator, plant.g, floor_tiles=8)
    root.worldbody.add("light", name="sun", pos=[0.3, -0.3, 1.0], dir=[-0.3, 0.3, -1.0])
    root.worldbody.add("geom", name="floor", type="plane", size=[0.6, 0.6, 0.01], material="floor",
                       contype=0, conaffinity=0)

    props = mass_properties(params)
    cubli = root.worldbody.add("body", name="cubli")
    cubli.add("joint", name="pivot", type="ball", damping=0.0)
    mass, com, diag = props["structure"]
    cubli.add("inertial", pos=com, mass=mass, diaginertia=diag)
    cubli.add("geom", name="structure", type="box", pos=np.full(3, l / 2.0), size=[l / 2.0] * 3, rgba=STRUCTURE_RGBA,
              density=0, contype=0, conaffinity=0, group=1)
    cubli.add("geom", name="pivot_vertex", type="sphere", size=[0.006], rgba=[0.1, 0.1, 0.1, 1],
              density=0, contype=0, conaffinity=0, group=1)
    radius, thick = params.wheel.visual_radius, params.wheel.visual_thickness
    for i in range(3):
        name = f"wheel_{i + 1}"
        mass, pos, diag = props[name]
        axis = AXES[i]
        wheel = cubli.add("body", name=name, pos=pos)
        joint = wheel.add("joint", name=name, type="hinge", axis=axis, damping=[plant.b_w, plant.c_d],
                          frictionloss=plant.tau_c if coulomb else 0.0)
        wheel.add("inertial", pos=[0, 0, 0], mass=mass, diaginertia=diag)
        # Drawn a few millimetres inside the face so it stays within the cube; the mass stays at r_wi (4.75).
        inset = axis * (thick / 2.0 + 0.01)
        wheel.add("geom", name=f"{name}_disc", type="cylinder", pos=inset, zaxis=axis,
                  size=[radius, thick / 2.0], rgba=WHEEL_RGBA, density=0, contype=0, conaffinity=0)
        spoke = np.zeros(3)
        spoke[(i + 1) % 3] = 0.9 * radius
        spoke_size = np.full(3, 0.004)
        spoke_size[(i + 1) % 3] = 0.9 * radius
        wheel.add("geom", name=f"{name}_spoke", type="box", pos=inset + axis * thick, size=spoke_size,
                  rgba=[0.95, 0.95, 0.95, 1], density=0, contype=0, conaffinity=0)
        root.actuator.add("motor", name=f"motor_{i + 1}", joint=joint,
                          gear=[1.0], ctrllimited=True, ctrlrange=[-motor.torque_limit, motor.torque_limit])
    root.keyframe.add("key", name="upright", qpos=np.concatenate([q_upright(), np.zeros(3)]))
    return root


def to_xml(params: Params, **kwargs) -> str:
    """The MJCF text of ``build_mjcf(params, **kwargs)`` (what ``models/generated/cubli.xml`` holds)."""
    return build_mjcf(params, **kwargs).to_xml_string(precision=16, zero_threshold=1e-300)


def compile_model(params: Params, **kwargs):
    """A compiled ``mujoco.MjModel`` of the Cubli."""
    import mujoco

    return mujoco.MjModel.from_xml_string(to_xml(params, **kwargs))
