"""What every robot tells the shared machinery (the run path, the CLI, the logs): facts and a few hooks.

A robot is a folder ``cubli_mj/robots/<robot>/`` with the same file names in every robot (``plant.py`` the
parameter schema and physical constants, ``conventions.py`` the state layout and conversions, ``builder.py`` the
MJCF, ``urdf.py`` the URDF, ``analytic.py`` the analytic model, ``crosscheck.py``, ``experiments``), its controllers
and their factory in ``controllers/<robot>/`` (installed as ``cubli_mj.controllers.<robot>``), and one
:class:`RobotSpec` instance named ``ROBOT`` in its ``robot.py``, registered in ``cubli_mj.robots.ROBOTS``.

A spec is mostly facts (class attributes); the hooks a robot must give are :meth:`RobotSpec.initial_state`,
:meth:`RobotSpec.tilt_rad`, :meth:`RobotSpec.summary_details` and :meth:`RobotSpec.log_series`. Everything else
has a default that reads the robot's modules by their conventional names.
"""

from __future__ import annotations

import abc
import importlib
import math
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from cubli_mj.params import ParamError, Params
from cubli_mj.simulation import MotorLimits, Simulation

#: the joint-space layout of a body on a ball joint carrying three wheels on hinges (Cubli, pendulum)
PIVOT_AND_THREE_WHEELS = {
    "qpos_labels": ("q_w", "q_x", "q_y", "q_z", "theta_1", "theta_2", "theta_3"),
    "qvel_labels": ("omega_x", "omega_y", "omega_z", "omega_1", "omega_2", "omega_3"),
    "ctrl_labels": ("tau_1", "tau_2", "tau_3"),
}


class RobotSpec(abc.ABC):
    """A robot as the shared machinery sees it. Subclasses set the facts and implement the four hooks."""

    #: the robot's name on the command line and in ``cubli_mj.make``
    name: str = ""
    #: one line for ``--help`` and ``cubli_mj.list_robots()``: what it is and its seed
    title: str = ""
    #: the robot's sub-package, e.g. "cubli_mj.robots.cubli"
    package: str = ""
    #: the model formats ``cubli-mj build`` writes for it (models/generated/<robot>.xml, .urdf)
    formats: tuple[str, ...] = ("mjcf", "urdf")
    default_duration_s: float = 5.0
    #: initial tilt of a run when none is given [deg], and what a tilt means for this robot (for ``--help``)
    default_tilt_deg: float = 10.0
    tilt_meaning: str = ""
    #: ``--tilt`` must lie strictly within +-this [deg]: beyond it the start wraps round to a smaller tilt (Euler
    #: angles: pitch in (-90, 90) deg; a rotation about one axis: (-180, 180) deg)
    tilt_range_deg: float = 90.0
    #: controllers that cannot recover from ``default_tilt_deg``: the start [deg] each needs instead
    controller_start_tilt_deg: Mapping[str, float] = {}
    #: joint-space layout, documented in ``conventions.py``
    qpos_labels: tuple[str, ...] = ()
    qvel_labels: tuple[str, ...] = ()
    ctrl_labels: tuple[str, ...] = ()
    #: the body that pushes act on when they name none (the balancing body)
    main_body: str = ""
    #: whether the balancing body's attitude is a ball joint at qpos[0:4] (qvel[0:3]), which a sensor offset
    #: (cubli_mj.disturbances.SensorOffset) rotates
    attitude_is_pivot_ball: bool = False
    #: the velocities the logs show beside their estimates: (what, unit, slice of qvel)
    estimated_velocities: tuple = ("body rates", "rad/s", slice(0, 3))

    # --- the controllers and estimators (controllers/<robot>/__init__.py) ------------------------------------

    def _controllers(self):
        return importlib.import_module(f"cubli_mj.controllers.{self.name}")

    @property
    def controllers(self) -> tuple[str, ...]:
        """The controller names of ``controllers/<robot>/``; the first is the default."""
        return tuple(self._controllers().CONTROLLERS)

    @property
    def estimators(self) -> tuple[str, ...]:
        """The estimator names (besides "none")."""
        return tuple(self._controllers().ESTIMATORS)

    def check_controller(self, name: str) -> None:
        """ParamError (one line) unless ``name`` is one of this robot's controllers."""
        if name not in self.controllers:
            raise ParamError(f"unknown controller {name!r} for the {self.name}; allowed: {', '.join(self.controllers)}")

    def check_estimator(self, name: str) -> None:
        """ParamError (one line) unless ``name`` is one of this robot's estimators."""
        if name not in self.estimators:
            if not self.estimators:
                raise ParamError(f"the {self.name} has no estimator (--estimator none)")
            raise ParamError(f"unknown estimator {name!r} for the {self.name}; allowed: "
                             f"{', '.join(self.estimators)}, none")

    def make_controller(self, name: str, params: Params):
        """The shipped controller ``name``, built from ``params``; it reads this robot's (qpos, qvel)."""
        self.check_controller(name)
        return self._controllers().make_controller(name, params)

    def make_estimator(self, name: str, params: Params):
        """The estimator ``name``: ``reset(held_reading, qpos0)`` and ``(t, reading, applied_torque) -> (qpos, qvel)``
        (see :meth:`cubli_mj.simulation.Simulation.set_estimation`)."""
        self.check_estimator(name)
        return self._controllers().make_estimator(name, params)

    def params_for_controller(self, controller: str, params: Params) -> Params:
        """The parameter set a run of the controller ``controller`` uses: ``params`` itself, unless the controller
        needs a setting of its own (the Cubli on a floor's edge controller starts the cube on its edge)."""
        return params

    def start_tilt_deg(self, controller: str) -> float:
        """The initial tilt of a run of ``controller`` when none is given [deg]."""
        return self.controller_start_tilt_deg.get(controller, self.default_tilt_deg)

    # --- parameters, plant and model --------------------------------------------------------------------------

    def _module(self, name: str):
        return importlib.import_module(f"{self.package}.{name}")

    def load_params(self, path: Path | str | Mapping | None = None, overrides: Sequence[str] = ()) -> Params:
        """The validated parameters: ``models/<robot>.toml`` (None), a file, or a ``{section: {key: value}}``
        mapping (optional keys default to the shipped file's), then the ``--set`` style ``overrides``."""
        return self._module("plant").load(path, overrides)

    def plant(self, params: Params):
        """The physical constants of ``params`` (``plant.py``), derived once per parameter set."""
        return self._module("plant").PLANT.from_params(params)

    def mjcf_xml(self, params: Params) -> str:
        return self._module("builder").to_xml(params)

    def urdf_xml(self, params: Params) -> str:
        if "urdf" not in self.formats:
            raise ParamError(f"the {self.name} has no URDF export (formats: {', '.join(self.formats)})")
        return self._module("urdf").to_urdf(params)

    def compile_xml(self, xml: str, params: Params):
        """A compiled MuJoCo model of this robot's MJCF text (robots whose model needs more than the XML, such as
        a per-dof armature, override this)."""
        import mujoco

        return mujoco.MjModel.from_xml_string(xml)

    def model_from_file(self, path):
        """A compiled MuJoCo model of a saved MJCF file."""
        import mujoco

        return mujoco.MjModel.from_xml_path(str(path))

    def sensor_specs(self, params: Params):
        """(ImuSpec, WheelSensorSpec) of the robot's ``[sensors]`` section."""
        raise ParamError(f"the {self.name} has no sensor models")

    def build_model(self, params: Params, with_sensors: bool = False):
        """The compiled MuJoCo model of ``params``, with the robot's sensors when ``with_sensors``."""
        xml = self.mjcf_xml(params)
        if with_sensors:
            from cubli_mj import sensors

            xml = sensors.add_sensors(xml, *self.sensor_specs(params))
        return self.compile_xml(xml, params)

    def passive_forces(self, params: Params) -> Callable | None:
        """Forces MJCF cannot express, ``(qpos, qvel, qfrc_applied) -> None`` at every dynamics evaluation."""
        return None

    def constraint_callback(self, params: Params, model) -> Callable | None:
        """``(m, d) -> None`` run at every dynamics evaluation after the controller, for constraints MJCF cannot
        express (it writes their forces into ``qfrc_applied``), or None. Also installable as MuJoCo's own control
        callback where it is native code (a fleet's threads call it without Python)."""
        return None

    def motor_limits(self, params: Params) -> MotorLimits:
        return MotorLimits(params.motor.torque_limit, params.motor.no_load_speed)

    def tilt_function(self, params: Params) -> Callable[[Sequence[float]], float]:
        """The tilt [rad] of a qpos of the model ``params`` builds (a variant may have its own layout)."""
        return self.tilt_rad

    def labels(self, params: Params) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]] | None:
        """The (qpos, qvel, ctrl) layout labels of the model ``params`` builds (a variant may have its own), or
        None where there are none."""
        return self.qpos_labels, self.qvel_labels, self.ctrl_labels

    def labels_fit(self, params: Params) -> bool:
        """Whether the model ``params`` builds has layout labels (:meth:`labels`)."""
        return self.labels(params) is not None

    def make_simulation(self, params: Params, controller, estimator: str = "none", seed: int = 0,
                        model=None) -> Simulation:
        """The one place a simulation of this robot is built: ``model`` (default: compiled from ``params``) under
        ``controller`` in the control callback, behind the motor limits; with ``estimator`` other than "none" the
        controller acts on that estimator's state from the robot's sensors (noise drawn from ``seed``)."""
        estimating = estimator != "none"
        if estimating:
            self.check_estimator(estimator)
        if model is None:
            model = self.build_model(params, with_sensors=estimating)
        sim = Simulation(
            model, controller, self.motor_limits(params),
            control_rate_hz=params.controller.rate_hz,
            record_rate_hz=params.simulation.record_rate_hz,
            tilt_rad=self.tilt_function(params),
            divergence_tilt_rad=math.radians(params.simulation.divergence_tilt_deg),
            passive=self.passive_forces(params),
            constraint=self.constraint_callback(params, model),
        )
        if estimating:
            from cubli_mj.sensors import Sensors

            imu, wheels = self.sensor_specs(params)
            sim.set_estimation(Sensors(model, imu, wheels, seed, params.environment.gravity),
                               self.make_estimator(estimator, params))
        return sim

    def apply_disturbances(self, sim: Simulation, disturbances) -> None:
        """Make ``sim`` (a simulation of this robot) apply ``disturbances`` (None or empty: none)."""
        if disturbances and disturbances.sensor is not None:
            if not self.attitude_is_pivot_ball:
                raise ParamError(f"sensor offsets act on a ball-joint attitude; the {self.name}'s state has none "
                                 "(robots with one: cubli, pendulum6dof)")
            if sim.estimator is not None:
                raise ParamError("a sensor offset stands in for the sensors when the controller sees the true "
                                 "state; with an estimator, misalign the IMU itself (sensors.gyro_misalignment_deg, "
                                 "sensors.accel_misalignment_deg)")
        sim.set_disturbances(disturbances, self.main_body)

    def turn_about_vertical(self, qpos, turn) -> np.ndarray:
        """``qpos`` with the robot turned about the world vertical by the unit quaternion ``turn`` (a start's
        tilt pointed another way; the sweeps' ``direction_deg``): its ball joint's attitude at qpos[0:4]."""
        from cubli_mj import quaternion as quat

        if not self.attitude_is_pivot_ball:
            raise ParamError(f"the {self.name} does not say how to turn it about the vertical")
        out = np.array(qpos, dtype=float)
        out[:4] = quat.multiply(turn, out[:4])
        return out

    def wheel_rates(self, params: Params):
        """The qvel indices of the wheels' rates relative to the body, or None when they are not states."""
        labels = ("omega_1", "omega_2", "omega_3")
        layout = self.labels(params)
        if layout is None or not set(labels) <= set(layout[1]):
            return None
        return [layout[1].index(label) for label in labels]

    def body_quaternion(self, qpos) -> np.ndarray:
        """The balancing body's attitude (body -> world, [w, x, y, z]) in a qpos of this robot."""
        return np.asarray(qpos[:4], dtype=float)

    # --- the hooks every robot implements ---------------------------------------------------------------------

    @abc.abstractmethod
    def initial_state(self, params: Params, tilt_deg: float, rng: np.random.Generator):
        """(qpos, qvel) at rest, tilted by ``tilt_deg`` as ``tilt_meaning`` says."""

    @abc.abstractmethod
    def tilt_rad(self, qpos: Sequence[float]) -> float:
        """Angle [rad] of the balancing body from upright."""

    @abc.abstractmethod
    def summary_details(self, params: Params, trajectory) -> dict:
        """Robot-specific entries added to ``summary.json``, from the run's last rows (all of them for a run in
        memory, the last few for a run recorded to disk): final values, settings."""

    def summary_maxima(self, params: Params, trajectory, qpos0) -> dict[str, float]:
        """Robot-specific entries of ``summary.json`` that are maxima over the whole run (how far a vertex slid,
        say), of one chunk of it; ``qpos0`` is the run's first qpos. The summary keeps each entry's largest value
        over the chunks, so a run recorded to disk gets the same numbers as one in memory. Default: none."""
        return {}

    @abc.abstractmethod
    def log_series(self, params: Params, trajectory) -> dict:
        """Plot panels for the logs: ``{panel title: {line name: (N,) array}}``."""
