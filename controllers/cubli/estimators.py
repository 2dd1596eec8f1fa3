"""Bobrow's Cubli state estimators (thesis Ch. 7, firmware App. B.1.2-B.1.3): plain floats, no mujoco.

* :class:`WheelObserver` -- the reaction-wheel observer of Sec. 7.1.2, eq. (7.8): a copy of the wheel
  dynamics I_w omega_dot = tau - tau_f(omega) (tau_f of (4.123)) corrected by the measured wheel speed with
  gain l_dw, plus an integrator for the ("pseudo-estimated") wheel angle. An optional angle-measurement mode
  (not in the thesis) closes the loop on an encoder angle with a two-gain correction.
* :class:`ComplementaryFilter` -- the quaternion complementary filter of Sec. 7.2, eqs. (7.18)-(7.29):
  the bias-corrected gyro (7.19)/(7.21) integrated as attitude kinematics, plus an accelerometer correction
  omega_corr = 2 l_ds s_e (7.18) with s_e the Gibbs vector of the tilt error; the gyro bias is the mean of
  the gyro over a rest period at start (firmware ``AttitudeEstimator::calibrate``).

Conventions: quaternions scalar first [w, x, y, z], rotating body vectors into the world frame (as
``cubli_mj.quaternion`` and Bobrow's (4.50)); world z is up. Angular rates are body-frame rad/s. The
accelerometer input is the *specific force* in the body frame, i.e. what a real accelerometer (and MuJoCo's
``accelerometer`` sensor) reads: +g along the body's "up" direction at rest, in m/s^2. Bobrow's (7.27)-(7.28)
instead use a = q-bar o g o q with g = (0, 0, -g), the gravity *acceleration* in the body frame, and his
firmware obtains it by negating the raw readings (``LSM9DS1::read_acc``: ``ax = -ay_raw*a_res`` ...). The
correction below only uses the cross and dot products of the measured and the predicted directions, which
are unchanged when both are negated, so the two conventions give the same filter.

Both classes run in the 1 kHz control callback on Python floats. Their per-period arithmetic is written
elementwise (``cubli_mj/elementwise.py``: :func:`wheel_observer_step`, :func:`attitude_step` and the functions they
call), so that :class:`BatchedFirmwareEstimator` runs the same code on arrays, one entry per run of a fleet, and
reproduces N single runs bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj.elementwise import cos, sin, sqrt

# ---- firmware constants (App. B.3.1, parameters.h; App. B.1.2-B.1.3) --------------------------------------
F_CONTROL = 1000.0  # parameters.h line 7: controller interrupt frequency [Hz]
DT = 1.0 / F_CONTROL  # parameters.h line 11
L_DW = 50.0  # parameters.h line 76: wheel observer gain [1/s]
L_DS = 0.02  # parameters.h line 75: attitude (complementary filter) gain [1/s]
WHEEL_BIAS_SECONDS = 0.5  # estimator_wheel.cpp lines 20-26: n = f/2 samples of the hall speed at rest
GYRO_BIAS_SECONDS = 1.0  # estimator_attitude.cpp lines 33-42: the loop runs f samples (its comment says 0.5 s)


def _where(condition, a, b):
    """``a`` where ``condition`` holds, else ``b``: a float's branch, or numpy's ``where`` on arrays. Both operands
    are evaluated in either form, so a division in them keeps its divisor off zero."""
    if isinstance(condition, (bool, np.bool_)):
        return a if condition else b
    return np.where(condition, a, b)


def wheel_friction(tau_c: float, b_w: float, c_d: float, w):
    """tau_f(omega) of (4.123): sign(w) (tau_c + b_w |w| + c_d w^2), and 0 at w = 0 (as the firmware's
    ``sign`` in ``WheelEstimator::predict``). [N m]; a float takes its branch, an array the same formula with
    numpy's ``sign`` (the same bits: b_w |w| = -(b_w w) exactly for w < 0)."""
    if isinstance(w, float):
        if w > 0.0:
            return tau_c + b_w * w + c_d * w * w
        if w < 0.0:
            return -(tau_c - b_w * w + c_d * w * w)
        return 0.0
    return np.sign(w) * (tau_c + b_w * np.abs(w) + c_d * w * w)


def wheel_predict(theta, omega, tau, I_w: float, tau_c: float, b_w: float, c_d: float, dt: float):
    """The model step (7.7) over one period, friction (4.123) evaluated at the estimate:
    omega_dot = (tau - tau_f(omega)) / I_w, theta += omega dt + omega_dot dt^2 / 2, omega += omega_dot dt.
    Returns (theta, omega); elementwise."""
    wdot = (tau - wheel_friction(tau_c, b_w, c_d, omega)) / I_w
    return theta + omega * dt + 0.5 * wdot * dt * dt, omega + wdot * dt


def wheel_observer_step(theta, omega, bias, tau, measured, I_w: float, tau_c: float, b_w: float, c_d: float,
                        dt: float, l_dw: float):
    """One period of the observer (7.8) on a hall speed: the prediction (7.7), then the discrete feedback
    omega += l_dw dt (omega_m - bias - omega). Returns (theta_hat, omega_hat); elementwise."""
    theta, omega = wheel_predict(theta, omega, tau, I_w, tau_c, b_w, c_d, dt)
    return theta, omega + l_dw * dt * (measured - bias - omega)


class WheelObserver:
    """Observer (7.8) of one reaction wheel: angle theta_hat [rad] and speed omega_hat [rad/s].

    Each ``update(tau, measurement)`` is one controller period ``dt``, in the firmware's order
    (``WheelEstimator::estimate``):

    1. predict with the model (7.7), friction evaluated at the estimate:
       omega_dot = (tau - tau_f(omega_hat)) / I_w,
       theta_hat += omega_hat dt + omega_dot dt^2 / 2,  omega_hat += omega_dot dt;
    2. correct with the measurement taken at the end of the period.

    ``measurement="velocity"`` (the thesis and firmware: the motor driver's hall-sensor speed output) applies
    the discrete form of the feedback l_dw (omega_m - omega_hat) of (7.8): omega_hat += l_dw dt (omega_m -
    omega_hat). The speed error then obeys e+ = (1 - l_dw dt)(1 - dt tau_f'(omega)/I_w) e: a discrete pole
    p = 1 - l_dw dt = 0.95 at 1 kHz (continuous equivalent -ln(p)/dt = 51.3 rad/s, design value l_dw = 50),
    slightly sped up by the viscous/drag slope. The angle is not corrected ("pseudo-estimate", Sec. 7.1.2):
    its error stops growing once the speed error has decayed, but never decays. The thesis has only this one
    gain; there is no second wheel gain in Ch. 7 or in parameters.h.

    ``measurement="angle"`` (an extension for an encoder / joint-angle sensor, not in the thesis) corrects
    both states with the angle residual r = theta_m - theta_hat: theta_hat += l_theta dt r,
    omega_hat += l_omega dt r. The gains put both discrete error poles at p = exp(-l_dw dt) (a double pole,
    i.e. the continuous design s = -l_dw twice): l_theta = (1 - p^2)/dt, l_omega = (1 - p)^2/dt^2
    (95.1 1/s and 2379 1/s^2 at l_dw = 50, dt = 1 ms), unless given explicitly.

    ``calibration_samples`` > 0 (velocity mode only) averages that many first measurements as the speed
    offset with the wheel at rest, as ``WheelEstimator::calibrate`` does (firmware: 0.5 s = 500 samples,
    :data:`WHEEL_BIAS_SECONDS`); during calibration ``update`` returns the initial state unchanged.

    Units: tau [N m] (the torque applied during the period that just ended), I_w [kg m^2], tau_c [N m],
    b_w [N m s/rad], c_d [N m s^2/rad^2], dt [s], l_dw [1/s].
    """

    def __init__(self, I_w: float, tau_c: float = 0.0, b_w: float = 0.0, c_d: float = 0.0, dt: float = DT,
                 l_dw: float = L_DW, measurement: str = "velocity", theta0: float = 0.0, omega0: float = 0.0,
                 calibration_samples: int = 0, l_theta: float | None = None, l_omega: float | None = None):
        if measurement not in ("velocity", "angle"):
            raise ValueError("measurement must be 'velocity' or 'angle'")
        if I_w <= 0.0 or dt <= 0.0 or l_dw <= 0.0:
            raise ValueError("I_w, dt and l_dw must be positive")
        if measurement == "velocity" and l_dw * dt >= 2.0:
            raise ValueError("l_dw * dt >= 2: the discrete observer is unstable")
        self.I_w = float(I_w)
        self.tau_c = float(tau_c)
        self.b_w = float(b_w)
        self.c_d = float(c_d)
        self.dt = float(dt)
        self.l_dw = float(l_dw)
        self.measurement = measurement
        p = math.exp(-self.l_dw * self.dt)
        self.l_theta = float(l_theta) if l_theta is not None else (1.0 - p * p) / self.dt
        self.l_omega = float(l_omega) if l_omega is not None else (1.0 - p) ** 2 / (self.dt * self.dt)
        self.theta = float(theta0)
        self.omega = float(omega0)
        self.bias = 0.0
        self._cal_left = int(calibration_samples) if measurement == "velocity" else 0
        self._cal_n = self._cal_left
        self._cal_sum = 0.0

    @classmethod
    def from_plant(cls, plant, dt: float = DT, **kwargs) -> "WheelObserver":
        """Constants from a ``CubliPlant`` (or anything with I_w, tau_c, b_w, c_d attributes)."""
        return cls(plant.I_w, plant.tau_c, plant.b_w, plant.c_d, dt=dt, **kwargs)

    @property
    def calibrated(self) -> bool:
        return self._cal_left == 0

    def error_poles(self) -> tuple[float, ...]:
        """Discrete poles of the estimation error without friction: (1 - l_dw dt,) in velocity mode, the
        two roots of z^2 - (2 - l_theta dt - l_omega dt^2) z + (1 - l_theta dt) in angle mode."""
        if self.measurement == "velocity":
            return (1.0 - self.l_dw * self.dt,)
        b = 2.0 - self.l_theta * self.dt - self.l_omega * self.dt * self.dt
        c = 1.0 - self.l_theta * self.dt
        disc = b * b - 4.0 * c
        if disc >= 0.0:
            r = math.sqrt(disc)
            return ((b + r) / 2.0, (b - r) / 2.0)
        return (math.sqrt(c), math.sqrt(c))  # complex pair: return the modulus twice

    def update(self, tau: float, measurement: float) -> tuple[float, float]:
        """One period: predict with torque ``tau`` [N m], correct with the wheel speed [rad/s] (velocity
        mode) or wheel angle [rad] (angle mode). Returns (theta_hat, omega_hat)."""
        m = float(measurement)
        if self._cal_left > 0:
            self._cal_sum += m
            self._cal_left -= 1
            if self._cal_left == 0:
                self.bias = self._cal_sum / self._cal_n
            return self.theta, self.omega
        dt = self.dt
        if self.measurement == "velocity":
            theta, w = wheel_observer_step(self.theta, self.omega, self.bias, float(tau), m, self.I_w, self.tau_c,
                                           self.b_w, self.c_d, dt, self.l_dw)
        else:
            theta, w = wheel_predict(self.theta, self.omega, float(tau), self.I_w, self.tau_c, self.b_w, self.c_d, dt)
            r = m - theta
            theta += self.l_theta * dt * r
            w += self.l_omega * dt * r
        self.theta = theta
        self.omega = w
        return theta, w


def _mul(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product a o b (4.34); elementwise."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 + a2 * b0 + a3 * b1 - a1 * b3,
            a0 * b3 + a3 * b0 + a1 * b2 - a2 * b1)


def _exp_step(q0, q1, q2, q3, wx, wy, wz, dt):
    """q o exp([0, w] dt / 2): rotate by the body rate w held over dt (zero-order hold, exact), with
    exp([0, w] dt / 2) = [cos h, w sin(h) / |w|], h = |w| dt / 2, by its series below h = 1e-6 (|w| -> 0). A float
    takes its branch, an array's entries theirs (the same bits)."""
    if isinstance(wx, float):
        n = math.sqrt(wx * wx + wy * wy + wz * wz)
        half = 0.5 * n * dt
        if half < 1e-6:
            c = 1.0 - 0.5 * half * half
            s = 0.5 * dt * (1.0 - half * half / 6.0)
        else:
            c = math.cos(half)
            s = math.sin(half) / n
        return _mul(q0, q1, q2, q3, c, wx * s, wy * s, wz * s)
    n = np.sqrt(wx * wx + wy * wy + wz * wz)
    half = 0.5 * n * dt
    c, s = 1.0 - 0.5 * half * half, 0.5 * dt * (1.0 - half * half / 6.0)
    turning = half >= 1e-6
    if turning.any():  # libm's cos and sin (cubli_mj/elementwise.py) only where they are needed
        c[turning], s[turning] = cos(half[turning]), sin(half[turning]) / n[turning]
    return _mul(q0, q1, q2, q3, c, wx * s, wy * s, wz * s)


def _direction(ax, ay, az, min_accel: float):
    """(|a| >= min_accel, a / |a| there (else a itself: any finite value, unused)). A float takes its branch, an
    array numpy's ``where`` (the same bits)."""
    if isinstance(ax, float):
        an = math.sqrt(ax * ax + ay * ay + az * az)
        if an >= min_accel:
            return True, ax / an, ay / an, az / an
        return False, ax, ay, az
    an = np.sqrt(ax * ax + ay * ay + az * az)
    measured = an >= min_accel
    an = np.where(measured, an, 1.0)
    return measured, ax / an, ay / an, az / an


def _correction_gain(measured, den, l_ds: float):
    """2 l_ds / den where the accelerometer ``measured`` and |den| > 1e-9, else 0 (no correction). A float takes its
    branch, an array numpy's ``where`` (the same bits)."""
    if isinstance(den, float):
        return 2.0 * l_ds / den if measured and abs(den) > 1e-9 else 0.0
    correcting = measured & (np.abs(den) > 1e-9)
    return np.where(correcting, 2.0 * l_ds / np.where(correcting, den, 1.0), 0.0)


def corrected_accel(F_a, b_a, ax, ay, az):
    """F_a (accel - b_a), the accelerometer calibration of (7.24) (``F_a`` 3x3 and ``b_a`` 3 of floats);
    elementwise."""
    dx, dy, dz = ax - b_a[0], ay - b_a[1], az - b_a[2]
    F = F_a
    return (F[0][0] * dx + F[0][1] * dy + F[0][2] * dz,
            F[1][0] * dx + F[1][1] * dy + F[1][2] * dz,
            F[2][0] * dx + F[2][1] * dy + F[2][2] * dz)


def tilt_alignment(q0, q1, q2, q3, ax, ay, az, min_accel: float):
    """The attitude that carries the measured body 'up' ``a`` (specific force) onto world z with zero yaw: the
    shortest rotation [1 + u.e_z, u x e_z] normalized, u = a / |a| (and pi about body x when upside down); q
    unchanged where |a| < ``min_accel`` (no measurement). Elementwise."""
    n = sqrt(ax * ax + ay * ay + az * az)
    missing = n < min_accel
    n = _where(missing, 1.0, n)
    ux, uy, uz = ax / n, ay / n, az / n
    w, x, y = 1.0 + uz, uy, -ux  # u x e_z = (uy, -ux, 0)
    m = sqrt(w * w + x * x + y * y)
    down = m < 1e-9
    m = _where(down, 1.0, m)
    return (_where(missing, q0, _where(down, 0.0, w / m)), _where(missing, q1, _where(down, 1.0, x / m)),
            _where(missing, q2, _where(down, 0.0, y / m)), _where(missing, q3, 0.0))


def attitude_step(q0, q1, q2, q3, wx, wy, wz, ax, ay, az, dt: float, l_ds: float, geometric: bool,
                  min_accel: float):
    """One period of the complementary filter (7.18)-(7.29) (see :class:`ComplementaryFilter`): q_hat o exp(omega_hat
    dt / 2) with the bias-corrected rate omega_hat (7.19), then the accelerometer correction omega_corr = 2 l_ds s_e
    (7.18) over dt from the calibrated specific force ``a`` (7.24) (``geometric``: s_e = tan(theta/2) n, else the
    firmware's tan(theta) n; none where |a| < ``min_accel`` or its denominator is below 1e-9), renormalized.
    Returns q_hat; elementwise."""
    q0, q1, q2, q3 = _exp_step(q0, q1, q2, q3, wx, wy, wz, dt)
    measured, mx, my, mz = _direction(ax, ay, az, min_accel)
    # predicted body 'up': R(q)^T e_z
    px = 2.0 * (q1 * q3 - q0 * q2)
    py = 2.0 * (q2 * q3 + q0 * q1)
    pz = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    cx = my * pz - mz * py
    cy = mz * px - mx * pz
    cz = mx * py - my * px
    d = mx * px + my * py + mz * pz
    k = _correction_gain(measured, 1.0 + d if geometric else d, l_ds)
    q0, q1, q2, q3 = _exp_step(q0, q1, q2, q3, k * cx, k * cy, k * cz, dt)  # k = 0: the identity
    n = sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    return q0 / n, q1 / n, q2 / n, q3 / n


class ComplementaryFilter:
    """Bobrow's quaternion complementary filter (Sec. 7.2, (7.18)-(7.29); ``AttitudeEstimator``).

    Per ``update(gyro, accel)`` (one period ``dt``):

    1. omega_hat = gyro - b_g ((7.19) with (7.21), F_g = I as the thesis assumes); predict
       q_hat <- q_hat o exp(omega_hat dt / 2) (the firmware integrates q_dot = q o omega / 2 with explicit
       Euler and renormalizes; the two differ by O((|omega| dt)^3) per step);
    2. correct with the accelerometer: u_m = F_a (accel - b_a) / |.| (the measured "up" direction in the body
       frame, (7.24)), u_p = R(q_hat)^T e_z (the predicted one), and the body rate
       omega_corr = 2 l_ds s_e (7.18) applied over dt, where s_e is the Gibbs vector of the error rotation
       that carries the estimate onto the measurement:

       - ``correction="geometric"`` (default): s_e = u_m x u_p / (1 + u_m . u_p) = tan(theta/2) n, the
         Gibbs vector of the true tilt error quaternion q_e = q_hat-bar o q of (7.13) restricted to tilt.
         The tilt error theta then obeys d/dt sin(theta/2) = -l_ds sin(theta/2) exactly (the (7.15) design:
         time constant 1/l_ds = 50 s), from any error below 180 deg.
       - ``correction="firmware"``: s_e = u_m x u_p / (u_m . u_p) = tan(theta) n, what the firmware's
         "measurement quaternion" q_m = g-bar o q_hat o a_c ((7.29) with q_hat on the right) produces: its
         error q_hat-bar o q_m = [cos theta, sin theta n] carries twice the tilt angle. Then
         d/dt sin(theta) = -2 l_ds sin(theta): time constant 1/(2 l_ds) = 25 s, singular at 90 deg, and an
         estimate more than 90 deg off converges to the upside-down attitude.

       Yaw (rotation about the vertical) is not observable from the accelerometer and is not corrected.
       If |accel| is below ``min_accel`` (free fall) the correction is skipped.

    ``calibration_samples`` (default: :data:`GYRO_BIAS_SECONDS` / dt = 1000, as the firmware's loop) first
    updates average the gyro as b_g with the Cubli at rest; during them ``update`` returns the initial
    ``q0`` and zero rate. ``align_on_calibration=True`` (not in the firmware, which starts at identity) also
    sets q_hat to the tilt of the mean accelerometer reading, with zero yaw, when calibration ends.
    :meth:`calibrate` does the same from recorded arrays.

    Units: gyro [rad/s] body frame, accel [m/s^2] specific force body frame, dt [s], l_ds [1/s];
    ``F_a`` (3x3, nested sequences or array) and ``b_a`` (3) are the accelerometer calibration of (7.24)
    (see ``controllers.cubli.imu_calibration.calibrate_accelerometer``), in this specific-force convention.
    """

    def __init__(self, dt: float = DT, l_ds: float = L_DS, q0=(1.0, 0.0, 0.0, 0.0),
                 calibration_samples: int | None = None, correction: str = "geometric", F_a=None, b_a=None,
                 gyro_bias=(0.0, 0.0, 0.0), align_on_calibration: bool = False, min_accel: float = 0.5):
        if correction not in ("geometric", "firmware"):
            raise ValueError("correction must be 'geometric' or 'firmware'")
        if dt <= 0.0 or l_ds < 0.0:
            raise ValueError("dt must be positive and l_ds nonnegative")
        self.dt = float(dt)
        self.l_ds = float(l_ds)
        self.correction = correction
        w, x, y, z = (float(v) for v in q0)
        n = math.sqrt(w * w + x * x + y * y + z * z)
        self.q0, self.q1, self.q2, self.q3 = w / n, x / n, y / n, z / n
        self.omega_hat = (0.0, 0.0, 0.0)
        self.bias = tuple(float(v) for v in gyro_bias)
        F = F_a if F_a is not None else ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
        self.F_a = tuple(tuple(float(F[i][j]) for j in range(3)) for i in range(3))
        self.b_a = tuple(float(v) for v in (b_a if b_a is not None else (0.0, 0.0, 0.0)))
        self.align_on_calibration = bool(align_on_calibration)
        self.min_accel = float(min_accel)
        if calibration_samples is None:
            calibration_samples = int(round(GYRO_BIAS_SECONDS / self.dt))
        self._cal_n = int(calibration_samples)
        self._cal_left = self._cal_n
        self._gsum = [0.0, 0.0, 0.0]
        self._asum = [0.0, 0.0, 0.0]

    # -- helpers ---------------------------------------------------------------------------------------------
    @property
    def q(self) -> tuple[float, float, float, float]:
        return (self.q0, self.q1, self.q2, self.q3)

    @property
    def calibrated(self) -> bool:
        return self._cal_left == 0

    def tilt_time_constant(self) -> float:
        """Small-angle time constant [s] of the tilt error without gyro errors: 1/l_ds (geometric) or
        1/(2 l_ds) (firmware)."""
        return 1.0 / (self.l_ds if self.correction == "geometric" else 2.0 * self.l_ds)

    def _corrected_accel(self, ax, ay, az):
        return corrected_accel(self.F_a, self.b_a, ax, ay, az)

    def _align(self, ax, ay, az):
        """q_hat = the shortest rotation carrying the measured body 'up' onto world z (zero yaw)."""
        self.q0, self.q1, self.q2, self.q3 = tilt_alignment(self.q0, self.q1, self.q2, self.q3, ax, ay, az,
                                                            self.min_accel)

    def calibrate(self, gyro_samples, accel_samples=None) -> None:
        """Batch version of the start-up calibration: b_g = mean of ``gyro_samples`` (N x 3, at rest); with
        ``align_on_calibration`` and ``accel_samples`` also the initial tilt. Ends any streaming calibration."""
        rows = [tuple(float(v) for v in r) for r in gyro_samples]
        if not rows:
            raise ValueError("no gyro samples")
        n = len(rows)
        self.bias = tuple(sum(r[i] for r in rows) / n for i in range(3))
        if self.align_on_calibration and accel_samples is not None:
            arows = [self._corrected_accel(*(float(v) for v in r)) for r in accel_samples]
            m = len(arows)
            self._align(*(sum(r[i] for r in arows) / m for i in range(3)))
        self._cal_left = 0

    # -- the filter ------------------------------------------------------------------------------------------
    def update(self, gyro, accel):
        """One period: ``gyro`` [rad/s] and ``accel`` [m/s^2] (specific force), both body frame, 3 values.
        Returns (q_hat, omega_hat) as tuples of floats."""
        gx, gy, gz = float(gyro[0]), float(gyro[1]), float(gyro[2])
        ax, ay, az = corrected_accel(self.F_a, self.b_a, float(accel[0]), float(accel[1]), float(accel[2]))
        if self._cal_left > 0:
            s = self._gsum
            s[0] += gx
            s[1] += gy
            s[2] += gz
            a = self._asum
            a[0] += ax
            a[1] += ay
            a[2] += az
            self._cal_left -= 1
            if self._cal_left == 0:
                n = self._cal_n
                self.bias = (s[0] / n, s[1] / n, s[2] / n)
                if self.align_on_calibration:
                    self._align(a[0] / n, a[1] / n, a[2] / n)
            return self.q, (0.0, 0.0, 0.0)
        bx, by, bz = self.bias
        wx, wy, wz = gx - bx, gy - by, gz - bz
        self.q0, self.q1, self.q2, self.q3 = attitude_step(self.q0, self.q1, self.q2, self.q3, wx, wy, wz, ax, ay, az,
                                                           self.dt, self.l_ds, self.correction == "geometric",
                                                           self.min_accel)
        self.omega_hat = (wx, wy, wz)
        return self.q, self.omega_hat


class FirmwareEstimator:
    """What the Cubli's controller sees on the real robot (App. B main loop): the complementary filter on the
    IMU and one :class:`WheelObserver` per wheel on the hall speeds, in the Cubli's state layout.

    ``reset(held_reading)`` is the start-up with the robot held still: ``calibration_samples`` readings from
    ``held_reading()`` give the gyro bias (``AttitudeEstimator::calibrate``), the initial tilt (the measured "up"
    direction, with no rotation about it: the twist-free attitude, which is how the thesis's initial states
    (4.139) are built) and the hall-sensor offsets (``WheelEstimator``, half as many samples; the sensor model
    has no hall offset, so this averages the noise and quantization of the wheels at rest). Each call
    ``(t, reading, applied_torque)`` then runs one period, wheels first with the torque applied over the period
    just ended, and returns (qpos, qvel) = ([q_hat, theta_hat], [omega_hat, omega_w_hat]) as lists of floats.
    The gyro and accelerometer are read in the body frame (the IMU nominally aligned with the body axes).
    :meth:`batched` gives the same estimator for a fleet's N runs (:class:`BatchedFirmwareEstimator`).
    """

    name = "complementary"

    def __init__(self, plant, dt: float = DT, l_ds: float = L_DS, l_dw: float = L_DW, correction: str = "geometric",
                 calibration_samples: int | None = None, F_a=None, b_a=None):
        self.plant, self.dt, self.l_ds, self.l_dw = plant, float(dt), float(l_ds), float(l_dw)
        self.correction, self.F_a, self.b_a = correction, F_a, b_a
        self.calibration_samples = int(round(GYRO_BIAS_SECONDS / dt)) if calibration_samples is None \
            else int(calibration_samples)
        if self.calibration_samples < 1:
            raise ValueError("the start-up calibration needs at least one sample")

    def reset(self, held_reading, qpos0=None) -> None:
        """Start-up at rest (see the class docstring); ``qpos0`` is not used: the filter finds the tilt itself and
        its heading is the twist-free one."""
        n = self.calibration_samples
        readings = [held_reading() for _ in range(n)]
        self.filter = self.new_filter()
        self.filter.calibrate([r.gyro for r in readings], [r.accel for r in readings])
        self.wheels = [self.new_wheel_observer() for _ in range(3)]
        half = self.wheel_calibration_samples
        for k, observer in enumerate(self.wheels):  # the hall offsets, from the first half of the rest period
            observer.bias = sum(r.wheels[k] for r in readings[:half]) / half

    @property
    def wheel_calibration_samples(self) -> int:
        """How many of the rest readings give the hall offsets: the first half (``WheelEstimator``)."""
        return max(1, self.calibration_samples // 2)

    def new_filter(self) -> ComplementaryFilter:
        """The complementary filter before its start-up calibration (which aligns it on the measured tilt)."""
        return ComplementaryFilter(self.dt, self.l_ds, calibration_samples=0, correction=self.correction,
                                   F_a=self.F_a, b_a=self.b_a, align_on_calibration=True)

    def new_wheel_observer(self) -> WheelObserver:
        """One wheel's observer (7.8) before its hall offset is set."""
        return WheelObserver.from_plant(self.plant, self.dt, l_dw=self.l_dw)

    def batched(self, n: int) -> "BatchedFirmwareEstimator":
        """This estimator for ``n`` runs at once (a fleet's), equal run by run to ``n`` copies of it."""
        return BatchedFirmwareEstimator(self, n)

    def __call__(self, t, reading, applied_torque):
        first, second, third = self.wheels
        measured = reading.wheels
        theta1, omega1 = first.update(applied_torque[0], measured[0])
        theta2, omega2 = second.update(applied_torque[1], measured[1])
        theta3, omega3 = third.update(applied_torque[2], measured[2])
        (q0, q1, q2, q3), (wx, wy, wz) = self.filter.update(reading.gyro, reading.accel)
        return [q0, q1, q2, q3, theta1, theta2, theta3], [wx, wy, wz, omega1, omega2, omega3]


def _sequential_mean(x: np.ndarray) -> np.ndarray:
    """The mean over axis 1 of ``x`` (n, samples, ...), summed sample after sample by Python's ``sum`` as the single
    run's calibration sums its readings (numpy's pairwise sum rounds differently); shape (n, ...)."""
    count = x.shape[1]
    rows = np.moveaxis(x, 1, -1).reshape(-1, count).tolist()
    return np.array([sum(row) for row in rows]).reshape(x.shape[:1] + x.shape[2:]) / count


class BatchedFirmwareEstimator:
    """:class:`FirmwareEstimator` for ``n`` runs at once (a fleet), run by run the same numbers: each run's state
    (q_hat, the gyro bias b_g, theta_hat and omega_hat of the wheels, the hall offsets) is a row of an array, and
    a call steps the rows of its runs with the same elementwise functions as the single run's filter
    (:func:`attitude_step`, (7.18)-(7.29)) and observers (:func:`wheel_observer_step`, (7.8)).

    ``reset(runs, gyro, accel, wheels, qpos0)`` is the start-up at rest of the runs ``runs`` (k,), from their
    ``calibration_samples`` static readings as (k, samples, 3) arrays (the gyro bias and the aligned tilt from all of
    them, the hall offsets from the first ``wheel_calibration_samples``: :meth:`FirmwareEstimator.reset`); each call
    ``(t, runs, gyro, accel, wheels, applied_torque)`` runs one period for the runs ``runs`` (k,) on their readings
    (k, 3) and the torques (k, 3) applied over the period just ended, and returns (qpos (k, 7), qvel (k, 6)).
    """

    def __init__(self, estimator: FirmwareEstimator, n: int):
        self.n = int(n)
        self.calibration_samples = estimator.calibration_samples
        self.wheel_calibration_samples = estimator.wheel_calibration_samples
        # the single run's objects hold the constants (and the filter its attitude before the alignment)
        self._filter, self._wheel = estimator.new_filter(), estimator.new_wheel_observer()
        self.q, self.gyro_bias = np.full((self.n, 4), np.nan), np.full((self.n, 3), np.nan)
        self.theta, self.omega, self.wheel_bias = (np.full((self.n, 3), np.nan) for _ in range(3))

    def reset(self, runs: np.ndarray, gyro: np.ndarray, accel: np.ndarray, wheels: np.ndarray, qpos0=None) -> None:
        """The start-up of the runs ``runs`` from their static readings (see the class docstring); ``qpos0`` is not
        used, as in :meth:`FirmwareEstimator.reset`."""
        f, w, k = self._filter, self._wheel, len(runs)
        self.gyro_bias[runs] = _sequential_mean(gyro)  # ComplementaryFilter.calibrate
        up = corrected_accel(f.F_a, f.b_a, accel[..., 0], accel[..., 1], accel[..., 2])
        ax, ay, az = _sequential_mean(np.stack(up, axis=-1)).T
        q0, q1, q2, q3 = (np.full(k, v) for v in f.q)
        self.q[runs] = np.column_stack(tilt_alignment(q0, q1, q2, q3, ax, ay, az, f.min_accel))
        self.wheel_bias[runs] = _sequential_mean(wheels[:, :self.wheel_calibration_samples])
        self.theta[runs], self.omega[runs] = w.theta, w.omega

    def __call__(self, t, runs, gyro: np.ndarray, accel: np.ndarray, wheels: np.ndarray,
                 applied_torque: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        f, w = self._filter, self._wheel
        theta, omega = wheel_observer_step(self.theta[runs], self.omega[runs], self.wheel_bias[runs], applied_torque,
                                           wheels, w.I_w, w.tau_c, w.b_w, w.c_d, w.dt, w.l_dw)
        rate = gyro - self.gyro_bias[runs]  # omega_hat (7.19)
        ax, ay, az = corrected_accel(f.F_a, f.b_a, accel[:, 0], accel[:, 1], accel[:, 2])
        q = self.q[runs]
        q = np.column_stack(attitude_step(q[:, 0], q[:, 1], q[:, 2], q[:, 3], rate[:, 0], rate[:, 1], rate[:, 2],
                                          ax, ay, az, f.dt, f.l_ds, f.correction == "geometric", f.min_accel))
        self.q[runs], self.theta[runs], self.omega[runs] = q, theta, omega
        return np.hstack([q, theta]), np.hstack([rate, omega])
