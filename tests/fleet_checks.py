"""A check the fleet tests share: laws built from each run's own parameters run as one stacked law."""

from __future__ import annotations

import numpy as np

import cubli_mj
from cubli_mj.fleet import Elementwise, Fleet


def own_laws_run_as_one(robot: str, controller: str, own: list, base, duration: float, tilt_deg: float):
    """A fleet whose run k has the law built from ``own[k]`` (``controller_params``) on the nominal plant ``base``:
    the laws are stacked into one elementwise law, and each run's qpos at the control ticks equals Sim.run with its
    own law, bit for bit. Returns the fleet's result."""
    fleet = Fleet(robot, len(own), controller=controller, controller_params=own, nthread=2)
    assert isinstance(fleet.law, Elementwise)
    result = fleet.run(duration, tilt_deg=tilt_deg, record=True)
    samples_per_tick = round(base.simulation.record_rate_hz / base.controller.rate_hz)
    for k, params in enumerate(own):
        law = fleet.robot.make_controller(controller, params)
        single = cubli_mj.make(robot, controller=law, params=base).run(duration, tilt_deg=tilt_deg)
        assert np.array_equal(result.trajectory_qpos[k], single["qpos"][::samples_per_tick])
    return result
