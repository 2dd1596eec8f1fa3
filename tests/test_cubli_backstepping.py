"""The ETH momentum-form model's state conversions (seed 001 (9)/(46); its agreement with Bobrow's exact model and
MuJoCo is in `cubli-mj crosscheck cubli`), and the backstepping controller (47)-(48) on the MuJoCo plant in the
seed's scenarios 4.5.1 and 4.5.3 (the experiments mirante-4.5.1 and mirante-4.5.3; issue 5, item 2)."""

import math

import numpy as np
import pytest

from cubli_mj.controllers.cubli.backstepping import Backstepping
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.eth_model import CubliETH
from cubli_mj.robots.cubli.plant import CubliPlant


def _random_states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        yield q, rng.normal(scale=3.0, size=3), rng.uniform(-700, 700, size=3), rng.uniform(-0.5, 0.5, size=3)


@pytest.fixture(scope="module")
def frictionless(cubli_params):
    return cubli_params.with_overrides({"friction.enabled": False})


def test_eth_state_conversions_round_trip(frictionless):
    """(g, p_wh, p_ww) <-> Bobrow's (q, omega, omega_w) at random states; the models' agreement (1.9e-16 with the
    exact model, 1.1e-14 with MuJoCo) and the ETH model's invariants are rows of `cubli-mj crosscheck cubli`."""
    eth = CubliETH(CubliPlant.from_params(frictionless))
    for q, w, ww, _ in _random_states(50, 2026):
        x = eth.from_bobrow(q, w, ww)
        w2, ww2 = eth.to_bobrow(x)
        assert np.allclose(w2, w, rtol=0, atol=1e-9) and np.allclose(ww2, ww, rtol=0, atol=1e-9)
        assert np.allclose(eth.gravity_body(eth.tilt_quaternion(x)), x[:3], atol=1e-12)


def test_backstepping_torque_sign_and_equilibrium(cubli_params):
    c = Backstepping(CubliPlant.from_params(cubli_params))
    assert c.gains.as_dict() == {"alpha": 15.0, "beta": 18.0, "gamma": 12.0, "delta": 1e-4}
    qpos = np.concatenate([conventions.q_upright(), np.zeros(3)])
    assert np.allclose(c(0.0, qpos, np.zeros(6)), 0.0, atol=1e-12)


def test_scenario_451_needs_more_than_the_motor_limit():
    """mirante-4.5.1: from rest on a face (tilt 54.7 deg) gravity pulls with 0.73 N m > 0.5 N m: behind the real
    motors it falls; with the limits lifted it balances, asking ~112 N m at first, with no z torque."""
    from cubli_mj.experiments import get_experiment

    o = get_experiment("mirante-4.5.1").run()
    d = o.details
    assert d["real_motors_diverged"] is True
    assert 0.2 < d["settling_time_s"] < 1.0  # measured 0.314 s (2 % of |g - g_upright|)
    assert d["peak_torque_Nm"] == pytest.approx(111.8, rel=0.01)
    free = o.runs[0].trajectory
    assert math.degrees(conventions.tilt_of(free.qpos[0])) == pytest.approx(54.7356, abs=1e-3)
    assert np.abs(free.ctrl[:, 2]).max() < 1e-9


def test_scenario_453_settles_in_under_a_second():
    """mirante-4.5.3: 4.5.1 plus p_wh = (0.1, 0, 0) N m s (wheels at rest in the inertial sense); the seed reads
    ~0.7 s off its g plot, we measure ~0.32 s (Bobrow's plant, not ETH's): "differs", with the reason."""
    from cubli_mj.experiments import DIFFERS, get_experiment

    o = get_experiment("mirante-4.5.3").run()
    assert 0.2 < o.details["settling_time_s"] < 1.0
    assert o.claims[0].verdict == DIFFERS and o.claims[1].verdict != DIFFERS


def test_backstepping_from_the_cli(tmp_path, capsys):
    """`cubli-mj simulate cubli --controller backstepping`: from the default 10 deg it balances within the real
    0.5 N m limit (it saturates briefly; measured settling 0.35 s, final tilt 0.01 deg at 5 s, the wheels still
    carrying ~90 rad/s that decays slowly); the gains come from [controller] backstepping_*; it regulates to q_u
    only, so any other reference is a one-line ParamError (exit 2)."""
    import json

    from cubli_mj.cli import main

    code = main(["simulate", "cubli", "--controller", "backstepping", "--duration", "3", "--no-rerun", "--no-plot",
                 "--out", str(tmp_path), "--set", "controller.backstepping_delta=2e-4"])
    assert code == 0, capsys.readouterr().err
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["controller"] == "backstepping" and not s["diverged"] and s["reference"] == "q_u"
    assert s["gains"] == {"alpha": 15.0, "beta": 18.0, "gamma": 12.0, "delta": 2e-4}
    assert s["max_abs_torque_Nm"] <= 0.5 and s["final_tilt_deg"] < 0.1 and s["settling_time_s"] < 1.0
    capsys.readouterr()
    for ref in ("min_jerk_yaw", "sine_yaw", "q_ne"):
        code = main(["simulate", "cubli", "--controller", "backstepping", "--no-rerun", "--no-plot",
                     "--out", str(tmp_path / ref), "--set", f"controller.reference={ref}"])
        err = capsys.readouterr().err
        assert code == 2 and "controller.reference" in err and "backstepping" in err and err.count("\n") == 1


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def test_the_float_law_is_the_seeds_matrix_form(cubli_params):
    """(47)-(48) as printed, T = K1 m~ g + K2 w_h + K3 p_wh - K4 p_ww with the K's built as matrices, against the
    controller's expanded float form at random momentum states."""
    plant = CubliPlant.from_params(cubli_params)
    c = Backstepping(plant)
    a, b, gam, d = c.gains.alpha, c.gains.beta, c.gains.gamma, c.gains.delta
    theta = np.full((3, 3), plant.I_bar_xy) + np.eye(3) * (plant.I_bar_xx - plant.I_bar_xy)
    m = np.array(c.m)
    rng = np.random.default_rng(7)
    for _ in range(50):
        g = rng.normal(size=3)
        g *= plant.g / np.linalg.norm(g)
        p_wh, p_ww = rng.normal(scale=0.2, size=3), rng.normal(scale=0.2, size=3)
        w_h = np.linalg.solve(theta, p_wh - p_ww)
        p_perp = p_wh - (p_wh @ g) / (g @ g) * g
        K1 = (1 + b * gam + d) * np.eye(3) + a * theta
        K2 = a * theta @ _skew(p_perp) + b * _skew(m) @ _skew(g) + _skew(p_wh)
        K3 = gam * (np.eye(3) + a * theta @ (np.eye(3) - np.outer(g, g) / (g @ g)))
        expected = K1 @ _skew(m) @ g + K2 @ w_h + K3 @ p_wh - gam * p_ww
        got = np.array(c.torque(tuple(g), tuple(p_wh), tuple(p_ww)))
        assert np.allclose(got, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())
