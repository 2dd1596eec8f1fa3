"""The Cubli's Monte Carlo robustness study (cubli_mj/robots/cubli/experiments/robustness.py): its plants, its
balance criterion, and a small study whose runs are the single runs of those plants."""

from __future__ import annotations

import numpy as np
import pytest

import cubli_mj
from cubli_mj.robots.cubli.experiments import robustness
from cubli_mj.robots.cubli.plant import CubliPlant


def test_the_drawn_plants_stay_within_the_stated_errors():
    params = cubli_mj.load_params("cubli")
    plants, directions, fraction = robustness.draw_plants(params, 200, seed=3)
    nominal = CubliPlant.from_params(params)
    mass = np.array([p.structure.mass for p in plants]) / params.structure.mass
    assert 0.9 <= mass.min() < 0.92 and 1.08 < mass.max() <= 1.1
    # the whole centre of mass moves by fraction x |r_c|: m_s delta / m_c
    moved = np.array([np.linalg.norm(p.structure.com_offset) for p in plants]) * nominal.m_s / nominal.m_c
    assert np.allclose(moved, fraction * nominal.r_c) and fraction.max() <= 0.1
    assert 0.0 <= directions.min() and directions.max() <= 360.0
    again, _, _ = robustness.draw_plants(params, 200, seed=3)
    assert [p.as_dict() for p in again] == [p.as_dict() for p in plants]


def test_the_balance_criterion():
    """Balances: not fallen and within 1 deg of where it ends over the last second; the settling time is the
    first tick after which it stays in that band."""
    period = 0.001
    t = np.arange(5001) * period
    settles = 10.0 * np.exp(-t / 0.3) + 3.0                 # to a 3 deg equilibrium (a centre-of-mass error)
    wobbles = 3.0 + 2.0 * np.sin(2 * np.pi * t)             # never within 1 deg of its end
    fell = np.minimum(10.0 + 20.0 * t, 45.0)
    m = robustness.balance_metrics(np.array([settles, wobbles, fell]), np.array([False, False, True]), period)
    assert m["balances"].tolist() == [True, False, False]
    expected = 0.3 * np.log(10.0 / 1.0)                     # 10 exp(-t / 0.3) falls below 1 deg
    assert m["settling_time_s"][0] == pytest.approx(expected, abs=2 * period)
    assert np.isnan(m["settling_time_s"][1:]).all()
    assert m["equilibrium_tilt_deg"][0] == pytest.approx(3.0, abs=1e-3)


def test_a_small_study_is_the_single_runs(monkeypatch):
    """Six plants under two controllers: the experiment's claims are formed, and the logged worst run (on the
    single path, its plant, the nominal law, the estimator with its seed) ends where its fleet run ends."""
    monkeypatch.setattr(robustness, "RUNS", 6)
    monkeypatch.setattr(robustness, "CONTROLLERS", ("nonlinear", "linear"))
    monkeypatch.setattr(robustness, "DURATION_S", 2.0)
    outcome = robustness.monte_carlo()
    d = outcome.details
    assert d["worst_nonlinear_run_single_path_final_tilt_deg"] == pytest.approx(
        d["worst_nonlinear_run_fleet_final_tilt_deg"], abs=1e-9)
    assert [c.verdict for c in outcome.claims][:2] == ["not comparable"] * 2
    assert set(d["per_controller"]) == {"nonlinear", "linear"}
    assert all(s["runs"] == 6 for s in d["per_controller"].values())
