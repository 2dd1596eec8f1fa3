"""The Cubli on a floor (``cubli-contact``) as the shared machinery sees it: the pivot model's cube as a free body
whose vertex rests on a floor with friction (``builder.py``), run by the Cubli's own controllers and estimator
through the boundary conversion of ``conventions.py`` (the controllers read the pivot model's layout).

The state layout (qpos, qvel, ctrl) is documented in ``conventions.py`` (and the README).
"""

from __future__ import annotations

import numpy as np

from cubli_mj.params import ParamError, Params
from cubli_mj.robots.cubli import conventions as pivot_conventions
from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.robots.cubli.robot import CubliSpec, PivotFriction
from cubli_mj.robots.cubli_contact import builder, conventions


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
    tilt_meaning = "from upright about the horizontal axis e_u of (4.139), at rest on the vertex"

    def _controllers(self):
        import cubli_mj.controllers.cubli as controllers

        return controllers

    def make_controller(self, name: str, params: Params):
        return conventions.OnPivotState(super().make_controller(name, params))

    def make_estimator(self, name: str, params: Params):
        return conventions.EstimatorOnContactState(super().make_estimator(name, params))

    def contact_model(self, params: Params):
        """The compiled model of ``params`` (once per parameter set): what the starts are solved on."""
        return params.derived(("cubli-contact model",), lambda p: builder.compile_model(p))

    def initial_state(self, params: Params, tilt_deg: float, rng: np.random.Generator):
        """At rest tilted as the pivot model's start, its vertex O at the world origin, as deep in the floor as the
        contact's load at that start makes it (:func:`builder.rest_height`); deterministic."""
        qpos, qvel = conventions.contact_state(*pivot_conventions.initial_state(tilt_deg))
        qpos[2] = builder.rest_height(self.contact_model(params), qpos, qvel)
        return qpos, qvel

    def tilt_rad(self, qpos) -> float:
        return conventions.tilt_of(qpos)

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
        position = trajectory.qpos[:, :3]
        slip = np.hypot(position[:, 0] - position[0, 0], position[:, 1] - position[0, 1])
        details.update({
            "max_vertex_slip_m": float(slip.max()) if len(slip) else 0.0,
            "max_vertex_lift_m": float((position[:, 2] - position[0, 2]).max()) if len(slip) else 0.0,
            "floor_friction": params.contact.floor_friction,
        })
        return details

    def log_series(self, params: Params, trajectory) -> dict:
        series = super().log_series(params, _PivotView(trajectory))
        p = trajectory.qpos[:, :3]
        series["vertex position [mm]"] = {name: 1e3 * (p[:, k] - p[0, k]) for k, name in enumerate("xyz")}
        return series

    def urdf_xml(self, params: Params) -> str:
        raise ParamError("the cubli-contact model has no URDF export (its floor contact has no URDF form); the pivot "
                         "model's URDF is `cubli-mj build cubli --format urdf`")


ROBOT = CubliContactSpec()
