"""The contact model's parameters: the Cubli's own file and schema (``models/cubli.toml``, whose ``[contact]``
section holds the floor's friction and MuJoCo's contact settings, whose ``[brake]`` section the wheel brakes) and
its plant constants, plus the checks the contact settings need and the brakes' torque law (numpy only).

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


@dataclass(frozen=True)
class BrakeSettings:
    """The wheel brakes (``[brake]``), validated: a friction brake per wheel, its torque on the wheel

        tau_b = -e(t) T_b sat(omega / omega_s),   omega_s = T_b tau_s / I_w,   sat(x) = max(-1, min(1, x)),

    opposing the wheel's rate omega relative to the structure (the reaction acts on the structure: a torque
    between the two bodies, as the motor's). e(t) is the engagement, ramping linearly at 1/t_e towards the
    command (0 released, 1 applied). Above the slip omega_s it is Coulomb friction at T_b; below, the torque falls
    linearly to zero with the slip (a regularized stick), so a locked wheel creeps at tau / (T_b / omega_s) under a
    load tau (0.1 rad/s under 6 mN m at the shipped values) and a slip decays with the time constant
    I_w / (T_b / omega_s) = tau_s (the wheel against a much heavier structure)."""

    max_torque: float
    engagement_time: float
    stick_time_constant: float
    slip_rate: float  # omega_s [rad/s]

    @classmethod
    def from_params(cls, params: Params) -> "BrakeSettings":
        b, where = params.brake, params.source
        dt = params.simulation.timestep
        if b.stick_time_constant < 2.0 * dt * (1.0 - 1e-9):
            raise ParamError(f"{where}: [brake] stick_time_constant = {b.stick_time_constant:g} s is below two "
                             f"timesteps (2 x simulation.timestep = {2 * dt:g} s), where RK4 cannot resolve the "
                             "brake's stick; allowed: >= 2 timesteps (lower the timestep with it)")
        return cls(b.max_torque, b.engagement_time, b.stick_time_constant,
                   b.max_torque * b.stick_time_constant / params.wheel.inertia_axial)

    def engagement(self, engaged: float, command: float, elapsed: float) -> float:
        """The engagement ``elapsed`` seconds after it was ``engaged`` and the command became ``command``."""
        if self.engagement_time <= 0.0:
            return command
        step = elapsed / self.engagement_time
        if command > engaged:
            return min(command, engaged + step)
        return max(command, engaged - step)

    def torque(self, engagement: float, rate: float) -> float:
        """tau_b [N m] on a wheel turning at ``rate`` [rad/s] relative to the structure (class docstring)."""
        x = rate / self.slip_rate
        return -engagement * self.max_torque * (1.0 if x > 1.0 else (-1.0 if x < -1.0 else x))


def load(path: Path | str | Mapping | None = None, overrides=()) -> Params:
    """The Cubli's parameters (default ``models/cubli.toml``) for the contact model, validated, contact included."""
    params = cubli_plant.load(path, overrides, robot=ROBOT_NAME)
    ContactSettings.from_params(params)
    BrakeSettings.from_params(params)
    return params


#: the robot's plant-constants class (``RobotSpec.plant``): the pivot model's
PLANT = CubliPlant
