"""The vector environment on the fleet engine (cubli_mj/envs/vector.py): episode i of reset(seed=s) is the single
environment's with seed s + i, step for step (observations, rewards, ends), across the next-step autoreset; the
exact Kugle's C constraint on MuJoCo's threads; falls end an episode with its reason."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import cubli_mj
import cubli_mj.envs  # noqa: F401  (registers the ids)
from cubli_mj.envs.vector import FleetVectorEnv


@pytest.mark.parametrize("env_id, n, duration", [("cubli_mj/CubliBalance-v0", 3, 0.02),
                                                 ("cubli_mj/KugleVelocity-v0", 2, 0.03)])
def test_each_episode_is_the_single_environments(env_id, n, duration):
    venv = gymnasium.make_vec(env_id, num_envs=n, duration_s=duration)
    assert isinstance(venv, FleetVectorEnv) and venv.metadata["autoreset_mode"].name == "NEXT_STEP"
    singles = [gymnasium.make(env_id, duration_s=duration).unwrapped for _ in range(n)]
    assert venv.single_observation_space == singles[0].observation_space
    assert venv.single_action_space == singles[0].action_space
    assert venv.observation_space.shape == (n, *singles[0].observation_space.shape)
    obs, _ = venv.reset(seed=10)
    assert np.array_equal(obs, np.array([env.reset(seed=10 + i)[0] for i, env in enumerate(singles)]))
    rng = np.random.default_rng(0)
    steps = int(round(duration / singles[0].core.period))
    restarted = 0
    for k in range(2 * steps + 3):
        actions = rng.uniform(-0.3, 0.3, (n, 3))
        obs, reward, terminated, truncated, info = venv.step(actions)
        for i, env in enumerate(singles):
            if env.core._ended:  # the step after an end: the next episode's first observation
                expected, r, term, trunc = env.reset()[0], 0.0, False, False
                restarted += 1
            else:
                expected, r, term, trunc, _ = env.step(actions[i])
            assert np.abs(obs[i] - expected).max() <= 1e-9 and abs(reward[i] - r) <= 1e-12
            assert (terminated[i], truncated[i]) == (term, trunc)
        if k == steps - 1:
            assert truncated.all() and info["_is_success"].all()
    assert restarted == 2 * n
    venv.close()


def test_falls_terminate_with_their_reason():
    venv = FleetVectorEnv(2, "CubliBalance")
    venv.reset(seed=0, options={"tilt_deg": 40.0})
    for _ in range(3000):
        obs, reward, terminated, truncated, info = venv.step(np.ones((2, 3)))
        if terminated.any():
            break
    assert terminated.any() and not truncated.any()
    assert set(info["divergence_reason"][info["_divergence_reason"]]) == {"tilt exceeded the divergence limit"}
    assert (info["tilt_deg"][terminated] > 45.0).all() and not info["is_success"].any()


def test_what_the_fleet_engine_does_not_take_is_refused():
    with pytest.raises(cubli_mj.ParamError):
        FleetVectorEnv(2, "CubliBalance", estimator="complementary")
    venv = FleetVectorEnv(2, "CubliBalance")
    for options in ({"sensor_noise": False}, {"disturbances": None}, {"sensor_seed": 1}):
        with pytest.raises(cubli_mj.ParamError):
            venv.reset(seed=0, options=options)


@pytest.mark.parametrize("env_id, n, duration", [("cubli_mj/CubliBalance-v0", 2, 0.01),
                                                 ("cubli_mj/KugleBalance-v0", 2, 0.02)])
def test_parameter_randomisation_is_the_single_environments(env_id, n, duration):
    """options["params"] on the fleet: episode i (and the next one, drawn at the autoreset) runs on the model and
    behind the motor limits of the parameter set the single environment draws with seed s + i, step for step; the
    control period and the physics step cannot be drawn."""
    robot = cubli_mj.envs.get_task(env_id).robot
    randomize = {"structure.mass" if robot == "cubli" else "body.mass": {"percent": 20},
                 "motor.torque_limit": [0.2, 0.3] if robot == "cubli" else [0.5, 0.8]}
    venv = gymnasium.make_vec(env_id, num_envs=n, duration_s=duration)
    singles = [gymnasium.make(env_id, duration_s=duration).unwrapped for _ in range(n)]
    obs, _ = venv.reset(seed=3, options={"params": randomize})
    firsts = [env.reset(seed=3 + i, options={"params": randomize}) for i, env in enumerate(singles)]
    assert np.array_equal(obs, np.array([o for o, _ in firsts]))
    for i, env in enumerate(singles):  # its own model (the batch steps venv._models[i]) and limits, the draw's
        assert venv._models[i] is not venv.fleet.model
        assert venv._limits.torque_limit[i, 0] == env.sim.params.motor.torque_limit != venv.fleet.limits.torque_limit
    steps = int(round(duration / singles[0].core.period))
    actions = np.ones((n, 3))  # at the torque limit, where the drawn limits show
    for k in range(2 * steps + 1):
        obs, reward, terminated, truncated, _ = venv.step(actions)
        for i, env in enumerate(singles):
            if env.core._ended:
                # the next episode: the same options, drawn from the episode's generator
                expected, r, end = env.reset(options={"params": randomize})[0], 0.0, (False, False)
                assert venv._limits.torque_limit[i, 0] == env.sim.params.motor.torque_limit
            else:
                expected, r, *end, info = env.step(actions[i])
                assert np.array_equal(venv.unwrapped._ctrl[i], info["torque"])
            assert np.abs(obs[i] - expected).max() <= 1e-9 and abs(reward[i] - r) <= 1e-12
            assert (terminated[i], truncated[i]) == tuple(end)
    with pytest.raises(cubli_mj.ParamError, match="control period"):
        venv.reset(seed=0, options={"params": {"controller.rate_hz": [500, 1000]}})
    venv.close()
    by_default = gymnasium.make_vec(env_id, num_envs=n, duration_s=duration, randomize=randomize)
    assert np.array_equal(by_default.reset(seed=3)[0], np.array([o for o, _ in firsts]))  # the constructor's
    by_default.close()
