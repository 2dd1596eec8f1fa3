"""cubli_mj/regions.py: the k-section, the turned starts and the regions of attraction on the fleet engine,
checked against known answers and against single runs (cubli_mj.make / Sim.run)."""

import math

import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj import regions
from cubli_mj.robots.cubli import conventions as cubli_conventions


def threshold(limit):
    return lambda xs: np.asarray(xs) <= limit


@pytest.mark.parametrize("limit", [4.0, 5.4, 6.93])
def test_k_section_brackets_a_threshold_as_six_bisections_do(limit):
    """Two rounds of seven narrow [4, 7] 64 times, to the bisection's dyadic grid: lo recovers, hi fails."""
    s = regions.k_section(threshold(limit), 4.0, 7.0, points=7, rounds=2)
    assert s.lo <= limit < s.hi and s.hi - s.lo == pytest.approx(3.0 / 64)
    assert (s.lo - 4.0) / (3.0 / 64) == pytest.approx(round((s.lo - 4.0) / (3.0 / 64)))
    assert len(s.tested) == 9 + 7 and s.rounds == 2


def test_k_section_ends():
    top = regions.k_section(threshold(10.0), 4.0, 7.0)
    assert top.lo == 7.0 and top.hi is None and top.done and top.rounds == 1
    bottom = regions.k_section(threshold(1.0), 4.0, 7.0)
    assert bottom.lo is None and bottom.hi == 4.0 and bottom.rounds == 1


def test_k_section_keeps_the_lowest_failure_where_recovery_is_not_monotonic():
    """A hole at 5.0-5.2 below a recovering band: the bracket closes on the hole's lower edge (every tested value
    below lo recovered), not on the band's top."""
    def ok(xs):
        xs = np.asarray(xs)
        return (xs <= 6.5) & ~((xs > 5.0) & (xs < 5.2))
    s = regions.k_section(ok, 4.0, 7.0)
    assert s.lo <= 5.0 < s.hi <= 5.2
    assert all(r for x, r in s.tested if x <= s.lo)


def test_run_searches_advances_searches_together():
    searches = {"a": regions.KSection(0.0, 1.0, points=3), "b": regions.KSection(0.0, 8.0, points=3)}
    limits, calls = {"a": 0.3, "b": 9.0}, []

    def evaluate(pending):
        calls.append(sorted(pending))
        return {k: np.asarray(xs) <= limits[k] for k, xs in pending.items()}
    regions.run_searches(searches, evaluate, rounds=3)
    assert calls == [["a", "b"], ["a"], ["a"]]  # "b" recovers everywhere after the first round
    assert searches["a"].lo <= 0.3 < searches["a"].hi and searches["a"].width == pytest.approx(1.0 / 64)
    assert searches["b"].hi is None


def test_turned_attitude_keeps_the_tilt_and_turns_its_axis():
    """The Cubli's start tilted 20 deg about e_u, turned 90 deg: the same tilt, about e_u turned 90 deg about the
    vertical, and q_u's heading (the rotation from q_u has no vertical component)."""
    q_u, q_t = cubli_conventions.q_upright(), cubli_conventions.q_tilted(math.radians(20.0))
    q = regions.turned_attitude(q_t, q_u, math.radians(90.0))
    assert math.degrees(cubli_conventions.tilt_of(q)) == pytest.approx(20.0, abs=1e-9)
    rotation = quat.multiply(q, quat.conjugate(q_u))  # world frame
    axis = rotation[1:] / np.linalg.norm(rotation[1:])
    e_u_world = quat.rotate(q_u, cubli_conventions.E_UP)
    turned = quat.rotate(quat.from_axis_angle((0, 0, 1), math.radians(90.0)), e_u_world)
    assert abs(axis @ turned) == pytest.approx(1.0, abs=1e-12) and abs(axis[2]) < 1e-12
    assert np.allclose(regions.turned_attitude(q_t, q_u, 0.0), q_t, atol=1e-15)


def test_region_numbers():
    tilts, dirs = regions.grid([0, 2, 4, 6], [0, 90])
    ok = np.array([True, True, True, True, True, False, True, True])  # direction 90: fails at 4, recovers at 6
    r = regions.Region("x", tilts, dirs, ok, ~ok, np.zeros(8))
    assert r.largest_by_direction() == {0.0: 6.0, 90.0: 2.0}
    assert r.largest_in_every_direction() == 2.0 and r.largest_recovered() == 6.0
    assert r.holes() == 1 and r.fraction == pytest.approx(7 / 8)
    assert r.boundary(90.0) == (3, 5) and r.worst_direction() == 90.0
    assert r.recovers(4, 90) is False and r.recovers(4, 0) is True


def test_pendulum_region_contains_a_recovery_and_excludes_a_fall_as_the_single_path_does():
    """lqr behind the assumed motors: phi = theta = psi = 5 deg at rest recovers along Fig. 7's diagonal (its
    limit there is 5.41 deg) but not turned 45 deg, where one tilt channel carries all of it (the wheels'
    momentum capacity then allows 3.96 deg); 3 deg recovers both ways. The zero tilt runs once for both
    directions. One start each way is checked against Sim.run."""
    from cubli_mj.sim import make

    r = regions.pivot_region("pendulum6dof", "lqr", [0.0, 3.0, 5.0], [0.0, 45.0], duration=4.0)
    assert r.recovers(5.0, 0.0) and r.recovers(3.0, 45.0) and r.recovers(3.0, 0.0) and r.recovers(0.0, 45.0)
    assert not r.recovers(5.0, 45.0) and r.diverged[r.tilt_deg.tolist().index(5.0) + 1]
    assert np.array_equal(r.final[0][0], r.final[0][1])  # the shared zero-tilt start, copied
    sim = make("pendulum6dof", controller="lqr")
    for row in (4, 5):  # (5 deg, 0) recovered and (5 deg, 45) fell
        run = sim.run(4.0, state=(r.start[0][row], r.start[1][row]))
        assert run.summary["diverged"] == bool(r.diverged[row])
