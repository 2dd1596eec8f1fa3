"""Estimation in a fleet: the controllers of N runs stepped together on a ``mujoco.batch.Batch``
(``cubli_mj/fleet.py``) act on estimates from the runs' simulated sensors, as the single path's controller does
(:meth:`cubli_mj.simulation.Simulation.set_estimation`), run by run the same numbers.

:class:`FleetEstimation` holds the sensors of the N runs (:class:`cubli_mj.sensors.BatchedSensors`: each run's
noise from its own seed, the same sample-and-hold clocks) and the N-run form of the sim's estimator (an estimator
that has one says so with a ``batched(n)`` method; the Cubli's firmware estimator, complementary filter (7.18)-(7.29)
and wheel observers (7.8), does: ``controllers/cubli/estimators.py``).

Timing. In the single path the estimator reads the sensors in the control callback at the first dynamics
evaluation of a tick's step: MuJoCo has just evaluated the position and velocity sensors (the gyro, the wheel speeds)
at the current state, while the accelerometer still holds the previous evaluation's value, at the state one physics
step earlier under the torque then held (``cubli_mj/sensors.py``). A batch stepped with
``step(..., stage=mjSTAGE_VEL)`` holds the same: its position and velocity sensors at the new state, its
acceleration sensors those of the last substep (tests/test_fleet_cubli.py measures the sensordata rows equal to the
callback's, bit for bit). So

* the batch must be stepped with ``stage=mjSTAGE_VEL`` between ticks (with ``mjSTAGE_NONE`` every sensor is one
  step old);
* at the first tick the accelerometer is that of ``mj_forward`` at the initial state with zero torque (the single
  path's ``set_state``): :meth:`FleetEstimation.start` runs that forward on the batch.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from cubli_mj.params import ParamError
from cubli_mj.sensors import SITE, BatchedSensors

#: runs calibrated together at a start (their static readings: 1000 samples of 9 values each at the Cubli's defaults)
CALIBRATION_GROUP = 256


class FleetEstimation:
    """The sensors and the estimator of ``n`` runs of ``sim`` (a :class:`cubli_mj.Sim` built with an estimator, e.g.
    a fleet's ``fleet.sim``), run r's sensor noise drawn from ``seeds[r]`` as a single run with that seed draws it.

    :meth:`start` before a run, :meth:`estimate` at every control tick; :meth:`batched_form` says whether a sim's
    estimator has an N-run form (None: it does not, and this class refuses it).
    """

    def __init__(self, sim, n: int, seeds: Sequence[int]):
        batched = self.batched_form(sim)
        if batched is None:
            raise ParamError(f"the {sim.robot.name}'s estimator {sim.estimator!r} has no batched form for a fleet")
        seeds = np.asarray(seeds)
        if seeds.shape != (n,) or seeds.dtype.kind not in "iu":
            raise ParamError(f"seeds: expected {n} whole numbers, one per run, got an array of shape {seeds.shape}")
        sensors = sim.simulation.sensors
        self.n = n
        self.sensors = BatchedSensors(sim.model, sensors.imu, sensors.wheels, seeds.tolist(), sensors.gravity)
        self.estimator = batched(n)
        self._site = sim.model.site(SITE).id

    @staticmethod
    def batched_form(sim) -> Callable | None:
        """``n -> the N-run form of sim's estimator`` (its ``batched`` method), or None when sim has no estimator,
        its estimator has no batched form, or its sensors have none (:meth:`BatchedSensors.supports`)."""
        simulation = sim.simulation
        if simulation.estimator is None or not BatchedSensors.supports(simulation.sensors.wheels):
            return None
        return getattr(simulation.estimator, "batched", None)

    def start(self, batch, qpos0: np.ndarray) -> None:
        """Before a run, once ``batch`` holds every run's initial state (``qpos0`` (n, nq), the velocities, zero
        torque): runs ``mj_forward`` on every run (the first accelerometer sample's state, see the module docstring),
        resets the sensors to their seeds and the estimators, which calibrate on static readings at each run's
        initial pose (the IMU site's attitude there), as :meth:`Simulation.start` does for one run."""
        qpos0 = np.asarray(qpos0, float)
        if not np.array_equal(batch.bind("qpos"), qpos0):
            raise ValueError("FleetEstimation.start: the batch does not hold qpos0; set the initial states first")
        batch.forward()
        R0 = batch.bind("site_xmat")[:, self._site].reshape(self.n, 3, 3)
        self.sensors.reset()
        for start in range(0, self.n, CALIBRATION_GROUP):  # a group at a time: the readings take memory
            runs = np.arange(start, min(start + CALIBRATION_GROUP, self.n))
            readings = self.sensors.static_readings(runs, R0[runs], self.estimator.calibration_samples)
            self.estimator.reset(runs, *readings, qpos0[runs])

    def estimate(self, t: float, batch, runs: np.ndarray, commanded: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """At a control tick: the estimated (qpos (k, nq), qvel (k, nv)) of the runs ``runs`` (k,) from ``batch``'s
        current sensordata rows of those runs (stepped with ``stage=mjSTAGE_VEL``), ``commanded`` (k, nu) each run's
        previous request within the torque limit (what the single path's estimator is given).

        The sensors sample on each run's own clock, the batch's ``time`` (the single path's ``data.time``, to the
        bit); ``t`` [s], the tick's time, is what the estimator is told, as in the single path."""
        runs = np.asarray(runs)
        gyro, accel, wheels = self.sensors.read(runs, batch.bind("time")[runs], batch.bind("sensordata")[runs])
        return self.estimator(t, runs, gyro, accel, wheels, np.asarray(commanded, float))
