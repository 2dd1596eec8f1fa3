"""The 6-DOF reaction-wheel pendulum's parameter schema and derived constants (numpy only, no MuJoCo).

Bobrow & Pereira da Silva (ABCM 2015) give lumped numbers only (footnote 3): m, g, z_G, J_x = J_y, J_z, J_r.
The builder needs bodies: a structure (rod, frame, motors) and three wheels at P on the rod's axis. This module
solves for the structure's mass, centre of mass and inertia so that the assembly's lumped mass, centre of mass
and inertia about O are exactly the paper's (:func:`structure_properties`), and rejects geometries for which
no rigid structure can do that.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from cubli_mj.params import SIMULATION_SECTION, Field, ParamError, Params, load_robot_params, optional
from cubli_mj.resources import model_file

DEFAULT_PARAMS = model_file("pendulum6dof.toml")

SCHEMA = {
    "pendulum": {
        "mass": Field(float, "kg", "positive", "lumped mass m, footnote 3"),
        "com_height": Field(float, "m", "positive", "z_G, footnote 3"),
        "inertia_transverse": Field(float, "kg m^2", "positive", "J_x = J_y, footnote 3"),
        "inertia_axial": Field(float, "kg m^2", "positive", "J_z, footnote 3"),
        "inertia_reference": Field(str, check=("com", "pivot"), doc="point J_x is taken about"),
    },
    "wheel": {
        "inertia_axial": Field(float, "kg m^2", "positive", "J_r, footnote 3"),
        "mass": Field(float, "kg", "positive", "wheel mass (ASSUMED)"),
        "inertia_transverse": Field(float, "kg m^2", "positive", "wheel transverse inertia (ASSUMED)"),
        "visual_radius": Field(float, "m", "positive", "wheel drawing radius"),
        "visual_thickness": Field(float, "m", "positive", "wheel drawing thickness"),
    },
    "geometry": {
        "wheel_height": Field(float, "m", "positive", "O -> P, the wheel centres (ASSUMED)"),
        "rod_radius": Field(float, "m", "positive", "rod drawing radius"),
    },
    "motor": {
        "torque_limit": Field(float, "N m", "positive", "actuator torque limit (ASSUMED)"),
        "no_load_speed": Field(float, "rad/s", "positive", "motor no-load speed (ASSUMED)"),
    },
    "environment": {"gravity": Field(float, "m/s^2", "nonnegative", "g, footnote 3")},
    "simulation": SIMULATION_SECTION,
    "controller": optional({
        "rate_hz": Field(float, "Hz", "positive", "control rate"),
        "wheel_gain_fraction": Field(float, "", "nonnegative", "wheel-speed gain / Routh-Hurwitz bound (24)"),
        "phi_sensor_offset_deg": Field(float, "deg", "any", "additive error on the phi measurement"),
    }),
}


@dataclass(frozen=True)
class PendulumPlant:
    """Lumped constants in the paper's symbols, inertias about the pivot O.

    ``J_x`` (= J_y) and ``J_z`` are the assembly's inertias about O (including the wheels); ``J_r`` is a
    wheel's axial inertia; ``J_bar_x``, ``J_bar_z`` exclude the wheels' axial inertias (one per axis), the
    I_bar of :class:`cubli_mj.gyrostat.Gyrostat`.
    """

    m: float
    g: float
    z_G: float
    J_x: float
    J_z: float
    J_r: float

    @property
    def J_bar_x(self) -> float:
        return self.J_x - self.J_r

    @property
    def J_bar_z(self) -> float:
        return self.J_z - self.J_r

    @property
    def gravity_stiffness(self) -> float:
        """m g z_G [N m/rad]: gravity torque per radian of tilt at upright."""
        return self.m * self.g * self.z_G

    @classmethod
    def from_params(cls, params: Params) -> "PendulumPlant":
        """The constants of ``params``, derived once per parameter set (:meth:`Params.derived`)."""
        return params.derived("PendulumPlant", cls._derive)

    @classmethod
    def _derive(cls, params: Params) -> "PendulumPlant":
        structure_properties(params)  # raises ParamError if no rigid structure fits
        p = params.pendulum
        return cls(m=p.mass, g=params.environment.gravity, z_G=p.com_height, J_x=inertia_about_pivot(params),
                   J_z=p.inertia_axial, J_r=params.wheel.inertia_axial)


def inertia_about_pivot(params: Params) -> float:
    """J_x about O: the paper's J_x plus m z_G^2 when it is read as about G (docs/errata.md P1)."""
    p = params.pendulum
    if p.inertia_reference == "com":
        return p.inertia_transverse + p.mass * p.com_height**2
    return p.inertia_transverse


def structure_properties(params: Params) -> tuple[float, float, np.ndarray]:
    """(mass, centre-of-mass height, diagonal inertia about its centre of mass) of the structure that makes the
    assembly's lumped mass, z_G and inertias about O equal the paper's, with the three wheels at P = (0, 0, L).

    Wheel i spins about body axis i: about O it adds m_r L^2 about x and y, its axial J_r about axis i and its
    transverse J_rt about the other two.
    """
    p, w, L = params.pendulum, params.wheel, params.geometry.wheel_height
    src = params.source
    if w.inertia_axial > 2.0 * w.inertia_transverse * (1 + 1e-12):
        raise ParamError(f"{src}: [wheel] inertia_axial = {w.inertia_axial:g} > 2 * inertia_transverse: no rigid "
                         "wheel has these inertias (triangle inequality)")
    m_s = p.mass - 3.0 * w.mass
    if m_s <= 0:
        raise ParamError(f"{src}: [wheel] mass = {w.mass:g}: three wheels weigh more than [pendulum] mass = {p.mass:g}")
    z_s = (p.mass * p.com_height - 3.0 * w.mass * L) / m_s
    if z_s <= 0:
        # a counterweight below the pivot is physical, but not for a pendulum standing on a ball joint on the floor
        raise ParamError(f"{src}: [geometry] wheel_height = {L:g} m puts the wheels so high that the structure's "
                         "centre of mass would have to lie below the pivot; lower it or lighten the wheels")
    wheels_x = w.inertia_axial + 2.0 * w.inertia_transverse + 3.0 * w.mass * L**2
    wheels_z = w.inertia_axial + 2.0 * w.inertia_transverse
    J_xO = inertia_about_pivot(params)
    I_x = J_xO - m_s * z_s**2 - wheels_x
    I_z = p.inertia_axial - wheels_z
    if J_xO < p.mass * p.com_height**2:
        raise ParamError(
            f"{src}: [pendulum] inertia_transverse = {p.inertia_transverse:g} about the pivot is less than "
            f"m z_G^2 = {p.mass * p.com_height**2:g}: impossible (parallel-axis theorem); set "
            "inertia_reference = \"com\" (docs/errata.md P1)")
    if I_x <= 0 or I_z <= 0 or I_z > 2.0 * I_x:
        raise ParamError(
            f"{src}: no rigid structure fits: it would need inertia ({I_x:.3g}, {I_x:.3g}, {I_z:.3g}) kg m^2 about "
            "its centre of mass; change [geometry] wheel_height, the [wheel] mass or the [wheel] inertias")
    return m_s, z_s, np.array([I_x, I_x, I_z])


def load(path: Path | str | Mapping | None = None, overrides=()) -> Params:
    """Load and validate a pendulum parameter file (default ``models/pendulum6dof.toml``)."""
    params = load_robot_params("pendulum6dof", SCHEMA, DEFAULT_PARAMS, path, overrides)
    PendulumPlant.from_params(params)
    return params


#: the robot's plant-constants class (``RobotSpec.plant``)
PLANT = PendulumPlant
