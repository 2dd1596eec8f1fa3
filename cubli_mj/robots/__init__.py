"""The robots this testbed knows, each in its own sub-package with its parameters, builder, analytic model,
scenarios and cross-checks side by side. A new robot is a new folder plus one line in ``ROBOTS``."""

from __future__ import annotations

import importlib

from cubli_mj.params import ParamError

#: robot name -> module that defines ``ROBOT`` (a :class:`cubli_mj.robot.RobotSpec`)
ROBOTS = {"cubli": "cubli_mj.robots.cubli.robot", "pendulum6dof": "cubli_mj.robots.pendulum6dof.robot",
          "kugle": "cubli_mj.robots.kugle.robot", "cubli-contact": "cubli_mj.robots.cubli_contact.robot"}


def get_robot(name: str):
    """The RobotSpec of ``name``; ParamError (one line) for an unknown robot."""
    if name not in ROBOTS:
        raise ParamError(f"unknown robot {name!r}; allowed: {', '.join(ROBOTS)}")
    return importlib.import_module(ROBOTS[name]).ROBOT
