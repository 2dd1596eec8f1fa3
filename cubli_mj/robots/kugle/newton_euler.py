"""The Kugle ballbot with its omniwheels as spinning bodies, as a rigid multibody system in maximal coordinates
(Newton-Euler with Lagrange multipliers; numpy only). An independent model to hold the thesis's Ch. 5 model
(:mod:`~cubli_mj.robots.kugle.analytic`) against: it shares only the constants of :class:`KuglePlant` with it.

Bodies
------
Every body j has 6 velocity unknowns v_j = [c_j', w_j]: the velocity of its centre of mass and its angular velocity,
both in world axes {I}. They are

* the ball: mass M_k, isotropic inertia J_k (Table 2.1, (5.15)-(5.18)), centre at (x, y, r_k);
* the body proper: the locked body of the thesis (mass M_b, centre of mass ^B p_COM (5.25), inertia J_b about it
  (5.20)) minus the spinning elements below (:func:`mass_layout`);
* on each shaft i = 0, 1, 2 (axis a_i = row i of plant.C, body frame, (4.7)-(4.8)) the spinning elements:
  ``lumped`` (the default) one wheel of axial inertia J_w (D.9) turning at the wheel rate thetad_i relative to the
  body; ``drivetrain`` the omniwheel (J_ow) at thetad_i and the motor rotor with its gear (J_m + J_g, Table 2.1)
  at n_gear thetad_i, coaxial. An element is axisymmetric about its shaft with its centre of mass on it, so its
  world inertia J_t I + (J_a - J_t) a a^T does not depend on its spin angle, which is therefore not tracked.

The thesis gives the elements' masses and transverse inertias nowhere (their locked share is inside M_b, p_COM and
J_b). :func:`mass_layout` chooses them and takes them out of the body proper by the parallel-axis theorem, so that
the locked totals stay exactly M_b, p_COM and J_b. The accelerations do not depend on that choice (the kinetic
energy of element and body proper together is the locked body's plus the terms in the elements' axial inertias).

Frames
------
{I}: the world, z up; {B}: the body frame at the ball centre (§3.1), R = R(q) rotates body vectors into {I}. All
unknowns, forces and constraint directions are in {I}; the body-fixed geometry (a_i, the contact normal n_i and
point p_c,i = r_k n_i (4.12), the tangent of positive wheel rotation d_m,i (4.13), the wheel centres
(r_k + r_w) n_i (4.14)-(4.15), the centres of mass) is rotated by R.

Constraints G(R) v = 0
----------------------
Each row group says that a linear combination of material-point velocities (c_j' + w_j x rho_j, rho_j the lever
from body j's centre of mass) or of angular velocities vanishes along some directions D:

* ball on the floor, 3 rows: the ball's point at the contact, lever -r_k e_z, is at rest (rolling without slip);
* no ball spin about the vertical, 1 row: e_z . w_ball = 0 (with the floor rows: ^I w_K = (1/r_k)[-yd, xd, 0],
  (4.5)/(4.6));
* spherical joint, 3 rows: the body's point at the ball centre moves with the ball centre (§3.2);
* each element on its shaft, 5 rows: its centre moves with the body's point there (3), and its angular velocity
  relative to the body has no component along d_m,i or n_i, i.e. it spins about a_i only (2);
* each omniwheel's no-slip along its driving direction, 1 row: the rim's point at the contact p_c,i and the ball's
  surface point there have the same velocity along d_m,i ((4.27)-(4.28); the rollers leave the roller axis free
  and the normal is held by the joint). With the other rows this is thetad_i = (r_k/r_w) a_i . w_rel (4.35),
  w_rel = w_B - R^T ^I w_K;
* drivetrain only, 1 row per shaft: the gearhead, a_i . (w_rotor - w_body) = n_gear a_i . (w_wheel - w_body).

Their time derivative along the motion is G v' + G' v = 0. Directions and levers are either fixed in the world (the
floor's) or fixed in the body (all others), and a body-fixed vector u changes as u' = w x u (w = R w_B, the body's
angular velocity in {I}), so a point row D (sum_j s_j (c_j' + w_j x rho_j)) = 0 has the velocity-product part

    G' v = D' (sum_j s_j (c_j' + w_j x rho_j)) + D (sum_j s_j w_j x rho_j'),      D' rows = w x d,

and an angular row D (sum_j s_j w_j) = 0 the part D' (sum_j s_j w_j) (:func:`velocity_products`).

Forces and the solve
--------------------
Per body: gravity -m g e_z, the gyroscopic term -w x J w (J its world inertia, so (J w)' = J w' + w x J w), and the
motor torques: +tau_i R a_i on the omniwheel (lumped: the wheel) of shaft i and -tau_i R a_i on the body proper
(tau the output-shaft torques, (5.52)-(5.57) and (D.7); with the drivetrain the gear row's multiplier carries
the rotor's share, and putting the motor's own torque tau_i / n_gear on the rotor instead gives the same
accelerations, as it has the same power on every admissible velocity). No friction: the plant's B_vk, B_vm,
B_vb must be zero. With the block-diagonal mass matrix M = diag(m_j I, J_j)::

    [ M  G^T ] [ v'      ]   [ f(x) + forces(tau) ]
    [ G  0   ] [ -lambda ] = [ -G' v              ]

is solved for the accelerations v' (lambda: the constraint forces and torques).

State map
---------
The thesis's state x = [x, y, q, xd, yd, qd] (5.97), w_B = 2 vee(q* o qd) in body axes (H.51), gives every body's
velocity with the wheel rates still free; the wheel rates are then solved from the no-slip rows (the gear rows
then hold by construction). Back: xdd, ydd are the ball centre's acceleration; the body's angular acceleration
in body axes is w_B' = R^T w' (w = R w_B, w' = R w_B' + w x w); and qdd = q o [-qd.qd, w_B'/2] / |q|^2, which
gives 2 vee(q* o qdd) = w_B' and the thesis's unit-norm row q.qdd = -qd.qd ((5.88) with beta = 0), the convention
:meth:`KugleAnalytic.accelerations` returns.

Against the thesis's model
--------------------------
The maximal-coordinate equations are d'Alembert's principle on the admissible velocities, so the omniwheel
constraint is handled as the nonholonomic constraint it is, and each element's kinetic energy is its full
1/2 J_a (a_i . w_B + r_e thetad_i)^2 (plus its transverse and translational energy), not the relative
1/2 J_w thetad_i^2 of (5.37). With the elements' axial inertias zero (J_ow = J_m = J_g = 0) nothing depends
on the wheel rates and the two models agree exactly; otherwise they differ by the cross term
sum_i sum_e J_a r_e thetad_i (a_i . w_B) (present at rest) and by the thesis's substitution of thetad into the
Lagrangian (a velocity-product force).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.robots.kugle.plant import KuglePlant

BALL, BODY = 0, 1  # body indices; the elements follow from 2 on
E_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, eq=False)
class Element:
    """A spinning element on shaft ``shaft``: ``kind`` "wheel" (carries the omniwheel's no-slip and the motor
    torque) or "rotor"; it turns at ``ratio`` * thetad_i relative to the body about a_i. ``centre``: its centre of
    mass in the body frame, on the shaft axis [m]; ``J_axial``, ``J_transverse``: its inertias about the shaft and
    about any axis normal to it through its centre of mass [kg m^2]."""

    shaft: int
    kind: str
    ratio: float
    mass: float
    centre: np.ndarray
    J_axial: float
    J_transverse: float

    def inertia(self, axis) -> np.ndarray:
        """The inertia tensor about the centre of mass for the shaft direction ``axis`` (unit, any frame)."""
        return self.J_transverse * np.eye(3) + (self.J_axial - self.J_transverse) * np.outer(axis, axis)


@dataclass(frozen=True, eq=False)
class MassLayout:
    """The bodies of the model: the body proper (mass, centre of mass in the body frame, inertia about it in body
    axes) and the spinning elements, for ``plant``."""

    plant: KuglePlant
    body_mass: float
    body_com: np.ndarray
    body_inertia: np.ndarray
    elements: tuple[Element, ...]

    @property
    def n_bodies(self) -> int:
        return 2 + len(self.elements)


def _parallel_axis(mass, r) -> np.ndarray:
    """m (|r|^2 I - r r^T): the inertia of a point mass at r about the origin."""
    r = np.asarray(r, dtype=float)
    return mass * (r @ r * np.eye(3) - np.outer(r, r))


def mass_layout(plant: KuglePlant, drivetrain: bool = False, *, wheel_mass: float | None = None,
                wheel_offset: float = 0.0, transverse: float = 0.5, rotor_mass: float = 0.1,
                rotor_offset: float = 0.04) -> MassLayout:
    """Split the thesis's locked body (M_b, p_COM, J_b) into the body proper and the spinning elements.

    Wheel i (lumped: J_axial = J_w (D.9); drivetrain: J_ow) has mass ``wheel_mass`` (default plant.M_w) at
    plant.wheel_centres[i] + ``wheel_offset`` a_i; the drivetrain's rotor (J_m + J_g at ratio n_gear) has mass
    ``rotor_mass`` at the wheel centre - ``rotor_offset`` a_i (the motor sits behind its wheel). Each element's
    transverse inertia is ``transverse`` * J_axial (0.5: a thin disc; an axisymmetric body needs at least 0.5).
    The body proper gets the rest, by mass, first moment and the parallel-axis theorem about p_COM. Raises
    ValueError if an element or the remainder is not a physical rigid body.
    """
    wheel_mass = plant.M_w if wheel_mass is None else wheel_mass
    if transverse < 0.5:
        raise ValueError(f"transverse = {transverse:g}: an axisymmetric body's transverse inertia is at least half "
                         "its axial inertia")
    if min(wheel_mass, rotor_mass) < 0.0:
        raise ValueError(f"element masses must be >= 0 (wheel {wheel_mass:g}, rotor {rotor_mass:g} kg)")
    elements = []
    for i in range(3):
        a, centre = plant.shaft_axes[i], plant.wheel_centres[i]
        J_wheel = plant.J_ow if drivetrain else plant.J_w
        elements.append(Element(i, "wheel", 1.0, wheel_mass, centre + wheel_offset * a, J_wheel,
                                transverse * J_wheel))
        if drivetrain:
            J_rotor = plant.J_m + plant.J_g
            elements.append(Element(i, "rotor", plant.n_gear, rotor_mass, centre - rotor_offset * a, J_rotor,
                                    transverse * J_rotor))

    mass = plant.M_b - sum(e.mass for e in elements)
    if not mass > 0.0:
        raise ValueError(f"the elements weigh {plant.M_b - mass:g} kg, not less than M_b = {plant.M_b:g} kg")
    p = plant.p_COM
    com = (plant.M_b * p - sum(e.mass * e.centre for e in elements)) / mass
    inertia = plant.J_b - _parallel_axis(mass, com - p) - sum(
        e.inertia(plant.shaft_axes[e.shaft]) + _parallel_axis(e.mass, e.centre - p) for e in elements)
    moments = np.linalg.eigvalsh(inertia)
    if moments[0] <= 0.0 or moments[2] > moments[0] + moments[1]:
        raise ValueError(
            "the body proper's inertia (J_b minus the elements' share) is not a rigid body's: principal moments "
            + ", ".join(f"{m:.4g}" for m in moments) + " kg m^2 (it must be positive definite and the largest "
            "at most the sum of the other two)")
    return MassLayout(plant, mass, com, inertia, tuple(elements))


@lru_cache(maxsize=32)
def default_layout(plant: KuglePlant, drivetrain: bool = False) -> MassLayout:
    """:func:`mass_layout` with its defaults (cached per plant object)."""
    return mass_layout(plant, drivetrain)


def _groups(layout: MassLayout):
    """The constraint row groups: (name, kind, D, D fixed in the body, terms), D's rows in the body frame if fixed
    in the body, else in {I}. ``kind`` "point": terms (body, sign, lever, lever fixed in the body), the lever from
    the body's centre of mass likewise in the body frame or in {I}; "angular": terms (body, sign)."""
    p = layout.plant
    zero = np.zeros(3)
    # ball on the floor: its material point at the contact does not move (rolling without slip)
    yield "floor", "point", np.eye(3), False, [(BALL, 1.0, -p.r_k * E_Z, False)]
    # the floor's torsional grip: the ball does not spin about the vertical
    yield "no spin", "angular", E_Z[None, :], False, [(BALL, 1.0)]
    # spherical joint: the body's material point at the ball centre moves with the ball centre
    yield "joint", "point", np.eye(3), False, [(BODY, 1.0, -layout.body_com, True), (BALL, -1.0, zero, True)]
    wheel_of = {e.shaft: k for k, e in enumerate(layout.elements, start=2) if e.kind == "wheel"}
    for k, e in enumerate(layout.elements, start=2):
        i = e.shaft
        # hinge: the element's centre of mass (on the shaft) moves with the body's material point there
        yield "hinge", "point", np.eye(3), False, [(k, 1.0, zero, True),
                                                    (BODY, -1.0, e.centre - layout.body_com, True)]
        # shaft fixed in the body: relative to the body the element turns about a_i only (d_m,i, n_i normal to a_i)
        yield "shaft", "angular", np.vstack([p.d_m[i], p.n_c[i]]), True, [(k, 1.0), (BODY, -1.0)]
        if e.kind == "wheel":
            # omniwheel no-slip: the rim and the ball surface at the contact move alike along the tangent d_m,i
            yield "no-slip", "point", p.d_m[i][None, :], True, [(k, 1.0, p.p_c[i] - e.centre, True),
                                                               (BALL, -1.0, p.p_c[i], True)]
        else:
            # gearhead: relative to the body the rotor turns n_gear times as fast as the wheel on its shaft
            yield "gear", "angular", p.shaft_axes[i][None, :], True, [(k, 1.0), (wheel_of[i], -e.ratio),
                                                                      (BODY, e.ratio - 1.0)]


@dataclass(frozen=True, eq=False)
class _Tables:
    """What a layout fixes, as arrays. Bodies: masses, centres of mass relative to the ball centre (body frame),
    and per element its body index, shaft, spin ratio, axis a_i (body frame) and inertias. Constraint rows (from
    :func:`_groups`): each row's name, direction and whether it turns with the body; each (row, term) entry's row,
    body, sign, whether it is a point term, lever and whether that turns with the body."""

    masses: np.ndarray
    offsets: np.ndarray
    element: np.ndarray
    shaft: np.ndarray
    ratio: np.ndarray
    axis: np.ndarray
    J_axial: np.ndarray
    J_transverse: np.ndarray
    wheel: np.ndarray  # the elements that are wheels (they take the motor torque)
    names: tuple[str, ...]
    no_slip: np.ndarray
    direction: np.ndarray
    direction_turns: np.ndarray
    row: np.ndarray
    body: np.ndarray
    sign: np.ndarray
    point: np.ndarray
    lever: np.ndarray
    lever_turns: np.ndarray

    def rotated(self, R) -> tuple[np.ndarray, np.ndarray]:
        """The rows' directions and the entries' levers in {I} at the attitude R."""
        D = np.where(self.direction_turns[:, None], self.direction @ R.T, self.direction)
        return D, np.where(self.lever_turns[:, None], self.lever @ R.T, self.lever)


@lru_cache(maxsize=32)
def _tables(layout: MassLayout) -> _Tables:
    p, elements = layout.plant, layout.elements
    names, direction, direction_turns, entries = [], [], [], []
    for name, kind, D, D_turns, terms in _groups(layout):
        first = len(names)
        names += [name] * len(D)
        direction += list(D)
        direction_turns += [D_turns] * len(D)
        for term in terms:
            lever, turns = (term[2], term[3]) if kind == "point" else (np.zeros(3), False)
            entries += [(first + r, term[0], term[1], kind == "point", lever, turns) for r in range(len(D))]
    row, body, sign, point, lever, lever_turns = (np.array(column) for column in zip(*entries))
    return _Tables(
        masses=np.array([p.M_k, layout.body_mass, *(e.mass for e in elements)]),
        offsets=np.vstack([np.zeros(3), layout.body_com, *(e.centre for e in elements)]),
        element=np.arange(2, layout.n_bodies), shaft=np.array([e.shaft for e in elements]),
        ratio=np.array([e.ratio for e in elements]), axis=p.shaft_axes[[e.shaft for e in elements]],
        J_axial=np.array([e.J_axial for e in elements]), J_transverse=np.array([e.J_transverse for e in elements]),
        wheel=np.flatnonzero([e.kind == "wheel" for e in elements]),
        names=tuple(names), no_slip=np.flatnonzero([name == "no-slip" for name in names]),
        direction=np.array(direction), direction_turns=np.array(direction_turns), row=row, body=body, sign=sign,
        point=point, lever=lever, lever_turns=lever_turns)


_NEXT, _AFTER = np.array([1, 2, 0]), np.array([2, 0, 1])


def _cross(a, b) -> np.ndarray:
    """a x b along the last axis (either may be a single vector)."""
    return a[..., _NEXT] * b[..., _AFTER] - a[..., _AFTER] * b[..., _NEXT]


def _skew(u) -> np.ndarray:
    """[u]x, so that the rows of X @ [u]x^T are u x (the rows of X)."""
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def constraint_jacobian(layout: MassLayout, R) -> np.ndarray:
    """G(R), rows x 6 n_bodies (module docstring; the rows in the order of :func:`_groups`)."""
    t = _tables(layout)
    D, L = t.rotated(R)
    d = D[t.row]
    s, point = t.sign[:, None], t.point[:, None]
    G = np.zeros((len(t.names), layout.n_bodies, 2, 3))  # per row: each body's [c', w] coefficients
    G[t.row, t.body, 0] = np.where(point, s * d, 0.0)
    G[t.row, t.body, 1] = s * np.where(point, _cross(L, d), d)  # d . (w x rho) = w . (rho x d)
    return G.reshape(len(t.names), -1)


def velocity_products(layout: MassLayout, R, v) -> np.ndarray:
    """G'(R, w) v, the velocity-product part of d/dt (G v) along the motion (module docstring)."""
    t = _tables(layout)
    D, L = t.rotated(R)
    v = np.asarray(v, dtype=float).reshape(-1, 6)
    turn = _skew(v[BODY, 3:]).T  # X @ turn: the rates of body-fixed vectors X (rows), w x X
    c, w = v[t.body, :3], v[t.body, 3:]
    s = t.sign[:, None]
    relative = s * np.where(t.point[:, None], c + _cross(w, L), w)  # each entry's share of the constrained velocity
    lever_rates = s * np.where((t.point & t.lever_turns)[:, None], _cross(w, L @ turn), 0.0)
    d = D[t.row]
    d_rates = np.where(t.direction_turns[t.row][:, None], d @ turn, 0.0)
    share = np.sum(d_rates * relative + d * lever_rates, axis=1)
    return np.bincount(t.row, weights=share, minlength=len(t.names))


def _attitude(x) -> tuple[np.ndarray, np.ndarray]:
    """R(q) (of the normalized q) and w_B = 2 vee(q* o qd) (H.51), body axes."""
    q, qd = x[2:6], x[8:12]
    return quat.to_matrix(q / np.sqrt(q @ q)), 2.0 * (q[0] * qd[1:] - qd[0] * q[1:] - _cross(q[1:], qd[1:]))


def body_velocities(layout: MassLayout, x) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(R, v, thetad, G) at the thesis state ``x`` (5.97): every body's [c', w] in {I} as v (n_bodies x 6,
    flattened), the wheel rates relative to the body solved from the no-slip rows, and G(R)."""
    x = np.asarray(x, dtype=float)
    t = _tables(layout)
    R, w_B = _attitude(x)
    w = R @ w_B
    rigid = np.empty((layout.n_bodies, 6))  # all velocities with the wheels locked to the body
    rigid[:, :3] = np.array([x[6], x[7], 0.0]) + _cross(w, t.offsets @ R.T)
    rigid[:, 3:] = w
    rigid[BALL, 3:] = np.array([-x[7], x[6], 0.0]) / layout.plant.r_k
    spin = np.zeros((layout.n_bodies, 6, 3))  # [:, :, i]: the velocities per unit wheel rate on shaft i
    spin[t.element, 3:, t.shaft] = t.ratio[:, None] * (t.axis @ R.T)
    rigid, spin = rigid.reshape(-1), spin.reshape(-1, 3)
    G = constraint_jacobian(layout, R)
    thetad = np.linalg.solve(G[t.no_slip] @ spin, -G[t.no_slip] @ rigid)
    return R, rigid + spin @ thetad, thetad, G


def _inertias(layout: MassLayout, R) -> np.ndarray:
    """Each body's inertia about its centre of mass in {I} (n_bodies x 3 x 3)."""
    t = _tables(layout)
    J = np.empty((layout.n_bodies, 3, 3))
    J[BALL] = layout.plant.J_k * np.eye(3)
    J[BODY] = R @ layout.body_inertia @ R.T
    a = t.axis @ R.T
    J[2:] = t.J_transverse[:, None, None] * np.eye(3) \
        + (t.J_axial - t.J_transverse)[:, None, None] * a[:, :, None] * a[:, None, :]
    return J


def _mass_matrix(masses, inertias) -> np.ndarray:
    """diag(m_j I, J_j) (6 n_bodies square)."""
    n = len(masses)
    M = np.zeros((n, 6, n, 6))
    j = np.arange(n)
    M[j, :3, j, :3] = masses[:, None, None] * np.eye(3)
    M[j, 3:, j, 3:] = inertias
    return M.reshape(6 * n, 6 * n)


def _layout(plant, drivetrain, layout) -> MassLayout:
    if layout is None:
        return default_layout(plant, drivetrain)
    if layout.plant is not plant:
        raise ValueError("the mass layout was made for another plant")
    return layout


def accelerations(plant: KuglePlant, x, tau=None, drivetrain: bool = False,
                  layout: MassLayout | None = None) -> np.ndarray:
    """chidd = [xdd, ydd, qdd0..qdd3] (6,) at the thesis state ``x`` (5.97) under the output-shaft torques ``tau``
    (default zero), in the convention of :meth:`KugleAnalytic.accelerations`. ``layout``: the bodies
    (default :func:`default_layout` of ``plant`` and ``drivetrain``)."""
    layout = _layout(plant, drivetrain, layout)
    if plant.B_vk or plant.B_vm or plant.B_vb:
        raise ValueError("the Newton-Euler model has no friction: the plant's B_vk, B_vm, B_vb must be zero")
    x = np.asarray(x, dtype=float)
    t = _tables(layout)
    R, v, _, G = body_velocities(layout, x)
    J = _inertias(layout, R)
    M = _mass_matrix(t.masses, J)
    w = v.reshape(-1, 6)[:, 3:]
    force = np.zeros((layout.n_bodies, 6))
    force[:, 2] = -plant.g * t.masses
    force[:, 3:] = -_cross(w, (J @ w[:, :, None])[:, :, 0])  # gyroscopic, -w x J w
    if tau is not None:
        torques = np.asarray(tau, dtype=float)[t.shaft[t.wheel], None] * (t.axis[t.wheel] @ R.T)
        force[t.element[t.wheel], 3:] += torques  # on the wheels, about a_i
        force[BODY, 3:] -= torques.sum(axis=0)  # and the reactions on the body
    n, m = M.shape[0], G.shape[0]
    A = np.zeros((n + m, n + m))
    A[:n, :n], A[:n, n:], A[n:, :n] = M, G.T, G
    rhs = np.concatenate([force.reshape(-1), -velocity_products(layout, R, v)])
    acc = np.linalg.solve(A, rhs)[:n].reshape(-1, 6)
    wd_B = R.T @ acc[BODY, 3:]
    q, qd = x[2:6], x[8:12]
    s, u = -(qd @ qd), 0.5 * wd_B  # qdd = q o [s, u] / |q|^2
    qdd = np.concatenate([[q[0] * s - q[1:] @ u], q[0] * u + s * q[1:] + _cross(q[1:], u)]) / (q @ q)
    return np.concatenate([acc[BALL, :2], qdd])


def wheel_rates(plant: KuglePlant, x) -> np.ndarray:
    """thetad (3,), the wheels' rates relative to the body [rad/s], from the no-slip rows at the state ``x``."""
    return body_velocities(default_layout(plant), x)[2]


def energy(plant: KuglePlant, x, drivetrain: bool = False, layout: MassLayout | None = None) -> float:
    """T + V of all bodies at the state ``x``, V = sum m g z of the centres of mass (z = 0 at the floor)."""
    layout = _layout(plant, drivetrain, layout)
    R, v, _, _ = body_velocities(layout, x)
    heights = plant.r_k + _tables(layout).offsets @ R[2]
    masses = _tables(layout).masses
    return float(0.5 * v @ _mass_matrix(masses, _inertias(layout, R)) @ v + plant.g * masses @ heights)
