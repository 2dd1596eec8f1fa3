"""The public API of cubli-mj (re-exported by ``cubli_mj``): make a simulation, run it, list what there is, rerun
an experiment, cross-check a robot. The command line is a thin layer over these functions.
"""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path
from typing import Mapping

from cubli_mj.fleet import Fleet
from cubli_mj.params import ParamError, Params
from cubli_mj.robots import ROBOTS, get_robot
from cubli_mj.run import Run
from cubli_mj.sim import Sim, make, resolve_params
from cubli_mj.simulation import Controller
from cubli_mj.sweeps import sweep

__all__ = ["make", "Sim", "Run", "Controller", "Fleet", "list_robots", "list_controllers", "list_estimators",
           "list_experiments", "run_experiment", "sweep", "crosscheck", "linearize", "lqr_report", "load_params",
           "ParamError", "Params"]


def list_robots() -> dict[str, str]:
    """The robots.

    Returns:
        ``{name: one-line description}`` in registry order; the names are what :func:`make` takes.
    """
    return {name: get_robot(name).title for name in ROBOTS}


def list_controllers(robot: str) -> tuple[str, ...]:
    """The shipped controllers of a robot.

    Args:
        robot: a robot name (:func:`list_robots`).

    Returns:
        The controller names; the first is the default of :func:`make`, the last is ``"none"`` (zero torque).
    """
    return get_robot(robot).controllers


def list_estimators(robot: str) -> tuple[str, ...]:
    """The estimators of a robot.

    Args:
        robot: a robot name (:func:`list_robots`).

    Returns:
        The estimator names :func:`make` takes besides ``"none"`` (empty for a robot without sensor models).
    """
    return get_robot(robot).estimators


def load_params(robot: str, params: Params | str | Path | Mapping | None = None, overrides=()) -> Params:
    """A robot's validated parameter set.

    Args:
        robot: a robot name.
        params: None, a TOML file path, a ``{section: {key: value}}`` dict or a :class:`Params` (see :func:`make`).
        overrides: ``"section.key=value"`` strings applied on top, in the file's units (SI).

    Returns:
        A read-only :class:`Params` (``params.<section>.<key>``); ParamError on bad input.
    """
    return resolve_params(get_robot(robot), params, overrides)


def list_experiments() -> dict[str, dict]:
    """The seeds' experiments.

    Returns:
        ``{name: {"robot", "source", "title", "slow"}}`` in registry order; the names are what
        :func:`run_experiment` takes.
    """
    from cubli_mj import experiments

    return {x.name: {"robot": x.robot, "source": x.source, "title": x.title, "slow": x.slow}
            for x in experiments.all_experiments().values()}


def run_experiment(name: str, *, controller=None, params: Params | str | Path | Mapping | None = None,
                   out: str | Path | None = None) -> dict:
    """Rerun the experiment ``name`` and judge each of its seed's claims.

    Args:
        name: an experiment name (:func:`list_experiments`).
        controller: None (the experiment's own), or a controller name or object (the :class:`Controller`
            protocol) that replaces the controller of every one of the experiment's simulations.
        params: None (the shipped parameters), or a parameter set (as in :func:`make`) that replaces the
            experiment's base parameters; the experiment's own overrides still apply on top.
        out: a directory for the artefacts (``summary.json``, figures, ``run.rrd``); None writes nothing.

    Returns:
        The experiment's summary (what ``summary.json`` holds): claims with their verdicts and reasons.
    """
    from cubli_mj import experiments

    summary, _ = experiments.run_experiment(name, None if out is None else Path(out), controller=controller,
                                            params=params)
    return summary


def _robot_module(robot: str, module: str):
    spec = get_robot(robot)
    return importlib.import_module(f"{spec.package}.{module}")


def crosscheck(robot: str, params: Params | str | Path | Mapping | None = None, overrides=()) -> list:
    """The cross-check triangle of a robot: MuJoCo against the analytic model and the seed's numbers.

    Args:
        robot, params, overrides: as for :func:`load_params`.

    Returns:
        A list of :class:`cubli_mj.checks.CheckResult`, each with its error and tolerance (in its ``unit``) and
        whether it passed.
    """
    return _robot_module(robot, "crosscheck").run_all(load_params(robot, params, overrides))


def linearize(robot: str, params: Params | str | Path | Mapping | None = None, overrides=()) -> dict:
    """The open-loop linearization at upright from MuJoCo, the analytic model and the seed.

    Args:
        robot, params, overrides: as for :func:`load_params`.

    Returns:
        ``{"json": A, B and eigenvalues [1/s] of each, "text": the table the CLI prints}``.
    """
    return _robot_module(robot, "crosscheck").linearization_report(load_params(robot, params, overrides))


def lqr_report(robot: str, params: Params | str | Path | Mapping | None = None, overrides=()) -> dict:
    """A robot's LQR design against the seed's printed gains, with the wheel-feedback stability bounds.

    Args:
        robot, params, overrides: as for :func:`load_params`.

    Returns:
        ``{"json": the gains and bounds, "text": the table the CLI prints}``; ParamError for a robot without one.
    """
    spec = get_robot(robot)
    with_lqr = [n for n in ROBOTS if importlib.util.find_spec(f"{get_robot(n).package}.lqr_report") is not None]
    if robot not in with_lqr:
        raise ParamError(f"the {spec.name} has no LQR design; robots with one: {', '.join(with_lqr)}")
    module = _robot_module(robot, "lqr_report")
    report = module.lqr_report(load_params(robot, params, overrides))
    return {"json": report, "text": module.format_report(report)}


