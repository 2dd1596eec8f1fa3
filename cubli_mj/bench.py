"""``cubli-mj bench``: the wall time of a controlled simulation against bare ``mj_step`` on the same model,
measured side by side in one process (best of N repeats, so background load inflates neither side), from the
robot's default start (as ``cubli-mj simulate ROBOT``).

The project's performance budget: controlled <= 1.3x bare, and >= 150x realtime.
"""

from __future__ import annotations

import os
import platform
import time
from contextlib import nullcontext

import mujoco

TARGET_OVERHEAD = 1.3
TARGET_REALTIME = 150.0
#: the fleet engine's budget: controlled cost per run-step against bare batched stepping (the project's performance budget)
TARGET_FLEET_OVERHEAD = 1.15
#: where a robot's fleet has another target: the Kugle's SMC evaluates its whole model at every tick
TARGET_FLEET_OVERHEAD_OF = {"kugle": 1.5}


def run(robot: str, params, controller_name: str, duration: float, repeats: int) -> dict:
    """Time ``repeats`` runs of ``duration`` s of ``controller_name`` on ``robot`` (through :func:`cubli_mj.make`,
    from the controller's default start) against bare ``mj_step`` on the same model from the same state."""
    from cubli_mj.sim import make

    sim = make(robot, controller=controller_name, params=params)
    qpos, qvel = sim.initial_state()
    model = sim.model
    steps = int(round(duration / model.opt.timestep))
    bare, bare_loop, controlled = [], [], []
    for _ in range(repeats):
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = qpos, qvel
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=steps)
        bare.append(time.perf_counter() - t0)
        data.qpos[:], data.qvel[:] = qpos, qvel
        data.time = 0.0
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        bare_loop.append(time.perf_counter() - t0)
        run = sim.run(duration, state=(qpos, qvel))
        if run.diverged:
            return {"diverged": True, "divergence_reason": run.summary["divergence_reason"]}
        controlled.append(run.summary["wall_time_s"])
    best_bare, best_loop, best_ctl = min(bare), min(bare_loop), min(controlled)
    return {
        "diverged": False,
        "robot": robot, "controller": controller_name, "duration_s": duration, "repeats": repeats,
        "timestep_s": model.opt.timestep, "integrator": params.simulation.integrator,
        "control_rate_hz": params.controller.rate_hz, "record_rate_hz": params.simulation.record_rate_hz,
        "bare_mj_step_s": best_bare, "bare_python_loop_s": best_loop, "controlled_s": best_ctl,
        "us_per_step": {"bare": best_bare / steps * 1e6, "bare_python_loop": best_loop / steps * 1e6,
                        "controlled": best_ctl / steps * 1e6},
        "overhead_ratio": best_ctl / best_bare, "realtime_factor": duration / best_ctl,
        "targets": {"overhead_ratio_max": TARGET_OVERHEAD, "realtime_factor_min": TARGET_REALTIME,
                    "overhead_met": best_ctl / best_bare <= TARGET_OVERHEAD,
                    "realtime_met": duration / best_ctl >= TARGET_REALTIME},
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                    "python": platform.python_version(), "mujoco": mujoco.__version__},
    }


def format_report(r: dict) -> str:
    u = r["us_per_step"]
    t = r["targets"]
    return "\n".join([
        f"{r['robot']} / {r['controller']}: {r['duration_s']:g} s simulated, dt {r['timestep_s'] * 1e3:g} ms "
        f"{r['integrator']}, control {r['control_rate_hz']:g} Hz, best of {r['repeats']}",
        f"  bare mj_step (C loop)     {r['bare_mj_step_s']:.3f} s  ({u['bare']:.2f} us/step)",
        f"  bare mj_step (Python)     {r['bare_python_loop_s']:.3f} s  ({u['bare_python_loop']:.2f} us/step)",
        f"  controlled simulation     {r['controlled_s']:.3f} s  ({u['controlled']:.2f} us/step)",
        f"  overhead ratio            {r['overhead_ratio']:.2f}x  (target <= {t['overhead_ratio_max']}: "
        f"{'met' if t['overhead_met'] else 'NOT met'})",
        f"  realtime factor           {r['realtime_factor']:.0f}x  (target >= {t['realtime_factor_min']:g}: "
        f"{'met' if t['realtime_met'] else 'NOT met'})",
        f"  machine                   {r['machine']['cores']} cores, {r['machine']['cpu']}, Python "
        f"{r['machine']['python']}, MuJoCo {r['machine']['mujoco']}",
    ])


def fleet_run(robot: str, params, controller_name: str, n: int, duration: float, threads: int,
              repeats: int = 1) -> dict:
    """The fleet engine (:mod:`cubli_mj.fleet`) against bare batched stepping of the same runs on the same
    threads, in one process: ``n`` runs of ``duration`` s from the controller's start tilt, controlled tick by
    tick, against MuJoCo alone stepping the same n runs with the same torques (the ones the fleet applied, recorded
    in an untimed run before, replayed through one ``Batch.rollout`` call: the physics' cost depends on the
    trajectory, e.g. the wheels' Coulomb friction takes more solver iterations while the torques change sign, so a
    bare run with zero torque would flatter the fleet's overhead; that one is reported too); and the same fleet on
    one thread, for the threads' speed-up.

    The controlled and the bare runs alternate ``repeats`` times and the best of each is compared, as in
    :func:`run`: a shared machine's speed drifts by 10-20 % over seconds, and alternating puts both under the same
    drift. Each pair's own ratio is reported too."""
    import mujoco.batch
    import numpy as np

    from cubli_mj.fleet import Fleet
    from cubli_mj.simulation import control_callback

    fleet = Fleet(robot, n, controller=controller_name, params=params, nthread=threads)
    states = fleet.initial_states()
    steps = int(round(duration / fleet.model.opt.timestep))
    # the torques to replay, from a first run that records them (untimed: recording is not part of the control);
    # every timed run repeats it bit for bit
    recorded = fleet.run(duration, states=states, record=("ctrl",))
    applied = np.zeros((n, steps, fleet.model.nu))  # the steps after the last tick (if any) hold zero
    ticked = recorded.trajectory_ctrl.shape[1] * fleet.steps_per_tick
    applied[:, :ticked] = np.repeat(recorded.trajectory_ctrl, fleet.steps_per_tick, axis=1)
    bare_batch = mujoco.batch.Batch(fleet.model, n, threads, fleet.batch.persistent)  # as the fleet's

    def start() -> None:
        """Every run back at the fleet's start, with zero torque."""
        bare_batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        bare_batch.bind("qpos")[:], bare_batch.bind("qvel")[:] = states
        bare_batch.bind("ctrl")[:] = 0.0

    def physics():
        """The model's own physics in every bare run too: a constraint it needs at every dynamics evaluation (the
        exact Kugle's omniwheels) is its native control callback, as in the fleet; without it the wheels would slip
        freely."""
        return control_callback(fleet.native_constraint) if fleet.native_constraint is not None else nullcontext()

    def bare_run(control) -> tuple[float, float]:
        """(wall, CPU) seconds of one rollout of the n runs."""
        start()
        with physics():
            t0, c0 = time.perf_counter(), time.process_time()
            bare_batch.rollout(steps, control=control, record=())
            return time.perf_counter() - t0, time.process_time() - c0

    pairs = []  # (controlled fleet result, bare wall, bare CPU)
    for _ in range(repeats):
        result = fleet.run(duration, states=states)
        if not np.array_equal(result.qpos, recorded.qpos):
            raise RuntimeError("bench --fleet: a timed run did not repeat the recorded one; the fleet is not "
                               "deterministic")
        pairs.append((result, *bare_run(applied)))
    best = min(pairs, key=lambda p: p[0].wall_time_s)[0]
    bare = min(p[1] for p in pairs)
    bare_cpu = min(p[2] for p in pairs)
    # the same torques written tick by tick, one Batch.step per tick with nothing in between: what the fleet's ticks
    # cost MuJoCo without the Python between them
    start()
    ctrl = bare_batch.bind("ctrl")
    with physics():
        t0 = time.perf_counter()
        for k in range(0, steps, fleet.steps_per_tick):
            ctrl[:] = applied[:, k]
            bare_batch.step(nstep=fleet.steps_per_tick)
        bare_ticked = time.perf_counter() - t0
    del applied, recorded
    bare_zero, _ = bare_run(None)
    controlled = best.wall_time_s
    cpu = min(p[0].cpu_time_s for p in pairs)
    one_thread = Fleet(robot, n, controller=controller_name, params=params, nthread=1).run(
        duration, states=states).wall_time_s if threads != 1 else controlled
    run_steps = n * steps
    return {
        "robot": robot, "controller": controller_name, "law": type(fleet.law).__name__, "runs": n,
        "duration_s": duration, "threads": threads, "timestep_s": fleet.model.opt.timestep,
        "control_rate_hz": params.controller.rate_hz, "repeats": repeats,
        "controlled_s": controlled, "bare_batch_s": bare,
        "controlled_cpu_s": cpu, "bare_batch_cpu_s": bare_cpu, "bare_zero_torque_s": bare_zero,
        "bare_tick_by_tick_s": bare_ticked, "law_and_bookkeeping_s": best.python_time_s,
        "one_thread_s": one_thread,
        "us_per_run_step": {"controlled": controlled / run_steps * 1e6, "bare": bare / run_steps * 1e6},
        "overhead_ratio": controlled / bare, "cpu_overhead_ratio": cpu / bare_cpu,
        "pair_ratios": [p[0].wall_time_s / p[1] for p in pairs],
        "thread_speedup": one_thread / controlled,
        "recovered": int(best.recovered.sum()),
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                    "python": platform.python_version(), "mujoco": mujoco.__version__},
    }


def format_fleet_report(r: dict) -> str:
    u = r["us_per_run_step"]
    return "\n".join([
        f"{r['robot']} / {r['controller']} fleet ({r['law']}): {r['runs']} runs x {r['duration_s']:g} s, dt "
        f"{r['timestep_s'] * 1e3:g} ms, control {r['control_rate_hz']:g} Hz, {r['threads']} threads, best of "
        f"{r['repeats']} alternating",
        f"  controlled fleet          {r['controlled_s']:.2f} s  ({u['controlled']:.2f} us per run-step; "
        f"{r['recovered']} of {r['runs']} recovered)",
        f"  bare batched mj_step      {r['bare_batch_s']:.2f} s  ({u['bare']:.2f} us per run-step; the same torques "
        f"replayed; with zero torque {r['bare_zero_torque_s']:.2f} s)",
        f"  the same, tick by tick    {r['bare_tick_by_tick_s']:.2f} s  (one Batch.step per tick, nothing between)",
        f"  the fleet's Python        {r['law_and_bookkeeping_s']:.2f} s  (law, limits, metrics between the steps, "
        f"while MuJoCo's threads wait)",
        f"  overhead ratio            {r['overhead_ratio']:.3f}x  (target <= "
        f"{TARGET_FLEET_OVERHEAD_OF.get(r['robot'], TARGET_FLEET_OVERHEAD)}; each pair: "
        f"{', '.join(f'{x:.3f}' for x in r['pair_ratios'])})",
        f"  in CPU time               {r['controlled_cpu_s']:.2f} s against {r['bare_batch_cpu_s']:.2f} s: "
        f"{r['cpu_overhead_ratio']:.3f}x  (every thread's; what the runs cost the machine under any load)",
        f"  on one thread             {r['one_thread_s']:.2f} s  ({r['thread_speedup']:.2f}x speed-up with "
        f"{r['threads']} threads)",
        f"  machine                   {r['machine']['cores']} cores, {r['machine']['cpu']}, Python "
        f"{r['machine']['python']}, MuJoCo {r['machine']['mujoco']}",
    ])