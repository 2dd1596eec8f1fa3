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

Fleets: :class:`BatchedSensors` reads N runs at once from the sensordata rows of a ``mujoco.batch.Batch`` (which,
stepped with ``stage=mjSTAGE_VEL``, holds the same values at a tick as the callback sees:
``cubli_mj/fleet_estimation.py``), run r bit for bit the readings of one run with its own seed.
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


class NoiseStreams:
    """Standard normal draws for ``n`` runs, run r's from ``numpy.random.default_rng(seeds[r])`` in the order they are
    asked for: the numbers one run's :class:`Sensors` draws with that seed (numpy's ``Generator`` gives the same
    stream however it is split into calls). Each run's stream is buffered ``block`` numbers ahead, so that a draw
    for many runs is one array operation."""

    def __init__(self, seeds: Sequence[int], block: int = 1024):
        self.seeds = [int(s) for s in seeds]
        self.block = int(block)
        self.reset()

    def reset(self) -> None:
        """Every stream back to its seed."""
        self._rngs = [np.random.default_rng(s) for s in self.seeds]
        self._buffer = np.empty((len(self.seeds), self.block))
        self._next = np.full(len(self.seeds), self.block)  # every buffer used up: filled at the first draw

    def draw(self, runs: np.ndarray, count: int) -> np.ndarray:
        """The next ``count`` draws of each run of ``runs`` (k,): (k, count)."""
        out = np.empty((len(runs), count))
        short = self._next[runs] + count > self.block
        rows = runs[~short]
        out[~short] = self._buffer[rows[:, None], self._next[rows][:, None] + np.arange(count)]
        self._next[rows] += count
        for i in np.flatnonzero(short):  # the rest of the buffer, fresh draws, then the buffer refilled
            r = runs[i]
            rest = self._buffer[r, self._next[r]:]
            out[i, :rest.size] = rest
            out[i, rest.size:] = self._rngs[r].standard_normal(count - rest.size)
            self._buffer[r] = self._rngs[r].standard_normal(self.block)
            self._next[r] = 0
        return out


def _rows_through(matrix: np.ndarray):
    """``V -> [M @ v for v in V]`` for the (k, 3) rows of V with the bits of ``M @ v``: for a diagonal M the product
    elementwise (the off-diagonal terms are exact zeros in any order of summation), else one ``M @ v`` per row (a
    batched product sums in another order than the 3-vector one)."""
    if not np.count_nonzero(matrix - np.diag(np.diagonal(matrix))):
        diagonal = np.diagonal(matrix).copy()
        return lambda rows: rows * diagonal
    return lambda rows: np.array([matrix @ v for v in rows]).reshape(rows.shape)


def _due_rows(next_time: np.ndarray, rate_hz: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`Sensors._due` for many runs: which take a new sample at their times ``t``, and their next sample times."""
    due = ~(t + 1e-9 < next_time)
    following = np.where(np.isfinite(next_time), np.maximum(next_time + 1.0 / rate_hz, t + 1e-9), t + 1.0 / rate_hz)
    return due, np.where(due, following, next_time)


class BatchedSensors:
    """:class:`Sensors` for ``n`` runs at once (a fleet's), read from the runs' sensordata rows of a
    ``mujoco.batch.Batch``: run r reads what one run with seed ``seeds[r]`` reads, bit for bit (its noise from its own
    stream, :class:`NoiseStreams`; the same sample-and-hold clocks, errors and quantization, run by run).

    :meth:`read` gives the held samples of the runs asked for, :meth:`static_readings` readings of the robots held
    still, for the calibrations. Wheel angles integrated from actuator rates (the ideal Kugle's encoders) have no
    batched form (:meth:`supports`)."""

    def __init__(self, model, imu: ImuSpec, wheels: WheelSensorSpec | None, seeds: Sequence[int], gravity: float):
        if not self.supports(wheels):
            raise ParamError("sensors: wheel angles integrated from the actuators' rates have no batched form")
        self.imu, self.wheels, self.gravity = imu, wheels, float(gravity)
        self.n = len(seeds)
        gyro, accel = int(model.sensor(GYRO).adr[0]), int(model.sensor(ACCEL).adr[0])
        self._gyro, self._accel = slice(gyro, gyro + 3), slice(accel, accel + 3)
        self._wheel_adr = np.array([int(model.sensor(_wheel_sensor(n, wheels)).adr[0]) for n in wheels.names]
                                   if wheels else [], dtype=int)
        self._Mg, self._Ma = _rows_through(imu.gyro.matrix()), _rows_through(imu.accel.matrix())
        self._bg, self._ba = np.asarray(imu.gyro.bias, float), np.asarray(imu.accel.bias, float)
        self.noise = NoiseStreams(seeds)
        self.reset()

    @staticmethod
    def supports(wheels: WheelSensorSpec | None) -> bool:
        """Whether sensors with these wheel sensors have a batched form."""
        return wheels is None or not (wheels.source == "actuator" and wheels.measures == "angle")

    def reset(self) -> None:
        """Every run's noise back to its seed and its clocks to "sample now", as :meth:`Sensors.reset`."""
        self.noise.reset()
        n = self.n
        self._next_imu, self._next_wheel = np.full(n, -math.inf), np.full(n, -math.inf)
        self._gyro_held, self._accel_held = np.zeros((n, 3)), np.zeros((n, 3))
        self._wheels_held = np.zeros((n, len(self._wheel_adr)))

    def _imu_samples(self, runs: np.ndarray, gyro_ideal: np.ndarray, accel_ideal: np.ndarray):
        noise = self.noise.draw(runs, 6)
        return (self._Mg(gyro_ideal) + self._bg + self.imu.gyro.noise_std * noise[:, :3],
                self._Ma(accel_ideal) + self._ba + self.imu.accel.noise_std * noise[:, 3:])

    def _quantize(self, value: np.ndarray) -> np.ndarray:
        """:meth:`Sensors._quantize` of every entry."""
        w = self.wheels
        step = w.resolution if w.measures == "speed" else 2.0 * math.pi / w.resolution
        return step * np.copysign(np.floor(np.abs(value) / step + 0.5), value)

    def _wheel_samples(self, runs: np.ndarray, ideal: np.ndarray) -> np.ndarray:
        """:meth:`Sensors._wheel_sample` of the (k, n_wheels) ideal readings of the runs ``runs``."""
        w = self.wheels
        return self._quantize(ideal + (self.noise.draw(runs, ideal.shape[1]) * w.noise_std if w.noise_std else 0.0))

    def read(self, runs: np.ndarray, time: np.ndarray, sensordata: np.ndarray):
        """The sensors of the runs ``runs`` (k,) at their times ``time`` (k,) from their sensordata rows (k,
        nsensordata): a new sample of a run whose sensor's period has passed, else its held one, as
        :meth:`Sensors.read`. Returns (gyro (k, 3) [rad/s], accel (k, 3) [m/s^2], wheels (k, n_wheels))."""
        due, self._next_imu[runs] = _due_rows(self._next_imu[runs], self.imu.rate_hz, time)
        if due.any():
            rows = sensordata[due]
            self._gyro_held[runs[due]], self._accel_held[runs[due]] = self._imu_samples(
                runs[due], rows[:, self._gyro], rows[:, self._accel])
        if self.wheels is not None:
            due, self._next_wheel[runs] = _due_rows(self._next_wheel[runs], self.wheels.rate_hz, time)
            if due.any():
                self._wheels_held[runs[due]] = self._wheel_samples(runs[due], sensordata[due][:, self._wheel_adr])
        return self._gyro_held[runs], self._accel_held[runs], self._wheels_held[runs]

    def static_readings(self, runs: np.ndarray, R_world_from_sensor: np.ndarray, count: int):
        """``count`` readings of each run of ``runs`` (k,) held still at its attitude ``R_world_from_sensor[i]``
        (k, 3, 3), drawn as ``count`` calls of :meth:`Sensors.static_reading` draw them: (gyro, accel, wheels), each
        (k, count, 3 or n_wheels)."""
        k, nw = len(runs), len(self._wheel_adr)
        g = np.array([0.0, 0.0, self.gravity])
        up = np.array([R.copy().T @ g for R in R_world_from_sensor]).reshape(k, 3)  # as Sensors.static_reading
        wheel_noise = self.wheels is not None and self.wheels.noise_std
        per_sample = 6 + (nw if wheel_noise else 0)
        noise = self.noise.draw(runs, count * per_sample).reshape(k, count, per_sample)
        gyro = (self._Mg(np.zeros((k, 3))) + self._bg)[:, None, :] + self.imu.gyro.noise_std * noise[:, :, :3]
        accel = (self._Ma(up) + self._ba)[:, None, :] + self.imu.accel.noise_std * noise[:, :, 3:6]
        if self.wheels is None:
            return gyro, accel, np.zeros((k, count, 0))
        at_rest = np.zeros((k, count, nw))
        return gyro, accel, self._quantize(at_rest + (noise[:, :, 6:] * self.wheels.noise_std if wheel_noise else 0.0))
