"""The Kugle's shipped controllers (smc, lqr, velocity-lqr) in a fleet: each law on arrays (Elementwise) equals it
on floats, and K fleet runs equal K single runs. The model evaluation the laws share, the elementwise solve of the
constrained equations (5.90), equals the thesis's form solved by LAPACK."""

from __future__ import annotations

import numpy as np
import pytest

import cubli_mj
from cubli_mj.controllers.kugle import lqr, smc
from cubli_mj.controllers.kugle.smc import quaternion_from_euler
from cubli_mj.fleet import Elementwise, Fleet
from cubli_mj.robots import get_robot
from cubli_mj.robots.kugle import builder
from cubli_mj.robots.kugle.analytic import KugleAnalytic
from cubli_mj.robots.kugle.crosscheck import random_states
from cubli_mj.robots.kugle.plant import KuglePlant
from cubli_mj.robots.kugle.robot import variant

CONTROLLERS = ("smc", "lqr", "velocity-lqr")
TIMES = (0.0, 0.005, 1.7, 3.2)


@pytest.fixture(scope="module")
def params():
    return cubli_mj.load_params("kugle", overrides=["model.variant=thesis"])


@pytest.fixture(scope="module")
def analytic(params):
    return KugleAnalytic(KuglePlant.from_params(params))


def mujoco_states(analytic, n: int, seed: int):
    """(qpos (n, 11), qvel (n, 9)): random thesis states as MuJoCo states, the ball at a random orientation, any
    yaw; half of them tilted up to 23 deg and moving at about 1 m/s and 1 rad/s (mostly at the torque limit), half
    near upright and slow (many inside it)."""
    far = random_states(analytic, n // 2, seed, speed=1.0, tilt=0.4)
    near = random_states(analytic, n - n // 2, seed + 100, speed=0.02, tilt=0.01)
    states = [builder.mujoco_state(analytic.plant, x, ball) for x, _, ball in (*far, *near)]
    return np.array([s[0] for s in states]), np.array([s[1] for s in states])


@pytest.mark.parametrize("name", CONTROLLERS)
def test_each_law_on_arrays_equals_it_on_floats(name, params, analytic):
    """1,000 runs, each through the same four ticks with new random states at each: the law on the transposed
    arrays (one law for all runs, its state one entry per run) equals, tick by tick, one law on floats taken
    through each run's ticks in turn, to 1e-12 relative to the torque's size (measured: bit for bit)."""
    spec = get_robot("kugle")
    law = spec.make_controller(name, params)
    assert law.elementwise
    ticks = [mujoco_states(analytic, 1000, seed) for seed in range(len(TIMES))]
    batched = Elementwise(law)
    batched.reset(1000)
    together = np.array([batched(t, qpos, qvel, np.arange(1000)) for t, (qpos, qvel) in zip(TIMES, ticks)])
    scalar = np.empty_like(together)
    one = spec.make_controller(name, params)
    for run in range(1000):
        one.reset()
        for k, (t, (qpos, qvel)) in enumerate(zip(TIMES, ticks)):
            scalar[k, run] = one(t, qpos[run].tolist(), qvel[run].tolist())
    assert together.shape == (len(TIMES), 1000, 3)
    assert np.mean(np.abs(scalar) < spec.motor_limits(params).torque_limit) > 0.2  # not all clipped
    assert np.abs(together - scalar).max() <= 1e-12 * max(1.0, np.abs(scalar).max())


@pytest.mark.parametrize("name, model", [(c, m) for c in CONTROLLERS for m in ("thesis", "exact")])
def test_a_kugle_fleet_equals_the_same_runs_one_by_one(name, model, analytic):
    """K = 5 runs over the robot's 5 s: the controller's start, half of it, the start turned 90 deg about the
    vertical, a start rolling at 0.3 m/s with the body turning, and a start at (16, -16, 16) deg that falls (the
    fleet keeps evaluating the law on its frozen state); the fleet's qpos at every control tick equals Sim.run's
    to 1e-9, and the same run diverges. On both MuJoCo models (the exact one's constraint runs in C on the
    batch's threads)."""
    overrides = [f"model.variant={model}"]
    fleet = Fleet("kugle", 5, controller=name, nthread=2, overrides=overrides)
    assert isinstance(fleet.law, Elementwise)
    start = fleet.robot.start_tilt_deg(name)
    qpos, qvel = fleet.initial_states([start, 0.5 * start, start, 0.0, 16.0])
    qpos[2] = fleet.robot.turn_about_vertical(qpos[2], np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]))
    a = np.radians(0.5 * start)
    moving = analytic.state((0.2, -0.1), quaternion_from_euler(a, 0.0, 0.3), (0.3, 0.1), (0.0, 0.2, 0.5))
    qpos[3], qvel[3] = variant(fleet.params).from_thesis_state(fleet.params, moving)
    result = fleet.run(5.0, states=(qpos, qvel), record=True)
    assert result.diverged.tolist() == [False, False, False, False, True]
    for k in range(5):
        single = cubli_mj.make("kugle", controller=name, overrides=overrides).run(5.0, state=(qpos[k], qvel[k]))
        assert single.summary["diverged"] == result.diverged[k]
        at_ticks = single["qpos"][::fleet.steps_per_tick]
        assert np.abs(result.trajectory_qpos[k, :len(at_ticks)] - at_ticks).max() < 1e-9


def other_configurations(plant):
    """The options the factory does not use: the (8.15) surface, the reference feed-forward on a sine, the balance
    LQR on a sine, the velocity LQR with both saturations and a moving command."""
    velocity = lqr.velocity_gains(plant)
    return {
        "smc (8.15)": smc.SlidingModeController(plant, surface="angular_velocity"),
        "smc feed-forward": smc.SlidingModeController(plant, reference=smc.SineReference(), feedforward=True),
        "lqr sine": lqr.BalanceLQR(plant, reference=smc.SineReference()),
        "velocity-lqr limited": lqr.VelocityLQR(plant, gains=velocity, omega_ref_limit=0.5,
                                                tilt_ref_limit=np.radians(0.1)),
        "velocity-lqr moving": lqr.VelocityLQR(plant, gains=velocity,
                                               velocity_reference=lambda t: (0.2, 0.0) if t > 1.0 else (0.0, 0.0)),
    }


def test_other_configurations_on_arrays_equal_them_on_floats(analytic):
    """As above on the thesis's state directly, 300 runs through the four ticks, for the options the shipped
    controllers leave off (both saturations act on some runs and not on others)."""
    states = [np.array([x for x, _, _ in random_states(analytic, 300, seed, speed=1.0, tilt=0.3)])
              for seed in range(len(TIMES))]
    for name, law in other_configurations(analytic.plant).items():
        law.reset()
        together = np.array([np.array(law(t, x.T)).T for t, x in zip(TIMES, states)])
        scalar = np.empty_like(together)
        for run in range(300):
            law.reset()
            for k, t in enumerate(TIMES):
                scalar[k, run] = law(t, states[k][run].tolist())
        assert np.array_equal(together, scalar), name


def test_the_elementwise_model_evaluation_is_the_constrained_equations(analytic):
    """control_affine_terms (the tangent-space solve the laws use) on floats equals it on arrays bit for bit and
    equals (5.90) solved by LAPACK, on and off the unit sphere and with Baumgarte's beta > 0 (5.88)."""
    rng = np.random.default_rng(5)
    states = np.array([x for x, _, _ in random_states(analytic, 200, 9, speed=1.0, tilt=0.5)])
    states[:100, 2:6] *= rng.uniform(0.98, 1.02, (100, 1))
    for model in (analytic, KugleAnalytic(analytic.plant, beta=20.0)):
        f, g = (np.array(v) for v in model.control_affine_terms(states.T))
        for k, x in enumerate(states):
            fk, gk = (np.array(v) for v in model.control_affine_terms(x.tolist()))
            assert np.array_equal(f[:, k], fk) and np.array_equal(g[:, :, k], gk)
            tau = rng.uniform(-1.6, 1.6, 3)
            want = model.accelerations(x, tau)
            assert np.abs(fk + gk @ tau - want).max() <= 1e-12 * np.abs(want).max()
