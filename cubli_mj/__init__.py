"""cubli-mj: a MuJoCo testbed for reaction-wheel and ball-balancing robots.

    >>> import cubli_mj
    >>> run = cubli_mj.make("cubli", controller="nonlinear").run(2.0, tilt_deg=10.0)
    >>> run.summary["diverged"]
    False

The public API is :mod:`cubli_mj.api`, re-exported here. Importing the package is cheap (no MuJoCo import): the
names are loaded on first use.
"""

__version__ = "0.1.0"

__all__ = ["make", "Sim", "Run", "Controller", "Fleet", "list_robots", "list_controllers", "list_estimators",
           "list_experiments", "run_experiment", "sweep", "crosscheck", "linearize", "lqr_report", "load_params",
           "ParamError", "Params"]


def __getattr__(name: str):
    if name in __all__:
        from cubli_mj import api

        return getattr(api, name)
    raise AttributeError(f"module 'cubli_mj' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
