"""The Cubli on an edge (issue 14 item 3): the edge reduction (cubli_contact/analytic.py) from Bobrow Table 1, its
state conversions, its cross-checks against the contact model, and the edge LQR balancing the contact model."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cubli_mj
from cubli_mj import quaternion as quat
from cubli_mj.cli import main
from cubli_mj.controllers.cubli.edge import EdgeLQR, closed_loop_poles, edge_gain, edge_weights
from cubli_mj.integrate import rk4_step
from cubli_mj.params import ParamError
from cubli_mj.robots import get_robot
from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.robots.cubli_contact import analytic, crosscheck
from cubli_mj.robots.cubli_contact import plant as contact_plant


@pytest.fixture(scope="module")
def params():
    return contact_plant.load()


@pytest.fixture(scope="module")
def edge(params):
    return analytic.EdgeModel.from_plant(CubliPlant.from_params(params, friction=False))


def test_constants_from_table_1(edge):
    # by hand from Table 1: m_s = 0.4, m_w = 0.15, l = 0.15, I_s = 2e-3, I_wyy = 4e-5
    m_bar = 0.4 + 2 * 0.15
    stiffness = m_bar * 9.80665 * 0.15 / math.sqrt(2.0)
    I_xx = 2e-3 + 2 * 4e-5 + m_bar * 0.15 ** 2 / 2  # (4.87)
    assert edge.gravity_stiffness == pytest.approx(stiffness, rel=1e-12) == pytest.approx(0.7281, abs=1e-4)
    assert edge.I_bar == pytest.approx(I_xx, rel=1e-12) == pytest.approx(9.955e-3, rel=1e-12)
    assert edge.pole == pytest.approx(math.sqrt(stiffness / I_xx), rel=1e-12) == pytest.approx(8.552, abs=1e-3)
    # d is |r_c| sqrt(2/3): the centre of mass's distance from the edge along e_3
    plant = CubliPlant.from_params(contact_plant.load())
    r_c = plant.r_c * np.ones(3) / math.sqrt(3.0)
    assert edge.d == pytest.approx(np.linalg.norm(np.cross(r_c, analytic.E3)), rel=1e-12)


def test_edge_attitude_and_conversions():
    R = quat.to_matrix(analytic.q_edge())
    np.testing.assert_allclose(R @ analytic.E3, [1, 0, 0], atol=1e-15)  # the edge along x
    np.testing.assert_allclose(R @ analytic.U2, [0, 0, 1], atol=1e-15)  # the centre of mass straight above it
    np.testing.assert_allclose(R @ analytic.U1, [0, 1, 0], atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)
    rng = np.random.default_rng(4)
    for phi, phi_dot, wheel in rng.uniform([-0.7, -3, -500], [0.7, 3, 500], size=(20, 3)):
        qpos, qvel = analytic.contact_state(phi, phi_dot, wheel, z=-1e-7)
        np.testing.assert_allclose(analytic.edge_state(qpos, qvel), [phi, phi_dot, wheel], rtol=1e-12, atol=1e-12)
        R = quat.to_matrix(qpos[3:7])
        # the centre of mass direction is cos(phi) z - sin(phi) y, the edge stays along x with both vertices level
        np.testing.assert_allclose(R @ analytic.U2, [0, -math.sin(phi), math.cos(phi)], atol=1e-14)
        np.testing.assert_allclose(analytic.edge_vertex_heights(qpos, 0.15), [[-1e-7, -1e-7]], atol=1e-15)
        assert analytic.edge_tilt_of(qpos[3:7]) == pytest.approx(0.0, abs=1e-14)
        turned = quat.multiply(quat.from_axis_angle([0, 0, 1], 0.8), qpos[3:7])  # phi reads gravity only
        assert analytic.phi_of(turned) == pytest.approx(phi, abs=1e-12)


def test_linearization_is_the_jacobian(edge):
    A, B = edge.linearization()
    eps = 1e-6
    J = np.column_stack([(edge.f(eps * e, 0.0) - edge.f(-eps * e, 0.0)) / (2 * eps) for e in np.eye(3)])
    np.testing.assert_allclose(A, J, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(B[:, 0], (edge.f(np.zeros(3), eps) - edge.f(np.zeros(3), -eps)) / (2 * eps),
                               rtol=1e-8)
    assert sorted(np.linalg.eigvals(A).real) == pytest.approx([-edge.pole, 0.0, edge.pole], abs=1e-9)


def test_energy_and_momentum_about_the_edge(edge):
    """The equations are Lagrange's: without torque T + V is constant; with any torque the momentum about the edge,
    (I_bar + I_w) phi_dot + I_w theta_dot_3, changes only by the gravity torque m_c g d sin(phi)."""
    def energy(x):
        phi, phi_dot, wheel = x
        return (0.5 * edge.I_bar * phi_dot ** 2 + 0.5 * edge.I_w * (phi_dot + wheel) ** 2
                + edge.gravity_stiffness * math.cos(phi))

    t, x = edge.simulate([0.3, -1.0, 40.0], 0.4, 1e-4)
    e = np.array([energy(xk) for xk in x])
    assert np.ptp(e) / abs(e[0]) < 1e-10
    dt, x, h, phi = 1e-4, np.array([0.2, 0.5, -30.0]), [], []
    for k in range(2000):
        h.append((edge.I_bar + edge.I_w) * x[1] + edge.I_w * x[2])
        phi.append(x[0])
        x = rk4_step(edge.f, x, 0.3 * math.sin(40 * k * dt), dt)
    dh = np.gradient(np.array(h), dt)[5:-5]
    np.testing.assert_allclose(dh, edge.gravity_stiffness * np.sin(phi)[5:-5], rtol=1e-4, atol=1e-6)


def test_cross_checks_against_the_contact_model(params):
    """`cubli-mj crosscheck cubli-contact`'s edge rows: MuJoCo's mass matrix gives the same pole, qacc at driven
    moving edge states within 1 - d, the open-loop fall from 1 deg within 0.05 deg, its growth rate within 1e-3."""
    checks = crosscheck.check_edge(params)
    assert [c.passed for c in checks] == [True] * 4, [(c.name, c.error, c.tolerance) for c in checks]
    pole, qacc, fall, growth = checks
    assert pole.details["pole_mujoco_rad_s"] == pytest.approx(8.5522, abs=1e-4)
    assert all(row["contacts"] == 2 for row in qacc.details["states"])  # both vertices in contact
    assert fall.details["max_vertex_height_m"] < 0.0 and fall.details["vertex_slip_m"] < 1e-5
    assert fall.details["duration_s"] > 0.45  # it did fall: 1 -> 30 deg takes acosh(30)/8.55 = 0.48 s
    assert growth.details["samples"] > 100


def test_qacc_check_fails_on_a_wrong_inertia(params, edge):
    """The qacc check can fail: an edge model with the inertia about a horizontal axis at the upright vertex
    (I_bar_xx - I_bar_xy, the wrong axis: 31% more) misses MuJoCo's accelerations far beyond 1 - d."""
    wrong = analytic.EdgeModel(CubliPlant.from_params(params).I_tilt, edge.I_w, edge.m_c, edge.d, edge.g)
    check = crosscheck.check_edge_qacc(params, wrong)
    assert not check.passed and check.error > 0.1


def test_edge_lqr_gains_and_poles(edge):
    Q, R = edge_weights()
    np.testing.assert_allclose(np.diag(Q), [1 / math.radians(5) ** 2, 1.0, 1 / 300 ** 2])
    assert R[0, 0] == pytest.approx(4.0)
    K = edge_gain(edge)
    poles = closed_loop_poles(edge, K)
    assert np.all(poles.real < -1.0)
    # the torque pushes the centre of mass back over the edge: tau_3 > 0 for phi > 0
    assert EdgeLQR(edge, K)(0.0, np.concatenate([analytic.q_of_phi(0.05), np.zeros(3)]), np.zeros(6))[2] > 0


def test_edge_lqr_balances_the_contact_model(params):
    """From the 5 deg start `simulate cubli-contact --controller edge-lqr` uses: never falls, both vertices of the
    edge stay in the floor (contact) at every sample, the edge does not slide, |phi| < 0.1 deg after 2 s and
    < 0.02 deg after 2.5 s; and phi follows the edge reduction's own closed loop (same K, limit, 1 kHz hold, wheel
    friction) within 0.05 deg."""
    sim = cubli_mj.make("cubli-contact", controller="edge-lqr")
    run = sim.run(3.0)
    s = run.summary
    assert s["stance"] == "edge" and "contact.stance=edge" in sim.params.overrides
    assert s["initial_tilt_deg"] == pytest.approx(5.0) and not s["diverged"]
    heights = analytic.edge_vertex_heights(run["qpos"], params.structure.side_length)
    assert heights.max() < 0.0 and s["max_edge_vertex_height_m"] == pytest.approx(heights.max())
    assert s["max_vertex_slip_m"] < 1e-5
    t, phi = run["t"], np.array([analytic.phi_of(q[3:7]) for q in run["qpos"]])
    assert np.degrees(np.abs(phi[t >= 2.0])).max() < 0.1 and np.degrees(np.abs(phi[t >= 2.5])).max() < 0.02
    model = analytic.EdgeModel.from_plant(CubliPlant.from_params(sim.params))
    K = edge_gain(model)
    x, ref = np.array([math.radians(5.0), 0.0, 0.0]), []
    for _ in t:
        ref.append(x[0])
        x = rk4_step(model.f, x, float(np.clip(-K @ x, -0.5, 0.5)), 1e-3)
    assert np.degrees(np.abs(phi - np.array(ref))).max() < 0.05


def test_edge_stance_selection_and_errors(params):
    spec = get_robot("cubli-contact")
    assert "edge-lqr" in spec.controllers and spec.controllers[-1] == "none"
    assert "edge-lqr" not in get_robot("cubli").controllers
    with pytest.raises(ParamError, match="contact.stance = edge"):
        spec.make_controller("edge-lqr", params)
    edge_params = params.with_overrides({"contact.stance": "edge"})
    with pytest.raises(ParamError, match="45 deg"):
        spec.initial_state(edge_params, 50.0, np.random.default_rng(0))
    qpos, qvel = spec.initial_state(edge_params, 3.0, np.random.default_rng(0))
    assert math.degrees(analytic.phi_of(qpos[3:7])) == pytest.approx(3.0) and -1e-6 < qpos[2] < 0.0
    # the open-loop cube released on its edge falls onto a face (|phi| reaches 45 deg)
    run = cubli_mj.make("cubli-contact", controller="none", overrides=("contact.stance=edge",)).run(1.0, tilt_deg=1.0)
    assert run.summary["diverged"] and 0.4 < run["t"][-1] < 0.8


def test_cli_simulates_the_edge(tmp_path):
    assert main(["simulate", "cubli-contact", "--controller", "edge-lqr", "--duration", "1", "--out",
                 str(tmp_path), "--no-rerun", "--no-plot"]) == 0
