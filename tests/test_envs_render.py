"""Rendering the environments: rgb_array through MuJoCo's renderer on a headless EGL context (in a subprocess:
the OpenGL backend is chosen when MuJoCo is imported), a one-line error where there is no OpenGL, and the rerun
recording of an episode that needs none."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium
import numpy as np
import pytest

import cubli_mj.envs  # noqa: F401  (registers the ids)

RENDER = """
import warnings
import gymnasium, numpy as np
import cubli_mj.envs
from cubli_mj.envs.render import RenderUnavailable
from gymnasium.utils.env_checker import check_env
try:
    env = gymnasium.make("cubli_mj/CubliBalance-v0", render_mode="rgb_array", width=64, height=48)
except RenderUnavailable as exc:
    print("UNAVAILABLE", exc)
    raise SystemExit
env.reset(seed=0)
first = env.render()
for _ in range(100):
    env.step(np.ones(3))
second = env.render()
assert first.shape == (48, 64, 3) and first.dtype == np.uint8 and first.std() > 5, (first.shape, first.std())
assert np.abs(first.astype(int) - second).sum() > 0  # the cube moved
with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message=".*infinity.*")
    check_env(env.unwrapped)  # with the render checks, which remake it through its spec
print("RENDERED")
"""


def run_python(code: str, backend: str) -> str:
    env = dict(os.environ, MUJOCO_GL=backend)
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_rgb_array_on_egl():
    out = run_python(RENDER, "egl")
    if "UNAVAILABLE" in out:
        pytest.skip(f"no EGL here: {out.strip()}")
    assert "RENDERED" in out


def test_without_opengl_the_error_is_one_line_and_says_what_to_do():
    out = run_python(RENDER, "disable").strip()
    assert out.startswith("UNAVAILABLE") and len(out.splitlines()) == 1
    assert "MUJOCO_GL=egl" in out and "write_rerun" in out


def test_rerun_recording_of_an_episode(tmp_path):
    env = gymnasium.make("cubli_mj/KugleBalance-v0", record=True, duration_s=0.2)
    obs, info = env.reset(seed=0)
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(np.zeros(3))
        steps += 1
        if terminated or truncated:
            break
    traj = env.unwrapped.core.trajectory()
    assert steps == 40 and len(traj.t) == steps + 1 and np.allclose(np.diff(traj.t), 0.005)
    assert np.array_equal(traj.qpos[-1], info["qpos"])
    path = tmp_path / "episode.rrd"
    env.unwrapped.write_rerun(path)
    assert path.stat().st_size > 10_000
    import rerun as rr

    tilt = []
    for chunk in rr.chunk.RrdReader(path).stream():
        if chunk.entity_path == "/plots/tilt_deg/tilt" and not chunk.is_static:
            tilt += chunk.to_record_batch().column("Scalars:scalars").flatten().to_numpy().tolist()
    assert np.allclose(sorted(tilt), sorted(np.degrees([env.unwrapped.sim.tilt_rad(q) for q in traj.qpos])))
