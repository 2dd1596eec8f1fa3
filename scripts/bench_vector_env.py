"""Throughput of the vector environment on the fleet engine against the fleet engine's bare stepping of the same
model (issue 15's target: at least 50 %).

The vector env (cubli_mj.envs.vector.FleetVectorEnv) runs N episodes for S steps under a shipped controller used
as the policy (its batched, elementwise form on the observations; the policy's own time is not counted). Then the
same N runs are stepped bare from the same starts with the torques the env applied, on a batch of the same model
and threads: tick by tick (``Batch.step`` per control period, nothing in between) and in one ``Batch.rollout``
call. Throughput is environment steps per second; the ratio is the env's over the bare stepping's, best of R
repeats each, all measured in this one process.

    .venv/bin/python scripts/bench_vector_env.py                      # CubliBalance, 64 envs, 2,000 steps
    .venv/bin/python scripts/bench_vector_env.py --env cubli_mj/KugleBalance-v0 --num-envs 32 --steps 400
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import mujoco
import numpy as np

import cubli_mj
from cubli_mj.envs import get_task
from cubli_mj.envs.vector import FleetVectorEnv

DEFAULT_CONTROLLER = {"cubli": "nonlinear", "pendulum6dof": "lqr-exact-wheels", "kugle": "smc"}


def machine() -> str:
    try:
        load = "load average %.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        load = "load average unknown"
    return (f"{platform.machine()}, {os.cpu_count()} CPUs, {platform.python_implementation()} "
            f"{platform.python_version()}, MuJoCo {mujoco.__version__}, numpy {np.__version__}, {load}")


def env_run(env_id: str, n: int, steps: int, threads: int, controller: str):
    """(seconds inside env.step, initial qpos, qvel, applied torques (steps, n, nu), the env)."""
    task = get_task(env_id)
    env = FleetVectorEnv(n, task.name, nthread=threads, duration_s=1e6)
    law = cubli_mj.make(task.robot, controller=controller).controller
    if not getattr(law, "elementwise", False):
        raise SystemExit(f"controller {controller!r} has no batched form")
    obs, info = env.reset(seed=0)
    qpos0, qvel0 = env._qpos.copy(), env._qvel.copy()
    law.reset()
    nq, nv = env.nq, env.nv
    applied = np.empty((steps, n, env.nu))
    inside = 0.0
    t = 0.0
    for k in range(steps):
        tau = np.array([np.broadcast_to(c, (n,)) for c in law(t, obs[:, :nq].T, obs[:, nq:nq + nv].T)]).T
        start = time.perf_counter()
        obs, reward, terminated, truncated, info = env.step(tau / env.torque_limit)
        inside += time.perf_counter() - start
        applied[k] = info["torque"]
        t = float(info["time"][0])
        if terminated.any() or truncated.any():
            raise SystemExit(f"an episode ended at step {k}: the policy does not hold every start")
    return inside, qpos0, qvel0, applied, env


def bare_runs(env, qpos0, qvel0, applied, threads: int) -> tuple[float, float]:
    """(seconds tick by tick, seconds in one rollout) stepping the same runs with the same torques."""
    fleet = cubli_mj.Fleet(env.task.robot, env.num_envs, controller="none", params=env.fleet.params, nthread=threads)
    b, per = fleet.batch, fleet.steps_per_tick
    qpos, qvel, ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
    callback = fleet.native_constraint
    from contextlib import nullcontext

    from cubli_mj.simulation import control_callback

    def start():
        b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        qpos[:], qvel[:], ctrl[:] = qpos0, qvel0, 0.0
        b.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)

    start()
    with control_callback(callback) if callback is not None else nullcontext():
        t0 = time.perf_counter()
        for k in range(len(applied)):
            ctrl[:] = applied[k]
            b.step(nstep=per)
        ticks = time.perf_counter() - t0
        start()
        control = np.repeat(applied.transpose(1, 0, 2), per, axis=1)  # (n, steps x per, nu)
        t0 = time.perf_counter()
        b.rollout(len(applied) * per, control=control, control_spec=int(mujoco.mjtState.mjSTATE_CTRL))
        rollout = time.perf_counter() - t0
    return ticks, rollout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="cubli_mj/CubliBalance-v0")
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0: one per CPU)")
    parser.add_argument("--controller", default=None, help="the shipped controller used as the policy")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    task = get_task(args.env)
    controller = args.controller or DEFAULT_CONTROLLER[task.robot]
    best_env = best_ticks = best_rollout = float("inf")
    for _ in range(args.repeats):
        inside, qpos0, qvel0, applied, env = env_run(args.env, args.num_envs, args.steps, args.threads, controller)
        ticks, rollout = bare_runs(env, qpos0, qvel0, applied, args.threads)
        best_env, best_ticks, best_rollout = min(best_env, inside), min(best_ticks, ticks), min(best_rollout, rollout)
    steps = args.num_envs * args.steps
    print(f"machine: {machine()}")
    print(f"{args.env}: {args.num_envs} envs x {args.steps} steps ({steps:,} env steps, "
          f"{env.fleet.steps_per_tick} physics step(s) each), policy {controller}, threads {args.threads or 'all'}, "
          f"best of {args.repeats}")
    print(f"  vector env (env.step only)   {best_env:7.3f} s  {steps / best_env:10,.0f} steps/s")
    print(f"  bare, Batch.step per tick    {best_ticks:7.3f} s  {steps / best_ticks:10,.0f} steps/s  "
          f"env/bare {best_ticks / best_env:6.1%}")
    print(f"  bare, one Batch.rollout      {best_rollout:7.3f} s  {steps / best_rollout:10,.0f} steps/s  "
          f"env/bare {best_rollout / best_env:6.1%}  (target >= 50 %)")


if __name__ == "__main__":
    main()
