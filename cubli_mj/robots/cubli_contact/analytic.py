"""The Cubli balancing on an edge: the one-degree-of-freedom reduction of the contact model (numpy only).

The cube stands on the edge along body axis 3 through the vertex O (Bobrow's body frame, Figs. 8, 17-19: O the
origin, the axes along the three cube edges that meet there, wheel i spinning about axis i), both vertices of that
edge, O and l e_3, on the floor. The edge stays where it is and the cube turns about it by the angle phi; wheel 3
spins about the edge, wheels 1 and 2 (perpendicular to it) are at rest and carry no torque. The constants are the
pivot model's (:class:`cubli_mj.robots.cubli.plant.CubliPlant`, Bobrow Table 1):

* the body's angular velocity is omega = phi_dot e_3, so its kinetic energy, from the kinetic energy of the pivoted
  Cubli with I_c-bar (4.86)-(4.88) (without the wheels' axial inertias) and the wheels' axial inertia I_w (4.85), is
  T = 1/2 I_bar_33 phi_dot^2 + 1/2 I_w (phi_dot + theta_dot_3)^2, with I_bar_33 = I_bar_xx (4.87) (the diagonal of
  I_c-bar is the same on every axis, by the cube's symmetry);
* the centre of mass lies on the body diagonal, r_c = |r_c| (1, 1, 1)/sqrt(3) (4.95), at the distance
  d = |r_c| sqrt(2/3) = m_bar l / (sqrt(2) m_c) from the edge (m_bar = m_s + 2 m_w (4.112), m_c (4.94)), so
  V = m_c g d cos(phi);
* the motor's torque tau_3 on the wheel (the reaction on the structure) and the wheel friction tau_f (4.123) do
  the work (tau_3 - tau_f) d theta_3.

Lagrange's equations give

    I_bar_xx phi_ddot = m_c g d sin(phi) - tau_3 + tau_f(theta_dot_3),
    I_w (phi_ddot + theta_ddot_3) = tau_3 - tau_f(theta_dot_3),

the planar form of the Cubli's (4.119)-(4.121) (Bobrow's gyrostat with omega along one body axis, where the
gyroscopic terms vanish). With Table 1: m_c g d = m_bar g l / sqrt(2) = 0.728 N m, I_bar_xx = 9.955e-3 kg m^2, so
the upright edge is unstable with the open-loop pole sqrt(m_c g d / I_bar_xx) = 8.552 rad/s (and a zero pole of
the wheel's rate).

phi = 0 is the equilibrium: the centre of mass straight above the edge. Its attitude (body -> world) puts the edge
along the world x axis and the centre of mass above it: R_edge = [y z x][u_1 u_2 e_3]^T, u_1,2 = (1, -+1, 0)/sqrt(2),
that is R_edge u_1 = y, R_edge u_2 = z (up), R_edge e_3 = x; phi turns the cube about its edge,
q(phi) = q_edge o rot(e_3, phi). Positive phi moves the centre of mass towards -y (R u_2 = cos(phi) z - sin(phi) y)
and the gravity torque about x is then +m_c g d sin(phi).

The state is x = (phi, phi_dot, theta_dot_3) (the wheel's angle theta_3 does not enter the dynamics; it is kept
alongside in the conversions), the input u = tau_3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.elementwise import atan2
from cubli_mj.integrate import rk4_step
from cubli_mj.robots.cubli.plant import CubliPlant

#: the edge's direction in the body frame (wheel 3's axis) and the body-frame unit vectors across it
E3 = np.array([0.0, 0.0, 1.0])
U1 = np.array([1.0, -1.0, 0.0]) / math.sqrt(2.0)
U2 = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
#: the edge's angle range: beyond +-45 deg a face lies on the floor
PHI_LIMIT = math.pi / 4.0


def _quaternion_of(R) -> np.ndarray:
    """The unit quaternion [w, x, y, z] of a rotation matrix (Shepperd's method: the largest of the four
    diagonal combinations first, so no division by a small number)."""
    R = np.asarray(R, dtype=float)
    t = np.trace(R)
    candidates = [t, R[0, 0], R[1, 1], R[2, 2]]
    k = int(np.argmax(candidates))
    if k == 0:
        w = 0.5 * math.sqrt(1.0 + t)
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)]
    elif k == 1:
        x = 0.5 * math.sqrt(1.0 + 2 * R[0, 0] - t)
        q = [(R[2, 1] - R[1, 2]) / (4 * x), x, (R[0, 1] + R[1, 0]) / (4 * x), (R[0, 2] + R[2, 0]) / (4 * x)]
    elif k == 2:
        y = 0.5 * math.sqrt(1.0 + 2 * R[1, 1] - t)
        q = [(R[0, 2] - R[2, 0]) / (4 * y), (R[0, 1] + R[1, 0]) / (4 * y), y, (R[1, 2] + R[2, 1]) / (4 * y)]
    else:
        z = 0.5 * math.sqrt(1.0 + 2 * R[2, 2] - t)
        q = [(R[1, 0] - R[0, 1]) / (4 * z), (R[0, 2] + R[2, 0]) / (4 * z), (R[1, 2] + R[2, 1]) / (4 * z), z]
    q = np.array(q)
    return q if q[0] >= 0 else -q


def q_edge() -> np.ndarray:
    """The attitude of the upright edge (phi = 0): R_edge = [y z x][u_1 u_2 e_3]^T (module docstring)."""
    world = np.eye(3)
    R = np.outer(world[1], U1) + np.outer(world[2], U2) + np.outer(world[0], E3)
    return _quaternion_of(R)


def q_of_phi(phi: float) -> np.ndarray:
    """q(phi) = q_edge o rot(e_3, phi): the cube turned by ``phi`` [rad] about its edge."""
    return quat.multiply(q_edge(), quat.from_axis_angle(E3, phi))


def phi_of(q) -> float:
    """phi [rad] of an attitude, from the world vertical seen in the body frame, up = R^T z (the third row of R):
    at q(phi), up = R_3(-phi) u_2 = ((cos + sin), (cos - sin), 0)/sqrt(2), so phi = atan2(up_x - up_y, up_x + up_y).
    It uses only where gravity points (what an accelerometer at rest tells), so a turn of the cube about the
    vertical does not change it; plain floats, or elementwise (``cubli_mj/elementwise.py``: a fleet's transposed
    quaternions give every run's phi)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    up_x, up_y = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x)
    return atan2(up_x - up_y, up_x + up_y)


def edge_tilt_of(q) -> float:
    """How far the edge itself is from horizontal [rad]: the angle of e_3 from the horizontal plane (zero while both
    its vertices are on the floor at the same depth)."""
    x, y = q[1], q[2]
    return math.asin(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))  # (R e_3)_z


@dataclass(frozen=True)
class EdgeModel:
    """The edge reduction's constants (module docstring) and its dynamics."""

    I_bar: float  # I_bar_xx (4.87): the inertia of the structure and wheels about the edge, without the axial I_w
    I_w: float  # wheel 3's axial inertia (4.85)
    m_c: float  # total mass (4.94)
    d: float  # distance of the centre of mass from the edge, |r_c| sqrt(2/3) (4.95)
    g: float
    tau_c: float = 0.0  # wheel friction (4.123)
    b_w: float = 0.0
    c_d: float = 0.0

    @classmethod
    def from_plant(cls, plant: CubliPlant) -> "EdgeModel":
        d = plant.m_bar * plant.l / (math.sqrt(2.0) * plant.m_c)  # = |r_c| sqrt(2/3), (4.95)
        return cls(plant.I_bar_xx, plant.I_w, plant.m_c, d, plant.g, plant.tau_c, plant.b_w, plant.c_d)

    @property
    def gravity_stiffness(self) -> float:
        """m_c g d = m_bar g l / sqrt(2) [N m/rad]: the gravity torque per radian at the upright edge."""
        return self.m_c * self.g * self.d

    @property
    def pole(self) -> float:
        """The open-loop unstable pole sqrt(m_c g d / I_bar_xx) [rad/s]."""
        return math.sqrt(self.gravity_stiffness / self.I_bar)

    def wheel_friction(self, theta_dot_3: float) -> float:
        """tau_f (4.123): sign(w) (tau_c + b_w |w| + c_d w^2)."""
        w = theta_dot_3
        return math.copysign(self.tau_c + self.b_w * abs(w) + self.c_d * w * w, w) if w else 0.0

    def accelerations(self, phi: float, phi_dot: float, theta_dot_3: float, tau_3: float) -> tuple[float, float]:
        """(phi_ddot, theta_ddot_3) of the equations of motion (module docstring)."""
        del phi_dot  # no velocity terms: the rotation is about a fixed axis
        net = tau_3 - self.wheel_friction(theta_dot_3)
        phi_ddot = (self.gravity_stiffness * math.sin(phi) - net) / self.I_bar
        return phi_ddot, net / self.I_w - phi_ddot

    def f(self, x, u) -> np.ndarray:
        """x' = f(x, u) with x = (phi, phi_dot, theta_dot_3), u = tau_3."""
        phi_ddot, theta_ddot = self.accelerations(x[0], x[1], x[2], float(np.ravel([u])[0]))
        return np.array([x[1], phi_ddot, theta_ddot])

    def linearization(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) at the upright edge (phi = 0, at rest, no friction: sin(phi) ~ phi) for x = (phi, phi_dot,
        theta_dot_3), u = tau_3: eigenvalues +-pole and 0."""
        a = self.gravity_stiffness / self.I_bar
        A = np.array([[0.0, 1.0, 0.0], [a, 0.0, 0.0], [-a, 0.0, 0.0]])
        B = np.array([[0.0], [-1.0 / self.I_bar], [1.0 / self.I_w + 1.0 / self.I_bar]])
        return A, B

    def simulate(self, x0, duration: float, dt: float = 1e-3, tau_3: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """RK4 at the step ``dt`` from ``x0`` with a constant torque: (t (N,), x (N, 3))."""
        n = int(round(duration / dt))
        x = np.empty((n + 1, 3))
        x[0] = x0
        for k in range(n):
            x[k + 1] = rk4_step(self.f, x[k], tau_3, dt)
        return dt * np.arange(n + 1), x


# --- the contact model's state on its edge (conventions.py: qpos = [x, y, z, q, theta], qvel = [v, omega, ...]) --

def contact_state(phi: float, phi_dot: float = 0.0, theta_dot_3: float = 0.0, theta_3: float = 0.0,
                  z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(qpos, qvel) of the contact model on its edge: the vertex O at (0, 0, z) (the edge along the world x axis
    from O), the attitude q(phi), the body rate phi_dot about e_3, wheel 3 at theta_3 turning at theta_dot_3
    relative to the structure, wheels 1 and 2 at rest. O lies on the edge, which does not move: its velocity is
    zero."""
    qpos = np.concatenate([[0.0, 0.0, z], q_of_phi(phi), [0.0, 0.0, theta_3]])
    qvel = np.array([0.0, 0.0, 0.0, 0.0, 0.0, phi_dot, 0.0, 0.0, theta_dot_3])
    return qpos, qvel


def edge_state(qpos, qvel) -> np.ndarray:
    """(phi, phi_dot, theta_dot_3) of a contact model state (:func:`phi_of`; the body rate about e_3; wheel 3's
    rate): the inverse of :func:`contact_state` on the edge, and its projection elsewhere."""
    return np.array([phi_of(qpos[3:7]), float(qvel[5]), float(qvel[8])])


def edge_vertex_heights(qpos, side_length: float) -> np.ndarray:
    """(N, 2) heights [m] of the edge's two vertices, O and l e_3, over a trajectory's qpos (N, 10): both below
    zero (in the floor by the contact's penetration) while the cube stands on its edge."""
    qpos = np.atleast_2d(qpos)
    x, y = qpos[:, 4], qpos[:, 5]
    far = qpos[:, 2] + side_length * (1.0 - 2.0 * (x * x + y * y))  # z of O + R l e_3
    return np.stack([qpos[:, 2], far], axis=1)


# --- the jump: rising from a face to the edge, and from the edge to the corner, by braking spinning wheels ------

#: the angle from the balance point at which the jumps start: a face on the floor (45 deg about the edge), and the
#: edge on the floor (the body diagonal acos(sqrt(2/3)) = 35.26 deg from the vertical through O)
FACE_ANGLE = math.pi / 4.0
EDGE_ANGLE = math.acos(math.sqrt(2.0 / 3.0))


@dataclass(frozen=True)
class Rise:
    """A jump as a planar swing about a fixed axis through the contact, the braked wheels acting as one equivalent
    wheel about that axis (issue 14 item 4; the derivation and the numbers are in docs/cubli-contact.md).

    ``model`` is the swing's :class:`EdgeModel`: I_bar the inertia about the axis without the braked wheels' axial
    inertias, I_w the equivalent wheel's inertia about the axis, d the distance of the centre of mass from the axis;
    the swing angle theta is measured from the balance point (the centre of mass above the axis) and starts at
    rest at ``start_angle`` on the floor. The braked wheels turn at omega each and the equivalent wheel at
    s = ``wheel_factor`` omega (its momentum I_w s is theirs along the axis), and a brake torque T on each of them is
    ``wheel_factor`` T on it.

    **Closed form.** A short brake hands the wheel's momentum about the axis to the whole cube: gravity's torque
    about the axis is finite, so over a brake of vanishing duration the angular momentum about it is conserved,
    I_w s = (I_bar + I_w) theta_dot+ (the wheel locked to the structure afterwards). The cube then rises if its
    kinetic energy lifts the centre of mass from d cos(theta_0) to d above the axis,
    1/2 (I_bar + I_w) theta_dot+^2 >= m_c g d (1 - cos theta_0), so the smallest wheel speed is

        s* = sqrt(2 m_c g d (1 - cos theta_0) (I_bar + I_w)) / I_w,   omega* = s* / wheel_factor.

    The brake's energy loss, 1/2 I_w s^2 - 1/2 (I_bar + I_w) theta_dot+^2, is the plastic collision's (a fraction
    I_bar / (I_bar + I_w) of the wheel's energy is lost in the brake)."""

    name: str
    model: EdgeModel
    start_angle: float
    wheel_factor: float

    @classmethod
    def face_to_edge(cls, plant: CubliPlant) -> "Rise":
        """From the face (both faces at the edge along e_3 are at 45 deg of its phi) onto the edge along e_3 by
        wheel 3 (its axis is parallel to the edge): :class:`EdgeModel` itself, the centre of mass at
        d = |r_c| sqrt(2/3) from the edge and d cos 45 deg = |r_c| / sqrt(3) above the floor on the face."""
        return cls("face to edge", EdgeModel.from_plant(plant), FACE_ANGLE, 1.0)

    @classmethod
    def edge_to_corner(cls, plant: CubliPlant) -> "Rise":
        """From the edge along e_3 (balanced, phi = 0) onto the vertex O: about the horizontal axis through O across
        the edge, n = -u_1 = (-e_1 + e_2)/sqrt(2) in the body frame (world -y at phi = 0; a turn about it lifts the
        vertex l e_3). n is a principal axis of I_c-bar (it is normal to the diagonal (1, 1, 1), and I_c-bar's
        off-diagonal entries are all I_bar_xy), with the moment I_bar_xx - I_bar_xy (4.87)-(4.88), and the centre of
        mass moves in the plane normal to n, so the swing stays planar. Wheels 1 and 2 turn at omega_1 = -omega,
        omega_2 = +omega: their momentum I_w (omega_1 e_1 + omega_2 e_2) = sqrt(2) I_w omega n is along n, and their
        axial inertias give I_w/2 + I_w/2 = I_w about n; so the equivalent wheel has I_w, s = sqrt(2) omega, and a
        brake torque T on each is sqrt(2) T about n (wheel 3, along the edge, does not take part). The centre of
        mass is at |r_c| (4.95) from O, on the diagonal at acos(sqrt(2/3)) = 35.26 deg from the vertical on the
        edge."""
        model = EdgeModel(plant.I_bar_xx - plant.I_bar_xy, plant.I_w, plant.m_c, plant.r_c, plant.g)
        return cls("edge to corner", model, EDGE_ANGLE, math.sqrt(2.0))

    @property
    def height_gain(self) -> float:
        """Delta h = d (1 - cos theta_0) [m]: how far the centre of mass rises."""
        return self.model.d * (1.0 - math.cos(self.start_angle))

    @property
    def rate_after_brake(self) -> float:
        """theta_dot+ [rad/s] the rise needs right after an impulsive brake: sqrt(2 m_c g Delta h / (I_bar + I_w))."""
        m = self.model
        return math.sqrt(2.0 * m.m_c * m.g * self.height_gain / (m.I_bar + m.I_w))

    @property
    def closed_form_speed(self) -> float:
        """omega* [rad/s], each braked wheel's smallest speed that rises (class docstring)."""
        m = self.model
        return (m.I_bar + m.I_w) * self.rate_after_brake / m.I_w / self.wheel_factor

    def wheel_inertia_for(self, speed: float) -> float:
        """The wheel inertia I_w [kg m^2] whose omega* is ``speed`` (the other constants kept): the positive root of
        (k I_w omega)^2 = 2 m_c g Delta h (I_bar + I_w)."""
        m = self.model
        a, e = (self.wheel_factor * speed) ** 2, 2.0 * m.m_c * m.g * self.height_gain
        return (e + math.sqrt(e * e + 4.0 * a * e * m.I_bar)) / (2.0 * a)

    @property
    def gravity_torque_at_start(self) -> float:
        """m_c g d sin(theta_0) [N m]: what holds the cube on the floor, and what a brake of finite duration works
        against while it hands the momentum over (each millisecond of it costs this x 1 ms of momentum)."""
        m = self.model
        return m.m_c * m.g * m.d * math.sin(self.start_angle)

    def _swing(self, speed: float, brake, dt: float, duration: float):
        """(t, theta, theta_dot, s, tau) after each RK4 step of :meth:`swing` (tau: the brakes' torque on the
        equivalent wheel, at the step's start)."""
        m, k, theta0 = self.model, self.wheel_factor, self.start_angle
        stiffness = m.gravity_stiffness

        def f(x, t):
            theta, theta_dot, s = x
            tau = k * brake.torque(brake.engagement(0.0, 1.0, t), s / k)  # on the equivalent wheel
            theta_ddot = (stiffness * math.sin(theta) - tau) / m.I_bar
            if theta >= theta0 and theta_ddot >= 0.0 and theta_dot >= 0.0:
                theta_ddot = 0.0  # on the floor: the floor takes the push, the structure stays
            return np.array([theta_dot, theta_ddot, tau / m.I_w - theta_ddot]), tau

        x, t = np.array([theta0, 0.0, -k * speed]), 0.0
        for _ in range(int(round(duration / dt))):
            k1, tau = f(x, t)
            k2 = f(x + 0.5 * dt * k1, t + 0.5 * dt)[0]
            k3 = f(x + 0.5 * dt * k2, t + 0.5 * dt)[0]
            k4 = f(x + dt * k3, t + dt)[0]
            x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            x[0] = min(x[0], theta0)
            t += dt
            yield t, float(x[0]), float(x[1]), float(x[2]), tau

    def swing(self, speed: float, brake, dt: float = 1e-4, duration: float = 1.0):
        """The swing after the brakes are applied at t = 0 to wheels at ``speed`` [rad/s] (towards the rise), the
        cube at rest at the start angle: RK4 at ``dt`` of (theta, theta_dot, s) with the floor holding the cube
        while the net torque presses it down (theta stays at theta_0, the wheel alone decelerates) and the brake
        law of ``brake`` (:class:`~cubli_mj.robots.cubli_contact.plant.BrakeSettings`) on each braked wheel.
        Returns the smallest angle reached [rad] (below zero: it went over the balance point) and the time [s]."""
        lowest, t_low = self.start_angle, 0.0
        for t, theta, theta_dot, _, _ in self._swing(speed, brake, dt, duration):
            if theta < lowest:
                lowest, t_low = theta, t
            if theta < 0.0 or (theta_dot > 0.0 and theta > lowest):
                break  # over the top, or falling back
        return lowest, t_low

    def transfer_centroid(self, speed: float, brake, dt: float = 1e-5, left: float = 0.01) -> float:
        """t_bar [s]: the centroid in time of the brakes' torque on the structure while they hand the momentum over
        (until the slip is down to ``left`` of its start), integral(t tau) / integral(tau).

        To first order in the brake's duration the structure then moves as after an impulsive brake delayed by
        t_bar, and gravity's torque G = m_c g d sin(theta_0) has taken G t_bar of the momentum meanwhile, so the
        smallest speed that rises is omega* + G t_bar / (k I_w) (k the wheel factor): :meth:`finite_brake_speed`."""
        first, moment, total = None, 0.0, 0.0
        for t, _, _, s, tau in self._swing(speed, brake, dt, 1.0):
            first = s if first is None else first
            moment += (t - 0.5 * dt) * tau * dt
            total += tau * dt
            if abs(s) < left * abs(first):
                break
        return moment / total

    def finite_brake_speed(self, brake) -> float:
        """omega* + G t_bar / (k I_w) [rad/s]: the closed form corrected to first order for the brake's duration
        (:meth:`transfer_centroid`, at the corrected speed: one fixed-point step from omega*)."""
        m, k = self.model, self.wheel_factor
        speed = self.closed_form_speed
        for _ in range(2):
            speed = self.closed_form_speed + self.gravity_torque_at_start * self.transfer_centroid(speed, brake) / (
                k * m.I_w)
        return speed

    def smallest_speed(self, brake, lo: float, hi: float, tol: float = 0.01, dt: float = 1e-4) -> float:
        """The smallest wheel speed [rad/s] in [lo, hi] whose :meth:`swing` goes over the balance point, by
        bisection to ``tol``."""
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            if self.swing(mid, brake, dt)[0] < 0.0:
                hi = mid
            else:
                lo = mid
        return hi
