"""The Kugle's cross-checks so far (issue 4, in progress): the ``ideal`` MuJoCo model against the analytic model
of Ch. 5 (``analytic.py``, derived with sympy) and against the thesis's assumptions (§3.2). The linearization
against (J.7)/(J.8), the planar model and (S.10) are still to come.

The ball-floor contact is the only departure from the thesis in the ``ideal`` model (design.md): torsional
friction stops yaw spin and the noslip solver suppresses slip. At static states the two models agree to the
contact's softness; at moving states they agree when the wheel inertia is zero and differ by terms of order
J_w (r_k/r_w)^2 |omega|^2 when it is not: MuJoCo treats the wheels as inertia on the body's rotation relative to
the ball (d'Alembert on the nonholonomic omniwheel constraint), while Ch. 5 substitutes the wheel rates into the
Lagrangian before applying Euler-Lagrange. Which is right is an open question of issue 4; the check reports the
size of the difference.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from cubli_mj import quaternion as quat
from cubli_mj.checks import CheckResult
from cubli_mj.params import Params
from cubli_mj.robots.kugle import builder
from cubli_mj.robots.kugle.analytic import KugleAnalytic
from cubli_mj.robots.kugle.plant import KuglePlant

#: the parameters whose zeroing removes the wheels' inertia (J_ow, the rotor and the gear)
WHEEL_INERTIA_KEYS = ("wheels.inertia", "motor.rotor_inertia", "motor.gear_inertia")


def random_states(analytic: KugleAnalytic, n: int, seed: int, speed: float = 0.0, tilt: float = 0.3):
    """Seeded thesis states (ball anywhere, body tilted up to ``tilt`` rad, any yaw, velocities of size
    ``speed``), torques within the limit and a random ball orientation (which the thesis does not track)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yaw = quat.from_axis_angle([0, 0, 1], rng.uniform(-math.pi, math.pi))
        q = quat.multiply(yaw, quat.from_axis_angle(rng.normal(size=3), rng.uniform(0.0, tilt)))
        x = analytic.state(rng.normal(size=2), q, speed * rng.normal(size=2), speed * rng.normal(size=3))
        ball = quat.from_axis_angle(rng.normal(size=3), rng.uniform(-math.pi, math.pi))
        yield x, rng.uniform(-1.6, 1.6, 3), ball


def qacc_errors(plant: KuglePlant, model, states) -> list[tuple[float, float]]:
    """(max |MuJoCo - thesis|, max |thesis|) of the accelerations chidd (5.98) at each state."""
    analytic = KugleAnalytic(plant)
    data = mujoco.MjData(model)
    out = []
    for x, tau, ball in states:
        qpos, qvel = builder.mujoco_state(plant, x, ball)
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, tau
        mujoco.mj_forward(model, data)
        if data.ncon != 1 or not data.efc_force[0] > 0.0:
            raise RuntimeError("the ball must stay on the floor at the compared states")
        a_mj = builder.thesis_accelerations(data.qpos, data.qvel, data.qacc)
        a_th = analytic.accelerations(x, tau)
        out.append((float(np.abs(a_mj - a_th).max()), float(np.abs(a_th).max())))
    return out


def rolling_under_random_torques(plant: KuglePlant, model, tilt: float, seconds: float = 1.0, seed: int = 2):
    """Largest contact-point slip [m/s] and ball yaw rate [rad/s] over a run with random torques."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[7:11] = quat.from_axis_angle([1.0, 0.5, 0.0], tilt)
    rng = np.random.default_rng(seed)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    slip = yaw = 0.0
    for _ in range(int(round(seconds / model.opt.timestep))):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
        w = quat.rotate(data.qpos[3:7], data.qvel[3:6])  # the ball's angular velocity in the world
        v_contact = data.qvel[0:3] + np.cross(w, [0.0, 0.0, -plant.r_k])
        slip = max(slip, float(np.linalg.norm(v_contact[:2])))
        yaw = max(yaw, abs(float(w[2])))
    return slip, yaw


def run_all(params: Params) -> list[CheckResult]:
    plant = KuglePlant.from_params(params)
    model = builder.compile_model(params)
    analytic = KugleAnalytic(plant)
    expected = plant.J_w * plant.ratio**2 * np.diag(plant.C.T @ plant.C)
    armature = builder.armature_from_model(model)
    data = mujoco.MjData(model)
    wheel_err = 0.0
    for x, tau, ball in random_states(analytic, 5, seed=1, speed=1.0):
        data.qpos[:], data.qvel[:] = builder.mujoco_state(plant, x, ball)
        mujoco.mj_forward(model, data)
        wheel_err = max(wheel_err, float(np.abs(data.actuator_velocity - analytic.wheel_rates(x)).max()))
    slip, yaw = rolling_under_random_torques(plant, model, tilt=0.1)
    static = qacc_errors(plant, model, random_states(analytic, 12, seed=5))
    params0 = params.with_overrides({key: 0.0 for key in WHEEL_INERTIA_KEYS})
    plant0 = KuglePlant.from_params(params0)
    moving0 = qacc_errors(plant0, builder.compile_model(params0), random_states(KugleAnalytic(plant0), 8, seed=6,
                                                                                 speed=0.7))
    moving = qacc_errors(plant, model, random_states(analytic, 8, seed=6, speed=0.7))
    return [
        CheckResult("omniwheel inertia = armature J_w (r_k/r_w)^2 diag(C^T C) on the body joint",
                    float(np.abs(armature - expected).max() / expected.max()), 1e-12, "relative",
                    "the same numbers through the builder's custom numeric and mj_setConst: rounding only",
                    {"armature": armature.tolist()}),
        CheckResult("wheel rates: MuJoCo's actuator velocity = (r_k/r_w) C omega_rel of (4.32)-(4.35)", wheel_err,
                    1e-12, "rad/s", "a linear map evaluated twice (3-vector gears vs the analytic model): rounding"),
        CheckResult("ball-floor contact: slip over 1 s of random torques", slip, 1e-6, "m/s",
                    "the noslip solver makes the tangential contact hard; what is left is its iteration tolerance "
                    "(measured ~6e-8), far below the 1e-3 m/s that would show in a balance run"),
        CheckResult("ball-floor contact: yaw spin over 1 s of random torques", yaw, 1e-5, "rad/s",
                    "torsional friction (condim 4) with noslip stops the spin the thesis's ball cannot have (4.6)"),
        CheckResult("qacc MuJoCo = Ch. 5 model at 12 static states (tilts up to 17 deg, random torques)",
                    max(e for e, _ in static), 2e-4, "1/s^2, m/s^2",
                    "at rest only the soft normal contact (solimp 0.9999) separates the models: it leaves ~4e-4 of "
                    "the normal acceleration; measured 6e-5 against accelerations up to ~30",
                    {"largest_acceleration": max(s for _, s in static)}),
        CheckResult("qacc MuJoCo = Ch. 5 model at 8 moving states with the wheel inertia removed",
                    max(e for e, _ in moving0), 2e-4, "1/s^2, m/s^2",
                    "as at rest: with J_w = 0 the velocity terms of both models agree, so any difference with J_w "
                    "comes from how the omniwheel constraint enters (module docstring)",
                    {"with_wheel_inertia_max_difference": max(e for e, _ in moving),
                     "with_wheel_inertia_largest_acceleration": max(s for _, s in moving)}),
    ]
