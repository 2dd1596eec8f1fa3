"""Sensor models built from MuJoCo sensors: a 3-axis gyro and accelerometer at a site, and wheel-speed or
wheel-angle sensors, with the errors of real parts, sampled at their own rates, seeded and deterministic.

MuJoCo computes the ideal readings: ``gyro`` (the site's angular velocity in the site frame) and
``accelerometer`` (the site's specific force a - g in the site frame, so the centripetal and tangential
accelerations of an off-axis site are in it, and +g up at rest), ``jointvel``/``jointpos`` of the wheel hinges.
:func:`add_sensors` adds the site and these sensors to a robot's MJCF (the generated model files stay as they are;
the simulation compiles the augmented XML).

Error model of each IMU axis triple (:class:`AxisErrors`), on the ideal reading v in the nominal sensor frame::

    reading = (1 + diag(scale)) R(misalignment)^T v + bias + noise,   noise ~ N(0, noise_std^2) per sample

with noise_std = noise_density sqrt(rate_hz) (the parameter files give the datasheet's noise density: white noise
of that density, sampled at the output data rate).

(R(misalignment) rotates the nominal axes onto the actual ones). Readings are sampled at ``rate_hz`` and held
in between (a 119 Hz IMU read by a 1 kHz controller sees each sample about 8 times, as Bobrow's firmware does).
Wheel sensors quantize: a speed sensor to ``resolution`` rad/s (an ADC step), an angle sensor to
``resolution`` counts per revolution (encoder ticks).

Timing inside the control callback: MuJoCo evaluates the gyro and joint sensors before the callback of the
step (current values) and the accelerometer after it, so the callback sees the accelerometer of the previous
dynamics evaluation (one physics step old, 1 ms; documented, negligible against a 119 Hz sample period).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from cubli_mj.params import Field, ParamError, Vector3Field, optional

SITE = "imu"
GYRO, ACCEL = "imu_gyro", "imu_accel"


def rotation_matrix(rotation_vector: Sequence[float]) -> np.ndarray:
    """R = exp([r]x) of a rotation vector [rad] (Rodrigues)."""
    r = np.asarray(rotation_vector, dtype=float)
    angle = float(np.linalg.norm(r))
    if angle == 0.0:
        return np.eye(3)
    k = r / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


@dataclass(frozen=True)
class AxisErrors:
    """Errors of a 3-axis inertial sensor (units of its reading: rad/s or m/s^2)."""

    noise_std: float = 0.0
    bias: tuple = (0.0, 0.0, 0.0)
    scale: tuple = (0.0, 0.0, 0.0)           # fractional scale-factor errors
    misalignment: tuple = (0.0, 0.0, 0.0)    # rotation vector [rad] of the actual axes from the nominal ones

    def matrix(self) -> np.ndarray:
        """(1 + diag(scale)) R(misalignment)^T: ideal reading -> reading, before bias and noise."""
        return np.diag(1.0 + np.asarray(self.scale, float)) @ rotation_matrix(self.misalignment).T

    def without_noise(self) -> "AxisErrors":
        return AxisErrors(0.0, self.bias, self.scale, self.misalignment)


@dataclass(frozen=True)
class ImuSpec:
    """An IMU on ``body`` at ``position`` (body frame, m), axes along the body's, read at ``rate_hz``."""

    body: str
    position: tuple
    rate_hz: float
    gyro: AxisErrors = field(default_factory=AxisErrors)
    accel: AxisErrors = field(default_factory=AxisErrors)


@dataclass(frozen=True)
class WheelSensorSpec:
    """Wheel sensors: ``measures`` "speed" (quantized to ``resolution`` rad/s, e.g. a hall sensor's ADC step) or
    "angle" (``resolution`` counts per revolution: encoder ticks), white noise ``noise_std`` (rad/s or rad) per
    sample. On the wheel hinges ``names`` (``source="joint"``) or, for a robot whose wheels are no bodies (the
    ideal Kugle: the wheel inertia is an armature), on the motors ``names`` (``source="actuator"``): MuJoCo's
    actuator velocity is the wheel rate, and the angle is its integral over the control samples."""

    names: tuple
    measures: str
    resolution: float
    rate_hz: float
    noise_std: float = 0.0
    source: str = "joint"

    def __post_init__(self):
        if self.measures not in ("speed", "angle"):
            raise ParamError(f"sensors.wheel_measures = {self.measures!r}: must be 'speed' or 'angle'")
        if self.source not in ("joint", "actuator"):
            raise ParamError(f"wheel sensor source {self.source!r}: must be 'joint' or 'actuator'")


#: the ``[sensors]`` section of a robot's parameter file (robots with an estimator)
SENSORS_SECTION = optional({
    "noise": Field(bool, doc="draw the sensors' white noise (false: every noise level is taken as 0)"),
    "imu_position": Vector3Field(float, "m", "any", "IMU site in the body frame"),
    "imu_rate_hz": Field(float, "Hz", "positive", "IMU output data rate"),
    "gyro_noise_density": Field(float, "rad/s/sqrt(Hz)", "nonnegative", "gyro white-noise density"),
    "gyro_bias": Vector3Field(float, "rad/s", "any", "gyro bias"),
    "gyro_scale": Vector3Field(float, "", "any", "gyro scale-factor errors (fractions)"),
    "gyro_misalignment_deg": Vector3Field(float, "deg", "any", "gyro axes' rotation from the body axes"),
    "accel_noise_density": Field(float, "m/s^2/sqrt(Hz)", "nonnegative", "accelerometer white-noise density"),
    "accel_bias": Vector3Field(float, "m/s^2", "any", "accelerometer bias"),
    "accel_scale": Vector3Field(float, "", "any", "accelerometer scale-factor errors (fractions)"),
    "accel_misalignment_deg": Vector3Field(float, "deg", "any", "accelerometer axes' rotation from the body axes"),
    "wheel_measures": Field(str, check=("speed", "angle"), doc="what the wheel sensors measure"),
    "wheel_resolution": Field(float, "", "positive", "speed step [rad/s] or counts per revolution"),
    "wheel_noise_std": Field(float, "", "nonnegative", "wheel sensor white noise per sample [rad/s or rad]"),
    "wheel_rate_hz": Field(float, "Hz", "positive", "wheel sensor sample rate"),
})


def specs_from_params(params, body: str, wheels: Sequence[str], wheel_source: str = "joint"):
    """(ImuSpec, WheelSensorSpec) of a robot's ``[sensors]`` section; the IMU on ``body``, the wheel sensors on
    the joints or actuators ``wheels``."""
    s = params.sensors
    on = 1.0 if s.noise else 0.0

    def errors(prefix):
        noise_std = getattr(s, f"{prefix}_noise_density") * math.sqrt(s.imu_rate_hz)
        return AxisErrors(on * noise_std, tuple(getattr(s, f"{prefix}_bias")),
                          tuple(getattr(s, f"{prefix}_scale")),
                          tuple(math.radians(v) for v in getattr(s, f"{prefix}_misalignment_deg")))

    imu = ImuSpec(body, tuple(s.imu_position), s.imu_rate_hz, errors("gyro"), errors("accel"))
    wheel = WheelSensorSpec(tuple(wheels), s.wheel_measures, s.wheel_resolution, s.wheel_rate_hz,
                            on * s.wheel_noise_std, wheel_source)
    return imu, wheel


@dataclass
class Reading:
    """One sample of every sensor: gyro [rad/s], accelerometer [m/s^2] (specific force, sensor frame), and per
    wheel its speed [rad/s] or angle [rad]."""

    gyro: list
    accel: list
    wheels: list


def add_sensors(xml: str, imu: ImuSpec, wheels: WheelSensorSpec | None) -> str:
    """``xml`` with the IMU site and its gyro and accelerometer, and the wheel joints' sensors, added (edited as
    XML, so every other number keeps its printed precision)."""
    from lxml import etree

    root = etree.fromstring(xml.encode())
    bodies = root.xpath(f'//body[@name="{imu.body}"]')
    if not bodies:
        raise ParamError(f"sensors: the IMU's body {imu.body!r} is not in the model")
    pos = " ".join(repr(float(v)) for v in imu.position)
    etree.SubElement(bodies[0], "site", name=SITE, pos=pos, size="0.005")  # appended: MJCF takes any order
    sensor = root.find("sensor")
    if sensor is None:
        sensor = etree.SubElement(root, "sensor")
    etree.SubElement(sensor, "gyro", name=GYRO, site=SITE)
    etree.SubElement(sensor, "accelerometer", name=ACCEL, site=SITE)
    if wheels is not None:
        if wheels.source == "joint":
            tag = "jointvel" if wheels.measures == "speed" else "jointpos"
        else:  # an actuator's velocity; its angle is integrated by Sensors.read
            tag = "actuatorvel"
        for name in wheels.names:
            kind = "joint" if wheels.source == "joint" else "actuator"
            if not root.xpath(f'//{"joint" if kind == "joint" else "*[parent::actuator]"}[@name="{name}"]'):
                raise ParamError(f"sensors: the wheel {kind} {name!r} is not in the model")
            etree.SubElement(sensor, tag, {"name": _wheel_sensor(name, wheels), kind: name})
    return etree.tostring(root, encoding="unicode")


def _wheel_sensor(name: str, wheels: WheelSensorSpec) -> str:
    return f"{name}_{'speed' if wheels.source == 'actuator' else wheels.measures}"


class Sensors:
    """The sensors of a compiled model (built with :func:`add_sensors`), sampled with their errors.

    ``read(data)`` returns the current :class:`Reading` (a new sample when a sensor's period has passed since its
    last, else the held one); :meth:`static_reading` gives readings of the robot held still, for calibrations.
    Random draws come from ``numpy.random.default_rng(seed)`` in a fixed order, so a run is a function of its
    seed."""

    def __init__(self, model, imu: ImuSpec, wheels: WheelSensorSpec | None, seed: int, gravity: float):
        self.imu, self.wheels = imu, wheels
        self.gravity = float(gravity)
        self._gyro_adr = int(model.sensor(GYRO).adr[0])
        self._accel_adr = int(model.sensor(ACCEL).adr[0])
        self._wheel_adr = [int(model.sensor(_wheel_sensor(n, wheels)).adr[0]) for n in wheels.names] if wheels else []
        # actuator-based angle sensors integrate the wheel rate between reads (trapezoid)
        self._integrate = wheels is not None and wheels.source == "actuator" and wheels.measures == "angle"
        self._Mg, self._Ma = imu.gyro.matrix(), imu.accel.matrix()
        self._bg, self._ba = np.asarray(imu.gyro.bias, float), np.asarray(imu.accel.bias, float)
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self._next_imu = -math.inf
        self._next_wheel = -math.inf
        self._reading = Reading([0.0] * 3, [0.0] * 3, [0.0] * len(self._wheel_adr))
        self._angle = [0.0] * len(self._wheel_adr)
        self._last = None  # (time, rates) of the previous read, for the integrated angles

    def _imu_sample(self, gyro_ideal: np.ndarray, accel_ideal: np.ndarray) -> tuple[list, list]:
        noise = self.rng.standard_normal(6)
        g = self._Mg @ gyro_ideal + self._bg + self.imu.gyro.noise_std * noise[:3]
        a = self._Ma @ accel_ideal + self._ba + self.imu.accel.noise_std * noise[3:]
        return g.tolist(), a.tolist()

    @staticmethod
    def _due(next_time: float, rate_hz: float, t: float) -> tuple[bool, float]:
        """Whether a sensor sampled at ``rate_hz`` takes a new sample at ``t`` (its next sample time reached, with
        a nanosecond of slack for the accumulated time), and its next sample time (on its own clock, never in
        the past)."""
        if t + 1e-9 < next_time:
            return False, next_time
        period = 1.0 / rate_hz
        return True, (max(next_time + period, t + 1e-9) if math.isfinite(next_time) else t + period)

    def _quantize(self, value: float) -> float:
        """A wheel reading on its sensor's grid: the ADC step [rad/s] of a speed sensor, the tick 2 pi / counts of
        an encoder, rounded half away from zero as the thesis's encoder model (N.1)."""
        w = self.wheels
        step = w.resolution if w.measures == "speed" else 2.0 * math.pi / w.resolution
        return step * math.copysign(math.floor(abs(value) / step + 0.5), value)

    def _wheel_sample(self, ideal: Sequence[float]) -> list:
        w = self.wheels
        noise = self.rng.standard_normal(len(ideal)) * w.noise_std if w.noise_std else None
        return [self._quantize(v + (noise[k] if noise is not None else 0.0)) for k, v in enumerate(ideal)]

    def read(self, data) -> Reading:
        """The sensors at ``data.time``: a new IMU or wheel sample if its period has passed, else the held one.
        Called once per control tick; an actuator-based encoder integrates the wheel rate between these calls
        (trapezoid over the control period: exact for rates linear in time, O(period^3) otherwise)."""
        t, s, r = data.time, data.sensordata, self._reading
        due, self._next_imu = self._due(self._next_imu, self.imu.rate_hz, t)
        if due:
            a0, g0 = self._accel_adr, self._gyro_adr
            r.gyro, r.accel = self._imu_sample(s[g0:g0 + 3], s[a0:a0 + 3])
        if self._integrate:
            rates = [s[adr] for adr in self._wheel_adr]
            if self._last is not None:
                h = t - self._last[0]
                for k, rate in enumerate(rates):
                    self._angle[k] += 0.5 * h * (rate + self._last[1][k])
            self._last = (t, rates)
        if self.wheels is not None:
            due, self._next_wheel = self._due(self._next_wheel, self.wheels.rate_hz, t)
            if due:
                r.wheels = self._wheel_sample(self._angle if self._integrate else [s[adr] for adr in self._wheel_adr])
        return r

    def static_reading(self, R_world_from_sensor: np.ndarray) -> Reading:
        """A sample of a robot held still at the attitude ``R`` (sensor frame -> world): the gyro sees 0 and the
        accelerometer R^T (0, 0, g), the wheel sensors a wheel at rest, each with its errors and noise."""
        g, a = self._imu_sample(np.zeros(3), R_world_from_sensor.T @ np.array([0.0, 0.0, self.gravity]))
        return Reading(g, a, self._wheel_sample([0.0] * len(self._wheel_adr)) if self.wheels is not None else [])
