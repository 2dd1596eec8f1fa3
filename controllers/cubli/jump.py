"""The jump-up of the Cubli on a floor (issue 14, item 5): from a face onto the edge, then onto the corner, by
spinning reaction wheels up and braking them (docs/cubli-contact.md derives the speeds), as a small state machine:

=================  ============================================================================================
``spin-up edge``   lying on a face: wheel 3 (its axis along the edge the cube will stand on) spun up at the
                   motor's limit, away from the side the cube lies on, to ``margin`` x the closed form's speed
``brake edge``     brake 3 applied (motors off): the wheel's momentum about the edge lifts the cube onto it
``balance edge``   within ``catch`` of the upright edge: brake 3 released, ``edge-lqr`` balances
                   (``controllers/cubli/edge.py``)
``spin-up corner`` after ``edge_balance_s`` on the edge: wheels 1 and 2 spun up in opposite senses (their momentum
                   along the horizontal axis across the edge through the vertex O) to ``margin`` x their speed,
                   ``edge-lqr`` still on wheel 3
``brake corner``   brakes 1 and 2 applied: the momentum lifts the far vertex l e_3, the cube turns about O onto
                   it; ``edge-lqr`` keeps wheel 3 balancing across (the turn is about u_1, which leaves phi at 0)
``balance corner`` within ``catch`` of the upright vertex: brakes released, ``nonlinear`` (Bobrow's (6.28))
                   balances on O, its reference the upright attitude nearest the cube's (its heading kept)
=================  ============================================================================================

It reads the pivot model's layout as every Cubli controller does (``qpos = [q_w, q_x, q_y, q_z, theta_1..3]``,
``qvel = [omega_x, omega_y, omega_z, omega_1..3]``) and returns the motor torques; its brake commands are the
attribute ``brake`` (three numbers in [0, 1], set at each tick), which the robot's wheel brakes read
(``cubli_mj/robots/cubli_contact/brakes.py``). ``phase`` names the current phase and ``phase_times`` the time each
began. MuJoCo-free, plain floats (numpy once, at the hand-over to the vertex law).
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.controllers.cubli.edge import EdgeLQR
from cubli_mj.robots.cubli.conventions import DIAGONAL, tilt_of
from cubli_mj.robots.cubli_contact.analytic import phi_of

PHASES = ("spin-up edge", "brake edge", "balance edge", "spin-up corner", "brake corner", "balance corner")


class UprightNearest:
    """The attitude reference of the vertex law: the upright attitude (the diagonal vertical) nearest a given one,
    set when the law takes over (omega_r = omega_r_dot = 0)."""

    def __init__(self):
        self._value = ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def set_from(self, q) -> None:
        """q_r = rot(a, alpha) o q: the smallest turn (about a horizontal world axis) that puts the body diagonal
        d = (1, 1, 1)/sqrt(3) of the attitude q straight up, so the heading about the vertical stays q's (once, at
        the hand-over: numpy is fine here)."""
        c = quat.rotate(q, DIAGONAL)  # the diagonal in the world frame
        axis = np.cross(c, [0.0, 0.0, 1.0])
        alpha = math.acos(max(-1.0, min(1.0, float(c[2]))))
        turn = quat.from_axis_angle(axis, alpha) if np.linalg.norm(axis) > 0.0 else np.array([1.0, 0.0, 0.0, 0.0])
        r = quat.multiply(turn, np.asarray(q, dtype=float))
        self._value = (tuple(float(v) for v in r), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def __call__(self, t: float):
        return self._value


class JumpUp:
    """The state machine of the module docstring.

    ``edge`` balances on the edge (:class:`EdgeLQR`), ``vertex`` on the corner (a
    :class:`~cubli_mj.controllers.cubli.quaternion_regulator.QuaternionRegulator` whose reference is ``reference``,
    an :class:`UprightNearest`); ``edge_speed`` and ``corner_speed`` [rad/s] are the wheel speeds to brake from
    (margin x the closed form's, ``Rise.closed_form_speed``); ``catch`` [rad] the hand-over angle; ``torque`` the
    spin-up torque of wheel 3 and ``corner_torque`` of wheels 1 and 2 [N m]; ``edge_balance_s`` [s] the time on the
    edge before the spin-up for the corner."""

    elementwise = False

    def __init__(self, edge: EdgeLQR, vertex, reference: UprightNearest, edge_speed: float, corner_speed: float,
                 catch: float, torque: float, corner_torque: float, edge_balance_s: float):
        self.name = "jump-up"
        self.edge, self.vertex, self.reference = edge, vertex, reference
        self.edge_speed, self.corner_speed = edge_speed, corner_speed
        self.catch, self.torque, self.corner_torque = catch, torque, corner_torque
        self.edge_balance_s = edge_balance_s
        self.gains = edge.gains
        self.brake = [0.0, 0.0, 0.0]
        self._tau = [0.0, 0.0, 0.0]
        self.reset()

    def reset(self) -> None:
        self.edge.reset()
        self.vertex.reset()
        self.brake[:] = [0.0, 0.0, 0.0]
        self._tau[:] = [0.0, 0.0, 0.0]
        self.phase = PHASES[0]
        self.phase_times: dict[str, float] = {}
        self._sense = 0.0  # the sense of wheel 3's spin-up: away from the side the cube lies on

    def _enter(self, phase: str, t: float) -> None:
        self.phase = phase
        self.phase_times[phase] = t

    def __call__(self, t, qpos, qvel):
        tau, brake = self._tau, self.brake
        phase = self.phase
        if not self.phase_times:
            self.phase_times[phase] = t
            # on the face at phi = +-45 deg; the rise needs the momentum towards phi = 0, so wheel 3 turns the
            # other way (the rise at phi > 0 has phi_dot < 0, from theta_dot_3 < 0)
            self._sense = -1.0 if phi_of(qpos) > 0.0 else 1.0
        if phase == "spin-up edge":
            tau[0], tau[1], tau[2] = 0.0, 0.0, self._sense * self.torque
            if abs(qvel[5]) >= self.edge_speed:
                tau[2] = 0.0
                brake[2] = 1.0
                self._enter("brake edge", t)
        elif phase == "brake edge":
            if abs(phi_of(qpos)) < self.catch:
                brake[2] = 0.0
                self._enter("balance edge", t)
                return self._on_edge(t, qpos, qvel)
        elif phase == "balance edge":
            self._on_edge(t, qpos, qvel)
            if t - self.phase_times["balance edge"] >= self.edge_balance_s:
                self._enter("spin-up corner", t)
        elif phase == "spin-up corner":
            self._on_edge(t, qpos, qvel)
            # about -u_1 = (-e_1 + e_2)/sqrt(2): omega_1 = -omega, omega_2 = +omega (their reaction presses l e_3 down)
            tau[0], tau[1] = -self.corner_torque, self.corner_torque
            if -qvel[3] >= self.corner_speed and qvel[4] >= self.corner_speed:
                tau[0] = tau[1] = 0.0
                brake[0] = brake[1] = 1.0
                self._enter("brake corner", t)
        elif phase == "brake corner":
            self._on_edge(t, qpos, qvel)
            if tilt_of(qpos) < self.catch:
                brake[0] = brake[1] = 0.0
                self.reference.set_from(qpos[:4])
                self._enter("balance corner", t)
                return self._on_vertex(t, qpos, qvel)
        else:
            self._on_vertex(t, qpos, qvel)
        return tau

    def _on_edge(self, t, qpos, qvel):
        self._tau[2] = self.edge(t, qpos, qvel)[2]
        return self._tau

    def _on_vertex(self, t, qpos, qvel):
        self._tau[:] = self.vertex(t, qpos, qvel)
        return self._tau
