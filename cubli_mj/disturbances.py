"""Disturbances a scenario can add to a run: torque pushes on a body, motor-torque offsets and sensor offsets.

* :class:`Push`: a force and torque (world frame, at the body's centre of mass) on a named body during
  ``[t_start, t_start + duration)``, through MuJoCo's ``xfrc_applied``, set at the start of every physics step
  whose start time is in the window and held over its RK4 stages (so a window on the step grid delivers exactly
  its impulse; sampled stage by stage, the step before t_start would get a sixth of a step of it), e.g. the hand
  pushes of Bobrow §9.1.
* :class:`MotorOffset`: a torque added to what the controller asks of each motor during a window, before the
  actuator limits (a software-injected disturbance as in Bobrow §9.4, "0.2 N m for 0.2 s on the x and y
  motors", or a constant motor offset with ``duration = inf``). The motors cannot deliver more than their limits,
  so neither can the offset.
* :class:`SensorOffset`: what a controller reading the state through a misaligned IMU sees, for robots on a
  ball-joint pivot (the Cubli, the pendulum): the attitude rotated by a fixed body-frame rotation vector (the
  sensor's frame is off by that rotation) and a constant bias on the body rates. The true state is what MuJoCo
  integrates and what the logs record.

The centre-of-mass offset is a model change, not a disturbance: it is a parameter of the robot's model (the
Cubli's ``structure.com_offset``), which the controllers' nominal constants do not see.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cubli_mj.params import ParamError


def _vector(value, what: str) -> tuple[float, float, float]:
    v = tuple(float(x) for x in value)
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ParamError(f"{what} = {list(value)}: must be three finite numbers")
    return v


def _window(t_start: float, duration: float, what: str) -> None:
    if not (math.isfinite(t_start) and t_start >= 0.0):
        raise ParamError(f"{what}.t_start = {t_start}: must be a time >= 0 s")
    if not (duration > 0.0) or math.isnan(duration):
        raise ParamError(f"{what}.duration = {duration}: must be > 0 s (inf for ever)")


@dataclass(frozen=True)
class Push:
    """Force [N] and torque [N m], world frame, on ``body`` at its centre of mass during the window."""

    t_start: float
    duration: float
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    body: str = ""  # empty: the robot's main body

    def __post_init__(self):
        _window(self.t_start, self.duration, "push")
        object.__setattr__(self, "torque", _vector(self.torque, "push.torque"))
        object.__setattr__(self, "force", _vector(self.force, "push.force"))

    def active(self, t: float) -> bool:
        return self.t_start <= t < self.t_start + self.duration


@dataclass(frozen=True)
class MotorOffset:
    """Torques [N m] added to the controller's request of each motor during the window."""

    torque: tuple[float, ...]
    t_start: float = 0.0
    duration: float = math.inf

    def __post_init__(self):
        _window(self.t_start, self.duration, "motor_offset")
        torque = tuple(float(x) for x in self.torque)
        if not all(math.isfinite(x) for x in torque):
            raise ParamError(f"motor_offset.torque = {list(self.torque)}: must be finite numbers [N m]")
        object.__setattr__(self, "torque", torque)

    def active(self, t: float) -> bool:
        return self.t_start <= t < self.t_start + self.duration


@dataclass(frozen=True)
class SensorOffset:
    """A misaligned attitude sensor: its frame is the body frame turned by the body-frame rotation vector
    ``rotation`` [rad], so it reports the attitude q o exp(rotation/2) and the body rates in its own axes,
    R(rotation)^T omega, plus ``rate_bias`` [rad/s]."""

    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "rotation", _vector(self.rotation, "sensor_offset.rotation"))
        object.__setattr__(self, "rate_bias", _vector(self.rate_bias, "sensor_offset.rate_bias"))

    def quaternion(self) -> tuple[float, float, float, float]:
        """exp(rotation/2) as a unit quaternion [w, x, y, z]."""
        rx, ry, rz = self.rotation
        angle = math.sqrt(rx * rx + ry * ry + rz * rz)
        if angle == 0.0:
            return (1.0, 0.0, 0.0, 0.0)
        s = math.sin(0.5 * angle) / angle
        return (math.cos(0.5 * angle), rx * s, ry * s, rz * s)


@dataclass(frozen=True)
class Disturbances:
    """Everything a scenario adds to a run; ``Disturbances()`` is none."""

    pushes: tuple[Push, ...] = ()
    motor_offsets: tuple[MotorOffset, ...] = ()
    sensor: SensorOffset | None = None

    def __bool__(self) -> bool:
        return bool(self.pushes or self.motor_offsets or self.sensor)


class AppliedDisturbances:
    """The disturbances bound to a compiled model, as the simulation's callback applies them (plain floats)."""

    def __init__(self, model, disturbances: Disturbances, main_body: str):
        self.pushes = []
        for push in disturbances.pushes:
            name = push.body or main_body
            try:
                body = model.body(name).id
            except KeyError:
                body = 0
            if body < 1:
                raise ParamError(f"push.body = {name!r}: no such body in the model")
            self.pushes.append((body, push))
        self.motor_offsets = list(disturbances.motor_offsets)
        for offset in self.motor_offsets:
            if len(offset.torque) != model.nu:
                raise ParamError(f"motor_offset.torque = {list(offset.torque)}: needs one torque per motor "
                                 f"({model.nu})")
        self.sensor = disturbances.sensor
        self._sensor_q = disturbances.sensor.quaternion() if disturbances.sensor else None
        if self._sensor_q is not None:  # rows of R(rotation)^T, which takes body-frame rates into the sensor's axes
            from cubli_mj.quaternion import to_matrix

            self._sensor_RT = to_matrix(self._sensor_q).T.tolist()

    def apply_pushes(self, t: float, xfrc) -> None:
        """Write the sum of the pushes active at ``t`` into ``xfrc_applied`` (rows of the pushed bodies only)."""
        for body, _ in self.pushes:
            xfrc[body] = 0.0
        for body, push in self.pushes:
            if push.active(t):
                row = xfrc[body]
                fx, fy, fz = push.force
                tx, ty, tz = push.torque
                row[0] += fx
                row[1] += fy
                row[2] += fz
                row[3] += tx
                row[4] += ty
                row[5] += tz

    def add_motor_offsets(self, t: float, tau: list) -> None:
        for offset in self.motor_offsets:
            if offset.active(t):
                for k, extra in enumerate(offset.torque):
                    tau[k] += extra

    def measure(self, qpos: list, qvel: list) -> None:
        """Replace, in place, the ball-joint attitude qpos[0:4] and body rates qvel[0:3] by what the misaligned
        sensor reports (see :class:`SensorOffset`)."""
        if self._sensor_q is None:
            return
        w, x, y, z = qpos[0], qpos[1], qpos[2], qpos[3]
        a, b, c, d = self._sensor_q
        qpos[0] = w * a - x * b - y * c - z * d
        qpos[1] = w * b + x * a + y * d - z * c
        qpos[2] = w * c - x * d + y * a + z * b
        qpos[3] = w * d + x * c - y * b + z * a
        wx, wy, wz = qvel[0], qvel[1], qvel[2]
        bx, by, bz = self.sensor.rate_bias
        r0, r1, r2 = self._sensor_RT
        qvel[0] = r0[0] * wx + r0[1] * wy + r0[2] * wz + bx
        qvel[1] = r1[0] * wx + r1[1] * wy + r1[2] * wz + by
        qvel[2] = r2[0] * wx + r2[1] * wy + r2[2] * wz + bz


def parse_push(text: str, what: str = "--push") -> Push:
    """``T_START:DURATION:TX,TY,TZ`` (s, s, N m world frame) -> :class:`Push` on the main body."""
    try:
        t_start, duration, torque = text.split(":")
        numbers = float(t_start), float(duration), tuple(float(v) for v in torque.split(","))
    except ValueError:
        raise ParamError(f"{what} {text!r}: expected T_START:DURATION:TX,TY,TZ, e.g. 1.0:0.05:0.5,0,0 "
                         "(seconds, seconds, N m about the world axes)") from None
    return Push(*numbers)


def parse_motor_offset(text: str, what: str = "--motor-offset") -> MotorOffset:
    """``T1,T2,T3[@T_START:DURATION]`` (N m per motor; for ever from 0 without the window)."""
    try:
        torque, _, window = text.partition("@")
        values = tuple(float(v) for v in torque.split(","))
        t_start, duration = (float(v) for v in window.split(":")) if window else (0.0, math.inf)
    except ValueError:
        raise ParamError(f"{what} {text!r}: expected T1,T2,T3 or T1,T2,T3@T_START:DURATION, e.g. "
                         "0.2,0.2,0@1.0:0.2 (N m per motor, seconds)") from None
    return MotorOffset(values, t_start, duration)


def describe(disturbances: Disturbances) -> dict:
    """The disturbances as JSON-able data for summaries."""
    return {
        "pushes": [{"t_start": p.t_start, "duration": p.duration, "torque_Nm": list(p.torque),
                    "force_N": list(p.force), "body": p.body} for p in disturbances.pushes],
        "motor_offsets": [{"t_start": m.t_start, "duration": m.duration if math.isfinite(m.duration) else None,
                           "torque_Nm": list(m.torque)} for m in disturbances.motor_offsets],
        "sensor_offset": None if disturbances.sensor is None else {
            "rotation_rad": list(disturbances.sensor.rotation), "rate_bias_rad_s": list(disturbances.sensor.rate_bias)},
    }
