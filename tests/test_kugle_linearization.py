"""The Kugle's linearization at upright (issue 4 item 3): MuJoCo's ``thesis`` model by finite differences of qacc,
the analytic model of Ch. 5 and the thesis's printed (J.7)/(J.8)/(J.14), through ``crosscheck.linearization_report``
and the three linearization checks of ``crosscheck.run_all``."""

import json

import numpy as np
import pytest

from cubli_mj.robots.kugle import crosscheck
from cubli_mj.robots.kugle import plant as kugle_plant
from cubli_mj.robots.kugle.analytic import KugleAnalytic

LINEARIZATION_CHECKS = ("linearization at upright: A of MuJoCo", "linearization at upright: eigenvalues",
                        "linearization at upright: analytic A with J_bx/J_by swapped")


@pytest.fixture(scope="module")
def params():
    return kugle_plant.load()


@pytest.fixture(scope="module")
def report(params):
    return crosscheck.linearization_report(params)


def linearization_checks(params):
    results = crosscheck.run_all(params)
    found = {prefix: [r for r in results if r.name.startswith(prefix)] for prefix in LINEARIZATION_CHECKS}
    assert all(len(v) == 1 for v in found.values()), [r.name for r in results]
    return results, {prefix: v[0] for prefix, v in found.items()}


def test_report_has_mujoco_analytic_and_thesis_matrices(report):
    js = report["json"]
    json.dumps(js, allow_nan=False)  # strict JSON: MuJoCo's unreachable columns are None, not NaN
    assert set(js["A"]) == {"mujoco", "analytic", "analytic_swapped", "thesis_J7"}
    assert set(js["B"]) == {"mujoco", "analytic", "analytic_swapped", "thesis_J8"}
    assert set(js["eigenvalues"]) == {"mujoco", "analytic", "analytic_swapped", "thesis_J14"}
    assert len(js["state"]) == 12 and len(js["input"]) == 3
    A_mj = np.array([[np.nan if v is None else v for v in row] for row in js["A"]["mujoco"]])
    A_an = np.array(js["A"]["analytic"])
    assert A_mj.shape == A_an.shape == (12, 12)
    assert np.isnan(A_mj[6:, [2, 8]]).all()  # q0, qd0: normal to the unit sphere
    cols = crosscheck.tangent_columns()
    np.testing.assert_allclose(A_mj[:, cols], A_an[:, cols], rtol=0, atol=1e-3)
    # the default labelling is Table 2.1's: (J.7)'s x and y numbers come out exchanged
    assert A_an[6, 4] == pytest.approx(-9.6220, abs=1e-4) and A_an[7, 3] == pytest.approx(9.5978, abs=1e-4)
    A_sw = np.array(js["A"]["analytic_swapped"])
    assert A_sw[6, 4] == pytest.approx(-9.5978, abs=1e-4) and A_sw[9, 3] == pytest.approx(14.0512, abs=1e-4)
    assert np.array(js["A"]["thesis_J7"])[9, 3] == 14.05
    np.testing.assert_allclose(js["B"]["mujoco"], js["B"]["analytic"], atol=1e-6)
    assert js["eigenvalues"]["thesis_J14"][0] == "+3.74840"
    assert js["eigenvalues"]["thesis_J14"].count("(missing)") == 1
    assert js["differences"]["relative_A_mujoco_minus_analytic"] < 2e-4
    for word in ("MuJoCo", "analytic", "(J.7)", "(J.8)", "(J.14)", "swapped", "eps"):
        assert word in report["text"]


def test_mujoco_fd_does_not_depend_on_the_step(params):
    """The FD error budget: A at eps and at 3 eps agree far inside the check's tolerance (the ~4e-5 left against
    the analytic model is the contact's, not the differences')."""
    A1, _ = crosscheck.mujoco_linearization(params, crosscheck.FD_EPS)
    A3, _ = crosscheck.mujoco_linearization(params, 3 * crosscheck.FD_EPS)
    cols = crosscheck.tangent_columns()
    assert np.abs(A1[:, cols] - A3[:, cols]).max() / np.abs(A1[:, cols]).max() < 1e-5


def test_linearization_checks_pass(params):
    results, checks = linearization_checks(params)
    assert all(r.passed for r in results), [(r.name, r.error, r.tolerance) for r in results if not r.passed]
    # static, slip and wheel-map checks, linearization at upright, coupled, planar, (S.10); the exact model's 11
    assert len(results) == 28
    assert checks[LINEARIZATION_CHECKS[0]].error < 1e-4
    assert checks[LINEARIZATION_CHECKS[2]].error < crosscheck.J7_PRINT_TOLERANCE


def test_scaled_analytic_A_fails_the_thesis_and_mujoco_checks(params, monkeypatch):
    original = KugleAnalytic.linearize

    def scaled(self, *args, **kwargs):
        A, B = original(self, *args, **kwargs)
        A = A.copy()
        A[6:] *= 1.01
        return A, B

    monkeypatch.setattr(KugleAnalytic, "linearize", scaled)
    _, checks = linearization_checks(params)
    assert not checks[LINEARIZATION_CHECKS[0]].passed
    assert not checks[LINEARIZATION_CHECKS[1]].passed
    assert not checks[LINEARIZATION_CHECKS[2]].passed


def test_table_2_1_labelling_fails_the_thesis_check(params, monkeypatch):
    monkeypatch.setattr(crosscheck, "swapped_labelling", lambda p: p)
    _, checks = linearization_checks(params)
    thesis = checks[LINEARIZATION_CHECKS[2]]
    assert not thesis.passed
    assert thesis.error == pytest.approx(0.0342, abs=1e-3)  # qdd1/q1 14.0158 vs 14.05 (xdd/q2 -9.622 vs -9.60)
    assert checks[LINEARIZATION_CHECKS[0]].passed  # MuJoCo and the analytic model still agree


def test_swapped_labelling_exchanges_the_inertias(params):
    sw = crosscheck.swapped_labelling(params)
    assert (sw.body.inertia_x, sw.body.inertia_y) == (params.body.inertia_y, params.body.inertia_x)
