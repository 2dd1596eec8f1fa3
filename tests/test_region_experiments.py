"""The experiments on regions of attraction and start limits (cubli_mj/robots/cubli/experiments/attraction.py,
the pendulum's and the Kugle's region and limit experiments): small grids and searches in the default suite,
each checked against single runs (Sim.run) or a known answer; the full experiments, which take a minute each
on two cores, marked slow with their measured numbers."""

import json

import numpy as np
import pytest

from cubli_mj import experiments as ex
from cubli_mj import regions
from cubli_mj.robots.cubli.experiments import attraction
from cubli_mj.robots.kugle import experiments as ke
from cubli_mj.robots.pendulum6dof import experiments as pe

NEW = ("cubli-region-of-attraction", "cubli-region-of-attraction-spinning", "mirante-3-global-stability",
       "pendulum-region-of-attraction", "kugle-ch13-start-limits", "kugle-region-of-attraction")


def test_registered():
    found = ex.all_experiments()
    assert all(name in found for name in NEW)
    assert not found["pendulum-recovery-limit"].slow


def test_cubli_regions_on_a_small_grid_contain_a_recovery_and_exclude_a_fall():
    """From rest 10 deg recovers and 30 deg falls, towards e_u and 120 deg round from it, under the nonlinear law
    and the backstepping (their limits are 26-28 deg); with every wheel at 200 rad/s the nonlinear law loses the
    18-30 deg band's lower part in some directions (20 deg falls towards 0, recovers towards 30 deg). One start
    each way agrees with the single path."""
    from cubli_mj.sim import make

    for law in ("nonlinear", "backstepping"):
        r = regions.pivot_region("cubli", law, [10.0, 30.0], [0.0, 120.0], duration=attraction.DURATION_S)
        assert r.recovers(10.0, 0.0) and r.recovers(10.0, 120.0)
        assert not r.recovers(30.0, 0.0) and not r.recovers(30.0, 120.0) and r.diverged[2:].all()
    spin = regions.pivot_region("cubli", "nonlinear", [20.0], [0.0, 30.0], duration=attraction.DURATION_S,
                                wheel_speed_rad_s=attraction.SPIN_RAD_S)
    assert not spin.recovers(20.0, 0.0) and spin.recovers(20.0, 30.0)
    sim = make("cubli", controller="nonlinear")
    for row in (0, 1):
        run = sim.run(attraction.DURATION_S, state=(spin.start[0][row], spin.start[1][row]))
        assert run.summary["diverged"] == bool(spin.diverged[row])


def test_kugle_start_limits_on_the_fleet_match_single_runs():
    """The zero-reference LQR's largest start (X, -X, X) by k-section on fleets, both plants in one fleet per
    round: nominal 9.75-9.97 deg, changed 8.66-8.88 deg (the edges tests/test_kugle_ch13.py brackets by single
    runs, 9.88-9.94 and 8.69-8.75); single runs at each end agree."""
    found = ke.start_limits([("zero", "lqr")])
    nominal, changed = found["zero", "lqr", "nominal"], found["zero", "lqr", "changed"]
    assert (nominal.lo, nominal.hi) == (9.75, 9.96875) and (changed.lo, changed.hi) == (8.65625, 8.875)
    assert all(s.hi - s.lo == pytest.approx(14.0 / 64) for s in (nominal, changed))
    for plant, s in (("nominal", nominal), ("changed", changed)):
        assert ke.stabilizes("lqr", plant, s.lo) and not ke.stabilizes("lqr", plant, s.hi)


def outcome(name):
    return ex.get_experiment(name).run()


def verdicts(o):
    return [c.verdict for c in o.claims]


@pytest.mark.slow
def test_cubli_region_of_attraction(tmp_path):
    """From rest (0, 5, 10-40 deg x 12 directions, 4 s): nonlinear and nonlinear-angle 132 of 216 starts (up to
    26 deg in every direction), nonlinear-attitude 126 (24-26 deg), backstepping 138 (26-28), linear 12 (it
    returns slowly: 78 not fallen), none 12 (the upright only)."""
    e = ex.get_experiment("cubli-region-of-attraction")
    o = e.run()
    assert ex.write(e, o, tmp_path, 1.0)[0] == "region-of-attraction.png"
    assert verdicts(o) == [ex.AGREES] + [ex.NOT_COMPARABLE] * 7
    c = o.details["controllers"]
    assert {k: v["recovered"] for k, v in c.items()} == {"nonlinear": 132, "nonlinear-angle": 132,
                                                         "nonlinear-attitude": 126, "linear": 12,
                                                         "backstepping": 138, "none": 12}
    assert c["nonlinear"]["largest_tilt_recovered_in_every_direction_deg"] == 26.0
    assert c["backstepping"]["largest_tilt_recovered_deg"] == 28.0
    assert json.loads((tmp_path / "summary.json").read_text())["runs"]


@pytest.mark.slow
def test_cubli_region_of_attraction_spinning():
    """Every wheel at 200 rad/s: the vertical momentum kept to ~1e-10 by every law; the nonlinear law's region
    shrinks to 18 deg in every direction (18-30 by direction, 114 starts), the backstepping's stays (141)."""
    o = outcome("cubli-region-of-attraction-spinning")
    assert verdicts(o) == [ex.AGREES] + [ex.NOT_COMPARABLE] * 6
    assert o.claims[0].measured < 1e-8
    c = o.details["controllers"]
    assert c["nonlinear"]["recovered"] == 114 and c["nonlinear"]["largest_tilt_recovered_in_every_direction_deg"] == 18
    assert c["backstepping"]["recovered"] == 141


@pytest.mark.slow
def test_mirante_global_stability():
    """Limits lifted: every start to 170 deg recovers; turned about the vertical with the wheel angles shifted,
    the backstepping's final state is the same to rounding, the nonlinear law's is not."""
    o = outcome("mirante-3-global-stability")
    assert verdicts(o) == [ex.AGREES, ex.AGREES]
    inv = o.details["heading_invariance"]
    assert inv["backstepping"]["final_rates_spread_rad_s"] < 1e-8 and inv["nonlinear"]["final_rates_spread_rad_s"] > 1.0


@pytest.mark.slow
def test_pendulum_region_of_attraction():
    """Behind the assumed motors: lqr and lqr-exact 3.5-5 deg by direction, lqr-exact-wheels 4.5-6.5; the wheels'
    momentum capacity predicts 3.96-5.41 deg for the linear loop."""
    o = outcome("pendulum-region-of-attraction")
    assert verdicts(o) == [ex.NOT_COMPARABLE] * 2
    c = o.details["controllers"]
    assert [c[k]["largest_tilt_recovered_in_every_direction_deg"] for k in pe.ROA_CONTROLLERS] == [4.5, 3.5, 3.5, 0.0]
    predicted = o.details["capacity_limit_by_direction_deg"]
    assert min(predicted.values()) == pytest.approx(3.96, abs=0.01)
    assert max(predicted.values()) == pytest.approx(5.41, abs=0.01)


@pytest.mark.slow
def test_kugle_start_limits_and_region():
    """§13.1.1 on fleets: the sine test's LQR limit 9.53-9.75 deg on the changed plant (between the thesis's two
    starts), 11.28-11.50 nominal; the regions from rest: SMC 10 deg in every direction, LQR 8, velocity LQR 4."""
    o = outcome("kugle-ch13-start-limits")
    assert verdicts(o) == [ex.AGREES, ex.AGREES, ex.NOT_COMPARABLE]
    limits = o.details["limits_deg"]
    assert limits["sine / lqr / changed"]["recovers"] == 9.53125
    assert limits["sine / lqr / nominal"]["recovers"] == 11.28125
    r = outcome("kugle-region-of-attraction")
    c = r.details["controllers"]
    assert [c[k]["largest_tilt_recovered_in_every_direction_deg"] for k in ("smc", "lqr", "velocity-lqr")] == [10, 8, 4]
    assert np.isclose(c["none"]["fraction_recovered"], 1 / 9)
