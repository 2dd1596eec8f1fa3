"""The Kugle's analytic model (Jespersen Ch. 5) derived with sympy: the generated module is up to date, its terms
agree with independent numpy evaluations of the energies, energy and the unit norm are conserved, the Baumgarte
row (5.88) pulls the quaternion back, and the linearization at upright reproduces (J.7), (J.8) and (J.14).

Where the thesis's printed numbers are not reproduced to their last digit, the test pins our value and says why
(the Kugle report of issue 4 gives the numbers):

* (J.7)/(J.8) hold to the printed two decimals with J_bx and J_by swapped (the Kugle-MATLAB labelling,
  kugle-digest §10 item 1), except B's q3dd row: -6.8948 with the exact J_w = 3.1946e-3 (D.9), printed -6.90;
  Table 2.1's rounded J_w = 3.19e-3 gives -6.8973, i.e. -6.90 (the thesis evidently used the rounded value).
* (J.14): our unstable poles are 3.74849 and 3.74377; the thesis prints 3.7484 and 3.7442 (the first agrees to
  its truncated last digit; the second is 4.3e-4 higher than ours, which no rounding of the Table 2.1 values
  explains: it needs J_by = 4.1719 instead of 4.173). It lists 7 zeros of the 8 the text counts; we get 8.
"""

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.robots.kugle import analytic, plant
from cubli_mj.robots.kugle import model_generated as gen
from cubli_mj.robots.kugle.analytic import KugleAnalytic, projection
from cubli_mj.robots.kugle.plant import KuglePlant

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "derive_kugle_model.py"
GENERATED = ROOT / "cubli_mj" / "robots" / "kugle" / "model_generated.py"
SWAPPED = ("body.inertia_x=4.161", "body.inertia_y=4.173")  # the labelling (J.7) needs (digest §10 item 1)


@pytest.fixture(scope="module")
def P():
    return KuglePlant.from_params(plant.load())


@pytest.fixture(scope="module")
def P_swapped():
    return KuglePlant.from_params(plant.load(None, SWAPPED))


@pytest.fixture(scope="module")
def model(P):
    return KugleAnalytic(P)


def random_states(model, n, seed=0, tilt=0.6):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = quat.from_axis_angle(rng.normal(size=3), rng.uniform(-tilt, tilt))
        yaw = quat.from_axis_angle([0, 0, 1], rng.uniform(-math.pi, math.pi))
        out.append(model.state(rng.normal(size=2), quat.multiply(yaw, q), rng.normal(size=2) * 0.5,
                               rng.normal(size=3)))
    return out


# --- the generated module -------------------------------------------------------------------------------------

def test_generated_module_is_up_to_date(tmp_path):
    out = tmp_path / "model_generated.py"
    subprocess.run([sys.executable, str(SCRIPT), "--out", str(out)], check=True, capture_output=True, cwd=ROOT)
    assert out.read_bytes() == GENERATED.read_bytes(), \
        "cubli_mj/robots/kugle/model_generated.py is stale: run scripts/derive_kugle_model.py"


def test_generated_header_names_the_command():
    head = GENERATED.read_text(encoding="utf-8").splitlines()[:2]
    assert head[0].startswith("# GENERATED FILE - DO NOT EDIT. Written by `python scripts/derive_kugle_model.py`")
    assert "sympy" in head[0]


def test_parameter_tuple_follows_the_generated_order(P):
    p = analytic.parameter_tuple(P)
    named = dict(zip(gen.PARAMETERS, p))
    assert len(p) == len(gen.PARAMETERS)
    assert (named["g"], named["r_k"], named["M_b"], named["p_z"], named["J_xx"]) == (9.82, 0.129, 16.154, 0.4213, 4.173)
    assert named["J_w"] == pytest.approx(3.1946e-3, abs=1e-7)
    assert named["W_02"] == pytest.approx(P.W[0, 2])


def test_omniwheel_map_from_4_32_matches_the_plant(P):
    W_tilde = gen.omniwheel_W_tilde(P.r_k, P.r_w, P.alpha, P.gamma)
    np.testing.assert_allclose(W_tilde, P.W_tilde, atol=1e-12)
    # and at another zenith angle, where the print (4.34) would differ (sin/cos swapped)
    W_30 = gen.omniwheel_W_tilde(P.r_k, P.r_w, math.radians(30), P.gamma)
    assert W_30[0, 1] == pytest.approx(-P.ratio * math.cos(math.radians(30)))
    assert W_30[0, 3] == pytest.approx(P.ratio * math.sin(math.radians(30)))


# --- the generated terms against independent evaluations --------------------------------------------------------

def kinetic_energy_by_hand(P, x):
    """(5.18) + (5.20) + (5.37) from the body angular velocity, with the plant's C (not the generated code)."""
    q, v = x[2:6], x[6:8]
    R = quat.to_matrix(q)
    w = KugleAnalytic.body_angular_velocity(x)
    w_ball = np.array([-v[1], v[0], 0.0]) / P.r_k  # (4.6)
    T_k = 0.5 * P.M_k * (v @ v) + 0.5 * P.J_k * (w_ball @ w_ball)
    v_com = np.array([v[0], v[1], 0.0]) + R @ np.cross(w, P.p_COM)
    T_b = 0.5 * w @ P.J_b @ w + 0.5 * P.M_b * (v_com @ v_com)
    w_rel = w - R.T @ w_ball  # the body relative to the ball, body frame
    thetad = P.ratio * P.C @ w_rel
    return T_k + T_b + 0.5 * P.J_w * (thetad @ thetad), thetad


def test_energies_and_wheel_rates_match_a_hand_evaluation(P, model):
    for x in random_states(model, 20):
        T, thetad = kinetic_energy_by_hand(P, x)
        assert model.kinetic_energy(x) == pytest.approx(T, rel=1e-12)
        M = model.mass_matrix(x[:6])
        assert 0.5 * x[6:] @ M @ x[6:] == pytest.approx(T, rel=1e-12)
        np.testing.assert_allclose(model.wheel_rates(x), thetad, rtol=1e-12, atol=1e-12)
        V = P.M_b * P.g * (quat.to_matrix(x[2:6]) @ P.p_COM)[2]
        assert model.potential_energy(x) == pytest.approx(V, rel=1e-12)


def test_coriolis_gravity_and_input_map_by_finite_differences(P):
    """c = (dM/dchi . chid) chid - 1/2 d(chid' M chid)/dchi, G = dV/dchi, Q = d thetad / d chid, from M, V and
    thetad alone (off the unit sphere too, where the model's polynomial form still defines them)."""
    p = analytic.parameter_tuple(dataclasses.replace(P, p_COM=np.array([-0.02e-3, -3.21e-3, 0.4212])))
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(5):
        chi = np.concatenate([rng.normal(size=2), rng.normal(size=4) * 0.6])
        dchi = rng.normal(size=6)
        dM = np.empty((6, 6, 6))  # dM[k] = dM/dchi_k
        dV = np.empty(6)
        for k in range(6):
            e = np.zeros(6)
            e[k] = h
            dM[k] = (gen.mass_matrix(chi + e, p) - gen.mass_matrix(chi - e, p)) / (2 * h)
            dV[k] = (gen.potential_energy(chi + e, p) - gen.potential_energy(chi - e, p)) / (2 * h)
        c = np.einsum("kij,j,k->i", dM, dchi, dchi) - 0.5 * np.einsum("ijk,j,k->i", dM, dchi, dchi)
        np.testing.assert_allclose(gen.coriolis(chi, dchi, p), c, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(gen.gravity(chi, p), dV, rtol=1e-6, atol=1e-7)
        J = np.column_stack([gen.wheel_rates(chi, np.eye(6)[j], p) for j in range(6)])
        np.testing.assert_allclose(gen.input_matrix(chi, p), J.T, rtol=1e-12, atol=1e-12)
        M, hh, Q = gen.equations_of_motion(chi, dchi, p)
        np.testing.assert_allclose(M, gen.mass_matrix(chi, p), rtol=1e-13)
        np.testing.assert_allclose(hh, gen.coriolis(chi, dchi, p) + gen.gravity(chi, p)
                                   + gen.friction(chi, dchi, p), rtol=1e-12, atol=1e-12)


def test_friction_is_5_62_to_5_68(P):
    Pf = dataclasses.replace(P, B_vk=0.3, B_vm=0.02, B_vb=0.05)
    m = KugleAnalytic(Pf)
    x = random_states(m, 1, seed=5)[0]
    chi, dchi = x[:6], x[6:]
    q = chi[2:]
    D = gen.friction(chi, dchi, m.p)
    expected = (0.3 * np.concatenate([dchi[:2], np.zeros(4)])
                + 4 * 0.05 * (q @ q) * np.concatenate([[0, 0], dchi[2:]])  # (5.65), |q| = 1
                + m.input_matrix(chi) @ (0.02 * m.wheel_rates(x)))
    np.testing.assert_allclose(D, expected, rtol=1e-12, atol=1e-14)


def test_projection_removes_the_multiplier_and_the_augmented_inertia(model):
    for x in random_states(model, 5, seed=7):
        q = x[2:6]
        H = projection(q)
        np.testing.assert_allclose(H @ np.concatenate([[0, 0], 2 * q]), 0, atol=1e-15)  # H~ H_q^T = 0 (5.76)
        assert np.linalg.matrix_rank(model.reduced_mass_matrix(x[:6])) == 6


# --- dynamics -------------------------------------------------------------------------------------------------

def test_energy_is_conserved_without_input(model):
    x0 = model.state((0.1, -0.2), quat.from_axis_angle([1, 2, 0], math.radians(5)), (0.2, -0.1), (0.3, -0.2, 1.0))
    traj = model.simulate(x0, 1e-3, 3000)
    E = np.array([model.energy(x) for x in traj[::50]])
    tilt = np.degrees(np.arccos(1 - 2 * (traj[:, 3] ** 2 + traj[:, 4] ** 2)))  # body z from the vertical
    assert tilt.max() > 60  # it falls: the check covers large motion, not just the linear range
    assert np.abs(E - E[0]).max() < 1e-9 * max(abs(E[0]), 1.0)


def test_energy_balance_with_input_and_friction(P):
    """dE/dt = thetad . tau - (dissipation), checked along a trajectory with friction and torques."""
    m = KugleAnalytic(dataclasses.replace(P, B_vk=0.01, B_vm=0.002, B_vb=0.01))
    x = m.state(q=quat.from_axis_angle([0, 1, 0], 0.05), velocity=(0.3, 0.1), omega=(0.2, 0.1, 0.5))
    tau = np.array([0.3, -0.2, 0.1])
    for _ in range(3):
        xd = m.derivative(x, tau)
        h = 1e-6
        dE = (m.energy(x + h * xd) - m.energy(x - h * xd)) / (2 * h)
        thetad = m.wheel_rates(x)
        w = m.body_angular_velocity(x)
        power = thetad @ tau - 0.01 * (x[6:8] @ x[6:8]) - 0.002 * (thetad @ thetad) - 0.01 * (w @ w)
        assert dE == pytest.approx(power, rel=1e-6, abs=1e-9)
        x = m.simulate(x, 1e-3, 100, torque=lambda t, s: tau)[-1]


def test_quaternion_norm_stays_one(model):
    x0 = model.state(q=quat.from_axis_angle([1, -1, 0], math.radians(10)), velocity=(0.3, 0.0),
                     omega=(0.5, 0.0, 2.0))
    traj = model.simulate(x0, 1e-3, 2000, torque=lambda t, x: np.array([0.5, -0.3, 0.2]) * math.sin(5 * t))
    q, dq = traj[:, 2:6], traj[:, 8:12]
    # beta = 0: the constraint row (5.85) holds h_q'' = 0, so only the integrator's error moves |q| (1.3e-10 here)
    assert np.abs(np.linalg.norm(q, axis=1) - 1).max() < 1e-9
    assert np.abs(np.einsum("ij,ij->i", q, dq)).max() < 1e-9


def test_baumgarte_row_pulls_the_quaternion_back(P):
    x0 = KugleAnalytic.state(q=quat.from_axis_angle([1, 0, 0], 0.05), omega=(0.2, 0.1, 0.3))
    x0[2:6] *= 1.01  # off the unit sphere, h_q = 0.0201
    free = KugleAnalytic(P, beta=0.0).simulate(x0, 1e-3, 1000)
    reg = KugleAnalytic(P, beta=20.0).simulate(x0, 1e-3, 1000)
    h_free = np.einsum("ij,ij->i", free[:, 2:6], free[:, 2:6]) - 1
    h_reg = np.einsum("ij,ij->i", reg[:, 2:6], reg[:, 2:6]) - 1
    assert np.abs(h_free - h_free[0]).max() < 1e-8  # beta = 0: h_q'' = 0 with h_q' = 0 keeps h_q
    # (5.87): h'' + beta h' + beta^2 h = 0 with h(0) = 0.0201, h'(0) = 0
    beta, t = 20.0, np.arange(1001) * 1e-3
    w = math.sqrt(3.0) / 2.0 * beta
    exact = h_reg[0] * np.exp(-beta * t / 2) * (np.cos(w * t) + beta / (2 * w) * np.sin(w * t))
    np.testing.assert_allclose(h_reg, exact, atol=1e-9)
    assert abs(h_reg[-1]) < 1e-4 * abs(h_reg[0])


def test_control_affine_form_is_the_forward_dynamics(model):
    for x in random_states(model, 3, seed=11):
        f, g = model.control_affine(x)
        tau = np.array([0.4, -1.0, 0.7])
        np.testing.assert_allclose(f + g @ tau, model.accelerations(x, tau), rtol=1e-11, atol=1e-12)


def test_invalid_beta_is_rejected(P):
    with pytest.raises(ValueError):
        KugleAnalytic(P, beta=-1.0)


# --- the linearization at upright, (J.7), (J.8), (J.14) --------------------------------------------------------

J7 = {(6, 4): -9.60, (7, 3): 9.62, (9, 3): 14.05, (10, 4): 14.02}  # (row, column) into x (5.97)
J8 = np.array([[0, -1.04, 1.04], [1.20, -0.60, -0.60], [0, 0, 0], [0.70, -0.35, -0.35], [0, 0.61, -0.61],
               [-6.90, -6.90, -6.90]])


def within_print(value, printed, decimals):
    return abs(value - printed) <= 0.5 * 10.0**-decimals + 1e-12


def check_structure(A, B):
    np.testing.assert_allclose(A[:6, 6:], np.eye(6), atol=1e-9)
    np.testing.assert_allclose(A[:6, :6], 0, atol=1e-9)
    mask = np.zeros((6, 12), dtype=bool)
    for (i, j) in J7:
        mask[i - 6, j] = True
    assert np.abs(A[6:][~mask]).max() < 1e-7  # decoupled: nothing else in the acceleration rows
    np.testing.assert_allclose(B[:6], 0, atol=1e-12)


def test_linearization_reproduces_J7_J8_with_the_swapped_inertia(P_swapped):
    A, B = KugleAnalytic(P_swapped).linearize()
    check_structure(A, B)
    for (i, j), printed in J7.items():
        assert within_print(A[i, j], printed, 2), ((i, j), A[i, j], printed)
    for i in range(5):
        for j in range(3):
            assert within_print(B[6 + i, j], J8[i, j], 2), ((i, j), B[6 + i, j], J8[i, j])
    # q3dd: -6.8948 with the exact J_w = 3.1946e-3 (D.9); the print -6.90 needs Table 2.1's J_w = 3.19e-3 (below)
    np.testing.assert_allclose(B[11], -6.8948, atol=1e-4)
    assert abs(B[11, 0] - J8[5, 0]) < 0.006
    # pinned at full precision
    assert A[6, 4] == pytest.approx(-9.5978, abs=1e-4)
    assert A[7, 3] == pytest.approx(9.6220, abs=1e-4)
    assert A[9, 3] == pytest.approx(14.0512, abs=1e-4)
    assert A[10, 4] == pytest.approx(14.0158, abs=1e-4)


def test_table_2_1_wheel_inertia_gives_the_printed_yaw_row(P_swapped):
    J_ow = 3.19e-3 - P_swapped.n_gear**2 * (P_swapped.J_m + P_swapped.J_g)  # so that J_w = 3.19e-3
    Pr = dataclasses.replace(P_swapped, J_ow=J_ow)
    assert Pr.J_w == pytest.approx(3.19e-3, abs=1e-15)
    A, B = KugleAnalytic(Pr).linearize()
    np.testing.assert_allclose(B[11], -6.8973, atol=1e-4)
    assert all(within_print(b, -6.90, 2) for b in B[11])
    for (i, j), printed in J7.items():
        assert within_print(A[i, j], printed, 2)


def test_linearization_with_the_table_2_1_labelling(model):
    """Table 2.1's J_bx = 4.173, J_by = 4.161 exchange the x and y numbers of (J.7) (digest §10 item 1)."""
    A, B = model.linearize()
    check_structure(A, B)
    assert A[6, 4] == pytest.approx(-9.6220, abs=1e-4)
    assert A[7, 3] == pytest.approx(9.5978, abs=1e-4)
    assert A[9, 3] == pytest.approx(14.0158, abs=1e-4)
    assert A[10, 4] == pytest.approx(14.0512, abs=1e-4)
    np.testing.assert_allclose(B[6:, :], [[0, -1.0432, 1.0432], [1.2033, -0.6017, -0.6017], [0, 0, 0],
                                          [0.6990, -0.3495, -0.3495], [0, 0.6069, -0.6069], [-6.8948] * 3],
                               atol=1e-4)


def test_poles_J14(P_swapped):
    A, _ = KugleAnalytic(P_swapped).linearize()
    ev = np.linalg.eigvals(A)
    assert np.abs(ev.imag).max() < 1e-6
    ev = np.sort(ev.real)
    assert np.sum(np.abs(ev) < 1e-5) == 8  # the text's "eight pure integrators" (the print lists seven zeros)
    unstable, stable = ev[-2:][::-1], ev[:2]
    np.testing.assert_allclose(unstable, [3.74849, 3.74377], atol=1e-5)  # ours, sqrt of (J.7)'s q1dd, q2dd
    np.testing.assert_allclose(stable, [-3.74849, -3.74377], atol=1e-5)
    assert abs(unstable[0] - 3.7484) < 1e-4  # (J.14) 3.7484 (and -3.748, truncated)
    assert abs(unstable[1] - 3.7442) < 5e-4  # (J.14) 3.7442: 4.3e-4 above ours, see the module docstring
