"""The contact model's parameters: the Cubli's own file and schema (``models/cubli.toml``, whose ``[contact]``
section holds the floor's friction and MuJoCo's contact settings) and its plant constants, plus the checks the
contact settings need (numpy only).

The physical constants are the pivot model's :class:`CubliPlant`: the same cube, wheels and motors. The cube's
collision box has the structure's edge ``[structure] side_length`` (l = 0.15 m, Bobrow Table 1), the same number
the pivot model's builder draws it with and puts the wheels by (4.75)-(4.78).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from cubli_mj.params import ParamError, Params
from cubli_mj.robots.cubli import plant as cubli_plant
from cubli_mj.robots.cubli.plant import CubliPlant

ROBOT_NAME = "cubli-contact"
SCHEMA = cubli_plant.SCHEMA
DEFAULT_PARAMS = cubli_plant.DEFAULT_PARAMS


@dataclass(frozen=True)
class ContactSettings:
    """The floor contact as the builder sets it (``[contact]``), validated."""

    mu: float
    timeconst: float
    dampratio: float
    d: float
    cone: str
    iterations: int
    noslip_iterations: int

    @classmethod
    def from_params(cls, params: Params) -> "ContactSettings":
        c, where = params.contact, params.source
        for key in ("solver_iterations", "noslip_iterations"):
            value = getattr(c, key)
            if value != int(value):
                raise ParamError(f"{where}: [contact] {key} = {value:g}: must be a whole number")
        if not c.solimp_d < 1.0:
            raise ParamError(f"{where}: [contact] solimp_d = {c.solimp_d:g}: must be < 1 (1 is a hard constraint, "
                             "which MuJoCo's soft contact cannot represent)")
        dt = params.simulation.timestep
        if c.solref_timeconst < 2.0 * dt * (1.0 - 1e-9):
            raise ParamError(f"{where}: [contact] solref_timeconst = {c.solref_timeconst:g} s is below two timesteps "
                             f"(2 x simulation.timestep = {2 * dt:g} s), where MuJoCo would silently raise it; lower "
                             "the timestep with it")
        return cls(c.floor_friction, c.solref_timeconst, c.solref_dampratio, c.solimp_d, c.cone,
                   int(c.solver_iterations), int(c.noslip_iterations))

    @property
    def solref(self) -> tuple[float, float]:
        return (self.timeconst, self.dampratio)

    @property
    def solimp(self) -> tuple[float, float, float, float, float]:
        """(d0, d_width, width, midpoint, power) with d0 = d_width: an impedance that does not depend on the
        penetration (the width and the shape then do not matter; MuJoCo's defaults for them)."""
        return (self.d, self.d, 0.001, 0.5, 2.0)


def load(path: Path | str | Mapping | None = None, overrides=()) -> Params:
    """The Cubli's parameters (default ``models/cubli.toml``) for the contact model, validated, contact included."""
    params = cubli_plant.load(path, overrides, robot=ROBOT_NAME)
    ContactSettings.from_params(params)
    return params


#: the robot's plant-constants class (``RobotSpec.plant``): the pivot model's
PLANT = CubliPlant
