"""MJCF of the Cubli on a floor: the pivot model's cube, wheels and motors (``cubli/builder.py``, the same
explicit inertials and the same wheel friction) with the ball joint at the vertex replaced by a free joint, and one
contact pair between the cube's collision box and the floor plane.

The box is the structure's cube: edge l = ``[structure] side_length`` (0.15 m, Bobrow Table 1), centred at
l/2 (1, 1, 1) in Bobrow's body frame, so its vertex at the body origin O is the pivot of the ideal model. The box
carries no mass (density 0): the masses stay the parameter file's. The contact's settings are ``[contact]``'s
(``plant.ContactSettings``), chosen by the convergence study of docs/cubli-contact.md against the pivot model:

* ``condim = 3``: sliding friction only, no torsional or rolling friction, so that on its vertex the cube turns
  about the vertical as freely as on the ideal pivot (whose friction about the vertical, ``[friction]
  pivot_viscous``, is applied on the free joint by the robot spec, as on the pivot);
* ``solref = (0.002 s, 1)``: two timesteps (MuJoCo's stiffest), critically damped; ``solimp`` d = 0.99 for all
  penetrations: the cube rests 0.43 um deep on its vertex;
* an elliptic cone (|F_t| <= mu F_n itself), the Newton solver (100 iterations at most; 5 give the same run), no
  noslip pass; RK4 at 1 ms as the pivot model.

The study's numbers are in the docs and in ``[contact]``'s comments; the cube starts at rest on the floor at its
penetration for the start's attitude (:func:`rest_height`), so a run does not start with a drop.
"""

from __future__ import annotations

import numpy as np

from cubli_mj.mjcf_util import mjcf
from cubli_mj.params import Params
from cubli_mj.robots.cubli import builder as pivot_builder
from cubli_mj.robots.cubli.conventions import q_upright
from cubli_mj.robots.cubli_contact.plant import ContactSettings

#: the free joint of the cube (the pivot model's ball joint ``pivot`` is gone)
FREE_JOINT = "free"
#: the contact pair's name
FLOOR_CONTACT = "cube_floor"


def build_mjcf(params: Params, friction: bool | None = None, coulomb: bool = True) -> mjcf.RootElement:
    """The contact model as an ``mjcf.RootElement`` (``friction``, ``coulomb`` as in the pivot builder)."""
    settings = ContactSettings.from_params(params)
    root = pivot_builder.build_mjcf(params, friction=friction, coulomb=coulomb)
    root.model = "cubli_contact"
    root.option.cone = settings.cone
    root.option.solver = "Newton"
    root.option.iterations = settings.iterations
    root.option.noslip_iterations = settings.noslip_iterations
    root.find("joint", "pivot").remove()
    cube = root.find("body", "cubli")
    cube.insert("freejoint", 0, name=FREE_JOINT)
    # one explicit pair: its settings are exactly these, whatever MuJoCo's mixing rules of two geoms would give
    # (the geoms themselves keep contype = conaffinity = 0, so nothing else collides)
    root.contact.add("pair", name=FLOOR_CONTACT, geom1="floor", geom2="structure", condim=3,
                     friction=[settings.mu, settings.mu, 0.0, 0.0, 0.0], solref=list(settings.solref),
                     solimp=list(settings.solimp))
    key = root.find("key", "upright")
    key.qpos = np.concatenate([[0.0, 0.0, 0.0], q_upright(), np.zeros(3)])
    return root


def to_xml(params: Params, **kwargs) -> str:
    """The MJCF text (what ``models/generated/cubli-contact.xml`` holds), its keyframe at rest on the vertex."""
    root = build_mjcf(params, **kwargs)
    model = _compile(root.to_xml_string(precision=16, zero_threshold=1e-300))
    qpos = np.concatenate([[0.0, 0.0, 0.0], q_upright(), np.zeros(3)])
    qpos[2] = rest_height(model, qpos)
    root.find("key", "upright").qpos = qpos
    return root.to_xml_string(precision=16, zero_threshold=1e-300)


def _compile(xml: str):
    import mujoco

    return mujoco.MjModel.from_xml_string(xml)


def compile_model(params: Params, **kwargs):
    """A compiled ``mujoco.MjModel`` of the contact model."""
    return _compile(to_xml(params, **kwargs))


def rest_height(model, qpos, qvel=None) -> float:
    """The height z of the vertex O at which the cube, at ``qpos``'s attitude (and at rest, or moving at ``qvel``)
    with zero motor torques, has no vertical acceleration of O: the soft contact's penetration under the load the
    start puts on it (a few tenths of a micrometre at the shipped settings). Found on MuJoCo's own forward dynamics
    (the acceleration rises with the depth: bracketed, then the Illinois variant of regula falsi to 1e-15 m), so it
    holds for any ``[contact]`` settings and also where the start's friction saturates."""
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    if qvel is not None:
        data.qvel[:] = qvel

    def vertical_acceleration(z: float) -> float:
        data.qpos[2] = z
        mujoco.mj_forward(model, data)
        return float(data.qacc[2])

    hi, a_hi = 0.0, vertical_acceleration(0.0)
    if a_hi >= 0.0:
        return 0.0  # nothing pulls it into the floor (no gravity, or lifting off)
    depth = 1e-9
    lo, a_lo = -depth, vertical_acceleration(-depth)
    while a_lo < 0.0:
        if depth > 0.1:
            raise RuntimeError("rest_height: no depth up to 0.1 m carries the cube's load")
        hi, a_hi = lo, a_lo
        depth *= 4.0
        lo, a_lo = -depth, vertical_acceleration(-depth)
    side = 0
    for _ in range(200):
        z = (lo * a_hi - hi * a_lo) / (a_hi - a_lo)
        a = vertical_acceleration(z)
        if a == 0.0 or hi - lo < 1e-15:
            return float(z)
        if a > 0.0:
            lo, a_lo = z, a
            if side == -1:
                a_hi *= 0.5
            side = -1
        else:
            hi, a_hi = z, a
            if side == 1:
                a_lo *= 0.5
            side = 1
    return float(z)
