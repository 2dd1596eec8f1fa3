"""The Kugle ballbot's parameter schema and the constants of Jespersen's model (numpy only, no MuJoCo).

Seed: T. K. Jespersen, *Kugle - Modelling and Control of a Ball-balancing Robot*, MSc thesis, Aalborg University,
2019. Everything downstream (builders, the
analytic model of Ch. 5, the controllers) takes its numbers from :class:`KuglePlant`, so Table 2.1, Appendix D
and the omniwheel kinematics (4.12)-(4.40) live here only.

Frames and the omniwheel kinematics
-----------------------------------
{B} is the body frame: origin at the ball centre, z up along the body, x forward (§3.1). Wheel ``wheel_k``
(k = 1, 2, 3) is the thesis's wheel/motor i = k - 1 (§4.1.2), at azimuth i*gamma about body z, touching the ball
at the polar angle alpha:

* contact normal ``n_i = [cos(i gamma) sin(alpha), sin(i gamma) sin(alpha), cos(alpha)]``, contact point
  ``p_c,i = r_k n_i`` (4.12), wheel centre ``(r_k + r_w) n_i`` (4.14)-(4.15);
* tangent of positive wheel rotation ``d_m,i = [-sin(i gamma), cos(i gamma), 0]`` (4.13);
* shaft axis ``a_i = [cos(i gamma) cos(alpha), sin(i gamma) cos(alpha), -sin(alpha)]``: the x-axis of the motor
  frame {M,i} (motor to wheel, (4.7)-(4.8)). The wheel rate theta_dot_i (4.16)-(4.17) is the wheel's rotation
  about +a_i *relative to the body*, and a positive motor torque tau_i drives it that way (the reaction acts on
  the body). ``a_i x n_i = -d_m,i``.

Let ``omega_rel`` = ^B omega_{B<-K'}, the body's angular velocity relative to the (rolling) ball {K'}, in body
coordinates: the ``qvel`` of a MuJoCo ball joint from the ball to the body. No slip along each wheel's tangent
(4.27)-(4.28) gives theta_dot_i = (1/r_w) d_m,i . (^B omega_{K'<-B} x p_c,i) = (r_k/r_w) a_i . omega_rel, i.e.

    theta_dot = (r_k / r_w) C omega_rel,    C = [a_0; a_1; a_2]   (rows = wheels, columns = body x, y, z).

For alpha = 45 deg, gamma = 120 deg::

        C = [[ 1/sqrt2,       0,        -1/sqrt2],      = [[ 0.70711,  0.     , -0.70711],
             [-1/(2 sqrt2),   sqrt6/4,  -1/sqrt2],         [-0.35355,  0.61237, -0.70711],
             [-1/(2 sqrt2),  -sqrt6/4,  -1/sqrt2]]         [-0.35355, -0.61237, -0.70711]]

Its rows are unit vectors; ``C^T C = diag(3/2 cos^2 alpha, 3/2 cos^2 alpha, 3 sin^2 alpha) = diag(3/4, 3/4, 3/2)``
for the symmetric layout. The thesis writes the same map for the ball relative to the body,
^B omega_{K'<-B} = -omega_rel: ``W = -(r_k/r_w) C`` (4.37)-(4.40), and on the pure quaternion
^B omega~_{K'<-B} of (4.35), ``W~ = [0 | W]`` (4.32)/(4.34). (4.34) is printed with sin(alpha) and cos(alpha)
swapped; the exact evaluation of (4.32) used here and in Kugle-MATLAB equals the print only at alpha = 45 deg
(kugle-digest §10 item 2).

In MuJoCo terms: the wheel energy (5.37) 1/2 J_w |theta_dot|^2 is
1/2 omega_rel^T J_w (r_k/r_w)^2 C^T C omega_rel, an armature on the body-ball joint's three dofs that is diagonal
for the symmetric layout (:attr:`KuglePlant.armature`), and motor i is an actuator on that joint with gear
(r_k/r_w) C[i] (:attr:`KuglePlant.actuator_gear`), the transpose of the kinematics by virtual work (5.52)-(5.57).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Mapping

import numpy as np

from cubli_mj.params import SIMULATION_SECTION, Field, ParamError, Params, load_robot_params, optional
from cubli_mj.resources import model_file
from cubli_mj.sensors import SENSORS_SECTION

DEFAULT_PARAMS = model_file("kugle.toml")

SCHEMA = {
    "ball": {
        "radius": Field(float, "m", "positive", "r_k, Table 2.1"),
        "mass": Field(float, "kg", "positive", "M_k, Table 2.1"),
        "inertia": Field(float, "kg m^2", "positive", "J_k, isotropic, Table 2.1 / (D.4)"),
    },
    "body": {
        "mass": Field(float, "kg", "positive", "M_b with shell, wheels and motors, Table 2.1"),
        "com": Field(str, check=("aligned", "measured"), doc="centre of mass [0, 0, l] (10.2) or Table 2.1's"),
        "com_height": Field(float, "m", "positive", "l, the aligned centre of mass above the ball centre"),
        "com_measured_x": Field(float, "m", "any", "^B p_COM,x, Table 2.1"),
        "com_measured_y": Field(float, "m", "any", "^B p_COM,y, Table 2.1"),
        "com_measured_z": Field(float, "m", "positive", "^B p_COM,z, Table 2.1"),
        "inertia": Field(str, check=("thesis", "cad"), doc="body inertia about its centre of mass"),
        "inertia_x": Field(float, "kg m^2", "positive", "J_bx, Table 2.1 / (D.12)"),
        "inertia_y": Field(float, "kg m^2", "positive", "J_by, Table 2.1 / (D.12)"),
        "inertia_z": Field(float, "kg m^2", "positive", "J_bz, Table 2.1 / (D.12)"),
        "cad_inertia_xx": Field(float, "kg m^2", "positive", "(D.10)"),
        "cad_inertia_yy": Field(float, "kg m^2", "positive", "(D.10)"),
        "cad_inertia_zz": Field(float, "kg m^2", "positive", "(D.10)"),
        "cad_inertia_xy": Field(float, "kg m^2", "any", "(D.10)"),
        "cad_inertia_xz": Field(float, "kg m^2", "any", "(D.10)"),
        "cad_inertia_yz": Field(float, "kg m^2", "any", "(D.10)"),
    },
    "wheels": {
        "zenith_angle_deg": Field(float, "deg", "positive", "alpha, Table 2.1"),
        "separation_deg": Field(float, "deg", "any", "gamma, Table 2.1"),
        "radius": Field(float, "m", "positive", "r_w, Table 2.1"),
        "mass": Field(float, "kg", "nonnegative", "M_w, Table 2.1 (included in the body mass)"),
        "inertia": Field(float, "kg m^2", "nonnegative", "J_ow, Table 2.1"),
    },
    "motor": {
        "gear_ratio": Field(float, "", "positive", "n_gear, Table 2.1"),
        "rotor_inertia": Field(float, "kg m^2", "nonnegative", "J_m, Table 2.1"),
        "gear_inertia": Field(float, "kg m^2", "nonnegative", "J_g as seen by the motor, Table 2.1"),
        "torque_constant": Field(float, "N m/A", "positive", "K_t"),
        "max_current": Field(float, "A", "positive", "driver current limit, Table C.1"),
        "torque_limit": Field(float, "N m", "positive", "output-shaft torque limit, App. O.2"),
        "max_speed": Field(float, "rad/s", "positive", "motor-shaft maximum speed, Table C.1"),
        "encoder_pulses": Field(float, "", "positive", "encoder pulses per motor revolution, Table C.1"),
    },
    "friction": {
        "ball": Field(float, "N s/m", "nonnegative", "B_vk, ball to ground"),
        "wheel": Field(float, "N m s/rad", "nonnegative", "B_vm, motor and wheel to ball"),
        "body": Field(float, "N m s/rad", "nonnegative", "B_vb, air friction of the body"),
    },
    "environment": {
        "gravity": Field(float, "m/s^2", "nonnegative", "g, Table 2.1"),
    },
    "simulation": SIMULATION_SECTION,
    "model": optional({
        "variant": Field(str, check=("exact", "thesis", "rollers"), doc="MuJoCo model: exact, thesis or rollers"),
        "drivetrain": Field(bool, doc="exact variant: the rotor turning at n_gear times the wheel (else lumped J_w)"),
    }),
    "sensors": SENSORS_SECTION,
    "estimator": optional({
        "calibration_s": Field(float, "s", "positive", "start-up rest period for the gyro bias and the tilt"),
    }),
    "controller": optional({
        "rate_hz": Field(float, "Hz", "positive", "control rate, §7.3"),
        "smc_surface": Field(str, check=("quaternion_derivative", "angular_velocity"),
                             doc="sliding surface (8.20) or (8.15)"),
        "smc_gains": Field(str, check=("aggressive", "non_aggressive"), doc="gain set (O.1) or (O.2)"),
    }),
}

_THESIS_INERTIA_KEYS = "inertia_x, inertia_y, inertia_z"
_CAD_INERTIA_KEYS = "cad_inertia_xx .. cad_inertia_yz"


def load(path: Path | str | Mapping | None = None, overrides=()) -> Params:
    """Load and validate a Kugle parameter file (default ``models/kugle.toml``), then check the physics.

    Raises :class:`ParamError` (one line, naming the file and the key) for anything the schema rejects and for
    physically impossible values (see :meth:`KuglePlant.from_params`).
    """
    params = load_robot_params("kugle", SCHEMA, DEFAULT_PARAMS, path, overrides)
    KuglePlant.from_params(params)
    steps = 1.0 / (params.controller.rate_hz * params.simulation.timestep)
    if not (steps >= 1.0 - 1e-9 and abs(steps - round(steps)) < 1e-6):
        raise ParamError(
            f"{params.source}: [controller] rate_hz = {params.controller.rate_hz:g}: the control period must be a "
            f"whole number of [simulation] timestep = {params.simulation.timestep:g} s")
    return params


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class KuglePlant:
    """The constants of the thesis's model in its own symbols (Table 2.1, App. D, §4, §5), SI units, radians.

    Primary: ``g``; the ball ``r_k``, ``M_k``, ``J_k`` ((5.15)-(5.18)); the body ``M_b``, ``p_COM`` (^B p_COM,
    (5.25)) and ``J_b``, the body inertia about its centre of mass as it enters (5.20) (``diag(J_bx, J_by, J_bz)``
    for ``inertia = "thesis"``, (5.21); the CAD tensor (D.10) for ``"cad"``); the geometry ``alpha``, ``gamma``,
    ``r_w``; ``M_w``, ``J_ow``, ``n_gear``, ``J_m``, ``J_g``; the motor ``K_t``, ``i_max``, ``tau_limit`` (App. O.2),
    ``omega_m_max`` (motor shaft); the viscous frictions ``B_vk``, ``B_vm``, ``B_vb`` (5.61)-(5.68); the encoder's
    ``n_pulses``.

    Derived (cached properties): ``l`` = |p_COM|; ``J_w`` (D.9); ``tau_max`` (Table 2.1); ``n_ticks`` (Table 2.1);
    the kinematics ``C``, ``W`` (4.40), ``W_tilde`` (4.32); the geometry ``n_c``, ``p_c`` (4.12), ``d_m`` (4.13),
    ``shaft_axes``, ``wheel_centres``; the MuJoCo mapping ``armature_matrix``, ``armature``, ``actuator_gear``.
    See the module docstring for the conventions.
    """

    g: float
    r_k: float
    M_k: float
    J_k: float
    M_b: float
    p_COM: np.ndarray
    J_b: np.ndarray
    alpha: float
    gamma: float
    r_w: float
    M_w: float
    J_ow: float
    n_gear: float
    J_m: float
    J_g: float
    K_t: float
    i_max: float
    tau_limit: float
    omega_m_max: float
    n_pulses: float
    B_vk: float
    B_vm: float
    B_vb: float

    # --- body -------------------------------------------------------------------------------------------------

    @property
    def l(self) -> float:
        """Distance from the ball centre to the body's centre of mass, |^B p_COM| (Table 2.1)."""
        return float(np.linalg.norm(self.p_COM))

    @property
    def J_bx(self) -> float:
        return float(self.J_b[0, 0])

    @property
    def J_by(self) -> float:
        return float(self.J_b[1, 1])

    @property
    def J_bz(self) -> float:
        return float(self.J_b[2, 2])

    @cached_property
    def J_b_about_ball(self) -> np.ndarray:
        """The body inertia about the ball centre, J_b + M_b (|p|^2 I - p p^T) (the parallel-axis step of (D.11)).

        For ``inertia = "cad"`` with the measured centre of mass this is (D.11). For ``"thesis"`` it counts
        M_b l^2 on top of Table 2.1's values, which are already about the ball centre: the model the thesis
        actually simulates (kugle-digest §1.5).
        """
        p = self.p_COM
        return _readonly(self.J_b + self.M_b * (p @ p * np.eye(3) - np.outer(p, p)))

    # --- motor and wheel --------------------------------------------------------------------------------------

    @property
    def J_w(self) -> float:
        """Total wheel inertia on the output shaft, J_ow + n_gear^2 (J_g + J_m) (D.9): 3.1946e-3 kg m^2."""
        return self.J_ow + self.n_gear**2 * (self.J_g + self.J_m)

    @property
    def tau_max(self) -> float:
        """Maximum output torque K_t i_max n_gear (Table 2.1: 1.9825 N m), lossless gear as in (D.7)."""
        return self.K_t * self.i_max * self.n_gear

    @property
    def omega_w_max(self) -> float:
        """Maximum wheel (output-shaft) speed, omega_m_max / n_gear (D.6)."""
        return self.omega_m_max / self.n_gear

    @property
    def n_ticks(self) -> float:
        """Encoder edges per wheel revolution, 4 n_pulses n_gear (quadrature; Table 2.1: 70997.33)."""
        return 4.0 * self.n_pulses * self.n_gear

    @property
    def ratio(self) -> float:
        """r_k / r_w, the ball-to-wheel radius ratio of the kinematics (4.34)."""
        return self.r_k / self.r_w

    # --- geometry and kinematics (§4.1.2) ---------------------------------------------------------------------

    @cached_property
    def n_c(self) -> np.ndarray:
        """Rows: the unit contact normals n_i = ^B p_c,i / r_k of wheels i = 0, 1, 2 (4.12)."""
        a = self.alpha
        return _readonly([[math.cos(i * self.gamma) * math.sin(a), math.sin(i * self.gamma) * math.sin(a),
                           math.cos(a)] for i in range(3)])

    @cached_property
    def p_c(self) -> np.ndarray:
        """Rows: the contact points ^B p_c,i = r_k n_i (4.12) [m]."""
        return _readonly(self.r_k * self.n_c)

    @cached_property
    def d_m(self) -> np.ndarray:
        """Rows: the tangents of positive wheel rotation ^B d_m,i (4.13)."""
        return _readonly([[-math.sin(i * self.gamma), math.cos(i * self.gamma), 0.0] for i in range(3)])

    @cached_property
    def shaft_axes(self) -> np.ndarray:
        """Rows: the shaft axes a_i (x of {M,i}, motor to wheel), the positive sense of theta_i and tau_i."""
        a = self.alpha
        return _readonly([[math.cos(i * self.gamma) * math.cos(a), math.sin(i * self.gamma) * math.cos(a),
                           -math.sin(a)] for i in range(3)])

    @cached_property
    def wheel_centres(self) -> np.ndarray:
        """Rows: the wheel centres (r_k + r_w) n_i in {B} [m] (4.14)-(4.15)."""
        return _readonly((self.r_k + self.r_w) * self.n_c)

    @property
    def C(self) -> np.ndarray:
        """theta_dot = (r_k/r_w) C omega_rel, omega_rel = ^B omega_{B<-K'}; rows = wheels, columns = body x, y, z.

        The rows are the shaft axes a_i (from (4.27)-(4.28) with n_i x d_m,i = -a_i).
        """
        return self.shaft_axes

    @cached_property
    def W(self) -> np.ndarray:
        """The thesis's square map theta_dot = W ^B omega_{K'<-B} (4.37)-(4.40): W = -(r_k/r_w) C."""
        return _readonly(-self.ratio * self.C)

    @cached_property
    def W_tilde(self) -> np.ndarray:
        """(4.32)/(4.34) on the pure quaternion ^B omega~_{K'<-B}: [0 | W], 3 x 4 (exact (4.32), see the module doc)."""
        return _readonly(np.hstack([np.zeros((3, 1)), self.W]))

    # --- the body-ball joint of the MuJoCo model ---------------------------------------------------------------

    @cached_property
    def armature_matrix(self) -> np.ndarray:
        """J_w (r_k/r_w)^2 C^T C: the wheels' kinetic energy (5.37) as inertia on omega_rel [kg m^2]."""
        return _readonly(self.J_w * self.ratio**2 * (self.C.T @ self.C))

    @cached_property
    def armature(self) -> np.ndarray:
        """The per-dof armature of the body-ball joint: the diagonal of :attr:`armature_matrix`, which is
        diagonal for the symmetric layout (checked by :meth:`from_params`): J_w (r_k/r_w)^2 (3/4, 3/4, 3/2)."""
        return _readonly(np.diag(self.armature_matrix))

    @cached_property
    def actuator_gear(self) -> np.ndarray:
        """Rows: motor i's gear on the body-ball joint, (r_k/r_w) C[i] (generalized force = gear * tau_i)."""
        return _readonly(self.ratio * self.C)

    # --- construction and validation --------------------------------------------------------------------------

    @classmethod
    def from_params(cls, params: Params) -> "KuglePlant":
        """The constants of ``params``, derived once per parameter set (:meth:`Params.derived`), rejecting
        physically impossible values with a one-line ParamError naming the key."""
        return params.derived("KuglePlant", cls._derive)

    @classmethod
    def _derive(cls, params: Params) -> "KuglePlant":
        src = params.source
        ball, body, wheels, motor, fr = params.ball, params.body, params.wheels, params.motor, params.friction

        thin_shell = 2.0 / 3.0 * ball.mass * ball.radius**2
        if ball.inertia > thin_shell * (1 + 1e-12):
            raise ParamError(
                f"{src}: [ball] inertia = {ball.inertia:g} exceeds (2/3) mass radius^2 = {thin_shell:g} kg m^2 "
                "(a thin hollow shell, the most a ball of this mass and radius can have)")

        J_thesis = np.diag([body.inertia_x, body.inertia_y, body.inertia_z])
        J_cad = np.array([
            [body.cad_inertia_xx, body.cad_inertia_xy, body.cad_inertia_xz],
            [body.cad_inertia_xy, body.cad_inertia_yy, body.cad_inertia_yz],
            [body.cad_inertia_xz, body.cad_inertia_yz, body.cad_inertia_zz],
        ])
        check_rigid_inertia(J_thesis, f"{src}: [body] {_THESIS_INERTIA_KEYS}")
        check_rigid_inertia(J_cad, f"{src}: [body] {_CAD_INERTIA_KEYS}")

        if 3.0 * wheels.mass >= body.mass:
            raise ParamError(
                f"{src}: [wheels] mass = {wheels.mass:g}: three wheels weigh at least [body] mass = {body.mass:g} kg, "
                "which includes them")

        if not 0.0 < wheels.zenith_angle_deg < 90.0:
            raise ParamError(
                f"{src}: [wheels] zenith_angle_deg = {wheels.zenith_angle_deg:g}: must lie strictly between 0 and 90 "
                "deg (the wheels touch the ball between its pole and its equator)")

        if body.com == "aligned":
            p_com = np.array([0.0, 0.0, body.com_height])
        else:
            p_com = np.array([body.com_measured_x, body.com_measured_y, body.com_measured_z])

        plant = cls(
            g=params.environment.gravity,
            r_k=ball.radius, M_k=ball.mass, J_k=ball.inertia,
            M_b=body.mass, p_COM=_readonly(p_com), J_b=_readonly(J_thesis if body.inertia == "thesis" else J_cad),
            alpha=math.radians(wheels.zenith_angle_deg), gamma=math.radians(wheels.separation_deg),
            r_w=wheels.radius, M_w=wheels.mass, J_ow=wheels.inertia,
            n_gear=motor.gear_ratio, J_m=motor.rotor_inertia, J_g=motor.gear_inertia,
            K_t=motor.torque_constant, i_max=motor.max_current, tau_limit=motor.torque_limit,
            omega_m_max=motor.max_speed, n_pulses=motor.encoder_pulses,
            B_vk=fr.ball, B_vm=fr.wheel, B_vb=fr.body,
        )

        C = plant.C
        if abs(np.linalg.det(C)) < 1e-6:
            raise ParamError(
                f"{src}: [wheels] separation_deg = {wheels.separation_deg:g}: the three wheels' shaft axes do not "
                "span the body's rotations (the kinematics matrix C of (4.32)-(4.40) is singular)")
        ctc = C.T @ C
        if np.abs(ctc - np.diag(np.diag(ctc))).max() > 1e-9:
            raise ParamError(
                f"{src}: [wheels] separation_deg = {wheels.separation_deg:g}: only the symmetric layout (120 deg) "
                "makes C^T C diagonal, which the wheels' per-dof armature on the body-ball joint needs")

        if plant.tau_limit > plant.tau_max * (1 + 1e-9):
            raise ParamError(
                f"{src}: [motor] torque_limit = {plant.tau_limit:g} N m exceeds what the current limit gives, "
                f"torque_constant * max_current * gear_ratio = {plant.tau_max:g} N m")
        return plant


def check_rigid_inertia(J: np.ndarray, where: str) -> np.ndarray:
    """Return the principal moments of the symmetric tensor ``J`` or raise ParamError (``where`` names the keys).

    A rigid body's inertia is positive definite and its principal moments obey the triangle inequality
    (each at most the sum of the other two); MuJoCo refuses anything else.
    """
    moments = np.linalg.eigvalsh(J)
    shown = ", ".join(f"{m:.4g}" for m in moments)
    if moments[0] <= 0.0:
        raise ParamError(f"{where}: the inertia tensor is not positive definite (principal moments {shown} kg m^2)")
    if moments[2] > (moments[0] + moments[1]) * (1 + 1e-12):
        raise ParamError(
            f"{where}: principal moments {shown} kg m^2 break the triangle inequality (the largest exceeds the sum "
            "of the other two): no rigid body has them")
    return moments


#: the robot's plant-constants class (``RobotSpec.plant``)
PLANT = KuglePlant
