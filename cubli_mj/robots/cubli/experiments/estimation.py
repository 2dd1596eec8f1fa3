"""Bobrow §9.1 with the estimators in the loop: the Cubli "did not stabilize at 0 deg inclination but around
4 deg ... probably due to construction imperfections or sensor misalignment. However, because the reaction wheels
angular displacements and velocities are also being feed-backed, the controller was able to find the real
equilibrium position."

Here the controller acts on the firmware's estimates (``--estimator complementary``: the complementary filter
(7.18)-(7.29) on a 119 Hz IMU with noise, the wheel observer (7.8) on 12-bit hall speeds), and the accelerometer
is misaligned by 4 deg about the horizontal axis e_u of (4.132): the start-up calibration and the filter then
agree on an attitude 4 deg from the true one, which is the "sensor misalignment" reading of §9.1. (The centre of
mass reading is bobrow-9.1-disturbance-rejection's.)
"""

from __future__ import annotations

import numpy as np

from cubli_mj import experiments as ex
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.experiments.ch8 import tilt_deg
from cubli_mj.robots.cubli.robot import ROBOT
from cubli_mj.run import estimation_errors

MISALIGNMENT_DEG = 4.0
DURATION = 20.0
START_TILT_DEG = 10.0


def _misaligned(deg: float) -> tuple[str, ...]:
    axis = conventions.E_UP * deg
    return (f"sensors.accel_misalignment_deg=[{float(axis[0])!r}, {float(axis[1])!r}, {float(axis[2])!r}]",)


def _run(controller: str, label: str) -> ex.SimRun:
    return ex.logged_run("cubli", label, DURATION, controller=controller, tilt_deg=START_TILT_DEG,
                       overrides=_misaligned(MISALIGNMENT_DEG), estimator="complementary")


def imu_misalignment() -> ex.Outcome:
    """§9.1's claims on the estimators with the misaligned accelerometer: (6.37) (``nonlinear-angle``) against
    (6.28) (``nonlinear``), released from 10 deg."""
    angle = _run("nonlinear-angle", "wheel velocity and angle feedback (6.37)")
    velocity = _run("nonlinear", "wheel velocity feedback (6.28)")
    e = estimation_errors(ROBOT, angle.trajectory)
    true_tilt, estimated_tilt = float(e["tilt"][-1]), float(e["tilt_estimated"][-1])
    wheels = float(np.linalg.norm(angle.trajectory.qvel[-1, 3:]))
    peak_wheels = float(np.linalg.norm(angle.trajectory.qvel[:, 3:], axis=1).max())
    fell = velocity.trajectory.diverged
    claims = [
        ex.within("with wheel angle and velocity feedback the controller finds the real equilibrium (§9.1)",
                  f"true tilt after {DURATION:g} s [deg]", true_tilt, upper=0.2,
                  if_agrees=f"the robot itself reads {estimated_tilt:.2f} deg, the thesis's 'around 4 deg'; 0.2 deg "
                            "is the settling band of the 10 deg release (2 %)",
                  if_differs="the misaligned estimate holds the Cubli off its equilibrium"),
        ex.within("the wheel velocities also decay to zero (§9.1)", "wheel speed norm at the end [rad/s]", wheels,
                  upper=0.02 * peak_wheels,
                  if_agrees=f"from a peak of {peak_wheels:.0f} rad/s",
                  if_differs="the wheels keep turning"),
        ex.holds("the wheel angle feedback is what finds it: with velocity feedback alone (6.28) the offset needs "
                 "more wheel speed than the motors have (see bobrow-9.1-disturbance-rejection)",
                 "the velocity-feedback run falls", fell,
                 evidence=velocity.trajectory.divergence_reason or
                 f"final tilt {velocity.summary['final_tilt_deg']:.2f} deg",
                 if_differs="velocity feedback alone also balanced with the misaligned IMU"),
    ]
    fig, axes = ex.figure(3, 1, f"Bobrow 9.1: IMU misaligned by {MISALIGNMENT_DEG:g} deg, controllers on the "
                                 "complementary filter and wheel observer", row_height_in=2.2)
    for run, style in ((angle, "-"), (velocity, "--")):
        t = run.trajectory.t
        ee = estimation_errors(ROBOT, run.trajectory)
        axes[0, 0].plot(t, tilt_deg(run.trajectory), style, label=f"true, {run.label}")
        axes[0, 0].plot(t, ee["tilt_estimated"], style, label=f"estimated, {run.label}")
        axes[1, 0].plot(t, np.linalg.norm(run.trajectory.qvel[:, 3:], axis=1), style, label=run.label)
        axes[2, 0].plot(t, ee["tilt_error"], style, label=run.label)
    for ax, name in zip(axes[:, 0], ("tilt [deg]", "|wheel speeds| [rad/s]", "tilt estimation error [deg]")):
        ax.set_ylabel(name)
        ax.legend(fontsize="x-small")
    axes[0, 0].set_ylim(-1, 12)
    axes[2, 0].set_xlabel("time [s]")
    return ex.Outcome(claims, {"fig66-imu-misalignment": fig}, [angle.logged, velocity.logged],
                      {"misalignment_deg": MISALIGNMENT_DEG, "true_tilt_deg": true_tilt,
                       "estimated_tilt_deg": estimated_tilt, "final_wheel_speed_norm_rad_s": wheels,
                       "velocity_feedback_diverged": fell,
                       "max_tilt_estimation_error_deg": float(e["tilt_error"].max())})


EXPERIMENTS = [
    ex.Experiment("bobrow-9.1-imu-misalignment", "cubli", "Bobrow §9.1, Fig. 66",
                  "a 4 deg IMU misalignment, the controllers on the estimators: wheel feedback finds the true "
                  "equilibrium", imu_misalignment),
]
