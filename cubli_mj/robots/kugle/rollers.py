"""MJCF model (dm_control.mjcf) of the Kugle ballbot, variant ``rollers``: real omniwheels in frictional contact.

Stock MuJoCo, no patches. Unlike the ``thesis`` (builder.py) and ``exact`` (exact.py) variants, nothing here
enforces the omniwheel kinematics: the wheel rates follow the body-ball rotation only through friction at the
rollers. As in ``exact``, every spinning element is a body on a hinge, with no armature anywhere: a wheel carried by
the turning body has the energy 1/2 J (thetad + a . w_B)^2 with its cross term J thetad (a . w_B), which hinge
armature (and the thesis's energy) lacks. So ``exact`` with the same ``[model] drivetrain`` is the model this one is
compared against (tests/test_kugle_rollers.py).

Structure
---------
* ``ball``: free joint ``ball``, sphere r_k, M_k, J_k (Kugle Table 2.1), the same ball-floor contact as the thesis
  variant (condim 4, elliptic cones, builder.CONTACT_* constants, noslip solver).
* ``body``: a second FREE joint ``body`` (not attached to the ball). Its frame is the thesis's {B} (origin at the
  ball centre when the wheels just touch). It rests on the ball through the three wheels' rollers.
* ``wheel_1..3``: bodies on hinges ``wheel_1..3`` of the body, axis +a_i (rows of C = plant.shaft_axes), centre
  (r_k + r_w) n_i (4.14): a rim of radius r_w then touches the ball at p_c,i = r_k n_i (4.12) since n_i is
  perpendicular to a_i. Wheel frame: x = -n_i (towards the ball), z = a_i. A wheel (hub + rollers) carries
  the shaft's spin inertia J on its bodies: J_ow with the drivetrain, the lumped J_w (D.9) without.
* ``wheel_k_roller_j`` (j = 0..N-1): N passive rollers per wheel on hinges tangent to the rim (axis perpendicular
  to the shaft), at angle 2 pi j / N about the shaft. Each is an ellipsoid with semi-axes (rho, h, rho) (radial,
  tangent, axial), centre at R_c = r_w - rho from the shaft, and h = sqrt(rho r_w): then the ellipse's curvature
  radius at its outer point is h^2 / rho = r_w, so every roller osculates the r_w circle (the support distance
  from the shaft is r_w to second order in the angle from the roller's centre).
* ``rotor_1..3`` (``[model] drivetrain = true``, the default, as in ``exact``): the motor rotor with its gear,
  J_m + J_g about a_i, on its own hinge of the body, coaxial with wheel i at its centre (the GP 52 C gearhead),
  held at n_gear times the wheel's angle by a joint equality ``gear_1..3`` (``polycoef = 0 n 0 0 0``; soft, see
  below). Its energy is 1/2 (J_m + J_g)(n thetad + a . w_B)^2: the relative energy is the thesis's
  1/2 J_w thetad^2 and the cross term's coefficient J_ow + n (J_m + J_g) = 1.43e-3 kg m^2 (lumped: J_w = 3.19e-3).
  The motor acts on the wheel hinge (the output-shaft torque), the gear passes the rotor's share through the
  equality.
* Contacts: only roller-ball (explicit ``<pair>``, condim 3, friction ROLLER_FRICTION) and ball-floor.
* ``motor_1..3``: motors on the wheel hinges, gear 1, ctrlrange +-1.6 N m (App. O.2): positive ctrl drives wheel i
  about +a_i relative to the body, the reaction acts on the body; actuator_velocity is theta_dot_i.

Choice of N and roller size (why a roller always touches)
---------------------------------------------------------
With N = 12 and rho = 12.5 mm, h = 25 mm, each roller reaches r_w within +-33.7 deg of its centre, more than the
half-spacing of 15 deg, so at every wheel angle one or two rollers are at the rim; the envelope of the N
ellipsoids ripples by 79 um below r_w (worst, midway between two rollers; :func:`envelope_ripple`). Under the
body's weight the rollers sink ~16 um; midway between rollers the body drops by the ripple, so the contact never
opens statically (tests/test_kugle_rollers.py settles at 13 wheel angles over one spacing: >= 1 contact and
> 50 N on every wheel). The ripple is the source of a small cogging (the wheels turn <= 0.02 rad towards the
valleys) and of the ~0.01-0.04 deg roll/pitch chatter under the SMC. N = 16 would cut the ripple to 26 um.

Contact parameters
------------------
Roller-ball: explicit pairs, condim 3 (the roller hinge already frees the axial direction; no torsion needed),
friction 1.0 (rubber on rubber; the torque limit needs 1.6 / r_w = 32 N against ~75 N normal load per wheel, so
0.43 at rest), solref (4 ms, 1), solimp (0.99, 0.999, 1 mm). The noslip solver of the thesis variant's floor
contact is kept (it acts on every contact, the roller contacts included). Measured: at the saturated start of the
SMC the torques' net tangential force unloads one wheel at a time for ~0.2 s (the normal force of a wheel reaches
0: the unilateral tripod cannot supply the joint force the thesis model's ball joint does), and that wheel slips
(rim slip up to 1.2 m/s with friction 1.0 and the drivetrain; 0.9 m/s before the wheels' spin inertia moved from
armature onto the bodies; 0.14 m/s with friction 2.0, measured then); afterwards slip is below 5 mm/s.

Gear coupling (drivetrain): a MuJoCo equality is a soft constraint. ROTOR_SOLREF (2 ms, the shortest time constant
MuJoCo allows at the 1 ms step, critically damped) and ROTOR_SOLIMP (impedance 0.999-0.9999 over 1e-3 rad). Measured
under the SMC from (3, -3, 3) deg for 30 s: the rotor's rate is off n thetad by at most 0.33 rad/s (at the
saturated start, rotor rates up to 104 rad/s), 0.002 rad/s RMS and <= 0.003 rad/s after 1 s; its angle by
<= 4.5e-4 rad. MuJoCo's default (20 ms, 0.9-0.95) gives 3.1 rad/s and 0.026 rad; impedance 0.9999 changes nothing
that matters (0.31 rad/s), and the balance is the same with any of the three (roll/pitch RMS difference from
``exact`` 0.013-0.015 deg).

Timestep 1 ms (implicitfast); 0.5 ms, 2.5 ms and RK4 at 1 ms give the same balance (late tilt 0.026 deg; the gear
residual scales with the step: 0.19 rad/s at 0.5 ms, 0.69 rad/s at 2.5 ms), RK4 at several times the cost. 30 s of
SMC run in ~2.5 s wall (~12x realtime; nv = 54 with the rotors).

Mass and inertia
----------------
Table 2.1's M_b, ^B p_COM and J_b are the body with its wheels (and rotors) locked, as in ``exact``: the body's own
inertial is exact.body_proper (Table 2.1's totals minus the wheels and rotors by the parallel-axis theorem), and
each wheel assembly (hub + N rollers, locked) is exactly ``exact``'s wheel element: mass M_w at the wheel centre,
spin inertia J about the shaft and an ASSUMED transverse inertia exact.TRANSVERSE_FRACTION J = 0.6 J about the
centre (MuJoCo's triangle inequality needs at least J/2; 0.6 gives a margin), so body + wheels + rollers + rotors
locked are exactly the thesis's (M_b, p_COM, J_b) (tested to 1e-12). The N rollers (ROLLER_MASS each) take their
share; the hub is the rest: with the drivetrain, hub diag(4.76e-4, 4.76e-4, 7.99e-4) kg m^2 (J = J_ow = 9e-4, of
which the rollers 1.0e-4); lumped, diag(1.85e-3, 1.85e-3, 3.09e-3) (J = J_w). J_ow exceeds M_w r_w^2 = 6.75e-4,
the most a 270 g wheel of 5 cm radius can hold (models/kugle.toml); MuJoCo only checks the triangle inequality, and
the spin inertia has to be on the body to carry the cross term. The rotor is ``exact``'s too: exact.ROTOR_MASS
(ASSUMED), J_m + J_g about the shaft, 0.6 (J_m + J_g) transverse. Each roller is a solid ellipsoid (3.1e-7 kg m^2
about its axis) plus ROLLER_EXTRA_SPIN = 2e-6 kg m^2 about its axis (ASSUMED; until now it was armature on the
roller hinge, runs without it not tried), its transverse moments raised to 0.6 of that (1.39e-6) for the triangle
inequality; no joint has armature.

Layout
------
``qpos``: [ball x, y, z, q_K (4) | body pos (3), q_B (world <- body, 4) | wheel_1, its N rollers | wheel_2, ... |
rotor_1..3 (drivetrain)]
``qvel``: [ball v (3), ball omega (ball frame, 3) | body v (3), body omega (body frame, 3) | wheel_1, rollers, ... |
rotor rates (drivetrain)]
(nq = 14 + 3 (N + 1) (+ 3), nv = 12 + 3 (N + 1) (+ 3)); :func:`wheel_qpos_index` / :func:`wheel_qvel_index` give
the wheel hinges, :func:`rotor_qpos_index` / :func:`rotor_qvel_index` the rotors'.
``ctrl`` (3,): tau_0..2 as in the thesis variant.
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.elementwise import acos, clip, sqrt
from cubli_mj.mjcf_util import mjcf, scene_root
from cubli_mj.params import Params
from cubli_mj.robots.kugle import builder, exact
from cubli_mj.robots.kugle.analytic import pure_product
from cubli_mj.robots.kugle.conventions import OnThesisState
from cubli_mj.robots.kugle.plant import KuglePlant, check_rigid_inertia

VARIANT = "rollers"

N_ROLLERS = 12                 # per wheel, ASSUMED (see the module docstring)
ROLLER_RADIUS = 0.0125         # rho [m], ASSUMED
ROLLER_MASS = 0.005            # [kg] each, ASSUMED (part of M_w)
ROLLER_EXTRA_SPIN = 2e-6       # [kg m^2] added to each roller's spin inertia on its body, ASSUMED
ROLLER_DAMPING = 0.0
ROLLER_CONDIM = 3
ROLLER_FRICTION = 1.0          # rubber roller on the rubber-coated ball, ASSUMED
ROLLER_SOLREF = (0.004, 1.0)
ROLLER_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
TIMESTEP = 0.001               # [s]: divides the 5 ms control period
INTEGRATOR = "implicitfast"
NOSLIP_ITERATIONS = builder.NOSLIP_ITERATIONS
NOSLIP_TOLERANCE = 1e-8
#: the rotor-wheel gear coupling (joint equality rotor_i = n_gear wheel_i): time constant 2 ms (twice the step,
#: MuJoCo's lower limit), impedance 0.999 (module docstring: measured residuals)
ROTOR_SOLREF = (0.002, 1.0)
ROTOR_SOLIMP = (0.999, 0.9999, 0.001, 0.5, 2.0)

ROLLER_RGBA = (0.2, 0.2, 0.7, 1.0)


def roller_half_length(rho: float = ROLLER_RADIUS, r_w: float = 0.05) -> float:
    """h = sqrt(rho r_w): the ellipsoid's curvature radius at its outer point equals r_w."""
    return math.sqrt(rho * r_w)


def envelope_ripple(r_w: float, n: int = N_ROLLERS, rho: float = ROLLER_RADIUS, samples: int = 2001) -> float:
    """Largest depth [m] of the N rollers' envelope below the r_w circle (the support distance from the shaft)."""
    rc, h = r_w - rho, roller_half_length(rho, r_w)
    d = np.linspace(0.0, 2.0 * math.pi / n, samples)
    s = np.max([rc * np.cos(d - p) + np.sqrt(rho**2 * np.cos(d - p)**2 + h**2 * np.sin(d - p)**2)
                for p in (0.0, 2.0 * math.pi / n)], axis=0)
    return float(r_w - s.min())


def _pa(p) -> np.ndarray:
    p = np.asarray(p, float)
    return p @ p * np.eye(3) - np.outer(p, p)


def _frame(x, y) -> np.ndarray:
    """Rotation matrix (columns x, y, z) from two orthogonal unit vectors."""
    x = np.asarray(x, float) / np.linalg.norm(x)
    y = np.asarray(y, float) / np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def wheel_parts(plant: KuglePlant, drivetrain: bool = True, n: int = N_ROLLERS, rho: float = ROLLER_RADIUS,
                m_r: float = ROLLER_MASS, transverse_fraction: float = exact.TRANSVERSE_FRACTION):
    """Hub and roller inertials in the wheel frame (x = -n_i, z = a_i), such that hub + rollers locked have the
    mass M_w, their centre of mass at the wheel centre and the inertia diag(f J, f J, J) about it, J the shaft's
    spin inertia (J_ow with the drivetrain, else the lumped J_w) and f the ASSUMED ``transverse_fraction``: the
    ``exact`` variant's wheel element (exact.element_inertia), so that exact.body_proper gives the body proper."""
    r_w = plant.r_w
    rc, h = r_w - rho, roller_half_length(rho, r_w)
    m_hub = plant.M_w - n * m_r
    if m_hub <= 0:
        raise ValueError("the rollers weigh more than the wheel's M_w")
    spin = exact.spinning_elements(plant, drivetrain)[0][1]
    # solid ellipsoid, semi-axes (rho, h, rho) along roller x (radial), y (tangent, its axis), z (shaft), with
    # ROLLER_EXTRA_SPIN about its axis; the transverse moments raised where needed to keep the triangle inequality
    # (Ix + Iz >= Iy) with the same 0.6 margin as the wheel's
    Iy = 2 * rho * rho * m_r / 5.0 + ROLLER_EXTRA_SPIN
    It = max(m_r / 5.0 * (h * h + rho * rho), transverse_fraction * Iy)
    roller_I = np.array([It, Iy, It])
    rollers_I = np.zeros((3, 3))
    for j in range(n):
        phi = 2 * math.pi * j / n
        R = _frame([math.cos(phi), math.sin(phi), 0], [-math.sin(phi), math.cos(phi), 0])
        rollers_I = rollers_I + R @ np.diag(roller_I) @ R.T + m_r * _pa(rc * R[:, 0])
    wheel_I = exact.element_inertia(spin, [0.0, 0.0, 1.0], transverse_fraction)
    hub_I = 0.5 * ((wheel_I - rollers_I) + (wheel_I - rollers_I).T)
    check_rigid_inertia(hub_I, "rollers variant: the omniwheel hub (spin inertia minus the rollers')")
    return dict(rc=rc, h=h, m_hub=m_hub, hub_I=hub_I, roller_I=roller_I, spin=spin, I_wheel=wheel_I)


def _wheel_frames(plant: KuglePlant):
    """Per wheel: rotation body <- wheel (x = -n_i, z = a_i)."""
    out = []
    for i in range(3):
        n, a = plant.n_c[i], plant.C[i]
        out.append(_frame(-n, np.cross(a, -n)))
    return out


def _fullinertia(J) -> list[float]:
    return [J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]]


def build_rollers_mjcf(params: Params, n_rollers: int = N_ROLLERS, roller_radius: float = ROLLER_RADIUS,
                       friction: float = ROLLER_FRICTION, timestep: float = TIMESTEP,
                       integrator: str = INTEGRATOR, noslip: bool = True,
                       drivetrain: bool | None = None) -> mjcf.RootElement:
    """The ``rollers`` Kugle as an ``mjcf.RootElement`` (module docstring); ``drivetrain`` None: ``[model]
    drivetrain``."""
    plant = KuglePlant.from_params(params)
    builder._check_supported(plant, params.source)
    with_rotors = exact.drivetrain(params) if drivetrain is None else bool(drivetrain)
    r_k, r_w = plant.r_k, plant.r_w
    parts = wheel_parts(plant, with_rotors, n_rollers, roller_radius)

    root = scene_root(f"kugle_{VARIANT}", timestep, integrator, plant.g, floor_tiles=16)
    root.option.cone = "elliptic"
    if noslip:
        root.option.noslip_iterations = NOSLIP_ITERATIONS
        root.option.noslip_tolerance = NOSLIP_TOLERANCE
    root.size.memory = "64M"
    root.worldbody.add("light", name="sun", pos=[0.5, -0.5, 2.0], dir=[-0.25, 0.25, -1.0])

    floor_contact = dict(condim=builder.CONTACT_CONDIM,
                         friction=[builder.SLIDING_FRICTION, builder.TORSIONAL_FRICTION, 0.0],
                         solimp=list(builder.CONTACT_SOLIMP), solref=list(builder.CONTACT_SOLREF))
    root.worldbody.add("geom", name="floor", type="plane", size=[5.0, 5.0, 0.05], material="floor",
                       contype=1, conaffinity=1, **floor_contact)

    z0 = builder.rest_height(plant)
    ball = root.worldbody.add("body", name="ball", pos=[0.0, 0.0, z0])
    ball.add("freejoint", name="ball")
    ball.add("inertial", pos=[0, 0, 0], mass=plant.M_k, diaginertia=[plant.J_k] * 3)  # Kugle Table 2.1
    ball.add("geom", name="ball", type="sphere", size=[r_k], rgba=builder.BALL_RGBA, density=0,
             contype=1, conaffinity=1, **floor_contact)
    for axis in ([1, 0, 0], [0, 1, 0]):
        ball.add("geom", name=f"ball_band_{'xy'[axis.index(1)]}", type="cylinder", zaxis=axis,
                 size=[r_k * 1.002, 0.004], rgba=[0.95, 0.95, 0.95, 1], density=0, contype=0, conaffinity=0,
                 group=1)

    body = root.worldbody.add("body", name="body", pos=[0.0, 0.0, z0])
    body.add("freejoint", name="body")
    # the body proper: Table 2.1's locked totals minus the wheels (hub + rollers) and the rotors
    m_core, c_core, J_core = exact.body_proper(plant, with_rotors, source=params.source)
    body.add("inertial", pos=c_core, mass=m_core, fullinertia=_fullinertia(J_core))
    draw = dict(density=0, contype=0, conaffinity=0, group=1)
    top = 2.0 * float(plant.p_COM[2])
    body.add("geom", name="body_column", type="cylinder", fromto=[0, 0, r_k + r_w + 0.03, 0, 0, top],
             size=[0.09], rgba=builder.BODY_RGBA, **draw)
    body.add("geom", name="com", type="sphere", pos=plant.p_COM, size=[0.015], rgba=[0.1, 0.1, 0.9, 1], **draw)

    n_r = n_rollers
    rho, rc, h = roller_radius, parts["rc"], parts["h"]
    for i, R in enumerate(_wheel_frames(plant)):
        k = i + 1
        centre = plant.wheel_centres[i]
        wheel = body.add("body", name=f"wheel_{k}", pos=centre, xyaxes=[*R[:, 0], *R[:, 1]])
        wheel.add("joint", name=f"wheel_{k}", type="hinge", axis=[0, 0, 1])
        wheel.add("inertial", pos=[0, 0, 0], mass=parts["m_hub"], fullinertia=_fullinertia(parts["hub_I"]))
        wheel.add("geom", name=f"hub_{k}", type="cylinder", size=[rc - 0.4 * rho, 0.006],
                  rgba=builder.WHEEL_RGBA, **draw)
        for j in range(n_r):
            phi = 2 * math.pi * j / n_r
            Rr = _frame([math.cos(phi), math.sin(phi), 0], [-math.sin(phi), math.cos(phi), 0])
            roller = wheel.add("body", name=f"wheel_{k}_roller_{j}", pos=rc * Rr[:, 0],
                               xyaxes=[*Rr[:, 0], *Rr[:, 1]])
            roller.add("joint", name=f"wheel_{k}_roller_{j}", type="hinge", axis=[0, 1, 0],
                       damping=ROLLER_DAMPING)
            roller.add("inertial", pos=[0, 0, 0], mass=ROLLER_MASS, diaginertia=list(parts["roller_I"]))
            roller.add("geom", name=f"wheel_{k}_roller_{j}", type="ellipsoid", size=[rho, h, rho],
                       rgba=ROLLER_RGBA, density=0, contype=0, conaffinity=0)
            root.contact.add("pair", geom1=f"wheel_{k}_roller_{j}", geom2="ball", condim=ROLLER_CONDIM,
                             friction=[friction, friction, 0.005, 0.0001, 0.0001],
                             solref=list(ROLLER_SOLREF), solimp=list(ROLLER_SOLIMP))
        root.actuator.add("motor", name=f"motor_{k}", joint=f"wheel_{k}", gear=[1.0],
                          ctrllimited=True, ctrlrange=[-plant.tau_limit, plant.tau_limit])  # Kugle App. O.2
    if with_rotors:
        # the motor rotor with the gear, coaxial with the shaft at the wheel centre, turning at n_gear times the
        # wheel relative to the body (exact.py's rotor_i: the same mass and ASSUMED transverse inertia)
        J_r = plant.J_m + plant.J_g
        I_r = exact.element_inertia(J_r, [0.0, 0.0, 1.0])
        for i, R in enumerate(_wheel_frames(plant)):
            k = i + 1
            rotor = body.add("body", name=f"rotor_{k}", pos=plant.wheel_centres[i], xyaxes=[*R[:, 0], *R[:, 1]])
            rotor.add("joint", name=f"rotor_{k}", type="hinge", axis=[0, 0, 1])
            rotor.add("inertial", pos=[0, 0, 0], mass=exact.ROTOR_MASS, fullinertia=_fullinertia(I_r))
            root.equality.add("joint", name=f"gear_{k}", joint1=f"rotor_{k}", joint2=f"wheel_{k}",
                              polycoef=[0.0, plant.n_gear, 0.0, 0.0, 0.0], solref=list(ROTOR_SOLREF),
                              solimp=list(ROTOR_SOLIMP))
    return root


def to_xml(params: Params, **kw) -> str:
    return build_rollers_mjcf(params, **kw).to_xml_string(precision=16, zero_threshold=1e-300)


def compile_rollers_model(params: Params, **kw):
    """A compiled ``mujoco.MjModel`` of the ``rollers`` Kugle."""
    import mujoco

    return mujoco.MjModel.from_xml_string(to_xml(params, **kw))


# --- layout ----------------------------------------------------------------------------------------------------

def wheel_qpos_index(model) -> list[int]:
    return [int(model.jnt_qposadr[model.joint(f"wheel_{k}").id]) for k in (1, 2, 3)]


def wheel_qvel_index(model) -> list[int]:
    return [int(model.jnt_dofadr[model.joint(f"wheel_{k}").id]) for k in (1, 2, 3)]


def has_rotors(model) -> bool:
    import mujoco

    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "rotor_1") >= 0


def rotor_qpos_index(model) -> list[int]:
    return [int(model.jnt_qposadr[model.joint(f"rotor_{k}").id]) for k in (1, 2, 3)]


def rotor_qvel_index(model) -> list[int]:
    return [int(model.jnt_dofadr[model.joint(f"rotor_{k}").id]) for k in (1, 2, 3)]


def gear_error(model, qpos, qvel, plant: KuglePlant) -> tuple[np.ndarray, np.ndarray]:
    """The soft gear coupling's residuals (phi - n theta [rad], phid - n thetad [rad/s]) of the three shafts; of a
    trajectory too (qpos, qvel with samples along the first axis)."""
    qpos, qvel = np.asarray(qpos, float), np.asarray(qvel, float)
    return (qpos[..., rotor_qpos_index(model)] - plant.n_gear * qpos[..., wheel_qpos_index(model)],
            qvel[..., rotor_qvel_index(model)] - plant.n_gear * qvel[..., wheel_qvel_index(model)])


def body_quaternion(qpos) -> tuple[float, float, float, float]:
    return (qpos[10], qpos[11], qpos[12], qpos[13])


def body_tilt(qpos) -> float:
    """Angle [rad] between the body's z axis and the world vertical; elementwise (``cubli_mj/elementwise.py``)."""
    w, x, y, z = qpos[10], qpos[11], qpos[12], qpos[13]
    n2 = w * w + x * x + y * y + z * z
    return acos(clip(1.0 - 2.0 * (x * x + y * y) / n2, -1.0, 1.0))


def thesis_state_entries(qpos, qvel) -> list:
    """The 12 entries of the thesis's state (5.97) of this model's (qpos, qvel): the ball centre's x, y and
    velocity, the body's world attitude q (the body free joint's quaternion, normalized) and
    qd = 1/2 q o [0, ^B omega_B] (H.49). Elementwise, as ``conventions.thesis_state_entries``."""
    w, x, y, z = qpos[10], qpos[11], qpos[12], qpos[13]
    n = sqrt(w * w + x * x + y * y + z * z)
    q = (w / n, x / n, y / n, z / n)
    qd = pure_product(q, (qvel[9], qvel[10], qvel[11]))
    return [qpos[0], qpos[1], *q, qvel[0], qvel[1], *(0.5 * v for v in qd)]


def thesis_state(qpos, qvel) -> np.ndarray:
    """The thesis's state (5.97) of this model's (qpos, qvel) as an array (:func:`thesis_state_entries`)."""
    return np.array(thesis_state_entries(np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)))


def omega_rel(qpos, qvel) -> np.ndarray:
    """The body's angular velocity relative to the ball, in body coordinates (the thesis variant's body qvel)."""
    qk, qb = np.asarray(qpos[3:7], float), np.asarray(qpos[10:14], float)
    w_k_world = quat.rotate(qk, np.asarray(qvel[3:6], float))
    return np.asarray(qvel[9:12], float) - quat.rotate(quat.conjugate(qb), w_k_world)


def wheel_slip(model, qpos, qvel, plant: KuglePlant) -> np.ndarray:
    """Rim slip speeds [m/s] r_w (theta_dot - (r_k/r_w) C omega_rel) of the three wheels."""
    th = np.asarray(qvel)[wheel_qvel_index(model)]
    return plant.r_w * (th - plant.ratio * plant.C @ omega_rel(qpos, qvel))


def ball_slip(qpos, qvel, r_k: float) -> tuple[np.ndarray, float]:
    """(horizontal slip velocity [m/s] of the ball's floor contact point, ball yaw rate [rad/s])."""
    qk = np.asarray(qpos[3:7], float)
    w = quat.rotate(qk, np.asarray(qvel[3:6], float))
    v = np.asarray(qvel[0:3], float) + np.cross(w, [0.0, 0.0, -r_k])
    return v[:2], float(w[2])


def initial_state(params: Params, model, q_body, ball_quat=(1.0, 0.0, 0.0, 0.0)):
    """(qpos, qvel) at rest, body at world attitude q_body about the ball centre, wheels and rollers at 0."""
    import mujoco

    plant = KuglePlant.from_params(params)
    d = mujoco.MjData(model)
    qpos = d.qpos.copy()
    z0 = builder.rest_height(plant)
    qpos[0:3] = [0, 0, z0]
    qpos[3:7] = ball_quat
    qpos[7:10] = [0, 0, z0]
    qpos[10:14] = np.asarray(q_body, float) / np.linalg.norm(q_body)
    return qpos, np.zeros(model.nv)


def on_rollers_state(controller):
    """A Kugle controller of ``controllers/kugle/`` fed from this model's state (see conventions.OnThesisState)."""
    return OnThesisState(controller, thesis_state_entries)
