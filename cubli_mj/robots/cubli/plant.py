"""The Cubli's parameter schema and the physical constants derived from it (numpy only, no MuJoCo).

Everything downstream (the MJCF builder, the analytic model, the controllers) takes its numbers from
:class:`CubliPlant`, so the formulas (4.73)-(4.95) of Bobrow's thesis live in exactly one place.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from cubli_mj.params import SIMULATION_SECTION, Field, ParamError, Params, Vector3Field, load_robot_params, optional
from cubli_mj.resources import model_file
from cubli_mj.sensors import SENSORS_SECTION

DEFAULT_PARAMS = model_file("cubli.toml")


#: ``[controller] reference`` values whose q_r moves with time (controllers/cubli/references.py)
TIME_VARYING_REFERENCES = ("min_jerk_yaw", "sine_yaw")

SCHEMA = {
    "structure": {
        "side_length": Field(float, "m", "positive", "cube edge l, Table 1"),
        "mass": Field(float, "kg", "positive", "structure mass m_s, Table 1"),
        "inertia_cm": Field(float, "kg m^2", "positive", "structure inertia I_sxx about its centre of mass"),
        "com_offset": Vector3Field(float, "m", "any", "offset of the built structure's centre of mass from l/2 "
                                   "(1, 1, 1), body frame; MuJoCo model only, the controllers keep the nominal one",
                                   optional=True),
    },
    "wheel": {
        "mass": Field(float, "kg", "positive", "wheel mass m_w, Table 1"),
        "inertia_axial": Field(float, "kg m^2", "positive", "wheel axial inertia I_wxx, Table 1"),
        "inertia_transverse": Field(float, "kg m^2", "positive", "wheel transverse inertia I_wyy, Table 1"),
        "repair_transverse_inertia": Field(bool, doc="build a physical wheel when I_wxx > 2 I_wyy"),
        "visual_radius": Field(float, "m", "positive", "wheel drawing radius"),
        "visual_thickness": Field(float, "m", "positive", "wheel drawing thickness"),
    },
    "friction": {
        "enabled": Field(bool, doc="apply the wheel friction (4.123)"),
        "coulomb": Field(float, "N m", "nonnegative", "tau_c, Table 2"),
        "viscous": Field(float, "N m s/rad", "nonnegative", "b_w, Table 2"),
        "drag": Field(float, "N m s^2/rad^2", "nonnegative", "c_d, Table 2"),
        "pivot_viscous": Field(float, "N m s/rad", "nonnegative", "surface friction b at the pivot"),
    },
    "motor": {
        "torque_constant": Field(float, "N m/A", "positive", "K_m"),
        "max_current": Field(float, "A", "positive", "current limit"),
        "no_load_speed": Field(float, "rad/s", "positive", "omega_nl"),
        "torque_limit": Field(float, "N m", "positive", "actuator torque limit"),
    },
    "environment": {
        "gravity": Field(float, "m/s^2", "nonnegative", "g"),
    },
    # the floor contact of the cubli-contact model (cubli_mj/robots/cubli_contact/); the pivot model ignores it
    "contact": optional({
        "floor_friction": Field(float, "", "positive", "sliding friction coefficient mu of the cube on the floor"),
        "solref_timeconst": Field(float, "s", "positive", "contact solref time constant (>= 2 timestep)"),
        "solref_dampratio": Field(float, "", "positive", "contact solref damping ratio"),
        "solimp_d": Field(float, "", "positive", "contact impedance d in (0, 1) (solimp d0 = d_width)"),
        "cone": Field(str, check=("elliptic", "pyramidal"), doc="friction cone"),
        "solver_iterations": Field(float, "", "positive", "Newton solver iterations (a whole number)"),
        "noslip_iterations": Field(float, "", "nonnegative", "noslip solver iterations (a whole number)"),
        "stance": Field(str, check=("vertex", "edge", "face"), doc="what a run's start stands on: the vertex O, the "
                        "edge along body axis 3 (the edge controllers select it), or a face at that edge (jump-up)"),
    }),
    # the wheel brakes of the cubli-contact model (its jump-up, docs/cubli-contact.md); the pivot model ignores it
    "brake": optional({
        "max_torque": Field(float, "N m", "positive", "the most torque a brake exerts on its wheel, T_b"),
        "engagement_time": Field(float, "s", "nonnegative", "time from a brake command to the full torque "
                                 "(a linear ramp of the pad force), t_e"),
        "stick_time_constant": Field(float, "s", "positive", "time constant of the regularized stick of a "
                                     "slipping brake near zero slip (>= 2 timestep), tau_s"),
    }),
    "simulation": SIMULATION_SECTION,
    "sensors": SENSORS_SECTION,
    "estimator": optional({
        "l_ds": Field(float, "1/s", "nonnegative", "complementary filter gain l_ds (7.18)"),
        "l_dw": Field(float, "1/s", "positive", "wheel observer gain l_dw (7.8)"),
        "correction": Field(str, check=("geometric", "firmware"), doc="tilt-error vector of the filter"),
        "calibration_s": Field(float, "s", "positive", "start-up rest period for the gyro bias and the tilt"),
    }),
    "controller": optional({
        "rate_hz": Field(float, "Hz", "positive", "control rate"),
        "zeta": Field(float, "", "positive", "closed-loop damping ratio"),
        "omega_n_ratio": Field(float, "", "positive", "omega_n / omega_n0"),
        "alpha": Field(float, "", "nonnegative", "wheel pole ratio"),
        "gain_model": Field(str, check=("exact", "thesis"), doc="plant constants the gains are computed from"),
        "reference": Field(str, check=("q_u", "q_ne") + TIME_VARYING_REFERENCES, doc="attitude reference"),
        "reference_tilt_deg": Field(float, "deg", "any", "tilt of q_ne from q_u"),
        "reference_feedforward": Field(bool, doc="feed omega_r, omega_r_dot of a time-varying reference forward"),
        "min_jerk_yaw_angle": Field(float, "rad", "any", "pos_traj: yaw turn of the min-jerk reference"),
        "min_jerk_yaw_rest": Field(float, "s", "nonnegative", "t_rest: time at q_u before the turn starts"),
        "min_jerk_yaw_duration": Field(float, "s", "positive", "t_traj: duration of the turn"),
        "sine_yaw_amplitude": Field(float, "rad", "any", "A_traj: amplitude of the sinusoidal yaw reference"),
        "sine_yaw_period": Field(float, "s", "positive", "T_traj: period of the sinusoidal yaw reference"),
        "backstepping_alpha": Field(float, "", "positive", "backstepping gain alpha, Mirante et al. (47)-(48)"),
        "backstepping_beta": Field(float, "", "positive", "backstepping gain beta"),
        "backstepping_gamma": Field(float, "", "positive", "backstepping gain gamma"),
        "backstepping_delta": Field(float, "", "nonnegative", "backstepping gain delta"),
        "jump_speed_margin": Field(float, "", "positive", "jump-up: wheel speed before a brake over the closed "
                                   "form's smallest speed that rises (> 1)"),
        "jump_catch_deg": Field(float, "deg", "positive", "jump-up: how close to the balance point a rise hands "
                                "over to the balancing law"),
        "jump_edge_balance_s": Field(float, "s", "positive", "jump-up: time balancing on the edge before the "
                                     "spin-up for the corner"),
        "jump_corner_spin_torque": Field(float, "N m", "positive", "jump-up: motor torque of each of wheels 1 "
                                         "and 2 while spinning up on the edge"),
    }),
}


def load(path: Path | str | Mapping | None = None, overrides=(), robot: str = "cubli") -> Params:
    """Load and validate a Cubli parameter file (default ``models/cubli.toml``), then check physics; ``robot``
    names the model the set is for (``cubli-contact`` reads the same file)."""
    params = load_robot_params(robot, SCHEMA, DEFAULT_PARAMS, path, overrides)
    CubliPlant.from_params(params)  # raises ParamError on physically impossible inertias
    m = params.motor
    if m.torque_limit > m.torque_constant * m.max_current * (1 + 1e-9):
        raise ParamError(
            f"{params.source}: [motor] torque_limit = {m.torque_limit:g} N m exceeds what the current limit gives, "
            f"torque_constant * max_current = {m.torque_constant * m.max_current:g} N m")
    return params


@dataclass(frozen=True)
class CubliPlant:
    """Physical constants of the Cubli in Bobrow's notation, derived from a parameter set.

    Attributes are the thesis's symbols: ``I_bar_xx``, ``I_bar_xy`` (4.87)-(4.88) of the inertia about the
    pivot without the wheels' axial inertias (4.86); ``I_w`` = I_wxx (4.85); ``m_bar`` = m_s + 2 m_w (4.112);
    ``m_c`` (4.94); ``l``; ``g``; wheel friction (4.123) and the pivot's viscous friction ``b``.
    """

    l: float
    g: float
    m_s: float
    m_w: float
    I_s: float
    I_w: float
    I_w_transverse: float
    I_bar_xx: float
    I_bar_xy: float
    tau_c: float
    b_w: float
    c_d: float
    b: float

    @property
    def m_c(self) -> float:
        """Total mass (4.94)."""
        return self.m_s + 3.0 * self.m_w

    @property
    def m_bar(self) -> float:
        """m_s + 2 m_w (4.112): m_c |r_c| = m_bar l sqrt(3)/2 by (4.95)."""
        return self.m_s + 2.0 * self.m_w

    @property
    def r_c(self) -> float:
        """Distance |r_c| from the pivot to the centre of mass (4.95)."""
        return self.m_bar * self.l * math.sqrt(3.0) / (2.0 * self.m_c)

    @property
    def gravity_stiffness(self) -> float:
        """m_c g |r_c| [N m/rad]: the gravity torque per radian of tilt at the upright equilibrium."""
        return self.m_c * self.g * self.r_c

    @property
    def I_tilt(self) -> float:
        """Principal inertia of I_c-bar about any horizontal axis at upright: I_bar_xx - I_bar_xy."""
        return self.I_bar_xx - self.I_bar_xy

    @property
    def I_spin(self) -> float:
        """Principal inertia of I_c-bar about the body diagonal: I_bar_xx + 2 I_bar_xy."""
        return self.I_bar_xx + 2.0 * self.I_bar_xy

    @classmethod
    def from_params(cls, params: Params, friction: bool | None = None) -> "CubliPlant":
        """The constants of ``params``, derived once per parameter set (:meth:`Params.derived`); ``friction``
        overrides ``params.friction.enabled`` (False zeroes it)."""
        on = params.friction.enabled if friction is None else friction
        return params.derived(("CubliPlant", bool(on)), lambda p: cls._derive(p, on))

    @classmethod
    def _derive(cls, params: Params, friction: bool) -> "CubliPlant":
        s, w, f = params.structure, params.wheel, params.friction
        physical_wheel_transverse(params)  # validates the wheel (raises ParamError)
        structure_inertia_cm(params)  # validates the structure after any repair
        l = s.side_length
        on = friction
        return cls(
            l=l,
            g=params.environment.gravity,
            m_s=s.mass,
            m_w=w.mass,
            I_s=s.inertia_cm,
            I_w=w.inertia_axial,
            I_w_transverse=w.inertia_transverse,
            I_bar_xx=s.inertia_cm + 2.0 * w.inertia_transverse + (s.mass + 2.0 * w.mass) * l * l / 2.0,  # (4.87)
            I_bar_xy=-(s.mass + w.mass) * l * l / 4.0,  # (4.88)
            tau_c=f.coulomb if on else 0.0,
            b_w=f.viscous if on else 0.0,
            c_d=f.drag if on else 0.0,
            b=f.pivot_viscous if on else 0.0,
        )


def physical_wheel_transverse(params: Params) -> float:
    """Transverse inertia the built wheel gets.

    A rigid disc needs I_axial <= 2 I_transverse (triangle inequality of principal moments). Table 1 breaks
    it; with ``repair_transverse_inertia`` the wheel gets I_axial/2 (a thin disc), otherwise the file is
    rejected.
    """
    w = params.wheel
    if w.inertia_axial <= 2.0 * w.inertia_transverse * (1.0 + 1e-12):
        return w.inertia_transverse
    if not w.repair_transverse_inertia:
        raise ParamError(
            f"{params.source}: [wheel] inertia_axial = {w.inertia_axial:g} > 2 * inertia_transverse = "
            f"{2 * w.inertia_transverse:g}: no rigid wheel has these inertias (triangle inequality); "
            "set [wheel] repair_transverse_inertia = true to build a physical wheel and keep I_c-bar"
        )
    return w.inertia_axial / 2.0


def structure_inertia_cm(params: Params) -> float:
    """Structure inertia about its centre of mass after moving the wheels' extra transverse inertia out.

    Each of the thesis's inertia axes sees two wheels transversely (4.87), so raising each wheel's
    transverse inertia by d lowers the structure's by 2 d and leaves I_c-bar unchanged.
    """
    extra = physical_wheel_transverse(params) - params.wheel.inertia_transverse
    inertia = params.structure.inertia_cm - 2.0 * extra
    if inertia <= 0.0:
        raise ParamError(
            f"{params.source}: [structure] inertia_cm = {params.structure.inertia_cm:g} is too small to "
            f"absorb the wheel inertia repair (needs > {2 * extra:g} kg m^2)"
        )
    return inertia


#: the robot's plant-constants class (``RobotSpec.plant``)
PLANT = CubliPlant
