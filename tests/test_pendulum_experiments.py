"""The pendulum's seed experiments (cubli_mj/robots/pendulum6dof/experiments.py; Bobrow & Pereira da Silva,
Figs. 7, 8, 11 and the domain of stability): the artefacts, the measured numbers behind each claim, and the
verdicts they give."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from cubli_mj import experiments as ex
from cubli_mj.robots.pendulum6dof import experiments as pe


def outcome_of(name):
    e = next(x for x in pe.EXPERIMENTS if x.name == name)
    return e, e.run()


def verdicts(outcome):
    return [c.verdict for c in outcome.claims]


def test_registered_names():
    names = [e.name for e in pe.EXPERIMENTS]
    assert names == ["pendulum-fig7", "pendulum-fig8", "pendulum-fig11", "pendulum-recovery-limit",
                     "pendulum-region-of-attraction"]
    assert [e.slow for e in pe.EXPERIMENTS] == [False] * 5
    assert all(e.robot == "pendulum6dof" for e in pe.EXPERIMENTS)
    assert all(ex.get_experiment(e.name) is e for e in pe.EXPERIMENTS)  # collected by the registry


def test_fig7(tmp_path):
    """Fig. 7: settling 0.91/0.89/0.27 s, peak torques 0.288/0.343/0.087 N m, within 0.11 deg of the linear loop
    (14); lqr vs lqr-exact: 1.8 % of the torque from 1 deg, a difference that doubles from 2 deg (15)-(16)."""
    e, o = outcome_of("pendulum-fig7")
    written = ex.write(e, o, tmp_path, 1.0)
    assert written == ["fig7.png", "run.rrd", "summary.json"]
    assert (tmp_path / "fig7.png").stat().st_size > 10_000 and (tmp_path / "run.rrd").stat().st_size > 10_000
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["verdicts"] == {"agrees": 4, "differs": 0, "not comparable": 2}
    assert len(summary["runs"]) == 5
    d = o.details
    assert [d["settling_time_s"][a] for a in pe.ANGLES] == pytest.approx([0.91, 0.89, 0.27], abs=0.02)
    assert [d["peak_abs_torque_Nm"][a] for a in "xyz"] == pytest.approx([0.288, 0.343, 0.087], abs=0.005)
    assert d["max_deviation_from_linear_loop_deg"] == pytest.approx(0.105, abs=0.01)
    assert d["final_wheel_speed_ours_rad_s"][:2] == pytest.approx([-1887, -1799], abs=5)
    near = d["lqr_vs_lqr_exact"]
    assert near["1 deg"]["torques_over_peak"] == pytest.approx(0.0177, abs=0.001)
    assert near["1 deg"]["angles_over_tilt"] == pytest.approx(0.0040, abs=0.0005)
    assert near["2 deg"]["torques_over_peak"] / near["1 deg"]["torques_over_peak"] == pytest.approx(2.03, abs=0.03)


def test_fig8(tmp_path):
    """Fig. 8 (1 deg phi error as a SensorOffset, speed limit lifted): phi at -1.85912 deg (the balance of
    (12)-(13)), -1.8575 with (20)'s k_phi; tau_x = -0.054523 N m (paper's sign); the x wheel at
    tau_x / J_r = -2146.56 rad/s^2, the others still; behind the assumed motors the wheel loses its torque at
    2.1 s and the pendulum falls at 2.89 s. The controller's phi_sensor_offset_deg gives the same steady state
    to 1e-9 deg and a transient within 0.08 deg (the Euler angle vs rotation vector offset)."""
    e, o = outcome_of("pendulum-fig8")
    assert ex.write(e, o, tmp_path, 1.0) == ["fig8.png", "fig8-assumed-motors.png", "run.rrd", "summary.json"]
    assert verdicts(o) == [ex.AGREES] * 5 + [ex.NOT_COMPARABLE]
    # against the balance with (20)'s printed k_phi, within what its printed digits move it
    assert o.claims[2].seed_value == pytest.approx(-1.85747, abs=1e-5)
    assert o.claims[2].measured == pytest.approx(-1.85912, abs=2e-5)
    assert o.claims[2].tolerance == pytest.approx(0.00219, abs=1e-5)
    d = o.details
    assert d["phi_steady_deg"] == pytest.approx(-1.85912, abs=2e-5)
    assert d["phi_predicted_deg"] == pytest.approx(-1.85912, abs=1e-5)
    assert d["phi_predicted_with_20_deg"] == pytest.approx(-1.8575, abs=1e-4)
    assert d["tau_x_Nm"] == pytest.approx(-0.054523, abs=2e-6)
    assert d["wheel_accelerations_rad_s2"][0] == pytest.approx(-2146.56, abs=0.1)
    assert abs(d["wheel_acceleration_predicted_rad_s2"] - d["wheel_accelerations_rad_s2"][0]) < 0.01
    assert max(abs(v) for v in d["wheel_accelerations_rad_s2"][1:]) < 1e-2
    assert d["x_wheel_fit_residual_rad_s"] < 1e-2  # of 8160 rad/s at 5 s
    assert d["y_z_wheel_max_rate_rad_s"] == pytest.approx(1766, abs=5)  # left by the theta recovery
    assert d["assumed_motors_lose_torque_at_s"] == pytest.approx(2.10, abs=0.05)
    assert "2.89" in d["assumed_motors_fall"]
    c = d["sensor_offset_vs_controller_parameter"]
    assert c["final_phi_difference_deg"] < 1e-6 and c["final_torque_difference_Nm"] < 1e-6
    assert 0.01 < c["max_angle_difference_deg"]["psi"] < 0.1
    assert c["max_angle_difference_deg"]["phi"] < 0.01


def test_fig11():
    """Fig. 11: phi back to the true upright, torques to zero, the x wheel at 800.49 rad/s (ours; -800.49 in the
    paper's sign), settling 2.51/2.46/1.21 s against Fig. 7's 0.91/0.89/0.27 s, phi swinging to -3.78 deg and
    back to +0.94 deg; k_w at half the printed (24) falls at 1.28 s."""
    _, o = outcome_of("pendulum-fig11")
    assert verdicts(o) == [ex.AGREES] * 4 + [ex.NOT_COMPARABLE, ex.AGREES, ex.NOT_COMPARABLE, ex.DIFFERS]
    d = o.details
    assert d["final_x_wheel_speed_ours_rad_s"] == pytest.approx(800.49, abs=0.01)
    assert d["final_x_wheel_predicted_paper_rad_s"] == pytest.approx(-800.49, abs=0.01)
    assert [d["settling_time_s"][a] for a in pe.ANGLES] == pytest.approx([2.51, 2.46, 1.21], abs=0.05)
    assert d["phi_min_deg"] == pytest.approx(-3.78, abs=0.03)
    assert d["phi_max_after_1s_deg"] == pytest.approx(0.94, abs=0.03)
    assert d["wheel_gain_bound_24_derived"] == pytest.approx(1.5856e-4, rel=1e-3)
    assert "1.28" in d["printed_bound_run"]
    assert o.claims[0].measured < 1e-4  # max |phi| over 8-10 s [deg]
    assert o.claims[1].measured < 1e-5  # |tau| over 8-10 s / peak


def test_fig8_steady_state_formulas():
    """The helpers the claims rest on: the linear limit of the balance and the wheel speed at rest,
    alpha' = -(k delta - m g z_G (delta - sin delta)) / k_w; by hand for delta = 1 deg = 0.0174533 rad:
    k delta = 0.0634637, m g z_G delta^3 / 6 = 1.489e-6, so alpha' = -634.622 rad/s at k_w = 1e-4."""
    mgz, k, delta = 1.6806, 3.6362, math.radians(1.0)
    assert pe.fig8_steady_state(k, mgz, delta) == pytest.approx(-k * delta / (k - mgz), rel=1e-3)
    assert pe.fig11_wheel_speed(k, 1e-4, mgz, delta) == pytest.approx(-634.622, abs=1e-3)


def test_settling_times_none_when_a_run_ends_outside_the_band():
    """cubli_mj.run.settling_time per angle: the first time after which |angle| stays in the 0.1 deg band,
    None when the run ends outside it (phi here), the start when it never leaves (psi)."""
    t = np.linspace(0.0, 1.0, 11)
    band = math.radians(pe.BAND_DEG)
    x = np.zeros((11, 6))
    x[:, 0] = 2 * band                  # never inside
    x[:5, 1] = -2 * band                # outside until t = 0.4 s
    assert pe.settling_times(SimpleNamespace(t=t), x) == [None, pytest.approx(0.5), 0.0]


def test_recovery_limit(tmp_path):
    """k-section on fleets (two rounds of seven: the six bisections' 1/64 of each bracket, and their very
    brackets): no limits, not falling: lqr 88.73 deg, lqr-exact 80.99 deg (within 0.1 deg after 10 s: 88.73 and
    70.16); torque only: 83.5 and 58.75; assumed motors: 5.41 and 5.27 (predicted by the wheels' momentum
    capacity 5.41). Each limit found on the fleet is confirmed by single runs (Sim.run) just inside and just
    outside it."""
    e, o = outcome_of("pendulum-recovery-limit")
    ex.write(e, o, tmp_path, 1.0)
    assert (tmp_path / "recovery-limit.png").exists() and (tmp_path / "run.rrd").exists()
    assert verdicts(o) == [ex.DIFFERS, ex.NOT_COMPARABLE]
    d = o.details
    free = d["no_limits_not_falling_deg"]
    assert free["lqr"] == {"recovers": 88.7265625, "fails": 89.5}
    assert free["lqr-exact"] == {"recovers": 80.9921875, "fails": 81.765625}
    lim = d["limits_deg"]
    assert lim["no limits"]["lqr-exact"] == {"recovers": 70.1640625, "fails": 70.9375}
    assert lim["torque only"]["lqr"] == {"recovers": 83.5, "fails": 84.25}
    assert lim["torque only"]["lqr-exact"] == {"recovers": 58.75, "fails": 59.5}
    assert lim["assumed motors"]["lqr"] == {"recovers": 5.40625, "fails": 5.453125}
    assert lim["assumed motors"]["lqr-exact"] == {"recovers": 5.265625, "fails": 5.3125}
    assert d["momentum_capacity_limit_predicted_deg"] == pytest.approx(5.41, abs=0.01)
    assert set(d["k_section"]["runs"].values()) == {16}
    # the fleet's limits against single runs on either side of them
    for name, controller, criterion in (("assumed motors", "lqr-exact", "settled"),
                                        ("no limits", "lqr-exact", "no falls")):
        params = ex.base_params("pendulum6dof", pe.RECOVERY_LIMITS[name][0])
        found = (lim[name] if criterion == "settled" else free)[controller]
        settle = criterion == "settled"
        assert pe.recovers(params, controller, found["recovers"], settle=settle)
        assert not pe.recovers(params, controller, found["fails"], settle=settle)
