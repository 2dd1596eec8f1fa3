"""The 6-DOF pendulum's cross-check triangle (issue 3, item 3): MuJoCo, the Newton-Euler model and the paper's
Euler-angle model (1)-(16). Every check passes at its stated tolerance, mutations make the relevant one fail,
and the paper's model is tested against its own definitions (Lagrangian, (9), (15)-(16))."""

import dataclasses
import json
import math

import numpy as np
import pytest

from cubli_mj.gyrostat import Gyrostat
from cubli_mj.robots.pendulum6dof import analytic, conventions, crosscheck
from cubli_mj.robots.pendulum6dof import plant as plant_mod
from cubli_mj.robots.pendulum6dof.analytic import EulerModel
from cubli_mj.robots.pendulum6dof.plant import PendulumPlant

PAPER_J_X = 2.28e-2  # footnote 3, as printed (about G, docs/errata.md P1)


@pytest.fixture(scope="module")
def params():
    return plant_mod.load()


@pytest.fixture(scope="module")
def plant(params):
    return PendulumPlant.from_params(params)


@pytest.fixture(scope="module")
def euler(plant):
    return EulerModel(plant)


@pytest.fixture(scope="module")
def results(params):
    return crosscheck.run_all(params)


def by_prefix(results, prefix):
    return next(r for r in results if r.name.startswith(prefix))


def random_paper_states(n, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.array([rng.uniform(-3, 3), rng.uniform(-1.3, 1.3), rng.uniform(-3, 3)])
        yield q, rng.normal(scale=2.0, size=3), rng.uniform(-2, 2, size=3)


# --- the cross-check table -------------------------------------------------------------------------------------
def test_every_check_passes(results):
    failed = [f"{r.name}: {r.error:.3e} > {r.tolerance:.1e}" for r in results if not r.passed]
    assert not failed, failed
    assert len(results) >= 18


def test_every_check_states_a_tolerance_and_a_reason(results):
    for r in results:
        assert r.tolerance > 0 and len(r.why) > 40, r.name
    json.dumps([r.as_dict() for r in results])  # what `crosscheck --json` prints


def test_checks_are_not_vacuous(results):
    assert any(r.error > 0 for r in results)
    names = " ".join(r.name for r in results)
    for needle in ("inertia", "qacc", "(1) + its omitted terms", "wheel rows", "(5)", "linearization",
                   "eigenvalues", "(9)", "(15)", "(16)", "energy", "momentum", "open-loop trajectory"):
        assert needle in names, needle


def test_omission_of_1_is_measured(results, plant):
    """With the wheels at rest relative to the body (1) is off by the double-counted J_r only, ~J_r/J_z on the
    yaw rows; at the wheel speeds of the sample the gyroscopic term dominates."""
    d = by_prefix(results, "(1) + its omitted terms").details
    assert plant.J_r / plant.J_x < d["wheels_at_rest_omission_relative_median"] < 2 * plant.J_r / plant.J_bar_z
    assert d["wheels_at_rest_omission_relative_max"] < 3 * plant.J_r / plant.J_bar_z
    assert d["omission_relative_median"] > 3 * d["wheels_at_rest_omission_relative_median"]
    assert d["fraction_of_states_where_gyroscopic_term_dominates"] > 0.9
    assert 1.0 < d["crossover_wheel_speed_median_rad_s"] < 1000.0


def test_paper_9_differs_from_mujoco_by_the_double_counted_wheel_inertia(results, plant):
    r = by_prefix(results, "(9) mapped")
    assert r.details["paper_9_vs_mujoco_B_max_entry_relative"] == pytest.approx(plant.J_r / plant.J_z, rel=1e-6)
    assert r.details["paper_9_vs_mujoco_A_max_entry_relative"] == pytest.approx(plant.J_r / plant.J_x, rel=1e-6)
    pole = by_prefix(results, "unstable pole").details
    assert pole["paper_9_unstable_pole"] == pytest.approx(math.sqrt(plant.gravity_stiffness / plant.J_x), rel=1e-12)
    assert pole["mujoco_unstable_pole"] == pytest.approx(math.sqrt(plant.gravity_stiffness / plant.J_bar_x), rel=1e-8)
    assert 2e-4 < pole["relative_difference"] < 3e-4


def test_paper_model_does_not_conserve_momentum(results):
    r = by_prefix(results, "Newton-Euler RK4: total angular momentum")
    assert r.details["paper_1_drift_N_m_s"] > 1e6 * max(r.error, 1e-15)


def test_linearization_report(params):
    report = crosscheck.linearization_report(params)
    js = json.loads(json.dumps(report["json"]))
    assert len(js["eigenvalues"]["mujoco"]) == 12 and len(js["paper_9"]["A"]) == 6
    assert "MuJoCo" in report["text"] and "paper (9)" in report["text"]


# --- mutations -------------------------------------------------------------------------------------------------
class NoWheelGyroscopic(Gyrostat):
    """The exact model with the wheels' gyroscopic torque -w x J_r w_w dropped."""

    def accelerations(self, q, omega, omega_w, tau):
        omega = np.asarray(omega, dtype=float)
        rhs = -np.cross(omega, self.I_bar @ omega) + self.gravity_torque(q) - np.asarray(tau, dtype=float)
        omega_dot = self.I_bar_inv @ rhs
        return omega_dot, np.asarray(tau, dtype=float) / self.I_w - omega_dot


def test_dropping_the_wheel_gyroscopic_term_fails_qacc(params, monkeypatch):
    def mutated(plant):
        return NoWheelGyroscopic(np.diag([plant.J_bar_x, plant.J_bar_x, plant.J_bar_z]), plant.J_r, plant.m,
                                 [0, 0, plant.z_G], plant.g)

    monkeypatch.setattr(crosscheck, "newton_euler", mutated)
    assert not crosscheck.check_qacc(params).passed


def test_dropping_the_gyroscopic_part_of_the_omission_fails_the_identity(params, monkeypatch):
    original = EulerModel.omitted_body_torque

    def inertia_only(self, omega, omega_dot, omega_w):
        inertia, gyro = original(self, omega, omega_dot, omega_w)
        return inertia, 0.0 * gyro

    monkeypatch.setattr(EulerModel, "omitted_body_torque", inertia_only)
    identity = by_prefix(crosscheck.check_euler_model(params), "(1) + its omitted terms")
    assert not identity.passed


def test_paper_J_x_about_G_fails_the_checks(params, monkeypatch):
    """Footnote 3's J_x taken about O (not G) in the analytic models: qacc, the (1) identity, the linearization
    and the pole ratio must all fail against the MuJoCo model built from the parameter file."""
    true = PendulumPlant.from_params(params)
    monkeypatch.setattr(crosscheck, "plant_of", lambda p: dataclasses.replace(PendulumPlant.from_params(p),
                                                                              J_x=PAPER_J_X))
    assert not crosscheck.check_qacc(params).passed
    assert not by_prefix(crosscheck.check_euler_model(params), "(1) + its omitted terms").passed
    lin = crosscheck.check_linearization(params)
    for prefix in ("linearization at upright: MuJoCo finite differences = Newton-Euler A", "open-loop eigenvalues",
                   "(9) mapped"):
        assert not by_prefix(lin, prefix).passed, prefix
    assert true.J_x == pytest.approx(PAPER_J_X + true.m * true.z_G**2, rel=1e-15)


def test_wrong_torque_sign_at_the_boundary_fails(params, monkeypatch):
    """Feed (1) the motor torque without the sign flip tau_paper = -tau: the identity must fail."""
    original = EulerModel.accelerations
    monkeypatch.setattr(EulerModel, "accelerations", lambda self, q, qd, u: original(self, q, qd, -np.asarray(u)))
    assert not by_prefix(crosscheck.check_euler_model(params), "(1) + its omitted terms").passed


# --- the paper's model against its own definitions ---------------------------------------------------------------
def test_M_is_E_transpose_J_E(euler):
    for q, _, _ in random_paper_states(10):
        E = conventions.euler_rate_matrix(*q)
        assert np.allclose(euler.M(q), E.T @ np.diag(euler.inertia) @ E, rtol=1e-14, atol=1e-16)
        assert np.allclose(euler.J(q), -E.T, atol=1e-16)


def test_L_and_K_are_the_lagrange_equations_of_T_and_V(euler):
    """L = M' q' - dT/dq (Coriolis/centrifugal of T = 1/2 q'^T M(q) q'), K = dV/dq, by finite differences of M and
    of V = m g z_G cos(phi) cos(theta), independent of the transcription of (1)."""
    h = 1e-6

    def V(q):
        return euler.mgz * math.cos(q[0]) * math.cos(q[1])

    for q, qd, _ in random_paper_states(10, seed=11):
        dM = [(euler.M(q + h * e) - euler.M(q - h * e)) / (2 * h) for e in np.eye(3)]
        Mdot = sum(dM[i] * qd[i] for i in range(3))
        dT_dq = np.array([0.5 * qd @ dM[i] @ qd for i in range(3)])
        assert np.allclose(euler.L(q, qd), Mdot @ qd - dT_dq, atol=1e-8)
        dV = np.array([(V(q + h * e) - V(q - h * e)) / (2 * h) for e in np.eye(3)])
        assert np.allclose(euler.K(q), dV, atol=1e-8)


def test_explicit_form_5_equals_2_solved(euler):
    for q, qd, u in random_paper_states(50, seed=5):
        assert np.allclose(euler.explicit_form_5(q, qd, u), euler.accelerations(q, qd, u), rtol=1e-12, atol=1e-12)


def test_linearization_9_equals_finite_differences_of_its_accelerations(euler):
    h = 1e-6
    A, B = euler.linearization()
    A_fd, B_fd = np.zeros((6, 6)), np.zeros((6, 3))
    for i in range(6):
        dx = np.zeros(6)
        dx[i] = h
        A_fd[:, i] = (euler.derivative(dx, np.zeros(3)) - euler.derivative(-dx, np.zeros(3))) / (2 * h)
    for j in range(3):
        du = np.zeros(3)
        du[j] = h
        B_fd[:, j] = (euler.derivative(np.zeros(6), du) - euler.derivative(np.zeros(6), -du)) / (2 * h)
    assert np.allclose(A, A_fd, rtol=1e-8, atol=1e-8)
    assert np.allclose(B, B_fd, rtol=1e-8, atol=1e-8)
    # the structure of (21): A_hat diagonal in the angles, B_hat = -diag(b_phi, b_theta, b_psi)
    assert A[3, 0] == A[4, 1] == pytest.approx(euler.mgz / euler.J_x) and A[5, 2] == 0.0
    assert np.allclose(B[3:], -np.diag([1 / euler.J_x, 1 / euler.J_x, 1 / euler.J_z]))


def test_exact_linearization_15_16(euler):
    """(15) du/dx = 0 and (16) du/dv = I at the origin, by central differences of u(x, v)."""
    h = 1e-6
    zx, zv = np.zeros(6), np.zeros(3)
    assert np.allclose(euler.exact_linearization(zx, zv), 0.0, atol=1e-15)
    du_dx = np.column_stack([(euler.exact_linearization(h * e, zv) - euler.exact_linearization(-h * e, zv)) / (2 * h)
                             for e in np.eye(6)])
    du_dv = np.column_stack([(euler.exact_linearization(zx, h * e) - euler.exact_linearization(zx, -h * e)) / (2 * h)
                             for e in np.eye(3)])
    assert np.max(np.abs(du_dx)) < 1e-8
    assert np.allclose(du_dv, np.eye(3), atol=1e-9)
    # away from the origin it does act (otherwise (15) would be vacuous)
    x = np.array([0.3, -0.2, 0.5, 0.4, 0.1, -0.6])
    assert np.linalg.norm(euler.exact_linearization(x, zv)) > 1e-2


def test_exact_linearization_is_13_as_written(euler):
    """The plain-float implementation equals J^-1 [L + K + M A_hat x] + J^-1 M B_hat v with the matrices of (2),
    and puts q'' = A_hat x + B_hat v."""
    for q, qd, v in random_paper_states(20, seed=9):
        x = np.concatenate([q, qd])
        Jinv = np.linalg.inv(euler.J(q))
        M = euler.M(q)
        u13 = Jinv @ (euler.L(q, qd) + euler.K(q) + M @ euler.A_hat @ x) + Jinv @ M @ euler.B_hat @ v
        u = euler.exact_linearization(x, v)
        assert np.allclose(u, u13, rtol=1e-12, atol=1e-12)
        assert np.allclose(euler.accelerations(q, qd, u), euler.A_hat @ x + euler.B_hat @ v, rtol=1e-10, atol=1e-10)


def test_euler_acceleration_conversion_is_d_dt_of_the_rate_relation():
    """omega(t) = -E(q(t)) q'(t) along q(t) = q0 + q'0 t + q''0 t^2 / 2: the time derivative by central
    differences must map to q''0 (and back)."""
    rng = np.random.default_rng(4)
    h = 1e-5
    for _ in range(10):
        q0, qd0, qdd0 = rng.uniform(-1.2, 1.2, 3), rng.normal(size=3), rng.normal(size=3)

        def omega(t):
            q, qd = q0 + qd0 * t + 0.5 * qdd0 * t * t, qd0 + qdd0 * t
            return conventions.omega_from_euler_rates(q, qd)

        omega_dot = (omega(h) - omega(-h)) / (2 * h)
        assert np.allclose(analytic.euler_accelerations_from_omega_dot(q0, qd0, omega_dot), qdd0, atol=1e-7)
        assert np.allclose(analytic.omega_dot_from_euler_accelerations(q0, qd0, qdd0), omega_dot, atol=1e-7)


def test_linearization_tangent_maps_the_wheel_rows(euler, plant):
    """(9)'s wheel rows J_r alpha'' = tau in MuJoCo's coordinates: omega_w'' = tau / J_r - omega'."""
    A, B = euler.linearization_tangent()
    assert np.allclose(B[9:12], np.eye(3) / plant.J_r - B[6:9], rtol=1e-15)
    assert np.allclose(A[9:12], -A[6:9], rtol=1e-15)
    assert np.allclose(B[6:9], -np.diag([1 / plant.J_x, 1 / plant.J_x, 1 / plant.J_z]), rtol=1e-15)
