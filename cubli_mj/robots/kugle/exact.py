"""MJCF model (dm_control.mjcf) of the Kugle ballbot, variant ``exact``: the omniwheels as spinning bodies under
their exact no-slip constraint, and the ball rolling exactly.

Why another model
-----------------
The thesis's model (Ch. 5) and the ``thesis`` MuJoCo model (builder.py) give a wheel on a shaft in the body the
kinetic energy 1/2 J_w thetad_i^2 of its rotation *relative to the body*, with its locked inertia in J_b. A wheel
carried by a turning body spins in space at thetad_i + a_i . w_B, so its energy has the cross term
J_w thetad_i (a_i . w_B) too (the gyrostat term; docs/errata.md K4). Here every spinning element is a MuJoCo body
on a hinge in the body, so MuJoCo's own rigid-body dynamics carries it, and the omniwheel's no-slip condition is
a constraint force computed exactly at every evaluation of the dynamics.

Structure
---------
* ``ball``: a body on two slide joints ``ball_x``, ``ball_y`` with its centre at height r_k: the ball rolls
  without slip and without spin about the vertical (Kugle assumptions 5 and 14, (4.5)/(4.6)), so its angular
  velocity ^I w_K = (1/r_k) [-yd, xd, 0] follows from its centre's velocity, and for an isotropic ball (assumption
  4) its orientation enters nothing. Its rotational energy 1/2 J_k |w_K|^2 = 1/2 (J_k / r_k^2)(xd^2 + yd^2) is an
  armature J_k / r_k^2 on each slide (exactly: d'Alembert with the virtual rotations (1/r_k)[-dy, dx, 0] gives the
  same generalized inertia force). The floor's normal, friction and torsional forces do no work on these motions:
  there is no contact, and so no slip to measure. The ball does not turn in the drawings, and the rerun log's
  angular momentum leaves out its J_k w_K. (Its joints are ``ball_x``, ``ball_y``: there is no single ``ball``
  joint to name as in the other variants.)
* ``body``: a ball joint ``body`` at the ball centre on the non-rotating ``ball`` frame, so its qpos is the body's
  attitude ^K_B q in the world and its qvel the body's angular velocity w_B in body axes.
* ``wheel_1..3``: bodies on hinges ``wheel_i`` about the shaft axes a_i (plant.C) at the wheel centres (4.14), each
  with the wheel's mass M_w, a transverse inertia (ASSUMED, see below) and, with ``[model] drivetrain = false``,
  the spin inertia J_w (D.9) (the omniwheel, the gear and the rotor lumped on the output shaft, as the thesis
  lumps them).
* With ``[model] drivetrain = true`` (the default): the shaft carries only the omniwheel's J_ow, and
  ``rotor_1..3`` (hinges about the same axes, coaxial as in the GP 52 C planetary gearhead) carry J_m + J_g
  and turn at n_gear times the wheel: the rotor turns at n thetad_i relative to the body, so its energy is
  1/2 (J_m + J_g)(n thetad_i + a_i . w_B)^2 and the cross-term coefficient is J_ow + n (J_m + J_g) = 1.43e-3
  instead of J_w = 3.19e-3 kg m^2 (the relative energy 1/2 J_w thetad^2 is the same).
* ``motor_1..3``: torque motors on the wheel hinges (gear 1, ctrlrange +-1.6 N m, App. O.2): MuJoCo applies tau_i
  to the wheel and -tau_i to the body. ``actuator_velocity`` is the wheel rate thetad_i, ``actuator_length`` its
  angle (what the encoders count).

Mass bookkeeping: Table 2.1's M_b, ^B p_COM and J_b are the body with its wheels (and motors) locked. The wheel
and rotor bodies take their masses and inertias out of the body proper (:func:`body_proper`), so that body and
wheels locked are exactly those. The split itself is not physics: the wheels' mass and transverse inertia move
with the body whatever they are, and the tests build two different splits with the same accelerations.

The constraint (``exact_constraint.c``, with the equations): the omniwheel rows
thetad_i = (r_k / r_w) a_i . (w_B - R^T ^I w_K) (4.27)-(4.35), and with the drivetrain rotor = n_gear x wheel.
It runs as MuJoCo's control callback at every RK4 stage (:func:`constraint_callback`), compiled C where a C
compiler is available (:mod:`cubli_mj.native`), else the same equations in Python (:func:`apply_constraint`).
Plain MuJoCo (``mujoco.MjModel.from_xml_path``) loads the MJCF but, without that callback, simulates wheels that
slip freely: the file says so in a comment.

Layout
------
``qpos``: [x, y | q_w, q_x, q_y, q_z (the body's attitude) | theta_1..3 (| phi_1..3, the rotors)].
``qvel``: [xd, yd | w_x, w_y, w_z (body axes) | thetad_1..3 (| phid_1..3)].
``ctrl`` (3,): [tau_0, tau_1, tau_2], the output-shaft torques [N m], as in every Kugle variant.
"""

from __future__ import annotations

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.mjcf_util import mjcf
from cubli_mj.params import ParamError, Params
from cubli_mj.robots.kugle.analytic import pure_product
from cubli_mj.robots.kugle.builder import scene_root
from cubli_mj.robots.kugle.plant import KuglePlant, check_rigid_inertia

VARIANT = "exact"
CONSTANTS_NUMERIC = "kugle_exact_constraint"
C_SOURCE = __file__.replace("exact.py", "exact_constraint.c")

#: Baumgarte rate of the velocity constraint, in units of 1/timestep: G v decays at 0.05/timestep (50/s at 1 ms)
#: instead of drifting with the integrator's error. The exact flow keeps G v = 0 by itself; this only corrects
#: RK4's O(h^5) per-step error, and is far below the rate (about 2.8/h) at which RK4 itself would go unstable.
BAUMGARTE_PER_STEP = 0.05

#: ASSUMED split of the locked inertia (module docstring; irrelevant to the dynamics): each spinning element's
#: transverse inertia as a fraction of its spin inertia (a disc of some thickness: more than the thin disc's 1/2,
#: so MuJoCo's triangle check holds with a margin), and a rotor's mass [kg] (MuJoCo needs a moving body's mass > 0;
#: the thesis gives none).
TRANSVERSE_FRACTION = 0.6
ROTOR_MASS = 0.05

BALL_RGBA = (0.80, 0.25, 0.20, 1.0)
BODY_RGBA = (0.85, 0.85, 0.88, 0.6)
WHEEL_RGBA = (0.15, 0.15, 0.15, 1.0)

HEADER = ("The Kugle ballbot, variant 'exact' (cubli_mj/robots/kugle/exact.py). The omniwheels' no-slip "
          "constraint is a force that cubli_mj computes at every evaluation of the dynamics "
          "(exact_constraint.c, installed as MuJoCo's control callback by cubli_mj). Plain MuJoCo loads this file "
          "but simulates the wheels without that constraint: they slip freely.")


def spinning_elements(plant: KuglePlant, drivetrain: bool,
                      rotor_mass: float = ROTOR_MASS) -> list[tuple[str, float, float, float]]:
    """Per shaft, the spinning elements (name, spin inertia [kg m^2], rate relative to the wheel's, mass [kg])."""
    if drivetrain:
        return [("wheel", plant.J_ow, 1.0, plant.M_w), ("rotor", plant.J_m + plant.J_g, plant.n_gear, rotor_mass)]
    return [("wheel", plant.J_w, 1.0, plant.M_w)]


def cross_term_coefficient(plant: KuglePlant, drivetrain: bool) -> float:
    """sum_e J_e r_e: the coefficient of the cross term thetad_i (a_i . w_B) in the kinetic energy [kg m^2]."""
    return sum(J * r for _, J, r, _ in spinning_elements(plant, drivetrain))


def _shift(mass: float, r) -> np.ndarray:
    """The parallel-axis term mass (|r|^2 I - r r^T)."""
    r = np.asarray(r, dtype=float)
    return mass * (r @ r * np.eye(3) - np.outer(r, r))


def element_inertia(spin: float, axis, transverse_fraction: float = TRANSVERSE_FRACTION) -> np.ndarray:
    """An element's inertia about its centre, body axes: ``spin`` about ``axis``, the ASSUMED transverse part."""
    a = np.asarray(axis, dtype=float)
    aa = np.outer(a, a)
    return spin * aa + transverse_fraction * spin * (np.eye(3) - aa)


def body_proper(plant: KuglePlant, drivetrain: bool, transverse_fraction: float = TRANSVERSE_FRACTION,
                rotor_mass: float = ROTOR_MASS, source: str = "") -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, inertia about it) of the body without its spinning elements, such that body and
    elements locked are Table 2.1's M_b, ^B p_COM and J_b. Raises ParamError if what is left is not a body."""
    elements = [(mass, plant.wheel_centres[i], element_inertia(spin, plant.C[i], transverse_fraction))
                for _, spin, _, mass in spinning_elements(plant, drivetrain, rotor_mass) for i in range(3)]
    M = plant.M_b - sum(m for m, _, _ in elements)
    if not M > 0.0:
        raise ParamError(f"{source}: [body] mass = {plant.M_b:g} kg does not exceed its wheels' and rotors' masses")
    p = (plant.M_b * plant.p_COM - sum(m * c for m, c, _ in elements)) / M
    J = plant.J_b + _shift(plant.M_b, plant.p_COM - p) - sum(I + _shift(m, c - p) for m, c, I in elements)
    check_rigid_inertia(J, f"{source}: [body] inertia without the wheels' and rotors' locked inertia")
    return M, p, J


def _check_supported(plant: KuglePlant, source) -> None:
    if plant.B_vk or plant.B_vm or plant.B_vb:
        raise ParamError(
            f"{source}: [friction] ball/wheel/body: the exact Kugle model does not model viscous friction yet "
            "(set all three to 0)")


def drivetrain(params: Params) -> bool:
    return bool(params.model.drivetrain)


def build_mjcf(params: Params, transverse_fraction: float = TRANSVERSE_FRACTION,
               rotor_mass: float = ROTOR_MASS) -> mjcf.RootElement:
    """The ``exact`` Kugle as an ``mjcf.RootElement``; the split of the locked inertia as given (module
    docstring)."""
    plant = KuglePlant.from_params(params)
    _check_supported(plant, params.source)
    with_rotors = drivetrain(params)
    sim = params.simulation
    r_k = plant.r_k
    M_body, p_body, J_body = body_proper(plant, with_rotors, transverse_fraction, rotor_mass, params.source)

    root = scene_root(f"kugle_{VARIANT}", sim, plant)
    root.option.flag.contact = "disable"  # the ball's rolling is in the joints, the omniwheels' in the callback
    beta = BAUMGARTE_PER_STEP / sim.timestep
    # [k = r_k/r_w, 1/r_k, Baumgarte rate, n_gear (0: no rotors)], read by exact_constraint.c
    root.custom.add("numeric", name=CONSTANTS_NUMERIC, size=4,
                    data=[plant.ratio, 1.0 / r_k, beta, plant.n_gear if with_rotors else 0.0])

    draw = dict(density=0, contype=0, conaffinity=0)
    root.worldbody.add("light", name="sun", pos=[0.5, -0.5, 2.0], dir=[-0.25, 0.25, -1.0])
    root.worldbody.add("geom", name="floor", type="plane", size=[5.0, 5.0, 0.05], material="floor", **draw)

    ball = root.worldbody.add("body", name="ball", pos=[0.0, 0.0, r_k])
    for axis, name in (([1, 0, 0], "ball_x"), ([0, 1, 0], "ball_y")):
        # the ball's rolling energy 1/2 (J_k / r_k^2) v^2 (module docstring), Kugle (5.15)-(5.18)
        ball.add("joint", name=name, type="slide", axis=axis, armature=plant.J_k / r_k**2)
    # the ball does not rotate in this model: its inertia here is never used (its rolling is the armature above)
    ball.add("inertial", pos=[0, 0, 0], mass=plant.M_k, diaginertia=[plant.J_k] * 3)  # Kugle Table 2.1
    ball.add("geom", name="ball", type="sphere", size=[r_k], rgba=BALL_RGBA, group=1, **draw)

    body = ball.add("body", name="body")
    body.add("joint", name="body", type="ball")
    body.add("inertial", pos=p_body, mass=M_body,
             fullinertia=[J_body[0, 0], J_body[1, 1], J_body[2, 2], J_body[0, 1], J_body[0, 2], J_body[1, 2]])
    top = 2.0 * float(plant.p_COM[2])
    body.add("geom", name="body_column", type="cylinder", fromto=[0, 0, r_k + plant.r_w, 0, 0, top], size=[0.09],
             rgba=BODY_RGBA, group=1, **draw)
    body.add("geom", name="com", type="sphere", pos=plant.p_COM, size=[0.015], rgba=[0.1, 0.1, 0.9, 1], group=1,
             **draw)
    for kind, spin, _, mass in spinning_elements(plant, with_rotors, rotor_mass):
        for i in range(3):
            centre, axis = plant.wheel_centres[i], plant.C[i]
            I = element_inertia(spin, axis, transverse_fraction)
            element = body.add("body", name=f"{kind}_{i + 1}", pos=centre)
            element.add("joint", name=f"{kind}_{i + 1}", type="hinge", axis=axis)
            element.add("inertial", pos=[0, 0, 0], mass=mass,
                        fullinertia=[I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])
            if kind == "wheel":
                element.add("geom", name=f"wheel_{i + 1}", type="cylinder", zaxis=axis, size=[plant.r_w, 0.012],
                            rgba=WHEEL_RGBA, group=1, **draw)
                # a spoke, so that the wheel's rotation shows
                element.add("geom", name=f"spoke_{i + 1}", type="box", zaxis=axis,
                            size=[0.9 * plant.r_w, 0.006, 0.013], rgba=[0.9, 0.9, 0.2, 1], group=1, **draw)
                body.add("geom", name=f"shaft_{i + 1}", type="cylinder", fromto=[*centre, *(centre + 0.06 * axis)],
                         size=[0.02], rgba=[0.6, 0.6, 0.6, 1], group=1, **draw)
    for i in range(3):
        root.actuator.add("motor", name=f"motor_{i + 1}", joint=f"wheel_{i + 1}", gear=[1.0],
                          ctrllimited=True, ctrlrange=[-plant.tau_limit, plant.tau_limit])  # Kugle App. O.2
    n_rot = 3 if with_rotors else 0
    root.keyframe.add("key", name="upright", qpos=[0, 0, 1, 0, 0, 0] + [0.0] * (3 + n_rot))
    return root


def to_xml(params: Params, **split) -> str:
    """The MJCF text of the ``exact`` Kugle, with a comment at its top saying what plain MuJoCo lacks (``split``:
    :func:`build_mjcf`'s transverse_fraction, rotor_mass)."""
    xml = build_mjcf(params, **split).to_xml_string(precision=16, zero_threshold=1e-300)
    return f"<!-- {HEADER} -->\n{xml}"


def compile_xml(xml: str):
    import mujoco

    return mujoco.MjModel.from_xml_string(xml)


def is_exact(model) -> bool:
    import mujoco

    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, CONSTANTS_NUMERIC) >= 0


# --- the constraint ----------------------------------------------------------------------------------------------


def native_constraint():
    """The compiled constraint (``exact_constraint.c``) as a :class:`cubli_mj.native.Callback`, or None where no C
    compiler is available."""
    from cubli_mj import native

    try:
        return native.Callback(native.function(C_SOURCE, "kugle_exact_constraint"))
    except native.NativeUnavailable as e:
        _warn_python_fallback(str(e))
        return None


_warned = []


def _warn_python_fallback(reason: str) -> None:
    if not _warned:
        import sys

        _warned.append(reason)
        print(f"cubli-mj: the Kugle's exact constraint runs in Python, about 10x slower ({reason})", file=sys.stderr)


def _dof(model, joint: str) -> int:
    return int(model.joint(joint).dofadr[0])


def constraint_rows(model, data) -> tuple[np.ndarray, np.ndarray]:
    """(G, Gdot v) of ``exact_constraint.c`` at the current state (after mj_kinematics), in Python."""
    c = model.numeric(CONSTANTS_NUMERIC).data
    k, inv_r, n_gear = c[0], c[1], c[3]
    rows = 6 if n_gear > 0 else 3
    dx, dy, dw = _dof(model, "ball_x"), _dof(model, "ball_y"), _dof(model, "body")
    R = data.xmat[model.body("body").id].reshape(3, 3)
    v = data.qvel
    w = R @ v[dw:dw + 3]
    G = np.zeros((rows, model.nv))
    gdot_v = np.zeros(rows)
    for i in range(3):
        j = model.joint(f"wheel_{i + 1}")
        b = data.xaxis[j.id]
        bd = np.cross(w, b)
        G[i, dx], G[i, dy] = k * inv_r * b[1], -k * inv_r * b[0]
        G[i, dw:dw + 3] = -k * (R.T @ b)
        G[i, j.dofadr[0]] = 1.0
        gdot_v[i] = k * inv_r * (bd[1] * v[dx] - bd[0] * v[dy])
        if rows == 6:
            G[3 + i, _dof(model, f"rotor_{i + 1}")] = 1.0
            G[3 + i, j.dofadr[0]] = -n_gear
    return G, gdot_v


def apply_constraint(model, data) -> None:
    """The constraint force of ``exact_constraint.c`` into qfrc_applied, in Python (the fallback, and the
    reference the C code is tested against)."""
    import mujoco

    G, gdot_v = constraint_rows(model, data)
    beta = model.numeric(CONSTANTS_NUMERIC).data[2]
    data.qfrc_applied[:] = 0.0
    mujoco.mj_fwdActuation(model, data)
    mujoco.mj_fwdAcceleration(model, data)
    Y = np.empty_like(G)
    mujoco.mj_solveM(model, data, Y, G)
    rhs = -gdot_v - beta * (G @ data.qvel) - G @ data.qacc_smooth
    data.qfrc_applied[:] = G.T @ np.linalg.solve(G @ Y.T, rhs)


def constraint_callback(model):
    """``(m, d) -> None`` enforcing the constraint, for :class:`cubli_mj.simulation.Simulation` (called at every
    dynamics evaluation, after the controller): the C function where it compiles (with ``.native`` for a fleet),
    else :func:`apply_constraint`."""
    return native_constraint() or apply_constraint


def residual(model, data) -> np.ndarray:
    """G v at the current state: each constraint's velocity error (omniwheels [rad/s]; rotors, with the
    drivetrain, [rad/s])."""
    G, _ = constraint_rows(model, data)
    return G @ data.qvel


# --- the thesis's state (5.97) <-> this model's coordinates --------------------------------------------------------


def thesis_state_entries(qpos, qvel) -> list:
    """The 12 entries of the thesis's state (5.97): the body's attitude is qpos[2:6], its angular velocity qvel[2:5]
    (body axes), qd = 1/2 q o [0, w_B] (H.49). Elementwise (``cubli_mj/elementwise.py``)."""
    q = (qpos[2], qpos[3], qpos[4], qpos[5])
    return [qpos[0], qpos[1], *q, qvel[0], qvel[1],
            *(0.5 * v for v in pure_product(q, (qvel[2], qvel[3], qvel[4])))]


def thesis_state(qpos, qvel) -> np.ndarray:
    return np.array(thesis_state_entries(np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)))


def labels(params: Params) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """The (qpos, qvel, ctrl) layout labels (module docstring)."""
    rotors = drivetrain(params)
    qpos = ("x", "y", "q_w", "q_x", "q_y", "q_z", "theta_1", "theta_2", "theta_3")
    qvel = ("vx", "vy", "omega_x", "omega_y", "omega_z", "omega_1", "omega_2", "omega_3")
    if rotors:
        qpos += ("phi_1", "phi_2", "phi_3")
        qvel += ("omega_r1", "omega_r2", "omega_r3")
    return qpos, qvel, ("tau_1", "tau_2", "tau_3")


def body_quaternion(qpos) -> tuple:
    return (qpos[2], qpos[3], qpos[4], qpos[5])


def body_tilt(qpos) -> float:
    """Angle [rad] between the body's z axis and the world vertical; elementwise."""
    from cubli_mj.elementwise import acos, clip

    x, y = qpos[3], qpos[4]
    return acos(clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))


def mujoco_state(plant: KuglePlant, x, rotors: bool = False, wheel_angles=(0.0, 0.0, 0.0)):
    """(qpos, qvel) of the thesis's state ``x`` (5.97); the wheel rates follow from the no-slip constraint."""
    x = np.asarray(x, dtype=float)
    q = x[2:6] / np.linalg.norm(x[2:6])
    w_b = 2.0 * quat.multiply(quat.conjugate(q), x[8:12])[1:]               # (H.51)
    w_ball = np.array([-x[7], x[6], 0.0]) / plant.r_k                        # (4.6)
    thetad = plant.ratio * plant.C @ (w_b - quat.rotate(quat.conjugate(q), w_ball))  # (4.27)-(4.35)
    n = 3 if rotors else 0
    qpos = np.concatenate([x[0:2], q, np.asarray(wheel_angles, dtype=float), np.zeros(n)])
    qvel = np.concatenate([x[6:8], w_b, thetad, plant.n_gear * thetad if rotors else []])
    return qpos, qvel


def thesis_accelerations(qpos, qvel, qacc) -> np.ndarray:
    """chidd = [xdd, ydd, qdd] (5.98) of MuJoCo's qacc: qdd = 1/2 qd o [0, w_B] + 1/2 q o [0, wd_B]."""
    q = np.asarray(qpos[2:6], dtype=float)
    w, wd = np.asarray(qvel[2:5], dtype=float), np.asarray(qacc[2:5], dtype=float)
    qd = 0.5 * quat.multiply(q, np.concatenate([[0.0], w]))
    qdd = 0.5 * quat.multiply(qd, np.concatenate([[0.0], w])) + 0.5 * quat.multiply(q, np.concatenate([[0.0], wd]))
    return np.concatenate([np.asarray(qacc[0:2], dtype=float), qdd])


def rest_state(params: Params, q_body):
    """(qpos, qvel) at rest with the body at attitude ``q_body``."""
    from cubli_mj.robots.kugle.analytic import KugleAnalytic

    return mujoco_state(KuglePlant.from_params(params), KugleAnalytic.state(q=q_body), rotors=drivetrain(params))


def energy(model, data) -> float:
    """T + V of the model at ``data``'s state (MuJoCo's energy, with the rolling armature), [J]."""
    import mujoco

    saved = model.opt.enableflags
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    try:
        mujoco.mj_forward(model, data)
        return float(data.energy[0] + data.energy[1])
    finally:
        model.opt.enableflags = saved
