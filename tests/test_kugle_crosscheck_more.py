"""Issue 4 item 3, the rest of the Kugle cross-check: the coupled linearization (J.10)-(J.13), the planar model of
App. K and the steady tilt-to-acceleration coefficient (S.10), in ``crosscheck.run_all``."""

import time

import pytest

from cubli_mj.robots.kugle import crosscheck
from cubli_mj.robots.kugle import plant as kugle_plant

PREFIXES = ("coupled linearization (J.10)", "planar model", "(S.10)")


@pytest.fixture(scope="module")
def params():
    return kugle_plant.load()


def test_new_checks_are_in_run_all_and_pass(params):
    t = time.perf_counter()
    results = crosscheck.run_all(params)
    assert time.perf_counter() - t < 15.0
    new = [r for r in results if r.name.startswith(PREFIXES)]
    assert len(new) == 8, [r.name for r in results]
    for r in new:
        assert r.passed, (r.name, r.error, r.tolerance, r.details)
        assert r.why


def test_numbers(params):
    j10 = {r.name: r for r in crosscheck.coupled_linearization_checks(params)}
    printed = next(r for n, r in j10.items() if "(J.12)/(J.13)" in n)
    assert printed.details["sign_exception_qdd3_qd2"]["model"] == pytest.approx(-0.373, abs=5e-4)
    planar = {r.name: r for r in crosscheck.planar_checks(params)}
    s10 = next(r for n, r in planar.items() if "K2 formula" in n)
    assert s10.details["c_q_mujoco"] == pytest.approx(14.53, abs=0.005)
    assert s10.details["planar_per_rad"] == pytest.approx(7.265, abs=5e-4)


def test_mutations_fail(params, monkeypatch):
    # the sign exception put back into the elementwise (J.12) comparison
    monkeypatch.setattr(crosscheck, "J12_SIGN_EXCEPTION", (6, 0))
    assert not all(r.passed for r in crosscheck.coupled_linearization_checks(params))
    monkeypatch.undo()
    # the planar model with the body inertia doubled
    real = crosscheck.planar_parameters
    monkeypatch.setattr(crosscheck, "planar_parameters", lambda plant: {**real(plant), "J_b": 2 * plant.J_by})
    failed = [r.name for r in crosscheck.planar_checks(params) if not r.passed]
    assert any(n.startswith("planar model") for n in failed)
    monkeypatch.undo()
    # a heavier body moves c_q away from the print
    heavy = params.with_overrides({"body.mass": 1.2 * params.body.mass})
    assert not all(r.passed for r in crosscheck.planar_checks(heavy) if r.name.startswith("(S.10) c_q: MuJoCo = 14.53"))
