"""MJCF model (dm_control.mjcf) of the Kugle ballbot, variant ``thesis``: exactly the thesis's assumptions (§3.2).

Structure
---------
* ``ball``: a body with a free joint ``ball`` resting on the floor plane, its mass M_k and isotropic inertia J_k
  (Kugle Table 2.1) as an explicit inertial at its centre. The sphere geom is its only colliding geom.
* ``body``: a child of the ball, attached by a ball joint ``body`` at the ball's centre, so its ``qvel`` is
  omega_rel = ^B omega_{B<-K'}, the body's rotation relative to the (rolling) ball in body coordinates (the no-slip
  omniwheels of assumption 15 make the body exactly a spherical joint on the ball). Its mass M_b, centre of mass
  ^B p_COM and inertia J_b about the centre of mass (Table 2.1, see ``models/kugle.toml`` on the "thesis" reading)
  are an explicit inertial. The body, the shaft housings and the omniwheels are drawing geoms only (density 0, no
  collisions).
* The omniwheels are not bodies. Their rates are theta_dot = (r_k/r_w) C omega_rel (4.27)-(4.35), so their
  kinetic energy (5.37) 1/2 J_w |theta_dot|^2 is an armature J_w (r_k/r_w)^2 C^T C on the ``body`` joint's three
  dofs: diag(3/4, 3/4, 3/2) J_w (r_k/r_w)^2 for the symmetric layout (:attr:`KuglePlant.armature`).
* ``motor_1..3``: torque motors on the ``body`` joint with the 3-vector gear (r_k/r_w) C[i] (a ball-joint
  transmission: the gear's first three components are a torque axis in the child (body) frame). The generalized
  force is gear * ctrl = J_tau^T tau (5.52)-(5.57): positive ctrl is the thesis's positive tau_i, which drives
  wheel i about +a_i relative to the body, the reaction acting on the body. The actuator "length rate"
  ``data.actuator_velocity`` is gear . omega_rel = theta_dot_i, the wheel rate. ctrlrange is +-1.6 N m (App. O.2).
* Ball-floor contact, the only departure from the thesis: condim 4 (tangential plus torsional friction: the
  torsional part stops the ball's yaw spin, assumption 5), elliptic cones, high friction and the noslip solver
  (``option noslip_iterations``), so the ball rolls without slip (assumption 14). condim 6 is not used: its rolling
  friction would resist exactly the rolling the thesis's ball does. The normal direction stays soft (MuJoCo has no
  hard contacts); solimp near 1 makes its residual small. ``tests/test_kugle_builder.py`` measures the slip.

The per-dof armature (MuJoCo 4.0.1 facts)
-----------------------------------------
MJCF gives a joint one ``armature`` value for all its dofs (``armature="a b c"`` is an XML error, "too much data"),
and ``mjsJoint.armature`` in MjSpec is a scalar too. An actuator ``armature`` on a ball-joint transmission is no
way out either: MuJoCo 4.0.1 adds armature * gear[0]^2 isotropically to all three dofs, not armature * g g^T. The
only place for a per-dof value is the compiled ``MjModel.dof_armature``. So the MJCF written here carries the three
values as ``<custom><numeric name="body_armature" .../>`` (and the joint's own ``armature`` is 0), and
:func:`model_from_xml` is the one way to compile it: it copies that numeric onto ``dof_armature`` of the ``body``
joint and recomputes the model's derived constants (``mj_setConst``). :func:`check_armature` raises when a model
(e.g. one loaded with a plain ``mujoco.MjModel.from_xml_path``) does not carry the numeric's armature. The text and
the model thus have one source, the numeric in the text.

Layout
------
``qpos`` (11,): [ball centre x, y, z (world) | ball quaternion q_K' (world <- ball) | body quaternion q_rel
(ball <- body)]; the body's attitude ^K_B q of the thesis is q_K' o q_rel.
``qvel`` (9,): [ball centre velocity (world) | ball angular velocity (ball frame) | omega_rel (body frame)].
``ctrl`` (3,): [tau_0, tau_1, tau_2], the output-shaft torques of motors i = 0, 1, 2 [N m].

The thesis's state (5.97) ``[x, y, q, xd, yd, qd]`` maps to and from these by :func:`mujoco_state` and
:func:`thesis_state`; :func:`thesis_accelerations` maps ``qacc`` to chidd.

Agreement with the thesis's model (tests/test_kugle_builder.py)
-------------------------------------------------------------
At static states (any tilt, any torques) qacc matches :class:`KugleAnalytic` to ~6e-5 (relative 1e-5), the
residual of the soft normal contact. At moving states it matches to the same precision only with J_w = 0; with the
wheel inertia the two differ by O(J_w (r_k/r_w)^2 |omega|^2) (3 % of the accelerations at ~0.7 rad/s and m/s).
MuJoCo's armature is the d'Alembert treatment of the (nonholonomic) wheel constraint, inertial force
J_w (r_k/r_w)^2 C^T C omega_rel_dot with no velocity term; the thesis substitutes theta_dot(chi, chi_dot) into the
Lagrangian and applies Euler-Lagrange (Ch. 5), which adds velocity terms that only an integrable constraint would
justify. Which one the ``thesis`` variant should follow is open.
"""

from __future__ import annotations

import numpy as np

from cubli_mj import mjcf_util
from cubli_mj import quaternion as quat
from cubli_mj.mjcf_util import mjcf
from cubli_mj.params import Params
from cubli_mj.robots.kugle.plant import KuglePlant

VARIANT = "thesis"
ARMATURE_NUMERIC = "body_armature"

BALL_RGBA = (0.80, 0.25, 0.20, 1.0)
BODY_RGBA = (0.85, 0.85, 0.88, 0.6)
WHEEL_RGBA = (0.15, 0.15, 0.15, 1.0)

# Contact of the thesis variant, ASSUMED (not the thesis's; see the module docstring).
CONTACT_CONDIM = 4
SLIDING_FRICTION = 2.0     # [-] Coulomb coefficient, high: the noslip solver keeps the contact inside the cone
TORSIONAL_FRICTION = 0.2   # [m] torque limit / normal force; yaw torque on the ball is at most ~9 N m vs ~170 N
CONTACT_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
CONTACT_SOLREF = (0.005, 1.0)  # [s, -] time constant of the normal direction (>= 2 timesteps), critical damping
NOSLIP_ITERATIONS = 50
NOSLIP_TOLERANCE = 1e-12


def rest_height(plant: KuglePlant) -> float:
    """The ball centre's height at rest on the floor [m]: r_k minus the soft contact's static sink.

    MuJoCo generates no constraint for a contact at distance exactly 0 (the ball would fall for a step), and a soft
    contact (impedance d, stiffness k = 1/(d^2 tc^2 zeta^2) of solref (tc, zeta)) holds a static load of normal
    acceleration g at the penetration (1 - d)/d g / k: 2.5e-8 m here.
    """
    d = CONTACT_SOLIMP[0]
    tc, zeta = CONTACT_SOLREF
    k = 1.0 / (d * d * tc * tc * zeta * zeta)
    return plant.r_k - (1.0 - d) / d * plant.g / k


def _check_supported(plant: KuglePlant, source) -> None:
    if plant.B_vk or plant.B_vm or plant.B_vb:
        raise ValueError(
            f"{source}: [friction] ball/wheel/body: the thesis Kugle builder does not model viscous friction yet "
            "(set all three to 0)")


def scene_root(name: str, sim, plant: KuglePlant) -> mjcf.RootElement:
    """What every Kugle MJCF starts with: radians, explicit inertials, the [simulation] step and integrator, the
    thesis's gravity, the light and the floor's checker material."""
    return mjcf_util.scene_root(name, sim.timestep, sim.integrator, plant.g, floor_tiles=16)


def build_mjcf(params: Params) -> mjcf.RootElement:
    """The ``thesis`` Kugle as an ``mjcf.RootElement`` (compile its XML with :func:`model_from_xml`)."""
    plant = KuglePlant.from_params(params)
    _check_supported(plant, params.source)
    sim = params.simulation
    r_k = plant.r_k

    root = scene_root(f"kugle_{VARIANT}", sim, plant)
    root.option.cone = "elliptic"
    root.option.noslip_iterations = NOSLIP_ITERATIONS
    root.option.noslip_tolerance = NOSLIP_TOLERANCE
    # The per-dof armature of the `body` joint (module docstring): applied by model_from_xml, checked by
    # check_armature. J_w (r_k/r_w)^2 diag(C^T C), Kugle (5.37), (D.9), (4.32)-(4.40).
    root.custom.add("numeric", name=ARMATURE_NUMERIC, size=3, data=list(plant.armature))

    root.worldbody.add("light", name="sun", pos=[0.5, -0.5, 2.0], dir=[-0.25, 0.25, -1.0])
    contact = dict(condim=CONTACT_CONDIM, friction=[SLIDING_FRICTION, TORSIONAL_FRICTION, 0.0],
                   solimp=list(CONTACT_SOLIMP), solref=list(CONTACT_SOLREF))
    root.worldbody.add("geom", name="floor", type="plane", size=[5.0, 5.0, 0.05], material="floor", **contact)

    ball = root.worldbody.add("body", name="ball", pos=[0.0, 0.0, rest_height(plant)])
    ball.add("freejoint", name="ball")
    ball.add("inertial", pos=[0, 0, 0], mass=plant.M_k, diaginertia=[plant.J_k] * 3)  # Kugle Table 2.1
    ball.add("geom", name="ball", type="sphere", size=[r_k], rgba=BALL_RGBA, density=0, **contact)
    # Meridians drawn on the ball so that its rotation shows.
    for axis in ([1, 0, 0], [0, 1, 0]):
        ball.add("geom", name=f"ball_band_{'xy'[axis.index(1)]}", type="cylinder", zaxis=axis,
                 size=[r_k * 1.002, 0.004], rgba=[0.95, 0.95, 0.95, 1], density=0, contype=0, conaffinity=0,
                 group=1)

    body = ball.add("body", name="body")
    body.add("joint", name="body", type="ball", armature=0.0, damping=0.0)
    J = plant.J_b
    body.add("inertial", pos=plant.p_COM, mass=plant.M_b,  # Kugle Table 2.1, (5.20)
             fullinertia=[J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]])
    draw = dict(density=0, contype=0, conaffinity=0, group=1)
    top = 2.0 * float(plant.p_COM[2])
    base = r_k + plant.r_w
    body.add("geom", name="body_column", type="cylinder", fromto=[0, 0, base, 0, 0, top], size=[0.09],
             rgba=BODY_RGBA, **draw)
    body.add("geom", name="com", type="sphere", pos=plant.p_COM, size=[0.015], rgba=[0.1, 0.1, 0.9, 1], **draw)
    for i in range(3):
        centre, axis = plant.wheel_centres[i], plant.C[i]
        body.add("geom", name=f"wheel_{i + 1}", type="cylinder", pos=centre, zaxis=axis,
                 size=[plant.r_w, 0.012], rgba=WHEEL_RGBA, **draw)
        body.add("geom", name=f"shaft_{i + 1}", type="cylinder", fromto=[*centre, *(centre + 0.06 * axis)],
                 size=[0.02], rgba=[0.6, 0.6, 0.6, 1], **draw)
        root.actuator.add("motor", name=f"motor_{i + 1}", joint="body",
                          gear=[*plant.actuator_gear[i], 0.0, 0.0, 0.0],  # (r_k/r_w) C[i], (4.32)-(4.40)
                          ctrllimited=True, ctrlrange=[-plant.tau_limit, plant.tau_limit])  # Kugle App. O.2
    root.keyframe.add("key", name="upright", qpos=[0, 0, rest_height(plant), 1, 0, 0, 0, 1, 0, 0, 0])
    return root


def to_xml(params: Params) -> str:
    """The MJCF text of the ``thesis`` Kugle (compile it with :func:`model_from_xml`, not a plain MjModel loader)."""
    return build_mjcf(params).to_xml_string(precision=16, zero_threshold=1e-300)


def armature_from_model(model) -> np.ndarray:
    """The per-dof armature the model's ``body_armature`` numeric asks for (3,)."""
    import mujoco

    nid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, ARMATURE_NUMERIC)
    if nid < 0:
        raise ValueError(f"the model has no <numeric name={ARMATURE_NUMERIC!r}>: not a Kugle builder model")
    adr, size = model.numeric_adr[nid], model.numeric_size[nid]
    if size != 3:
        raise ValueError(f"<numeric name={ARMATURE_NUMERIC!r}> has {size} values, expected 3")
    return np.array(model.numeric_data[adr:adr + 3])


def body_dofs(model) -> slice:
    """The three dofs of the ``body`` ball joint."""
    import mujoco

    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "body")
    adr = int(model.jnt_dofadr[jid])
    return slice(adr, adr + 3)


def check_armature(model) -> None:
    """Raise ValueError unless the ``body`` dofs carry the armature of the model's ``body_armature`` numeric."""
    want, have = armature_from_model(model), np.array(model.dof_armature[body_dofs(model)])
    if not np.array_equal(want, have):
        raise ValueError(
            f"the body joint's dof_armature {have} differs from <numeric name={ARMATURE_NUMERIC!r}> {want}: "
            "compile Kugle MJCF with cubli_mj.robots.kugle.builder.model_from_xml")


def model_from_xml(xml: str):
    """Compile Kugle MJCF text and apply its per-dof ``body`` armature (module docstring)."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(xml)
    model.dof_armature[body_dofs(model)] = armature_from_model(model)
    mujoco.mj_setConst(model, mujoco.MjData(model))  # dof_M0, invweights, ... depend on the armature
    check_armature(model)
    return model


def model_from_path(path) -> "object":
    """:func:`model_from_xml` of a saved file (e.g. ``models/generated/kugle.xml``)."""
    from pathlib import Path

    return model_from_xml(Path(path).read_text())


def compile_model(params: Params):
    """A compiled ``mujoco.MjModel`` of the ``thesis`` Kugle, armature applied."""
    return model_from_xml(to_xml(params))


# --- the thesis's state (5.97) <-> MuJoCo's coordinates ---------------------------------------------------------


def mujoco_state(plant: KuglePlant, x, ball_quat=(1.0, 0.0, 0.0, 0.0), z=None) -> tuple[np.ndarray, np.ndarray]:
    """(qpos, qvel) of the thesis's state ``x`` (5.97) with the ball at orientation ``ball_quat`` (the thesis does
    not track it) and its centre at height ``z`` (default :func:`rest_height`).

    The thesis's ball rolls without slip or yaw (4.5)/(4.6): ^I omega_K' = (1/r_k) [-yd, xd, 0]. The body's world
    attitude q = q_K' o q_rel, and ^B omega_B = R_rel^T ^K' omega_K' + omega_rel.
    """
    x = np.asarray(x, dtype=float)
    qb = np.asarray(ball_quat, dtype=float) / np.linalg.norm(ball_quat)
    q = x[2:6]
    q_rel = quat.multiply(quat.conjugate(qb), q)
    omega_b = 2.0 * quat.multiply(quat.conjugate(q), x[8:12])[1:]           # (H.51)
    w_ball_world = np.array([-x[7], x[6], 0.0]) / plant.r_k                  # (4.6)
    w_ball_local = quat.rotate(quat.conjugate(qb), w_ball_world)
    omega_rel = omega_b - quat.rotate(quat.conjugate(q_rel), w_ball_local)
    qpos = np.concatenate([[x[0], x[1], rest_height(plant) if z is None else z], qb, q_rel])
    qvel = np.concatenate([[x[6], x[7], 0.0], w_ball_local, omega_rel])
    return qpos, qvel
