"""Shared pieces of the URDF exporters (yourdfpy): poses, inertials, visuals taken from a compiled MuJoCo model,
and the serialization with a leading comment.

Each robot's ``urdf.py`` says which links and joints it has; this module only turns numbers into yourdfpy
objects and text. Every number is written by yourdfpy as ``str`` of a float64, the shortest string that reads
back to the same double.
"""

from __future__ import annotations

import mujoco
import numpy as np
import yourdfpy
from lxml import etree

_GEOMETRY = {
    mujoco.mjtGeom.mjGEOM_BOX: lambda size: yourdfpy.Geometry(box=yourdfpy.Box(size=2.0 * size)),
    mujoco.mjtGeom.mjGEOM_CYLINDER: lambda size: yourdfpy.Geometry(
        cylinder=yourdfpy.Cylinder(radius=float(size[0]), length=2.0 * float(size[1]))),
    mujoco.mjtGeom.mjGEOM_SPHERE: lambda size: yourdfpy.Geometry(sphere=yourdfpy.Sphere(radius=float(size[0]))),
}


def pose(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The 4x4 homogeneous transform yourdfpy takes as an ``origin``."""
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


def visuals(model: mujoco.MjModel, body_name: str) -> list:
    """The geoms of MJCF body ``body_name`` as URDF visuals, in that body's frame (the link's frame).

    MuJoCo's box and cylinder sizes are half-extents; URDF cylinders lie along their local z, as MuJoCo's do,
    so the geom's orientation carries over unchanged. The colours stay float32, as MuJoCo stores them, so that
    they print as written in the builder. Only boxes, cylinders and spheres are supported (KeyError otherwise).
    """
    body = model.body(body_name).id
    out = []
    for g in range(model.body_geomadr[body], model.body_geomadr[body] + model.body_geomnum[body]):
        geom = model.geom(g)
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, geom.quat)
        out.append(yourdfpy.Visual(
            name=geom.name,
            origin=pose(rotation.reshape(3, 3), geom.pos),
            geometry=_GEOMETRY[int(geom.type[0])](geom.size),
            material=yourdfpy.Material(name=geom.name, color=yourdfpy.Color(rgba=geom.rgba.copy())),
        ))
    return out


def inertial(mass: float, com: np.ndarray, diag: np.ndarray) -> yourdfpy.Inertial:
    """Mass at ``com`` (link frame) with the diagonal inertia ``diag`` about it, axes along the link's."""
    return yourdfpy.Inertial(origin=pose(np.eye(3), com), mass=mass, inertia=np.diag(diag))


def to_string(urdf: yourdfpy.URDF, comment: str) -> str:
    """The pretty-printed URDF text of ``urdf`` with ``comment`` before ``<robot>``.

    yourdfpy's ``write_xml_string`` cannot pretty-print (it forwards its keyword arguments as positional
    ones), so the element tree is serialized here.
    """
    tree = urdf.write_xml()
    tree.getroot().addprevious(etree.Comment(comment))
    return etree.tostring(tree, xml_declaration=True, encoding="UTF-8", pretty_print=True).decode("utf-8")
