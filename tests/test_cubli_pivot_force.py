"""The pivot model's constraint force (issue 14 item 2): MuJoCo's ball-joint reaction is Newton's m_c a_c = F + m_c g
(at rest with the analytic model's accelerations, and at moving states), the force differentiated from a trajectory
is that reaction, the verdicts follow the force, and the friction the pivot needs is the friction below which the
contact model's vertex starts to slide."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import cubli_mj
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.analytic import CubliAnalytic
from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.robots.cubli_contact import pivot_force as pf


@pytest.fixture(scope="module")
def frictionless():
    sim = cubli_mj.make("cubli", overrides=["friction.enabled=false"])
    return sim.model, sim.params


@pytest.fixture(scope="module")
def balancing_run():
    sim = cubli_mj.make("cubli")
    return sim.model, sim.run(5.0, tilt_deg=10.0)


def test_at_rest_the_reaction_is_newtons_with_the_analytic_accelerations(frictionless):
    """Released at rest at any attitude, F = m_c (R (omega_dot x r_c) - g) with omega_dot from Bobrow's equations
    and r_c = |r_c| d (4.95): MuJoCo's joint reaction against numbers MuJoCo did not compute."""
    model, params = frictionless
    plant = CubliPlant.from_params(params, friction=False)
    analytic = CubliAnalytic(plant)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    m_c, r_c = plant.m_c, plant.r_c * conventions.DIAGONAL
    for tilt in (0.0, 10.0, 35.0, 120.0):
        q = conventions.q_tilted(math.radians(tilt))
        data.qpos[:4], data.qpos[4:], data.qvel[:], data.ctrl[:] = q, 0.0, 0.0, 0.0
        mujoco.mj_forward(model, data)
        omega_dot, _ = analytic.accelerations(q, np.zeros(3), np.zeros(3), np.zeros(3))
        expected = pf.force_from_motion(q, np.zeros(3), omega_dot, r_c, m_c, plant.g)
        assert np.abs(pf.joint_reaction(model, data) - expected).max() < 1e-12 * m_c * plant.g
    # upright at rest: the weight, straight up
    data.qpos[:4] = conventions.q_upright()
    mujoco.mj_forward(model, data)
    assert np.abs(pf.joint_reaction(model, data) - [0, 0, m_c * plant.g]).max() < 1e-12
    # moving states with motor torques: Newton with MuJoCo's own qacc
    mc, rc = pf.com_in_body(model)
    assert mc == pytest.approx(m_c, rel=1e-15) and np.allclose(rc, r_c, rtol=0, atol=1e-15)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        data.qpos[:4], data.qvel[:3], data.qvel[3:] = q, rng.normal(0, 3, 3), rng.uniform(-700, 700, 3)
        data.ctrl[:] = rng.uniform(-0.5, 0.5, 3)
        mujoco.mj_forward(model, data)
        expected = pf.force_from_motion(q, data.qvel[:3], data.qacc[:3], rc, mc, plant.g)
        assert np.abs(pf.joint_reaction(model, data) - expected).max() < 1e-11 * max(1.0, np.abs(expected).max())


def test_the_force_from_a_trajectory_is_the_joint_reaction(balancing_run):
    """Central differences of the centre of mass velocity against MuJoCo's reaction at every sample of the nonlinear
    run from 10 deg: 5e-6 N typically; up to 5e-3 N (6e-4 of the weight) where the acceleration jumps between two
    steps (the first control ticks, a wheel's Coulomb friction changing sign), which the differences average."""
    model, run = balancing_run
    forces = pf.pivot_forces(model, run["t"], run["qpos"], run["qvel"])
    data = mujoco.MjData(model)
    errors = []
    for k in range(len(run["t"])):
        data.qpos[:], data.qvel[:], data.ctrl[:] = run["qpos"][k], run["qvel"][k], run["ctrl"][k]
        mujoco.mj_forward(model, data)
        errors.append(np.abs(pf.joint_reaction(model, data) - forces.force[k]).max())
    assert np.median(errors) < 2e-5 and max(errors) < 1e-2


def test_the_verdicts_follow_the_force():
    t = np.linspace(0.0, 1.0, 5)
    force = np.array([[0.0, 0.0, 8.0], [2.0, 0.0, 8.0], [0.0, 3.0, 4.0], [0.0, 0.0, -1.0], [0.0, 0.0, 8.0]])
    forces = pf.PivotForces(t, force, np.array([True, True, True, True, False]))
    v = forces.verdict(0.5)
    assert v["max_required_friction"] == pytest.approx(0.75) and v["min_normal_force_N"] == -1.0
    assert v["lifts_off"] and v["first_lift_off_s"] == 0.75 and v["slips"] and v["first_slip_s"] == 0.5
    assert v["leaves_vertex"] and v["first_off_vertex_s"] == 1.0
    assert not forces.verdict(0.8)["slips"]


def test_the_friction_the_pivot_needs_is_where_the_contact_model_starts_to_slide(balancing_run):
    """From 10 deg the pivot needs |F_t|/F_n up to 0.151; on the floor with a little more friction the vertex stays
    put (the 0.9 um of the soft contact's creep), with a little less it slides (the contact model, independently)."""
    model, run = balancing_run
    need = pf.pivot_forces(model, run["t"], run["qpos"], run["qvel"]).verdict(0.8)["max_required_friction"]
    assert 0.14 < need < 0.16

    def slip(mu):
        return cubli_mj.make("cubli-contact", overrides=[f"contact.floor_friction={mu}"]).run(5.0).summary[
            "max_vertex_slip_m"]

    sticking, sliding = slip(1.06 * need), slip(0.92 * need)
    assert sticking < 2e-6 and sliding > 5 * sticking


def test_the_report_over_an_experiments_runs():
    """bobrow-fig63's runs hold on a floor (|F_t|/F_n at most 0.36, F_n above 3 N); the fast steady precession of
    bobrow-4.5-dynamic-equilibria (psi_2 of (4.145)) needs |F_t|/F_n = 0.86 throughout: it would slip at mu = 0.8."""
    from cubli_mj import experiments as ex
    from cubli_mj.robots.cubli_contact import pivot_report

    fig63 = pivot_report.report_runs("bobrow-fig63", ex.get_experiment("bobrow-fig63").run())
    assert len(fig63) == 2 and not any(r.at_risk for r in fig63)
    assert all(r.summary() == "holds" for r in fig63)
    assert max(r.verdict["max_required_friction"] for r in fig63) < 0.4
    rows = {r.run: r for r in pivot_report.report_runs(
        "bobrow-4.5-dynamic-equilibria", ex.get_experiment("bobrow-4.5-dynamic-equilibria").run())}
    fast = rows["simulation 8b (psi_2 of (4.145))"]
    assert fast.at_risk and fast.verdict["first_slip_s"] == 0.0
    assert fast.verdict["max_required_friction"] == pytest.approx(0.861, abs=0.002)
    assert not rows["simulation 8 (psi_1 of (4.145))"].at_risk
    assert "slips" in pivot_report.format_report(list(rows.values()))


def test_the_fast_precession_slips_on_the_contact_model_below_the_friction_it_needs():
    """The run the report puts at risk, on the floor: psi_2's steady precession (needs |F_t|/F_n = 0.861) slides
    millimetres at mu = 0.8 and stays put at mu = 0.9."""
    from cubli_mj.robots.cubli.crosscheck import steady_precession_rates
    from cubli_mj.robots.cubli.experiments import validation
    from cubli_mj.robots.cubli_contact import builder
    from cubli_mj.robots.cubli_contact import conventions as contact

    params = cubli_mj.load_params("cubli-contact", overrides=list(validation.FREE))
    plant = CubliPlant.from_params(params, friction=False)
    q = conventions.q_tilted(validation.NUTATION)
    _, psi2 = steady_precession_rates(plant.I_tilt, plant.I_spin, plant.gravity_stiffness, validation.SPIN_6,
                                      validation.NUTATION)
    omega = validation._omega_precession(validation.SPIN_6, psi2, q)
    slips = {}
    for mu in (0.8, 0.9):
        sim = cubli_mj.make("cubli-contact", controller="none", params=params,
                            overrides=[f"contact.floor_friction={mu}"])
        qpos, qvel = contact.contact_state(np.concatenate([q, np.zeros(3)]), np.concatenate([omega, -omega]))
        qpos[2] = builder.rest_height(sim.model, qpos, qvel)
        slips[mu] = sim.run(3.0, state=(qpos, qvel)).summary["max_vertex_slip_m"]
    assert slips[0.8] > 1e-3 and slips[0.9] < 2e-5


def test_every_cubli_experiment_is_in_the_pivot_force_report(monkeypatch):
    """The report goes through every experiment of the cubli robot in the registry (the slow Monte Carlo one
    included, on its fleets), and docs/cubli-contact.md's table has rows of each. Stubs stand in for the runs."""
    from pathlib import Path

    from cubli_mj import experiments as ex
    from cubli_mj.robots.cubli_contact import pivot_report

    registry = [name for name, e in ex.all_experiments().items() if e.robot == "cubli"]
    assert pivot_report.MONTE_CARLO in registry and pivot_report.cubli_experiments() == registry
    seen = []

    class Stub:
        def __init__(self, name):
            self.name = name

        def run(self):
            seen.append(self.name)
            return ex.Outcome([], {}, [], {})

    monkeypatch.setattr(ex, "get_experiment", Stub)
    monkeypatch.setattr(pivot_report, "monte_carlo_report", lambda mu, runs, progress: seen.append("mc") or [])
    pivot_report.report(progress=None)
    assert seen == ["mc" if name == pivot_report.MONTE_CARLO else name for name in registry]
    doc = (Path(__file__).resolve().parents[1] / "docs" / "cubli-contact.md").read_text()
    table = doc.split("<!-- pivot-forces:begin -->")[1].split("<!-- pivot-forces:end -->")[0]
    in_table = {line.split("|")[1].strip() for line in table.splitlines()[2:] if line.startswith("|")}
    assert set(registry) <= in_table, f"not in the table: {set(registry) - in_table}"


def test_the_monte_carlo_rows_come_from_its_fleets(monkeypatch):
    """Two of the Monte Carlo experiment's draws under one controller, shortened to 0.3 s: one row, one report per
    run (the normal force near each plant's own weight, 7.5-9.2 N), the counts adding up to the runs."""
    from cubli_mj.robots.cubli.experiments import robustness
    from cubli_mj.robots.cubli_contact import pivot_report

    monkeypatch.setattr(robustness, "CONTROLLERS", ("nonlinear",))
    monkeypatch.setattr(robustness, "DURATION_S", 0.3)
    (row,) = pivot_report.monte_carlo_report(runs=2, progress=None)
    c = row.counts()
    assert c["runs"] == 2 and c["holds"] == 2 and c["fell"] == 0
    assert all(7.0 < r.verdict["min_normal_force_N"] < r.verdict["max_normal_force_N"] < 9.5 for r in row.reports)
    assert row.reports[0].verdict != row.reports[1].verdict  # two plants, two starts
    assert len(row.cells()) == 7 and "nonlinear, 2 runs" in pivot_report.format_report([row])


def test_mirante_452_with_the_limits_lifted_is_thrown_off_the_floor():
    """The run the report says slips at the first step (|F_t|/F_n = 5.4), on the contact model: the pivot model's
    reaction pulls at the second tick (its torque flips from -23.8 to +5.4 N m), so no friction holds it: at
    mu = 0.8 the vertex slides over 0.1 mm in 2 ms and at mu = 6 (above the 5.4 needed) the cube is thrown over
    as well, within 20 ms; the pivot model balances."""
    from cubli_mj.robots.cubli_contact import pivot_report

    r = pivot_report.mirante_452_on_the_floor(((0.8, (), "shipped"), (6.0, (), "shipped")))
    assert not r["pivot"]["diverged"] and r["pivot"]["final_tilt_deg"] < 0.2
    assert r["pivot"]["reaction_first_samples_N"][0][2] > 0 > r["pivot"]["reaction_first_samples_N"][1][2]
    low, high = r["floors"]
    assert low["slide_at_2ms_m"] > 1e-4
    for f in (low, high):
        assert f["diverged"] and not f["balances"] and f["duration_s"] < 0.02 and f["final_tilt_deg"] > 90
        assert f["max_slide_on_vertex_m"] > 0.01
