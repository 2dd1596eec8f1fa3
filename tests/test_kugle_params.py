"""Kugle parameters: the default file reproduces Jespersen's Table 2.1 / App. D numbers, the omniwheel kinematics
has the properties the thesis states, and bad input gives one ParamError line naming the file and the key."""

import math
import shutil

import numpy as np
import pytest

from cubli_mj.params import ParamError
from cubli_mj.robots.kugle import plant
from cubli_mj.robots.kugle.plant import KuglePlant

S2 = math.sqrt(2.0)


@pytest.fixture
def toml_copy(tmp_path):
    path = tmp_path / "kugle.toml"
    shutil.copy(plant.DEFAULT_PARAMS, path)
    return path


def edit(path, old, new):
    text = path.read_text()
    assert text.count(old) == 1, old
    path.write_text(text.replace(old, new))


def error_of(path=None, overrides=()):
    with pytest.raises(ParamError) as info:
        plant.load(path, overrides)
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.fixture(scope="module")
def P():
    return KuglePlant.from_params(plant.load())


# --- the default file and the thesis's numbers ----------------------------------------------------------------

def test_default_file_loads_with_table_2_1():
    p = plant.load()
    assert p.environment.gravity == 9.82
    assert (p.ball.radius, p.ball.mass, p.ball.inertia) == (0.129, 1.478, 15.4e-3)
    assert (p.body.mass, p.body.com_height) == (16.154, 0.4213)
    assert (p.body.com_measured_x, p.body.com_measured_y, p.body.com_measured_z) == (-0.02e-3, -3.21e-3, 0.4212)
    assert (p.body.inertia_x, p.body.inertia_y, p.body.inertia_z) == (4.173, 4.161, 0.1004)
    assert (p.wheels.zenith_angle_deg, p.wheels.separation_deg, p.wheels.radius) == (45.0, 120.0, 0.05)
    assert (p.wheels.mass, p.wheels.inertia) == (0.270, 9e-4)
    assert p.motor.gear_ratio == 13 / 3
    assert (p.motor.rotor_inertia, p.motor.gear_inertia) == (1.21e-4, 1.2e-6)
    assert p.motor.torque_limit == 1.6  # App. O.2
    assert (p.friction.ball, p.friction.wheel, p.friction.body) == (0.0, 0.0, 0.0)
    assert p.controller.rate_hz == 200.0  # §7.3
    assert (p.body.com, p.body.inertia, p.controller.smc_surface) == ("aligned", "thesis", "quaternion_derivative")


def test_derived_constants_match_the_thesis(P):
    assert P.J_w == pytest.approx(3.1946e-3, abs=1e-7)  # (D.9), exact
    assert round(P.J_w, 5) == 3.19e-3  # Table 2.1
    assert P.J_w == pytest.approx(3.20e-3, abs=0.01e-3)  # (D.9) prints 3.20e-3
    assert P.tau_max == pytest.approx(1.9825, abs=1e-12)  # Table 2.1
    assert P.tau_limit == pytest.approx(0.8 * 2.0)  # App. O.2: 80 % of 2 N m
    assert P.n_ticks == pytest.approx(70997.33, abs=0.005)  # Table 2.1
    assert P.omega_w_max == pytest.approx(6000 * 2 * math.pi / 60 * 3 / 13)
    assert (P.alpha, P.gamma) == (pytest.approx(math.pi / 4), pytest.approx(2 * math.pi / 3))
    assert P.ratio == pytest.approx(2.58)
    # aligned centre of mass [0, 0, l] (10.2)/(J.9), thesis inertia diag(J_bx, J_by, J_bz) (5.21)
    np.testing.assert_array_equal(P.p_COM, [0.0, 0.0, 0.4213])
    assert P.l == 0.4213
    np.testing.assert_array_equal(P.J_b, np.diag([4.173, 4.161, 0.1004]))
    # the ball: (D.1) hollow > J_k > (D.2) solid
    assert 2 / 5 * P.M_k * P.r_k**2 < P.J_k < 2 / 3 * P.M_k * P.r_k**2


def test_ball_inertia_formulas_of_appendix_d1(P):
    r_i = P.r_k - 0.008
    assert 2 / 3 * P.M_k * P.r_k**2 == pytest.approx(16.4e-3, abs=0.05e-3)  # (D.1)
    assert 2 / 5 * P.M_k * P.r_k**2 == pytest.approx(9.8e-3, abs=0.05e-3)  # (D.2)
    shell = 2 / 5 * P.M_k * (P.r_k**5 - r_i**5) / (P.r_k**3 - r_i**3)  # (D.3) with r_i^5 (printed r_i^2)
    assert shell == pytest.approx(P.J_k, abs=0.05e-3)
    assert 2 / 3 * P.M_k * ((P.r_k + r_i) / 2) ** 2 == pytest.approx(P.J_k, abs=0.05e-3)  # (D.5)


def test_measured_com_and_cad_inertia_reproduce_d11():
    P = KuglePlant.from_params(plant.load(None, ["body.com=measured", "body.inertia=cad"]))
    np.testing.assert_array_equal(P.p_COM, [-0.02e-3, -3.21e-3, 0.4212])
    assert P.l == pytest.approx(0.42121, abs=1e-5)  # Table 2.1 prints 421.3 mm from the unrounded CAD vector
    assert P.J_b[0, 0] == 1.306 and P.J_b[1, 2] == -2.373e-4  # (D.10)
    D11 = np.array([[4.173, 6.332e-5, 3.187e-2], [6.332e-5, 4.161, 2.159e-2], [3.187e-2, 2.159e-2, 1.004e-1]])
    J = P.J_b_about_ball
    # to the rounding of the printed centre of mass (421.2 mm against the CAD's 421.24 mm)
    np.testing.assert_allclose(np.diag(J), np.diag(D11), rtol=5e-4)
    np.testing.assert_allclose(J - np.diag(np.diag(J)), D11 - np.diag(np.diag(D11)), atol=2e-5)


def test_thesis_inertia_counts_the_parallel_axis_term_on_top(P):
    # (5.20) takes Table 2.1's values about the centre of mass: tilt inertia about the ball ~7.04 kg m^2
    assert P.J_b_about_ball[0, 0] == pytest.approx(4.173 + 16.154 * 0.4213**2)
    assert P.J_b_about_ball[0, 0] == pytest.approx(7.04, abs=0.005)


def test_omniwheel_inertia_is_more_than_a_rim_of_its_mass_can_have(P):
    # documented thesis inconsistency: J_ow (from the ETH Rezero [2]) > M_w r_w^2
    assert P.J_ow > P.M_w * P.r_w**2 == pytest.approx(6.75e-4)


# --- the omniwheel kinematics -------------------------------------------------------------------------------

def test_C_for_alpha_45_gamma_120(P):
    C = np.array([[1 / S2, 0.0, -1 / S2],
                  [-1 / (2 * S2), math.sqrt(6) / 4, -1 / S2],
                  [-1 / (2 * S2), -math.sqrt(6) / 4, -1 / S2]])
    np.testing.assert_allclose(P.C, C, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(P.C, axis=1), 1.0, atol=1e-15)  # rows are the shaft axes
    # symmetric layout: C^T C = diag(3/2 cos^2 a, 3/2 cos^2 a, 3 sin^2 a) = diag(3/4, 3/4, 3/2)
    np.testing.assert_allclose(P.C.T @ P.C, np.diag([0.75, 0.75, 1.5]), atol=1e-15)
    # and the thesis's W^T W = (r_k/r_w)^2 C^T C = diag(4.992, 4.992, 9.985) (digest §1.4)
    np.testing.assert_allclose(np.diag(P.W.T @ P.W), [4.992, 4.992, 9.985], atol=0.0005)


def test_C_is_the_no_slip_condition_of_4_27(P):
    """theta_dot_i = (1/r_w) d_m,i . (omega_{K'<-B} x p_c,i) with omega_{K'<-B} = -omega_rel."""
    rng = np.random.default_rng(0)
    for _ in range(5):
        w_rel = rng.normal(size=3)
        direct = [P.d_m[i] @ np.cross(-w_rel, P.p_c[i]) / P.r_w for i in range(3)]
        np.testing.assert_allclose(P.ratio * P.C @ w_rel, direct, atol=1e-13)
    for i in range(3):  # frames: a_i x n_i = -d_m,i, a_i . n_i = 0, d_m,i . n_i = 0
        np.testing.assert_allclose(np.cross(P.shaft_axes[i], P.n_c[i]), -P.d_m[i], atol=1e-15)
        assert abs(P.shaft_axes[i] @ P.n_c[i]) < 1e-15 and abs(P.d_m[i] @ P.n_c[i]) < 1e-15
    np.testing.assert_allclose(P.p_c[0], [0.09122, 0.0, 0.09122], atol=5e-6)  # digest §1.4
    np.testing.assert_allclose(P.wheel_centres[1], [-0.063285, 0.109613, 0.12657], atol=5e-6)


def test_W_tilde_is_the_corrected_4_34(P):
    # digest §1.4 with r_k/r_w = 2.58
    W = np.array([[0, -1.8243, 0, 1.8243], [0, 0.9122, -1.5799, 1.8243], [0, 0.9122, 1.5799, 1.8243]])
    np.testing.assert_allclose(P.W_tilde, W, atol=5e-5)
    # (4.36) at upright and rest, [V] numbers of the digest: theta_dot = W~ [0, -y_dot, x_dot, 0] / r_k
    np.testing.assert_allclose(P.W_tilde @ np.array([0, 0, 1, 0]) / P.r_k, [0, -12.247, 12.247], atol=5e-4)
    np.testing.assert_allclose(P.W_tilde @ np.array([0, -1, 0, 0]) / P.r_k, [14.142, -7.071, -7.071], atol=5e-4)
    # a body yaw rate of 1 rad/s (ball at rest): theta_dot = -1.824 [1, 1, 1]; omega_x = 1: [1.824, -0.912, -0.912]
    np.testing.assert_allclose(P.ratio * P.C @ [0, 0, 1], [-1.824] * 3, atol=5e-4)
    np.testing.assert_allclose(P.ratio * P.C @ [1, 0, 0], [1.824, -0.912, -0.912], atol=5e-4)


def test_armature_and_actuator_gear(P):
    expected = P.J_w * 2.58**2 * np.array([0.75, 0.75, 1.5])
    np.testing.assert_allclose(P.armature, expected, rtol=1e-12)
    np.testing.assert_allclose(P.armature, [0.015949, 0.015949, 0.031897], atol=1e-6)
    np.testing.assert_allclose(P.armature_matrix, np.diag(P.armature), atol=1e-17)
    # wheel energy 1/2 J_w |theta_dot|^2 = 1/2 w^T armature w, and virtual work: gear^T tau . w = tau . theta_dot
    rng = np.random.default_rng(1)
    w, tau = rng.normal(size=3), rng.normal(size=3)
    theta_dot = P.ratio * P.C @ w
    assert 0.5 * P.J_w * theta_dot @ theta_dot == pytest.approx(0.5 * w @ P.armature_matrix @ w, rel=1e-12)
    assert (P.actuator_gear.T @ tau) @ w == pytest.approx(tau @ theta_dot, rel=1e-12)


def test_plant_arrays_are_read_only(P):
    with pytest.raises(ValueError):
        P.C[0, 0] = 1.0
    with pytest.raises(ValueError):
        P.J_b[0, 0] = 1.0


# --- bad input --------------------------------------------------------------------------------------------------

def test_missing_file(tmp_path):
    msg = error_of(tmp_path / "nope.toml")
    assert "nope.toml" in msg and "not found" in msg


def test_unknown_and_missing_keys(toml_copy):
    edit(toml_copy, "mass = 1.478 ", "mass = 1.478\nmas = 1.0 ")
    msg = error_of(toml_copy)
    assert "'mas'" in msg and "[ball]" in msg and str(toml_copy) in msg
    edit(toml_copy, "mas = 1.0 ", "")
    edit(toml_copy, "radius = 0.129 ", "")
    msg = error_of(toml_copy)
    assert "missing key 'radius'" in msg and "[ball]" in msg


def test_schema_rejects_bad_values(toml_copy):
    msg = error_of(None, ["wheels.radius=-0.05"])
    assert "--set wheels.radius" in msg and "> 0" in msg
    assert "finite" in error_of(None, ["body.mass=nan"])
    msg = error_of(None, ["body.com=offset"])
    assert "--set body.com" in msg and "'aligned'" in msg and "'measured'" in msg
    assert "'cad'" in error_of(None, ["body.inertia=table"])
    edit(toml_copy, "inertia_z = 0.1004 ", 'inertia_z = "0.1004" ')
    assert "[body] inertia_z" in error_of(toml_copy)


def test_ball_inertia_above_a_thin_shell():
    msg = error_of(None, ["ball.inertia=0.02"])
    assert "[ball] inertia" in msg and "thin hollow shell" in msg


def test_body_inertia_breaking_the_triangle_inequality():
    msg = error_of(None, ["body.inertia_z=9.0"])
    assert "[body] inertia_x, inertia_y, inertia_z" in msg and "triangle inequality" in msg


def test_cad_inertia_not_positive_definite():
    msg = error_of(None, ["body.cad_inertia_xy=2.0"])
    assert "[body] cad_inertia_xx .. cad_inertia_yz" in msg and "positive definite" in msg


def test_wheel_geometry():
    msg = error_of(None, ["wheels.zenith_angle_deg=90"])
    assert "[wheels] zenith_angle_deg" in msg and "between 0 and 90" in msg
    msg = error_of(None, ["wheels.separation_deg=180"])  # wheels 0 and 2 coincide: C singular
    assert "[wheels] separation_deg" in msg and "singular" in msg
    msg = error_of(None, ["wheels.separation_deg=100"])
    assert "[wheels] separation_deg" in msg and "diagonal" in msg
    KuglePlant.from_params(plant.load(None, ["wheels.zenith_angle_deg=50"]))  # any alpha keeps C^T C diagonal


def test_wheels_heavier_than_the_body():
    msg = error_of(None, ["wheels.mass=6"])
    assert "[wheels] mass" in msg and "[body] mass" in msg


def test_torque_limit_above_what_the_driver_gives():
    msg = error_of(None, ["motor.torque_limit=2.5"])
    assert "[motor] torque_limit" in msg and "1.9825" in msg
    P = KuglePlant.from_params(plant.load(None, ["motor.torque_limit=1.9825"]))
    assert P.tau_limit == P.tau_max


def test_control_period_must_be_whole_physics_steps():
    msg = error_of(None, ["controller.rate_hz=300"])
    assert "[controller] rate_hz" in msg and "[simulation] timestep" in msg
    assert plant.load(None, ["controller.rate_hz=1000"]).controller.rate_hz == 1000.0


def test_overrides_select_the_alternatives():
    p = plant.load(None, ["body.com=measured", "friction.ball=0.001", "controller.smc_gains=non_aggressive"])
    P = KuglePlant.from_params(p)
    assert P.p_COM[1] == -3.21e-3 and P.B_vk == 0.001 and p.controller.smc_gains == "non_aggressive"
    # the repository labelling that reproduces (J.7) is one override away
    P = KuglePlant.from_params(plant.load(None, ["body.inertia_x=4.161", "body.inertia_y=4.173"]))
    assert (P.J_bx, P.J_by) == (4.161, 4.173)
