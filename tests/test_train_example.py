"""scripts/train_ppo.py runs end to end on a few hundred steps (the optional extra `train`; skipped without it)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium", reason="the envs extra is not installed (pip install -e '.[envs]')")
pytest.importorskip("stable_baselines3",
                    reason="the train extra is not installed (pip install torch==2.13.0, then -e '.[envs,train]')")

ROOT = Path(__file__).resolve().parents[1]


def load_script():
    spec = importlib.util.spec_from_file_location("train_ppo", ROOT / "scripts" / "train_ppo.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["train_ppo"] = module
    spec.loader.exec_module(module)
    return module


def test_adapter_starts_an_ended_episode_in_the_same_step():
    train = load_script()
    venv = train.make_vec(4, 100.0, 1)
    env, keep = train.sb3_vec_env(venv, {"tilt_deg": [20.0, 30.0]})
    env.seed(0)
    obs = env.reset()
    assert obs.shape == (4, 10) and "theta_1" not in [venv.observation_labels[i] for i in keep]
    for _ in range(200):  # zero torque from 20-30 deg falls within a few tenths of a second
        env.step_async(np.zeros((4, 3)))
        obs, reward, done, infos = env.step_wait()
        if done.any():
            break
    assert done.any()
    r = int(done.argmax())
    assert "terminal_observation" in infos[r] and infos[r]["is_success"] is False
    assert infos[r]["TimeLimit.truncated"] is False
    assert not (obs[r] == infos[r]["terminal_observation"]).all()  # the next episode's first observation
    assert (venv.tilt_limit_rad > venv._tilt()).all()


def test_a_short_run_writes_the_curve_and_the_numbers(tmp_path):
    train = load_script()
    assert train.main(["--steps", "256", "--num-envs", "4", "--n-steps", "64", "--batch-size", "128",
                       "--epochs", "1", "--eval-episodes", "2", "--final-episodes", "2", "--nthread", "1",
                       "--out", str(tmp_path)]) == 0
    numbers = json.loads((tmp_path / "train_ppo_cubli.json").read_text())
    assert numbers["env_steps"] >= 256 and numbers["final_eval"]["episodes"] == 2
    assert 0.0 <= numbers["final_eval"]["success_rate"] <= 1.0 and len(numbers["curve"]) >= 2
    assert (tmp_path / "train_ppo_cubli.png").stat().st_size > 1000
