"""The corrected Kugle model (Lagrange-d'Alembert on the omniwheel constraint, optional exact wheel energy):
its generated module is up to date; without wheel inertia it is the thesis's model; without the cross term it is
the MuJoCo ``thesis`` model (to the soft contact's precision) and differs from KugleAnalytic by exactly the
substitution force; energy is conserved and balances the motor power; the cross term's inertia is the closed form
at upright."""

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.robots.kugle import builder, conventions, plant
from cubli_mj.robots.kugle import model_generated as gen
from cubli_mj.robots.kugle.analytic import KugleAnalytic, projection
from cubli_mj.robots.kugle.crosscheck import random_states
from cubli_mj.robots.kugle.exact_analytic import KugleExactAnalytic, cross_term_coefficient, yaw_inertia
from cubli_mj.robots.kugle.plant import KuglePlant

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "derive_kugle_exact_model.py"
GENERATED = ROOT / "cubli_mj" / "robots" / "kugle" / "model_exact_generated.py"


@pytest.fixture(scope="module")
def params():
    return plant.load()


@pytest.fixture(scope="module")
def P(params):
    return KuglePlant.from_params(params)


def relative(a, b) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_generated_module_is_up_to_date(tmp_path):
    out = tmp_path / "model_exact_generated.py"
    subprocess.run([sys.executable, str(SCRIPT), "--out", str(out)], check=True, capture_output=True, cwd=ROOT)
    assert out.read_bytes() == GENERATED.read_bytes(), \
        "cubli_mj/robots/kugle/model_exact_generated.py is stale: run scripts/derive_kugle_exact_model.py"


def test_without_wheel_inertia_it_is_the_thesis_model(P):
    P0 = dataclasses.replace(P, J_ow=0.0, J_m=0.0, J_g=0.0)
    thesis = KugleAnalytic(P0)
    models = [KugleExactAnalytic(P0), KugleExactAnalytic(P0, drivetrain=True)]
    worst = 0.0
    for x, tau, _ in random_states(thesis, 50, seed=21, speed=1.0):
        a = thesis.accelerations(x, tau)
        assert np.abs(x[6:]).max() > 0.1
        for m in models:
            worst = max(worst, relative(m.accelerations(x, tau), a))
    assert worst < 1e-10
    # and with the wheels the corrected model is a different one, already at rest (the cross term's inertia)
    x = KugleAnalytic.state(q=quat.from_axis_angle([1, 2, 0], 0.2))
    tau = np.array([0.5, -0.2, 0.3])
    assert relative(KugleExactAnalytic(P).accelerations(x, tau), KugleAnalytic(P).accelerations(x, tau)) > 0.05
    np.testing.assert_allclose(KugleExactAnalytic(P, cross_term=False).accelerations(x, tau),
                               KugleAnalytic(P).accelerations(x, tau), rtol=1e-12, atol=1e-12)


def test_without_the_cross_term_it_is_the_mujoco_thesis_model(params, P):
    """The d'Alembert treatment of the thesis's energy is what the thesis model's armature is: at moving states
    they agree to the soft contact's residual (~6e-5, as at static states), the thesis's model does not."""
    model = builder.compile_model(params)
    data = mujoco.MjData(model)
    thesis, dalembert = KugleAnalytic(P), KugleExactAnalytic(P, cross_term=False)
    err, err_thesis, err_rest = [], [], []
    for x, tau, ball in random_states(thesis, 20, seed=6, speed=1.0):
        data.qpos[:], data.qvel[:] = builder.mujoco_state(P, x, ball)
        data.ctrl[:] = tau
        mujoco.mj_forward(model, data)
        assert data.ncon == 1 and data.efc_force[0] > 0.0
        a_mj = conventions.thesis_accelerations(data.qpos, data.qvel, data.qacc)
        err.append(np.abs(dalembert.accelerations(x, tau) - a_mj).max())
        err_thesis.append(np.abs(thesis.accelerations(x, tau) - a_mj).max())
        # the substitution force accounts for the whole of the thesis's difference from MuJoCo
        S_acc = thesis.accelerations(x, tau) - dalembert.accelerations(x, tau)
        err_rest.append(np.abs((thesis.accelerations(x, tau) - a_mj) - S_acc).max())
    print(f"max |chidd - MuJoCo|: d'Alembert {max(err):.2e}, thesis {max(err_thesis):.2e} "
          f"(median ratio {np.median(np.array(err_thesis) / np.array(err)):.0f})")
    assert max(err) < 1e-4
    assert max(err_rest) < 1e-4
    assert np.median(err_thesis) > 100 * np.median(err)


def test_thesis_equations_are_these_plus_the_substitution_force(P):
    thesis, m = KugleAnalytic(P), KugleExactAnalytic(P, cross_term=False)
    rng = np.random.default_rng(4)
    for x, tau, _ in random_states(thesis, 10, seed=8, speed=1.0):
        chidd = rng.normal(size=6)
        M_t, h_t, Q_t = (np.array(v) for v in thesis_terms(thesis, x))
        M, h, Q = m.terms(x)
        S = m.substitution_force(x)
        lhs_t, lhs = M_t @ chidd + h_t, M @ chidd + h + S
        np.testing.assert_allclose(lhs, lhs_t, rtol=0, atol=1e-12 * np.abs(lhs_t).max())
        np.testing.assert_allclose(Q, Q_t, atol=1e-14)
        assert np.abs(S).max() > 1e-3 * np.abs(h_t).max()      # not a vanishing term at these states
        assert abs(x[6:] @ S) < 1e-12 * np.abs(S).max()        # workless
        # so the accelerations differ by the constrained solution of S
        M_r = m.reduced_mass_matrix(x[:6])
        d = np.linalg.solve(M_r, np.concatenate([-projection(x[2:6]) @ S, [0.0]]))
        np.testing.assert_allclose(m.accelerations(x, tau) + d, thesis.accelerations(x, tau), rtol=1e-10, atol=1e-10)
    rest = KugleAnalytic.state(q=quat.from_axis_angle([0, 1, 0], 0.3))
    assert np.abs(m.substitution_force(rest)).max() == 0.0
    assert np.abs(KugleExactAnalytic(P).substitution_force(rest)).max() == 0.0


def thesis_terms(thesis, x):
    return gen.equations_of_motion(x[:6], x[6:], thesis.p)


def test_energy_is_conserved_with_the_cross_term(P):
    m = KugleExactAnalytic(P)
    x0 = m.state((0.1, -0.2), quat.from_axis_angle([1, -2, 0], math.radians(8)), (0.6, -0.4), (0.5, -0.3, 2.0))
    traj = m.simulate(x0, 1e-3, 2000)
    E = np.array([m.energy(x) for x in traj[::20]])
    assert np.ptp(traj[:, 6]) > 0.1 and np.ptp(traj[:, 11]) > 0.1  # it moves
    assert np.abs(E - E[0]).max() < 1e-8 * abs(E[0])
    # the thesis's energy is not conserved along the corrected model's motion (the energy is not a formality)
    E_th = np.array([KugleAnalytic(P).energy(x) for x in traj[::20]])
    assert np.abs(E_th - E_th[0]).max() > 1e-5 * abs(E_th[0])


@pytest.mark.parametrize("drivetrain", [False, True])
def test_energy_balance_is_the_motor_power(P, drivetrain):
    """dE/dt = thetad . tau: the motors' torques act between the body and the wheels, whose relative rates are
    thetad, and the constraint forces do no work."""
    m = KugleExactAnalytic(P, drivetrain=drivetrain)
    for x, tau, _ in random_states(m, 5, seed=9, speed=1.0):
        xd = m.derivative(x, tau)
        h = 1e-6
        dE = (m.energy(x + h * xd) - m.energy(x - h * xd)) / (2 * h)
        assert dE == pytest.approx(m.wheel_rates(x) @ tau, rel=1e-6, abs=1e-8)


def test_yaw_inertia_is_the_closed_form(P):
    """Upright, a pure yaw turn at w turns every wheel at thetad_i = (r_k/r_w) (a_i . z) w (the ball does not
    yaw), so with s = sum (a_i . z)^2 = 3 sin^2(alpha) the thesis's energy adds J_w (r_k/r_w)^2 s to J_bz and the
    cross term J_c thetad^T C w_B adds 2 J_c (r_k/r_w) s."""
    s = float(np.sum(P.C[:, 2] ** 2))  # 3 sin^2(alpha)
    base = P.J_bz + P.J_w * P.ratio**2 * s
    assert yaw_inertia(KugleAnalytic(P)) == pytest.approx((base, base), rel=1e-12)
    assert yaw_inertia(KugleExactAnalytic(P, cross_term=False)) == pytest.approx((base, base), rel=1e-12)
    for drivetrain in (False, True):
        J_c = cross_term_coefficient(P, drivetrain)
        want = base + 2.0 * J_c * P.ratio * s
        assert yaw_inertia(KugleExactAnalytic(P, drivetrain=drivetrain)) == pytest.approx((want, want), rel=1e-12)
    assert cross_term_coefficient(P, True) == pytest.approx(P.J_ow + P.n_gear * (P.J_m + P.J_g))
    assert cross_term_coefficient(P, False) == P.J_w


def test_linearization_at_rest_and_control_affine_form(P):
    A_t, B_t = KugleAnalytic(P).linearize()
    A_n, B_n = KugleExactAnalytic(P, cross_term=False).linearize()
    np.testing.assert_allclose(A_n, A_t, atol=1e-9)   # S is quadratic in the velocities
    np.testing.assert_allclose(B_n, B_t, atol=1e-12)
    A_x, B_x = KugleExactAnalytic(P).linearize()
    assert abs(B_x[11, 0] / B_t[11, 0] - 1) > 0.1     # the yaw row: the cross term's inertia
    m = KugleExactAnalytic(P, drivetrain=True)
    for x, tau, _ in random_states(m, 3, seed=11, speed=1.0):
        f, g = m.control_affine(x)
        np.testing.assert_allclose(f + g @ tau, m.accelerations(x, tau), rtol=1e-11, atol=1e-12)
