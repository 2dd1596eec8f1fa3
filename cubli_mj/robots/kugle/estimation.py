"""The Kugle's estimators in the loop: Jespersen's QEKF (App. M) and VEKF (App. N) of ``controllers/kugle/`` fed
by the MuJoCo sensors, their estimate handed to the controllers in MuJoCo's layout (the controllers then convert
it to the thesis's state (5.97) as they do the true state).

* ``qekf``: the attitude q and body rate omega from the QEKF (gyro and accelerometer at 200 Hz); the ball's
  position and velocity are not estimated and reach the controller as zero, so only controllers that do not use
  them may run on it (the sliding-mode controller and the balance LQR; the velocity LQR needs ``qekf+vekf``).
* ``qekf+vekf``: and the ball's velocity from the VEKF (encoder ticks, the accelerometer, the QEKF's q, qdot and
  their covariances (N.34)); its position is the velocity integrated, as the thesis does.

Start-up: the robot held still for ``[estimator] calibration_s``: the mean gyro initializes the QEKF's bias state
and the mean accelerometer its tilt; the heading at start is taken as known (the thesis gives the QEKF a heading
from Vicon/SLAM at start, M.9), since no sensor here measures it.
"""

from __future__ import annotations

import math

import numpy as np

from cubli_mj import quaternion as quat

ESTIMATORS = ("qekf", "qekf+vekf")


def tilt_quaternion(up_body, heading: float) -> np.ndarray:
    """The body attitude (body -> world) whose body-frame "up" is ``up_body`` and whose heading (M.36) is
    ``heading``: the twist-free tilt, then the rotation about the world vertical that sets the heading."""
    u = np.asarray(up_body, float) / np.linalg.norm(up_body)
    tilt = np.array([1.0 + u[2], u[1], -u[0], 0.0])  # the shortest rotation carrying u onto world z
    tilt /= np.linalg.norm(tilt)
    from cubli_mj.controllers.kugle.qekf import heading as heading_of

    yaw = heading - heading_of(tilt)
    return quat.multiply(np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]), tilt)


class KugleEstimator:
    """``qekf`` or ``qekf+vekf`` (see the module docstring) as the simulation's estimator."""

    def __init__(self, name: str, plant, dt: float, calibration_samples: int, counts_per_rev: float,
                 body_quaternion, to_model_state):
        """``body_quaternion(qpos)``: the body's attitude in the model's qpos; ``to_model_state(x)``: the model's
        (qpos, qvel) of a thesis state (5.97), the estimate handed to the controllers."""
        from cubli_mj.controllers.kugle.qekf import QEKF
        from cubli_mj.controllers.kugle.vekf import VEKF

        self.name, self.plant, self.dt = name, plant, float(dt)
        self.body_quaternion, self.to_model_state = body_quaternion, to_model_state
        self.calibration_samples = int(calibration_samples)
        self.counts_per_rev = float(counts_per_rev)  # the encoders' (the VEKF's model has plant.n_ticks)
        self.qekf = QEKF(dt=self.dt)
        self.vekf = VEKF.from_plant(plant, dt=self.dt) if name == "qekf+vekf" else None

    def reset(self, held_reading, qpos0) -> None:
        from cubli_mj.controllers.kugle.qekf import heading

        readings = [held_reading() for _ in range(self.calibration_samples)]
        gyro = np.mean([r.gyro for r in readings], axis=0)
        accel = np.mean([r.accel for r in readings], axis=0)
        q0 = tilt_quaternion(accel, heading(np.array(self.body_quaternion(qpos0))))
        self.qekf.reset(q0=q0, bias0=gyro)
        if self.vekf is not None:
            self.vekf.reset(position=np.asarray(qpos0[:2], float),
                            ticks0=self._ticks(readings[-1].wheels))

    def _ticks(self, wheel_angles) -> np.ndarray:
        """The encoder counts of the wheel angles (the sensor model already put them on its tick grid with the
        rounding of (N.1), so this recovers the integers)."""
        return np.rint(np.asarray(wheel_angles, float) * (self.counts_per_rev / (2.0 * math.pi)))

    def __call__(self, t, reading, applied_torque):
        self.qekf.update(reading.gyro, reading.accel)
        q, dq = self.qekf.q, self.qekf.dq
        if self.vekf is not None:
            self.vekf.update(self._ticks(reading.wheels), q, dq, reading.accel, self.qekf.cov_q, self.qekf.cov_dq)
            position, velocity = self.vekf.position, self.vekf.velocity
        else:
            position, velocity = np.zeros(2), np.zeros(2)
        x = np.concatenate([position, q, velocity, dq])
        qpos, qvel = self.to_model_state(x)
        return qpos.tolist(), qvel.tolist()
