"""Time-varying attitude references for the Cubli with their feed-forward (Bobrow Ch. 6, (6.28); 9.3; App. B).

A reference is a callable ``ref(t) -> (q_r, omega_r, omega_r_dot)``, the interface of
:class:`controllers.cubli.quaternion_regulator.ConstantAttitude`: ``q_r`` = (w, x, y, z) (reference body ->
world), ``omega_r`` the reference's angular velocity in the reference's own body frame,
``omega_r = 2 conj(q_r) o dq_r/dt`` (vector part), and ``omega_r_dot`` its time derivative in that same frame.
The regulator rotates both into the actual body frame by q_e (6.7), as the firmware's ``state_regulator`` does
(``controller_attitude_wheel.cpp`` lines 69-74 and the "attitude feedforward" lines 66-71).

Both references here turn the Cubli about the world vertical through the pivot, starting from a base attitude
(q_u (4.135) by default): ``q_r(t) = q_z(psi(t)) o q_base`` with ``q_z(psi) = (cos psi/2, 0, 0, sin psi/2)``.
Because the rotation is about a fixed world axis, the reference's body-frame rate has a constant direction,
``v = R(q_base)' e_z`` (the world vertical in the base body frame; the body diagonal for q_u), and
``omega_r = psi_dot v``, ``omega_r_dot = psi_ddot v`` exactly.

Firmware (Bobrow App. B.3.1, ``parameters.h`` lines 124-134)::

    pos_traj = 2 pi; t_rest = 5; t_traj = 20
    cra_0 = 720 pos_traj / t_traj^5;  sna_0 = 360 pos_traj / t_traj^4;  jer_0 = 60 pos_traj / t_traj^3
    A_traj = pi/36/100;  T_traj = 10/100

The thesis prints the parameters and ``main.cpp`` (B.4: ``att_tra.init()`` when the controller arms,
``att_tra.generate()`` every 1 kHz control step, ``att_tra.qr*, omega_r_*, alpha_r_*`` passed to the
controller), but not the ``AttitudeTrajectory`` class (``trajectory_attitude.h/.cpp`` is missing from App. B),
so how the constants are used is our reading:

* **Minimum jerk** (:class:`MinimumJerkProfile`): the rest-to-rest quintic from psi = 0 to P = ``pos_traj``
  over T = ``t_traj``, starting after ``t_rest``; with s = t - t_rest, tau = s / T:
  psi = P (10 tau^3 - 15 tau^4 + 6 tau^5), psi' = P/T (30 tau^2 - 60 tau^3 + 30 tau^4),
  psi'' = P/T^2 (60 tau - 180 tau^2 + 120 tau^3); psi''' = P/T^3 (60 - 360 tau + 360 tau^2),
  psi'''' = P/T^4 (-360 + 720 tau), psi''''' = 720 P/T^5. So the firmware's constants are the quintic's
  initial jerk (``jer_0`` = psi'''(t_rest)), minus its initial snap (``sna_0`` = -psi''''(t_rest)) and its
  constant crackle (``cra_0``): the firmware evidently generates the trajectory by integrating the chain
  crackle -> snap -> jerk -> acceleration -> velocity -> position from (jer_0, -sna_0, cra_0), since
  jer_0 s^3/3! - sna_0 s^4/4! + cra_0 s^5/5! = P (10 tau^3 - 15 tau^4 + 6 tau^5) (60/6 = 10, 360/24 = 15,
  720/120 = 6). We evaluate the closed form (exact at every t; no integration drift), held at P after
  t_rest + T: the full turn 2 pi ends at the start attitude, with zero velocity and acceleration at both ends.
* **Sinusoid** (:class:`SineProfile`, Ch. 6.1 "third way", 9.3 Fig. 68): psi = A sin(2 pi t / T), zero-mean,
  from the arming time t = 0. We read the constants literally as SI values: A = ``A_traj`` = pi/36/100 rad
  = 8.73e-4 rad (0.05 deg) and T = ``T_traj`` = 10/100 s = 0.1 s (10 Hz). The "/100" on both reads as a
  5 deg / 10 s sinusoid scaled down by 100 in amplitude and period alike, which keeps its peak rate
  2 pi A / T = 0.0548 rad/s; no counter or rate of 100 Hz appears in ``parameters.h`` (the loop runs at
  f = 1000 Hz, logging at 25 Hz, printing at 10 Hz), so we cannot confirm another meaning. A 10 Hz yaw wiggle
  is well above the closed loop's 1.3 Hz bandwidth: it acts as a small persistent excitation of the yaw
  rather than a motion the Cubli visibly follows. Both values are parameters (``[controller] sine_yaw_*``).

Plain floats, no numpy, no mujoco: ``__call__`` runs in the control callback at the control rate.
"""

from __future__ import annotations

import math

_ZERO3 = (0.0, 0.0, 0.0)


class MinimumJerkProfile:
    """psi(t) of a rest-to-rest quintic from 0 to ``angle`` [rad] over ``duration`` [s], after ``rest`` [s]."""

    def __init__(self, angle: float = 2.0 * math.pi, rest: float = 5.0, duration: float = 20.0):
        if not duration > 0.0:
            raise ValueError("duration must be > 0")
        self.angle, self.rest, self.duration = float(angle), float(rest), float(duration)

    def firmware_constants(self) -> dict:
        """``cra_0``, ``sna_0``, ``jer_0`` as ``parameters.h`` lines 128-130 compute them."""
        P, T = self.angle, self.duration
        return {"cra_0": 720.0 * P / T**5, "sna_0": 360.0 * P / T**4, "jer_0": 60.0 * P / T**3}

    def derivatives(self, t: float) -> tuple:
        """(psi, psi', psi'', psi''', psi'''', psi''''') at time t (the profile's derivatives 0-5; the higher
        ones are those of the polynomial inside [rest, rest + duration] and zero outside)."""
        P, T = self.angle, self.duration
        s = t - self.rest
        if s <= 0.0:
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if s >= T:
            return (P, 0.0, 0.0, 0.0, 0.0, 0.0)
        x = s / T
        return (P * x * x * x * (10.0 + x * (-15.0 + 6.0 * x)),
                P / T * x * x * (30.0 + x * (-60.0 + 30.0 * x)),
                P / T**2 * x * (60.0 + x * (-180.0 + 120.0 * x)),
                P / T**3 * (60.0 + x * (-360.0 + 360.0 * x)),
                P / T**4 * (-360.0 + 720.0 * x),
                P / T**5 * 720.0)

    def __call__(self, t: float):
        """(psi, psi_dot, psi_ddot) [rad, rad/s, rad/s^2]."""
        P, T = self.angle, self.duration
        s = t - self.rest
        if s <= 0.0:
            return 0.0, 0.0, 0.0
        if s >= T:
            return P, 0.0, 0.0
        x = s / T
        return (P * x * x * x * (10.0 + x * (-15.0 + 6.0 * x)),
                P / T * x * x * (30.0 + x * (-60.0 + 30.0 * x)),
                P / (T * T) * x * (60.0 + x * (-180.0 + 120.0 * x)))


class SineProfile:
    """psi(t) = amplitude sin(2 pi t / period) [rad]."""

    def __init__(self, amplitude: float = math.pi / 36.0 / 100.0, period: float = 10.0 / 100.0):
        if not period > 0.0:
            raise ValueError("period must be > 0")
        self.amplitude, self.period = float(amplitude), float(period)
        self._w = 2.0 * math.pi / self.period

    def __call__(self, t: float):
        A, w = self.amplitude, self._w
        s, c = math.sin(w * t), math.cos(w * t)
        return A * s, A * w * c, -A * w * w * s


class YawReference:
    """q_r(t) = q_z(psi(t)) o q_base: ``profile(t) -> (psi, psi_dot, psi_ddot)`` about the world vertical.

    ``feedforward=False`` returns omega_r = omega_r_dot = 0 (the reference attitude alone, for comparison).
    """

    def __init__(self, profile, q_base=None, feedforward: bool = True):
        if q_base is None:
            from cubli_mj.robots.cubli.conventions import q_upright

            q_base = q_upright()
        b0, b1, b2, b3 = (float(v) for v in q_base)
        n = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3)
        self.q_base = (b0 / n, b1 / n, b2 / n, b3 / n)
        b0, b1, b2, b3 = self.q_base
        #: the world vertical in the base (and every reference) body frame: the third row of R(q_base)
        self.axis = (2.0 * (b1 * b3 - b0 * b2), 2.0 * (b2 * b3 + b0 * b1), 1.0 - 2.0 * (b1 * b1 + b2 * b2))
        self.profile = profile
        self.feedforward = bool(feedforward)

    def __call__(self, t: float):
        psi, dpsi, ddpsi = self.profile(t)
        c, s = math.cos(0.5 * psi), math.sin(0.5 * psi)
        b0, b1, b2, b3 = self.q_base
        q = (c * b0 - s * b3, c * b1 - s * b2, c * b2 + s * b1, c * b3 + s * b0)
        if not self.feedforward:
            return q, _ZERO3, _ZERO3
        vx, vy, vz = self.axis
        return q, (dpsi * vx, dpsi * vy, dpsi * vz), (ddpsi * vx, ddpsi * vy, ddpsi * vz)


def min_jerk_yaw(angle: float = 2.0 * math.pi, rest: float = 5.0, duration: float = 20.0, q_base=None,
                 feedforward: bool = True) -> YawReference:
    """Bobrow's minimum-jerk yaw turn (``parameters.h`` lines 124-130): defaults pos_traj, t_rest, t_traj."""
    return YawReference(MinimumJerkProfile(angle, rest, duration), q_base, feedforward)


def sine_yaw(amplitude: float = math.pi / 36.0 / 100.0, period: float = 10.0 / 100.0, q_base=None,
             feedforward: bool = True) -> YawReference:
    """Bobrow's sinusoidal yaw reference (9.3; ``parameters.h`` lines 132-134): defaults A_traj, T_traj."""
    return YawReference(SineProfile(amplitude, period), q_base, feedforward)
