"""Train PPO (stable-baselines3) to balance the Cubli on its vertex: ``cubli_mj/CubliBalance-v0`` on the fleet engine.

Needs the optional extra ``train`` (``pip install -e '.[envs,train]'``; install ``torch==2.13.0`` first on a machine
whose disk holds that CPU wheel, so that pip does not fetch a CUDA build). Not part of the test suite.

    python scripts/train_ppo.py                       # the run of docs/envs.md: 0-10 deg, 10 minutes
    python scripts/train_ppo.py --minutes 2 --out /tmp/ppo

What it does:

* The environments: ``gymnasium.make_vec("cubli_mj/CubliBalance-v0", num_envs=N)`` (the fleet engine's vector env)
  with ``controller.rate_hz`` set to ``--rate-hz`` (default 100 Hz): one environment step is then one 10 ms control
  period with the action's torques held, instead of the robot's 1 ms, so an episode is 500 decisions and the
  discount's horizon covers the fall. The physics step (1 ms, RK4), the motors' limits, the reward, the fall and
  the success test are the environment's own.
* The policy sees the observation without the three wheel angles (they grow without bound and do not enter the
  dynamics); SB3's ``VecNormalize`` scales the observations and the rewards.
* Training stops at ``--minutes`` of wall time (or ``--steps``). At log-spaced step counts (``--eval-first``, then
  times ``--eval-growth``, at the end of a PPO rollout) the deterministic policy is evaluated on the same seeded
  episodes (``--eval-episodes``, reset seed ``--eval-seed`` + i, the tilt range of ``--tilt-deg``); the final
  evaluation uses ``--final-episodes`` seeded episodes. Success is the
  environment's ``info["is_success"]``: at the time limit within 1 deg of upright.
* It writes ``<out>/train_ppo_cubli.json`` (the settings, the machine, the curve, the final evaluation) and
  ``<out>/train_ppo_cubli.png`` (mean episode return and success rate against environment steps).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import gymnasium
import numpy as np

import cubli_mj.envs  # noqa: F401  (registers the ids)

ENV_ID = "cubli_mj/CubliBalance-v0"


def make_vec(num_envs: int, rate_hz: float, nthread: int):
    return gymnasium.make_vec(ENV_ID, num_envs=num_envs, overrides=[f"controller.rate_hz={rate_hz:g}"],
                              nthread=nthread)


def sb3_vec_env(venv, options: dict):
    """``venv`` (a FleetVectorEnv) as an SB3 ``VecEnv``.

    SB3 expects an ended episode to be replaced at once (its first observation returned by the same step, the last
    one in ``info["terminal_observation"]``); the fleet env resets an ended episode on the following step. The
    adapter starts the ended episodes itself, through the fleet env's own episode start (``_start``: the next
    episode's draw from that episode's generator, what its autoreset would do one step later)."""
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnv

    labels = venv.observation_labels
    keep = np.array([i for i, k in enumerate(labels) if not k.startswith("theta_")])

    class FleetSB3(VecEnv):
        def __init__(self):
            space = spaces.Box(-np.inf, np.inf, (len(keep),), dtype=np.float32)
            super().__init__(venv.num_envs, space, venv.single_action_space)
            self._actions = None
            self._seed = None

        def reset(self):
            obs, _ = venv.reset(seed=self._seed, options=options)
            self._seed = None
            return obs[:, keep].astype(np.float32)

        def seed(self, seed=None):
            self._seed = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def step_async(self, actions):
            self._actions = actions

        def step_wait(self):
            obs, reward, terminated, truncated, info = venv.step(self._actions)
            done = terminated | truncated
            infos = [{} for _ in range(self.num_envs)]
            rows = np.flatnonzero(done)
            if len(rows):
                for r in rows:
                    infos[r]["terminal_observation"] = obs[r, keep].astype(np.float32)
                    infos[r]["TimeLimit.truncated"] = bool(truncated[r] and not terminated[r])
                    infos[r]["is_success"] = bool(info["is_success"][r])
                venv._start(rows)
                obs = venv._observation()
            return obs[:, keep].astype(np.float32), reward.astype(np.float32), done, infos

        def close(self):
            venv.close()

        def get_attr(self, attr_name, indices=None):
            return [getattr(venv, attr_name)] * len(self._indices(indices))

        def set_attr(self, attr_name, value, indices=None):
            setattr(venv, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            # SB3 calls this only for per-episode wrappers' methods, which one fleet-backed env does not have
            raise AttributeError(f"env_method({method_name!r}): the fleet vector env runs every episode in one "
                                 "object and has no per-episode methods")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._indices(indices))

        def _indices(self, indices):
            if indices is None:
                return range(self.num_envs)
            return [indices] if isinstance(indices, int) else indices

    return FleetSB3(), keep


def evaluate(model, vecnorm, venv, keep, episodes: int, seed: int, options: dict) -> dict:
    """The deterministic policy on ``episodes`` seeded episodes (reset seed ``seed + i``), all at once on ``venv``
    (``venv.num_envs == episodes``): return, success rate, fraction fallen, mean length."""
    n = venv.num_envs
    assert n == episodes
    obs, _ = venv.reset(seed=seed, options=options)
    ret = np.zeros(n)
    length = np.zeros(n)
    alive = np.ones(n, bool)
    success = np.zeros(n, bool)
    fell = np.zeros(n, bool)
    while alive.any():
        x = vecnorm.normalize_obs(obs[:, keep].astype(np.float32))
        action, _ = model.predict(x, deterministic=True)
        obs, reward, terminated, truncated, info = venv.step(action)
        ret += np.where(alive, reward, 0.0)
        length += alive
        ended = (terminated | truncated) & alive
        if ended.any():
            success[ended] = info["is_success"][ended]
            fell[ended] = terminated[ended]
            alive &= ~ended
    period = venv.period
    return {"mean_return": float(ret.mean()), "std_return": float(ret.std()), "success_rate": float(success.mean()),
            "fell": float(fell.mean()), "mean_length_s": float(length.mean() * period),
            "max_return": float(venv.max_steps)}


def machine() -> dict:
    import mujoco
    import stable_baselines3
    import torch
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        cpu = platform.processor()
    return {"cpu": cpu, "cores": os.cpu_count(), "machine": platform.machine(),
            "python": platform.python_version(), "mujoco": mujoco.__version__, "torch": torch.__version__,
            "stable_baselines3": stable_baselines3.__version__, "numpy": np.__version__,
            "torch_threads": torch.get_num_threads(),
            "load_average_at_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def plot(curve: list, path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.maximum([c["env_steps"] for c in curve], 1e3)  # the untrained policy drawn at 1e3
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    ax.plot(steps, [c["eval"]["mean_return"] for c in curve], color="C0", marker=".", label="eval return (mean)")
    ax.plot(steps, [c["train_return"] for c in curve], color="C0", alpha=0.4, label="training return (last 100)")
    ax.set_xscale("log")
    ax.set_xlabel("environment steps (10 ms each; the untrained policy at 1e3)")
    ax.set_ylabel("episode return", color="C0")
    ax.set_ylim(bottom=0)
    ax2 = ax.twinx()
    ax2.plot(steps, [100 * c["eval"]["success_rate"] for c in curve], color="C3", marker=".", label="eval success")
    ax2.set_ylabel("success rate [%]", color="C3")
    ax2.set_ylim(-2, 102)
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [line.get_label() for line in lines], loc="center right", fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tilt-deg", type=float, nargs=2, default=[0.0, 10.0], metavar=("LO", "HI"),
                    help="start tilt range of training and evaluation [deg] (default 0 10, the env's default)")
    ap.add_argument("--minutes", type=float, default=10.0, help="wall-time budget of training (default 10)")
    ap.add_argument("--steps", type=int, default=None, help="stop after this many environment steps instead")
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--rate-hz", type=float, default=100.0, help="control rate: one env step per period")
    ap.add_argument("--n-steps", type=int, default=256, help="PPO rollout length per environment")
    ap.add_argument("--batch-size", type=int, default=2048)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--log-std-init", type=float, default=-1.0, help="initial log std of the Gaussian policy")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-first", type=float, default=16384, help="environment steps of the first evaluation")
    ap.add_argument("--eval-growth", type=float, default=1.3,
                    help="each evaluation at this factor times the steps of the previous one (a log-spaced curve)")
    ap.add_argument("--eval-episodes", type=int, default=64)
    ap.add_argument("--final-episodes", type=int, default=200)
    ap.add_argument("--eval-seed", type=int, default=100_000)
    ap.add_argument("--nthread", type=int, default=0, help="MuJoCo threads of the fleet (0: one per CPU)")
    ap.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = ap.parse_args(argv)

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    torch.manual_seed(args.seed)
    options = {"tilt_deg": list(args.tilt_deg)}
    venv = make_vec(args.num_envs, args.rate_hz, args.nthread)
    train_env, keep = sb3_vec_env(venv, options)
    train_env.seed(args.seed)
    vecnorm = VecNormalize(train_env, norm_obs=True, norm_reward=True, gamma=args.gamma)
    eval_env = make_vec(args.eval_episodes, args.rate_hz, args.nthread)
    final_env = make_vec(args.final_episodes, args.rate_hz, args.nthread)  # built now: the run reads no file later
    model = PPO("MlpPolicy", vecnorm, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=args.epochs,
                gamma=args.gamma, gae_lambda=0.95, learning_rate=args.lr, clip_range=0.2, ent_coef=0.0,
                policy_kwargs={"net_arch": [64, 64], "log_std_init": args.log_std_init}, seed=args.seed, verbose=0,
                device="cpu")
    info = {"machine": machine()}
    budget_s = args.minutes * 60.0
    curve: list = []
    recent_returns: list = []
    recent_success: list = []
    start = time.perf_counter()
    eval_time = [0.0]

    def record(steps: int) -> None:
        t0 = time.perf_counter()
        ev = evaluate(model, vecnorm, eval_env, keep, args.eval_episodes, args.eval_seed, options)
        eval_time[0] += time.perf_counter() - t0
        entry = {"env_steps": steps, "train_wall_s": round(time.perf_counter() - start - eval_time[0], 1),
                 "train_return": float(np.mean(recent_returns[-100:])) if recent_returns else 0.0,
                 "train_success": float(np.mean(recent_success[-100:])) if recent_success else 0.0, "eval": ev}
        curve.append(entry)
        print(f"{entry['train_wall_s']:7.1f} s {steps:>10,d} steps  train return {entry['train_return']:6.1f}  "
              f"eval return {ev['mean_return']:6.1f} success {100 * ev['success_rate']:5.1f} % "
              f"fell {100 * ev['fell']:5.1f} %", flush=True)

    class Progress(BaseCallback):
        def __init__(self):
            super().__init__()
            self.returns = np.zeros(args.num_envs)
            self.next_eval = args.eval_first

        def _on_step(self) -> bool:
            self.returns += vecnorm.get_original_reward()
            for i, done in enumerate(self.locals["dones"]):
                if done:
                    recent_returns.append(float(self.returns[i]))
                    recent_success.append(bool(self.locals["infos"][i].get("is_success", False)))
                    self.returns[i] = 0.0
            return not (args.steps is None and time.perf_counter() - start - eval_time[0] > budget_s)

        def _on_rollout_end(self) -> None:
            if self.num_timesteps >= self.next_eval:
                self.next_eval *= args.eval_growth
                vecnorm.training = False
                record(self.num_timesteps)
                vecnorm.training = True

    record(0)
    model.learn(total_timesteps=args.steps or 10 ** 10, callback=Progress())
    train_wall = time.perf_counter() - start - eval_time[0]
    vecnorm.training = False
    record(model.num_timesteps)
    final = evaluate(model, vecnorm, final_env, keep, args.final_episodes, args.eval_seed, options)
    print(f"final: {args.final_episodes} episodes from {args.tilt_deg[0]:g}-{args.tilt_deg[1]:g} deg: "
          f"success {100 * final['success_rate']:.1f} %, return {final['mean_return']:.1f} "
          f"of {final['max_return']:.0f}, fell {100 * final['fell']:.1f} %", flush=True)

    args.out.mkdir(parents=True, exist_ok=True)
    info.update({
        "env": ENV_ID, "algorithm": "PPO (stable-baselines3)", "command": " ".join([Path(sys.argv[0]).name,
                                                                                  *(argv or sys.argv[1:])]),
        "settings": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        "control_period_s": venv.period, "episode_steps": venv.max_steps,
        "observation": [venv.observation_labels[i] for i in keep],
        "env_steps": int(model.num_timesteps), "simulated_s": float(model.num_timesteps * venv.period),
        "train_wall_s": round(train_wall, 1), "eval_wall_s": round(eval_time[0], 1),
        "final_eval": {"episodes": args.final_episodes,
                       "seeds": [args.eval_seed, args.eval_seed + args.final_episodes - 1],
                       "tilt_deg": list(args.tilt_deg), **final},
        "curve": curve})
    stem = args.out / "train_ppo_cubli"
    stem.with_suffix(".json").write_text(json.dumps(info, indent=1) + "\n")
    plot(curve, stem.with_suffix(".png"),
         f"PPO on {ENV_ID} ({args.rate_hz:g} Hz), start tilt {args.tilt_deg[0]:g}-{args.tilt_deg[1]:g} deg, "
         f"eval on {args.eval_episodes} seeded episodes")
    print(f"wrote {stem}.json, {stem}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
