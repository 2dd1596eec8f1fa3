"""The ``cubli-mj`` command line: simulate, build, linearize, crosscheck, lqr, bench, experiment, view.

Exit status: 0 on success, 1 when a simulation diverged or a check failed, 2 on bad input (one line on
stderr naming the offending file, key or value).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from cubli_mj import interrupts
from cubli_mj.fileio import OutputError, OutputFolder, atomic_path, check_writable_folder, one_line, show
from cubli_mj.params import ParamError
from cubli_mj.resources import model_file

GENERATED = model_file("generated")
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (and exit status 2)."""

    def error(self, message: str):
        sys.stderr.write(f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _robot_names() -> list[str]:
    from cubli_mj.robots import ROBOTS

    return list(ROBOTS)


def _specs():
    from cubli_mj.robots import ROBOTS, get_robot

    return [get_robot(name) for name in ROBOTS]


def _seed(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text}")
    return value


def _path(text: str) -> Path:
    """A path option's value: not empty (``Path("")`` would be the working directory)."""
    if text == "":
        raise argparse.ArgumentTypeError("an empty path; give a file or directory name")
    return Path(text)


def _name(text: str) -> str:
    """A name option's value (--controller, --estimator): not empty or blank."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: an empty name; see --help for the names")
    return text


_UNITS = {"": 1, "k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12}


def _size(text: str) -> float:
    """--max-output: bytes, or with a suffix k, M, G, T (powers of 1000, an optional B); ``none``: no limit."""
    raw = text.strip().lower()
    if raw in ("none", "inf", "unlimited"):
        return math.inf
    number = raw[:-1] if raw.endswith("b") else raw
    unit = number[-1:] if number[-1:] in _UNITS else ""
    try:
        value = float(number[:-1] if unit else number) * _UNITS[unit]
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a size such as 500M, 2G or 1.5T, or none")
    return value


def _bytes(n: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


#: the default of --max-output [bytes]: a 3,600 s Cubli run with its rerun log writes about 1.8 GB
DEFAULT_MAX_OUTPUT = 2e9


def _controller_help() -> str:
    return "; ".join(f"{r.name}: {', '.join(r.controllers)}" for r in _specs())


def _tilt_help() -> str:
    parts = []
    for r in _specs():
        starts = "".join(f", {c} {t:g}" for c, t in r.controller_start_tilt_deg.items())
        parts.append(f"{r.name}: {r.tilt_meaning}, |DEG| < {r.tilt_range_deg:g} (and a start within "
                     f"simulation.divergence_tilt_deg), default {r.default_tilt_deg:g}{starts}")
    return "; ".join(parts)


def _estimator_help() -> str:
    return "; ".join(f"{r.name}: {', '.join(r.estimators)}" for r in _specs() if r.estimators)


def _duration_help() -> str:
    return ", ".join(f"{r.name} {r.default_duration_s:g} s" for r in _specs())


def _build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="cubli-mj",
                description="Simulate, build, linearize and cross-check reaction-wheel robots in MuJoCo.",
                epilog="Exit status: 0 success, 1 a simulation diverged or a check failed, 2 bad input.",
                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    robots = ", ".join(_robot_names())
    p.description += " Robots: " + "; ".join(f"{r.name}, {r.title}" for r in _specs()) + "."

    s = sub.add_parser("simulate", help="run a controlled simulation and write summary.json, trajectory.npz, run.rrd",
                       description="Run ROBOT under a controller from a tilted start. Writes DIR/summary.json, "
                                   "DIR/trajectory.npz and DIR/run.rrd (a rerun log; open it with `rerun DIR/run.rrd`).")
    s.add_argument("robot", help=f"robot name ({robots})")
    s.add_argument("--controller", type=_name, help="control law (default: the robot's first); " + _controller_help())
    s.add_argument("--duration", type=float, metavar="S",
                   help=f"simulated time [s] (default the robot's: {_duration_help()})")
    s.add_argument("--tilt", type=float, metavar="DEG",
                   help=f"initial tilt [deg] (default: the robot's, or the controller's where it needs a smaller "
                        f"start). {_tilt_help()}")
    s.add_argument("--seed", type=_seed, default=0, metavar="N",
                   help="seed of the run's random generator (noise, disturbances); same seed, same run (default 0)")
    s.add_argument("--params", type=_path, metavar="FILE", help="parameter file (default models/<robot>.toml)")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a parameter, e.g. --set controller.alpha=0.3 --set friction.enabled=false "
                        "(repeatable; keys are section.key of the parameter file, units as there)")
    s.add_argument("--estimator", type=_name, default="none", metavar="NAME",
                   help="the controller acts on this estimator's state from the robot's sensors instead of the true "
                        f"state ({_estimator_help()}; default none); the logs show both")
    s.add_argument("--push", action="append", default=[], metavar="T:DUR:TX,TY,TZ",
                   help="a torque push on the robot's body: from T for DUR seconds, (TX, TY, TZ) N m about the "
                        "world axes (repeatable), e.g. --push 4.7:0.05:0.6,-0.6,0")
    s.add_argument("--motor-offset", action="append", default=[], metavar="T1,T2,T3[@T:DUR]",
                   help="torques [N m] added to the controller's request of each motor, for ever or from T for "
                        "DUR seconds (repeatable), e.g. --motor-offset 0.2,0.2,0@1:0.2 (Bobrow 9.4)")
    s.add_argument("--sensor-offset", metavar="RX,RY,RZ[:BX,BY,BZ]",
                   help=f"a misaligned attitude sensor ({', '.join(r.name for r in _specs() if r.attitude_is_pivot_ball)}): "
                        "body-frame rotation vector [deg] of the measured attitude, and optionally a rate bias [deg/s]")
    s.add_argument("--out", type=_path, metavar="DIR",
                   help="output directory (default runs/<robot>-<controller>; a run of other inputs replacing the "
                        "previous run there says so in its summary)")
    s.add_argument("--no-rerun", action="store_true", help="do not write run.rrd")
    s.add_argument("--max-output", type=_size, default=DEFAULT_MAX_OUTPUT, metavar="SIZE",
                   help="refuse a run whose files would exceed SIZE, estimated before it starts (e.g. 500M, 20G, "
                        f"none; default {_bytes(DEFAULT_MAX_OUTPUT)})")
    s.add_argument("--no-plot", action="store_true", help="do not write plots.png (tilt, attitude error, rates, "
                                                          "wheel speeds and torques against time)")

    b = sub.add_parser("build", help="write the generated MJCF or URDF model",
                       description="Build a robot's model from its parameter file. With --all, regenerate every "
                                   "file under models/generated/.")
    b.add_argument("robot", nargs="?", help=f"robot name ({robots})")
    b.add_argument("--all", action="store_true", help="regenerate models/generated/ for every robot")
    b.add_argument("--format", choices=("mjcf", "urdf"), default="mjcf", help="model format (default mjcf)")
    b.add_argument("-o", "--output", type=_path, metavar="FILE", help="write here instead of stdout")
    b.add_argument("--params", type=_path, metavar="FILE", help="parameter file (default models/<robot>.toml)")
    b.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")

    for name, text in (("linearize", "open-loop A, B and eigenvalues at upright: MuJoCo, analytic and the seed"),
                       ("crosscheck", "the cross-check triangle: MuJoCo vs analytic model vs the seed's numbers")):
        c = sub.add_parser(name, help=text, description=text.capitalize() + ".")
        c.add_argument("robot", help=f"robot name ({robots})")
        c.add_argument("--json", action="store_true", help="print JSON instead of a table")
        c.add_argument("--params", type=_path, metavar="FILE", help="parameter file (default models/<robot>.toml)")
        c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")

    q = sub.add_parser("lqr", help="the robot's LQR design: computed gains against the seed's, stability bounds",
                       description="Print the LQR gains computed from the model (Q = C^T C, R = I for the "
                                   "pendulum), the seed's printed gains entry by entry, and the Routh-Hurwitz bounds "
                                   "of the wheel-speed feedback.")
    q.add_argument("robot", help="robot name (pendulum6dof)")
    q.add_argument("--json", action="store_true", help="print everything as JSON instead of the summary table")
    q.add_argument("--params", type=_path, metavar="FILE", help="parameter file (default models/<robot>.toml)")
    q.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")

    k = sub.add_parser("bench", help="wall time of a controlled simulation against bare mj_step",
                       description="Time bare mj_step and the controlled simulation on the same model, side by "
                                   "side in one run, and report the overhead ratio and the realtime factor.")
    k.add_argument("robot", nargs="?", default="cubli", help=f"robot name ({robots}; default cubli)")
    k.add_argument("--controller", type=_name, help="control law (default: the robot's first)")
    k.add_argument("--duration", type=float, default=10.0, metavar="S", help="simulated time per repeat [s]")
    k.add_argument("--repeats", type=int, default=3, metavar="N",
                   help="repeats (with --fleet: the controlled and the bare runs alternate); the best is reported "
                        "(default 3)")
    k.add_argument("--fleet", type=int, metavar="N",
                   help="time the fleet engine instead: N runs stepped together on MuJoCo's threads against bare "
                        "batched stepping of the same model, and against one thread")
    k.add_argument("--threads", type=int, default=0, metavar="T", help="with --fleet: MuJoCo's threads "
                                                                       "(default 0: one per CPU)")
    k.add_argument("--json", action="store_true", help="print JSON")
    k.add_argument("--params", type=_path, metavar="FILE", help="parameter file (default models/<robot>.toml)")
    k.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")

    e = sub.add_parser("experiment", help="rerun one of the seeds' experiments: claims, verdicts, figures, run.rrd",
                       description="Rerun a seed experiment on the MuJoCo plants and judge each of the seed's "
                                   "claims against the measured value and a stated tolerance (agrees, differs or "
                                   "not comparable, with the reason). Writes DIR/summary.json, the figures as "
                                   "DIR/*.png and DIR/run.rrd.")
    e.add_argument("name", nargs="?", help="experiment name (see --list)")
    e.add_argument("--list", action="store_true", help="list the experiments with their sources and exit")
    e.add_argument("--json", action="store_true", help="with --list: print JSON")
    e.add_argument("--out", type=_path, metavar="DIR", help="output directory (default runs/experiments/NAME)")

    w = sub.add_parser("sweep", help="many runs from a sweep file on the fleet engine: a per-run table, the region "
                                     "of attraction", description="Run every start a sweep file declares (a grid "
                       "and random draws of the initial tilt, its direction and the wheel speeds; see "
                       "models/sweeps/) on MuJoCo's threads. Writes DIR/results.parquet (every input and metric, "
                       "with the sweep file and versions in its metadata), DIR/results.csv, the figures "
                       "(region_of_attraction.png, settling_times.png), the worst runs re-simulated one by one "
                       "(DIR/worst_runs.rrd) and, last, DIR/summary.json. With --ray the chunks of runs are Ray "
                       "tasks, on a local Ray or on a cluster; the table is the same on every backend.")
    w.add_argument("robot", help=f"robot name ({robots})")
    w.add_argument("spec", type=_path, metavar="SPEC.toml", help="the sweep file")
    w.add_argument("--out", type=_path, metavar="DIR", help="output directory (default runs/sweeps/<file stem>)")
    w.add_argument("--threads", type=int, default=0, metavar="N",
                   help="MuJoCo's threads (default 0: one per CPU); with --ray, per worker (default 1)")
    w.add_argument("--worst", type=int, default=5, metavar="K", help="re-simulate the K worst runs on the single "
                                                                     "path into DIR/worst_runs.rrd (default 5; 0: none)")
    w.add_argument("--ray", nargs="?", const=True, default=False, metavar="ADDRESS",
                   help="run the chunks as Ray tasks (needs pip install 'cubli-mj[ray]'): alone, on a local Ray "
                        "started for the sweep and stopped after it; with ADDRESS (host:port of a head node, or "
                        "auto), on that running cluster")
    w.add_argument("--workers", type=int, metavar="W", help="with --ray and no ADDRESS: the local Ray's workers, "
                                                            "each on --threads threads (default: the CPUs / threads)")
    w.add_argument("--params", type=_path, metavar="FILE", help="parameter file (default models/<robot>.toml)")

    v = sub.add_parser("view", help="open a saved run's run.rrd in the rerun viewer (or say how)",
                       description="Open DIR/run.rrd (a simulate or experiment output directory, or an .rrd file) "
                                   "in the rerun viewer; on a machine without a display, print how to open it.")
    v.add_argument("dir", type=_path, metavar="DIR", help="run directory or .rrd file")
    return p


def _load(args):
    from cubli_mj.api import load_params
    from cubli_mj.robots import get_robot

    robot = get_robot(args.robot)
    return robot, load_params(args.robot, getattr(args, "params", None), args.set)


def _print_summary(s: dict, out: Path | None, written: list[str], replaced: str | None = None) -> None:
    settle = "never" if s["settling_time_s"] is None else f"{s['settling_time_s']:.3f} s"
    lines = [
        f"{s['robot']} / {s['controller']}: {s['simulated_s']:.2f} s simulated"
        + (f" (stopped: {s['divergence_reason']})" if s["diverged"] else ""),
        f"  tilt          {s['initial_tilt_deg']:.3f} deg -> {s['final_tilt_deg']:.4f} deg (max {s['max_tilt_deg']:.3f} deg)",
        f"  settling      {settle} (band {s['settling_band_deg']:.3f} deg)",
        f"  torque        max |tau| {s['max_abs_torque_Nm']:.4f} N m",
        f"  wheels        max |omega| {s['max_abs_wheel_speed_rad_s']:.2f} rad/s, final "
        + ", ".join(f"{v:.3f}" for v in s["final_wheel_speed_rad_s"]) + " rad/s",
        f"  timing        {s['wall_time_s']:.2f} s wall, {s['realtime_factor']:.0f}x realtime "
        f"(dt {s['timestep_s'] * 1e3:g} ms {s['integrator']}, control {s['control_rate_hz']:g} Hz)",
        f"  diverged      {'YES' if s['diverged'] else 'no'}",
    ]
    if out is not None:
        lines.append(f"  written       {show(out)}: {', '.join(written)}")
    if replaced:
        lines.append(f"  replaced      the previous run of other inputs in this default folder ({replaced}); "
                     "--out DIR keeps runs apart")
    print("\n".join(lines))


def _disturbances(args):
    """The --push, --motor-offset and --sensor-offset options as Disturbances."""
    from cubli_mj.disturbances import Disturbances, SensorOffset, parse_motor_offset, parse_push

    sensor = None
    if args.sensor_offset:
        rotation, _, bias = args.sensor_offset.partition(":")
        try:
            sensor = SensorOffset(tuple(math.radians(float(v)) for v in rotation.split(",")),
                                  tuple(math.radians(float(v)) for v in bias.split(",")) if bias else (0.0, 0.0, 0.0))
        except ValueError:
            raise ParamError(f"--sensor-offset {args.sensor_offset!r}: expected RX,RY,RZ or RX,RY,RZ:BX,BY,BZ "
                             "(deg, deg/s)") from None
    return Disturbances(tuple(parse_push(p) for p in args.push),
                        tuple(parse_motor_offset(m) for m in args.motor_offset), sensor)


def _check_rerun(what: str) -> None:
    """Refuse, before anything runs, a command that must write run.rrd where rerun logging is disabled."""
    from cubli_mj import rerun_log

    if not rerun_log.logging_enabled():
        raise ParamError(f"RERUN={os.environ.get('RERUN', '')!r} in the environment disables rerun logging, so "
                         f"run.rrd cannot be written: unset RERUN{what}")


#: the inputs of a run that make two runs different runs (summary.json keys)
RUN_INPUTS = ("duration_s", "requested_tilt_deg", "seed", "params_file", "overrides", "estimator", "disturbances")


def _previous_inputs(out: Path) -> dict | None:
    """The inputs of the run this project last wrote into ``out`` (None if none, or not a simulate run)."""
    from cubli_mj.fileio import read_manifest

    if "summary.json" not in read_manifest(out):
        return None
    try:
        previous = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(previous, dict) or "robot" not in previous or "experiment" in previous:
        return None
    return {k: previous.get(k) for k in RUN_INPUTS}


def cmd_simulate(args) -> int:
    from cubli_mj.run import expected_output_bytes
    from cubli_mj.sim import make

    sim = make(args.robot, controller=args.controller, estimator=args.estimator, params=args.params,
               overrides=args.set)
    disturbances = _disturbances(args)
    default_out = args.out is None
    out = Path("runs") / f"{sim.robot.name}-{sim.controller_name}" if default_out else args.out
    # every input is checked before the first step and before anything is created
    sim.reset(args.tilt, seed=args.seed, disturbances=disturbances)  # the tilt, the disturbances on this model
    duration = sim.robot.default_duration_s if args.duration is None else args.duration
    if not (math.isfinite(duration) and duration > 0):
        raise ParamError(f"--duration {args.duration}: must be a finite number of seconds > 0")
    sizes = expected_output_bytes(sim, duration, rerun=not args.no_rerun, plot=not args.no_plot)
    total = sum(sizes.values())
    if total > args.max_output:
        files = ", ".join(f"{name} {_bytes(size)}" for name, size in sizes.items())
        raise ParamError(f"--duration {duration:g}: the run's files would take about {_bytes(total)} ({files}), "
                         f"beyond --max-output {_bytes(args.max_output)}; pass --max-output "
                         f"{math.ceil(total / 1e9 * 1.1)}G to allow it (or --no-rerun, a shorter --duration, a lower "
                         "--set simulation.record_rate_hz)")
    if not args.no_rerun:
        _check_rerun(" or pass --no-rerun")
    check_writable_folder(out)
    previous = _previous_inputs(out) if default_out and out.is_dir() else None
    _STATE["output"] = folder = OutputFolder(out)
    with folder:  # locked for the whole run: a second process on it is refused
        run = sim.run(duration, tilt_deg=args.tilt, seed=args.seed, disturbances=disturbances, progress=True,
                      record_to=folder.staging / "spool")
        written = run.save(folder, rerun=not args.no_rerun, plot=not args.no_plot)
    replaced = None
    if previous is not None:
        changed = [f"{k} {previous[k]!r} -> {run.summary.get(k)!r}" for k in RUN_INPUTS
                   if previous[k] != run.summary.get(k)]
        replaced = "; ".join(changed) or None
    _print_summary(run.summary, out, written, replaced)
    return EXIT_FAILED if run.summary["diverged"] else EXIT_OK


def cmd_build(args) -> int:
    from cubli_mj.robots import ROBOTS, get_robot

    if args.all:
        if args.robot or args.output:
            raise ParamError("build --all takes no ROBOT and no -o (it writes every file under models/generated/)")
        GENERATED.mkdir(parents=True, exist_ok=True)
        for name in ROBOTS:
            robot = get_robot(name)
            params = robot.load_params()
            writers = {"mjcf": ("xml", robot.mjcf_xml), "urdf": ("urdf", robot.urdf_xml)}
            for suffix, write in (writers[f] for f in robot.formats):
                text = write(params)
                path = GENERATED / f"{name}.{suffix}"
                with atomic_path(path) as tmp:
                    tmp.write_text(text)
                print(f"wrote {path}")
        return EXIT_OK
    if not args.robot:
        raise ParamError("build needs a ROBOT (or --all)")
    robot, params = _load(args)
    text = robot.mjcf_xml(params) if args.format == "mjcf" else robot.urdf_xml(params)
    if args.output:
        if args.output.is_dir() or not args.output.parent.is_dir():
            raise ParamError(f"-o {args.output}: must be a file in an existing directory")
        with atomic_path(args.output) as tmp:
            tmp.write_text(text)
        print(f"wrote {args.output}")
    else:
        sys.stdout.write(text)
    return EXIT_OK


def cmd_linearize(args) -> int:
    from cubli_mj.api import linearize

    report = linearize(args.robot, args.params, args.set)
    if args.json:
        print(json.dumps(report["json"], indent=2))
    else:
        print(report["text"])
    return EXIT_OK


def cmd_crosscheck(args) -> int:
    from cubli_mj.api import crosscheck
    from cubli_mj.checks import format_table

    results = crosscheck(args.robot, args.params, args.set)
    if args.json:
        print(json.dumps({"robot": args.robot, "passed": all(r.passed for r in results),
                          "checks": [r.as_dict() for r in results]}, indent=2))
    else:
        print(format_table(results))
    return EXIT_OK if all(r.passed for r in results) else EXIT_FAILED


def cmd_lqr(args) -> int:
    from cubli_mj.api import lqr_report

    report = lqr_report(args.robot, args.params, args.set)
    print(json.dumps(report["json"], indent=2) if args.json else report["text"])
    return EXIT_OK


#: the longest simulation a benchmark repeat may time [s] (kept in memory, timed more than once)
BENCH_MAX_DURATION_S = 3600.0


def cmd_bench(args) -> int:
    from cubli_mj import bench

    robot, params = _load(args)
    if not (math.isfinite(args.duration) and args.duration > 0) or args.repeats < 1:
        raise ParamError("bench: --duration must be > 0 s and --repeats >= 1")
    if args.duration > BENCH_MAX_DURATION_S or args.repeats > 100:
        raise ParamError(f"bench --duration {args.duration:g} --repeats {args.repeats}: at most "
                         f"{BENCH_MAX_DURATION_S:g} s per repeat and 100 repeats (a timing needs seconds; "
                         "cubli-mj simulate runs long simulations)")
    controller = args.controller or robot.controllers[0]
    robot.check_controller(controller)
    if args.fleet is not None:
        if args.fleet < 1 or args.threads < 0:
            raise ParamError("bench --fleet N needs N >= 1 runs and --threads T >= 0")
        report = bench.fleet_run(robot.name, params, controller, args.fleet, args.duration,
                                 args.threads or (os.cpu_count() or 1), args.repeats)
        print(json.dumps(report, indent=2) if args.json else bench.format_fleet_report(report))
        return EXIT_OK
    report = bench.run(robot.name, params, controller, args.duration, args.repeats)
    if report["diverged"]:
        sys.stderr.write(f"cubli-mj: bench run diverged ({report['divergence_reason']}): the timing would not be "
                         "of a full run; pick a controller that balances\n")
        return EXIT_FAILED
    print(json.dumps(report, indent=2) if args.json else bench.format_report(report))
    return EXIT_OK


def cmd_experiment(args) -> int:
    from cubli_mj import experiments

    if args.list:
        if args.name:
            raise ParamError("experiment --list takes no NAME")
        found = experiments.all_experiments().values()
        if args.json:
            print(json.dumps([{"name": x.name, "robot": x.robot, "source": x.source, "title": x.title,
                               "slow": x.slow} for x in found], indent=2))
        else:
            width = max((len(x.name) for x in found), default=4)
            for x in found:
                print(f"{x.name:<{width}}  {x.source}: {x.title}" + ("  [slow]" if x.slow else ""))
        return EXIT_OK
    if not args.name:
        raise ParamError("experiment needs a NAME (or --list)")
    experiments.get_experiment(args.name)  # a bad name fails before any directory is made
    out = args.out if args.out is not None else Path("runs") / "experiments" / args.name
    _check_rerun(" (an experiment always writes its run.rrd)")
    check_writable_folder(out)
    _STATE["output"] = folder = OutputFolder(out)
    with folder:
        summary, written = experiments.run_experiment(args.name, folder)
    print(experiments.format_summary(summary))
    print(f"  written  {show(out)}: {', '.join(written)}")
    return EXIT_OK


def cmd_sweep(args) -> int:
    from cubli_mj.robots import get_robot
    from cubli_mj.sweeps import load_spec, sweep

    get_robot(args.robot)
    spec = load_spec(args.spec)  # a bad file fails before anything runs or any directory is made
    if args.threads < 0 or args.worst < 0:
        raise ParamError(f"--threads {args.threads} --worst {args.worst}: both must be >= 0")
    if args.workers is not None and (args.ray is not True or args.workers < 1):
        raise ParamError(f"--workers {args.workers}: needs --ray without an ADDRESS (a local Ray), and W >= 1")
    out = args.out if args.out is not None else Path("runs") / "sweeps" / args.spec.stem
    check_writable_folder(out)
    if args.worst:
        _check_rerun(" or pass --worst 0 (the worst runs go to worst_runs.rrd)")
    _STATE["output"] = folder = OutputFolder(out)
    with folder:  # one sweep at a time on a folder; its files staged and swapped in as a set, summary.json last
        result = sweep(args.robot, spec, params=args.params, threads=args.threads, out=folder, worst=args.worst,
                       progress=True, ray=args.ray, workers=args.workers)
    written = result.written
    c = result.columns
    print(f"{result.robot} / {result.controller}: {result.runs} runs from {args.spec}, "
          f"{int(c['recovered'].sum())} recovered, {int(c['diverged'].sum())} diverged")
    print(f"  written  {show(out)}: {', '.join(written)}")
    return EXIT_OK


def cmd_view(args) -> int:
    from cubli_mj.view import view

    status, message = view(args.dir)
    if message:
        print(message)
    return status


COMMANDS = {"simulate": cmd_simulate, "build": cmd_build, "linearize": cmd_linearize,
            "crosscheck": cmd_crosscheck, "lqr": cmd_lqr, "bench": cmd_bench, "experiment": cmd_experiment,
            "sweep": cmd_sweep, "view": cmd_view}


def _shut_down_rerun() -> None:
    """rerun's own exit handler, run here where an interrupt is handled rather than in the interpreter's exit."""
    rerun = sys.modules.get("rerun")
    if rerun is not None:
        rerun.rerun_shutdown()
        rerun.unregister_shutdown()


def _error(exc: OSError | ParamError | OutputError) -> int:
    """The one line of a command that failed on bad input or a file it cannot use, and its exit status."""
    if isinstance(exc, BrokenPipeError):  # the output was piped into something that stopped reading (| head)
        sys.stdout = open(os.devnull, "w")
        return EXIT_OK
    if isinstance(exc, OSError):  # a file that cannot be read or written (the disk filled up, permissions)
        name = f" {show(exc.filename)}:" if exc.filename else ""
        sys.stderr.write(f"cubli-mj: error:{name} {one_line(str(exc.strerror or exc))}\n")
    else:
        sys.stderr.write(f"cubli-mj: error: {one_line(str(exc))}\n")
    return EXIT_BAD_INPUT


def _interrupted(exc: KeyboardInterrupt) -> int:
    """The one line of the command interrupted by ``exc`` (from interrupts.cause) and its exit status, 128 + the
    signal (130 SIGINT, 143 SIGTERM).
    An interrupted run writes nothing: its output folder keeps the previous run's files, as they were."""
    when = getattr(exc, "sim_time", None)
    at = f" at t = {when:.3f} s of the simulation" if when is not None else ""
    output = _STATE.get("output")
    if output is not None and output.committed:
        what = f"; the run's files were written into {show(output.path)} before the signal was handled"
    elif output is not None:
        what = f"; nothing of this run was written ({show(output.path)} keeps its previous files)"
    else:
        what = ""
    return interrupts.report(exc.signum, at + what)


#: what the running command has done with its output folder, for the message of an interrupt
_STATE: dict = {}


def main(argv=None) -> int:
    """The command line; ``argv`` None (the program, ``cubli-mj``) also takes over SIGINT and SIGTERM for the
    process (cubli_mj.interrupts): either stops the command cleanly with 130 / 143 and one line, at any
    moment, and from the command's end on ends the process quietly."""
    program = argv is None
    if program:
        interrupts.take_over()
    _STATE.clear()
    try:
        try:
            with interrupts.held():  # the robots' modules and their libraries imported: a signal waits for them
                parser = _build_parser()
            args = parser.parse_args(argv)
            code = COMMANDS[args.command](args)
            interrupts.check()  # a signal whose interrupt a library swallowed: done, but asked to stop
        except (ParamError, OutputError, OSError) as exc:
            if interrupts.cause(exc) is not None:
                raise
            code = _error(exc)
        if program:
            _shut_down_rerun()
            interrupts.end_quietly()
    except BaseException as exc:  # the interrupt, or what a library made of it (ImportError, RuntimeError, ...)
        interrupt = interrupts.cause(exc)
        if program:
            interrupts.end_quietly()
        if interrupt is None:
            raise
        code = _interrupted(interrupt)
    if program:
        interrupts.exit_with(code)
    return code


if __name__ == "__main__":  # the program's entry is cubli_mj.__main__, which takes the signals over sooner
    sys.exit(main())
