"""The Cubli on a floor (``cubli-contact``) as the shared machinery sees it: the pivot model's cube as a free body
whose vertex rests on a floor with friction (``builder.py``), run by the Cubli's own controllers and estimator
through the boundary conversion of ``conventions.py`` (the controllers read the pivot model's layout).

A run starts on the vertex O (``[contact] stance = "vertex"``, the pivot model's start) or on the edge along body
axis 3 (``stance = "edge"``: the edge reduction of ``analytic.py``, its tilt the angle phi about the edge). The edge
controllers (:data:`EDGE_CONTROLLERS`, ``controllers/cubli/edge.py``) select the edge themselves
(:meth:`CubliContactSpec.params_for_controller`), so ``cubli-mj simulate cubli-contact --controller edge-lqr`` starts
on the edge; ``--controller none --set contact.stance=edge`` shows the open-loop fall from it. The jump-up
(``controllers/cubli/jump.py``) starts lying on a face at that edge (``stance = "face"``) and rises onto the edge and
then the vertex by braking its wheels: its runs get the wheel brakes (``brakes.py``, ``[brake]``), whose torques the
trajectory records (``qfrc_applied``), and the floor's contact forces in their logs.

The state layout (qpos, qvel, ctrl) is documented in ``conventions.py`` (and the README).
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj.controllers.cubli.edge import EdgeLQR
from cubli_mj.controllers.cubli.jump import JumpUp, UprightNearest
from cubli_mj.mujoco_runs import contacts_along
from cubli_mj.params import ParamError, Params
from cubli_mj.robots.cubli import conventions as pivot_conventions
from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.robots.cubli.robot import CubliSpec, PivotFriction
from cubli_mj.robots.cubli_contact import analytic, builder, conventions
from cubli_mj.robots.cubli_contact.brakes import WheelBrakes
from cubli_mj.robots.cubli_contact.plant import BrakeSettings

#: the controllers that balance on the edge (``controllers/cubli/edge.py``); they start the cube on its edge
EDGE_CONTROLLERS = ("edge-lqr",)
#: the controllers that jump up from a face (``controllers/cubli/jump.py``); they start lying on a face
JUMP_CONTROLLERS = ("jump-up",)
#: a jump-up run has fallen when its body diagonal is this far from the vertical [deg]: lying on the start's face
#: it is 54.7 deg (acos(1/sqrt(3))), on a face away from O 125.3 deg
JUMP_DIVERGENCE_TILT_DEG = 90.0


class _PivotView:
    """A trajectory seen in the pivot model's layout (the Cubli's summaries and plots read that)."""

    def __init__(self, trajectory):
        self.t, self.ctrl = trajectory.t, trajectory.ctrl
        self.qpos = trajectory.qpos[:, conventions.POSITION:]
        self.qvel = trajectory.qvel[:, conventions.POSITION:]


class FreeJointPivotFriction:
    """The pivot's viscous friction b about the vertical (``cubli.robot.PivotFriction``) on the free joint's
    rotational degrees of freedom: on the floor it is the corner's friction about the contact normal, which the
    contact itself (condim 3) leaves out."""

    def __init__(self, plant: CubliPlant):
        self.friction = PivotFriction(plant)

    def __call__(self, qpos, qvel, qfrc) -> None:
        self.friction(qpos[3:7], qvel[3:6], qfrc[3:6])


class CubliContactSpec(CubliSpec):
    name = "cubli-contact"
    title = ("the Cubli on a floor: Bobrow's cube as a free body with a box collision geometry on a plane with "
             "friction, balancing on its vertex")
    package = "cubli_mj.robots.cubli_contact"
    formats = ("mjcf",)
    qpos_labels, qvel_labels, ctrl_labels = conventions.QPOS_LABELS, conventions.QVEL_LABELS, conventions.CTRL_LABELS
    attitude_is_pivot_ball = False
    estimated_velocities = ("body rates", "rad/s", slice(3, 6))
    tilt_meaning = ("from upright about the horizontal axis e_u of (4.139), at rest on the vertex; on the edge "
                    "(contact.stance = edge, which edge-lqr selects) the angle phi about the edge from its upright; "
                    "on a face (contact.stance = face, which jump-up selects) 0 only")
    controller_start_tilt_deg = {"edge-lqr": 5.0, "jump-up": 0.0}

    @property
    def controllers(self) -> tuple[str, ...]:
        """The Cubli's controllers, then the edge and the jump controllers (``none`` stays last)."""
        names = super().controllers
        return (*names[:-1], *EDGE_CONTROLLERS, *JUMP_CONTROLLERS, names[-1])

    def params_for_controller(self, controller: str, params: Params) -> Params:
        """An edge controller's run stands on the edge: ``contact.stance = edge``; a jump-up's lies on a face,
        ``contact.stance = face``, and falls only beyond ``simulation.divergence_tilt_deg = 90`` (the face is at
        54.7 deg); both recorded as overrides."""
        if controller in EDGE_CONTROLLERS and params.contact.stance != "edge":
            return params.with_overrides({"contact.stance": "edge"}, ("contact.stance=edge",))
        if controller in JUMP_CONTROLLERS:
            changes = {}
            if params.contact.stance != "face":
                changes["contact.stance"] = "face"
            if params.simulation.divergence_tilt_deg < JUMP_DIVERGENCE_TILT_DEG:
                changes["simulation.divergence_tilt_deg"] = JUMP_DIVERGENCE_TILT_DEG
            if changes:
                return params.with_overrides(changes, tuple(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                                            for k, v in changes.items()))
        return params

    def _controllers(self):
        import cubli_mj.controllers.cubli as controllers

        return controllers

    def make_controller(self, name: str, params: Params):
        if name in EDGE_CONTROLLERS:
            if params.contact.stance != "edge":
                raise ParamError(f"controller {name!r} balances the cube on its edge: it needs contact.stance = edge "
                                 "(cubli_mj.make and the CLI set it; a fleet or a controller built by hand must)")
            return conventions.OnPivotState(EdgeLQR(analytic.EdgeModel.from_plant(CubliPlant.from_params(params))))
        if name in JUMP_CONTROLLERS:
            return conventions.OnPivotState(self.make_jump_up(params))
        return conventions.OnPivotState(super().make_controller(name, params))

    def make_jump_up(self, params: Params) -> JumpUp:
        """The jump-up (``controllers/cubli/jump.py``) of ``params``: its brake speeds ``[controller]
        jump_speed_margin`` x the closed form's (:class:`analytic.Rise`), edge-lqr on the edge and nonlinear (6.28)
        on the corner."""
        from cubli_mj.controllers.cubli import make_gains
        from cubli_mj.controllers.cubli.quaternion_regulator import QuaternionRegulator

        if params.contact.stance != "face":
            raise ParamError("controller 'jump-up' starts lying on a face: it needs contact.stance = face "
                             "(cubli_mj.make and the CLI set it; a controller built by hand must)")
        c = params.controller
        if not c.jump_speed_margin >= 1.0:
            raise ParamError(f"{params.source}: [controller] jump_speed_margin = {c.jump_speed_margin:g}: must be >= 1 "
                             "(below the closed form's speed the cube cannot rise)")
        plant = CubliPlant.from_params(params)
        reference = UprightNearest()
        vertex = QuaternionRegulator("nonlinear", plant, make_gains(params, "velocity"), reference, "velocity")
        edge_speed = c.jump_speed_margin * analytic.Rise.face_to_edge(plant).closed_form_speed
        corner_speed = c.jump_speed_margin * analytic.Rise.edge_to_corner(plant).closed_form_speed
        limit = params.motor.no_load_speed
        for what, speed in (("face to edge", edge_speed), ("edge to corner", corner_speed)):
            if speed >= limit:
                raise ParamError(f"{params.source}: the jump {what} needs wheels at {speed:.4g} rad/s "
                                 f"(controller.jump_speed_margin x the closed form's), at or above the motor's "
                                 f"no-load speed motor.no_load_speed = {limit:g} rad/s: this Cubli cannot jump")
        return JumpUp(EdgeLQR(analytic.EdgeModel.from_plant(plant)), vertex, reference, edge_speed, corner_speed,
                      math.radians(c.jump_catch_deg), params.motor.torque_limit,
                      min(c.jump_corner_spin_torque, params.motor.torque_limit), c.jump_edge_balance_s)

    def make_simulation(self, params: Params, controller, estimator: str = "none", seed: int = 0, model=None):
        """The Cubli's simulation; for a controller that brakes (an attribute ``brake``, the jump-up) with the wheel
        brakes of ``[brake]`` at every dynamics evaluation, their torques recorded as ``qfrc_applied``."""
        sim = super().make_simulation(params, controller, estimator, seed, model)
        if getattr(controller, "brake", None) is not None:
            if sim.constraint is not None:
                raise ParamError(f"the {self.name}'s model has a constraint of its own; the brakes need its place")
            sim.constraint = WheelBrakes(BrakeSettings.from_params(params), sim.model, controller)
        return sim

    def make_estimator(self, name: str, params: Params):
        return conventions.EstimatorOnContactState(super().make_estimator(name, params))

    def contact_model(self, params: Params):
        """The compiled model of ``params`` (once per parameter set): what the starts are solved on."""
        return params.derived(("cubli-contact model",), lambda p: builder.compile_model(p))

    def initial_state(self, params: Params, tilt_deg: float, rng: np.random.Generator):
        """At rest tilted as the pivot model's start, its vertex O at the world origin, as deep in the floor as the
        contact's load at that start makes it (:func:`builder.rest_height`); deterministic. On the edge
        (``contact.stance = edge``): at rest turned by phi = ``tilt_deg`` about the edge (``analytic.contact_state``:
        the edge along the world x axis from O at the origin), at its rest depth. On a face (``stance = face``): at
        rest lying on the face at phi = +45 deg of that edge, at its rest depth."""
        if params.contact.stance == "face":
            if tilt_deg != 0.0:
                raise ParamError(f"--tilt {tilt_deg:g}: lying on a face (contact.stance = face) the start is flat; "
                                 "allowed: 0")
            qpos, qvel = analytic.contact_state(analytic.FACE_ANGLE)
        elif params.contact.stance == "edge":
            if not abs(tilt_deg) < math.degrees(analytic.PHI_LIMIT):
                raise ParamError(f"--tilt {tilt_deg:g}: on the edge the start phi must lie within +-45 deg (beyond, "
                                 "a face is on the floor)")
            qpos, qvel = analytic.contact_state(math.radians(tilt_deg))
        else:
            qpos, qvel = conventions.contact_state(*pivot_conventions.initial_state(tilt_deg))
        qpos[2] = builder.rest_height(self.contact_model(params), qpos, qvel)
        return qpos, qvel

    def tilt_rad(self, qpos) -> float:
        return conventions.tilt_of(qpos)

    def tilt_function(self, params: Params):
        """On the vertex the body diagonal's tilt (as the pivot model's); on the edge |phi| (``analytic.phi_of``),
        so that a run on the edge has fallen (onto a face) at 45 deg."""
        if params.contact.stance == "edge":
            return lambda qpos: abs(analytic.phi_of(qpos[3:7]))  # elementwise: abs of a float or of an array
        return self.tilt_rad

    def body_quaternion(self, qpos) -> np.ndarray:
        return np.asarray(qpos[3:7], dtype=float)

    def turn_about_vertical(self, qpos, turn) -> np.ndarray:
        """The cube turned about the vertical through its vertex (which stays where it is)."""
        from cubli_mj import quaternion as quat

        out = np.array(qpos, dtype=float)
        out[3:7] = quat.multiply(turn, out[3:7])
        return out

    def passive_forces(self, params: Params):
        plant = CubliPlant.from_params(params)
        return FreeJointPivotFriction(plant) if plant.b else None

    def summary_details(self, params: Params, trajectory) -> dict:
        details = super().summary_details(params, _PivotView(trajectory))
        details.update({"floor_friction": params.contact.floor_friction, "stance": params.contact.stance})
        if params.contact.stance == "edge" and len(trajectory.t):
            details["final_phi_deg"] = math.degrees(analytic.phi_of(trajectory.qpos[-1, 3:7]))
        return details

    def summary_maxima(self, params: Params, trajectory, qpos0) -> dict[str, float]:
        """How far the vertex O slid and rose from its start, and on the edge how high its higher vertex went."""
        if not len(trajectory.t):
            return {}
        position = trajectory.qpos[:, :3]
        out = {
            "max_vertex_slip_m": float(np.hypot(position[:, 0] - qpos0[0], position[:, 1] - qpos0[1]).max()),
            "max_vertex_lift_m": float((position[:, 2] - qpos0[2]).max()),
        }
        if params.contact.stance == "edge":
            heights = analytic.edge_vertex_heights(trajectory.qpos, params.structure.side_length)
            out["max_edge_vertex_height_m"] = float(heights.max())
        return out

    def log_series(self, params: Params, trajectory) -> dict:
        series = super().log_series(params, _PivotView(trajectory))
        p = trajectory.qpos[:, :3]
        series["vertex position [mm]"] = {name: 1e3 * (p[:, k] - p[0, k]) for k, name in enumerate("xyz")}
        if params.contact.stance == "edge":
            # on the edge the run's tilt is |phi| (tilt_function), not the body diagonal's; q_e is relative to the
            # vertex's q_u, which an edge run does not regulate to
            q = trajectory.qpos[:, 3:7].T
            phi = np.degrees(analytic.phi_of(q))
            series["tilt [deg]"] = {"tilt": np.abs(phi)}
            series.pop("q_e (vector part)", None)
            series["phi about the edge [deg]"] = {"phi": phi}
            series["edge vertex heights [um]"] = dict(zip(("O", "l e_3"), 1e6 * analytic.edge_vertex_heights(
                trajectory.qpos, params.structure.side_length).T))
        if params.contact.stance == "face":  # the jump-up: phi shows the rise onto the edge (it stays 0 on O)
            series.pop("q_e (vector part)", None)  # its vertex law's reference is not q_u (jump.UprightNearest)
            series["phi about the edge [deg]"] = {"phi": np.degrees(analytic.phi_of(trajectory.qpos[:, 3:7].T))}
        if trajectory.qfrc_applied is not None:  # a braking run: the brakes' torques and the floor's forces
            first = conventions.QVEL_LABELS.index("omega_1")  # the wheels' degrees of freedom, omega_1..3
            series["brake torques [N m]"] = {f"brake {k + 1}": trajectory.qfrc_applied[:, first + k] for k in range(3)}
            contacts = contacts_along(self.contact_model(params), trajectory.qpos, trajectory.qvel, trajectory.ctrl,
                                      trajectory.qfrc_applied)
            series["floor contact force [N]"] = {"normal": contacts.normal, "tangential": contacts.tangential}
        return series

    def urdf_xml(self, params: Params) -> str:
        raise ParamError("the cubli-contact model has no URDF export (its floor contact has no URDF form); the pivot "
                         "model's URDF is `cubli-mj build cubli --format urdf`")


ROBOT = CubliContactSpec()
