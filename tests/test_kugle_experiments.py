"""The Kugle experiments of Jespersen Ch. 10 and §13.1 (cubli_mj/robots/kugle/experiments.py): each run once,
its measured numbers asserted (the verdicts follow from them), and the artefacts written for one experiment of
each chapter. The scenarios are shared (cached per process) with tests/test_kugle_scenarios.py and
tests/test_kugle_ch13.py, which hold the measured tables in their docstrings."""

import json

import pytest

from cubli_mj import experiments as ex

NAMES = ("kugle-ch10-smc-step", "kugle-ch10-changed-plant", "kugle-ch10-sine", "kugle-ch10-chirp",
         "kugle-ch10-com-misalignment", "kugle-ch13-sine", "kugle-ch13-chirp", "kugle-ch13-changed-plant",
         "kugle-estimators")


@pytest.fixture(scope="module")
def outcomes():
    return {}


def run(outcomes, name):
    if name not in outcomes:
        outcomes[name] = ex.get_experiment(name).run()
    return outcomes[name]


def measured(outcome):
    """(measured value, verdict) per claim, in order."""
    return [(c.measured, c.verdict) for c in outcome.claims]


def test_all_registered_and_fast():
    found = ex.all_experiments()
    for name in NAMES:
        assert found[name].robot == "kugle" and not found[name].slow


@pytest.mark.parametrize("name", ["kugle-ch10-smc-step", "kugle-ch13-sine"])
def test_artefacts_are_written(outcomes, name, tmp_path):
    e = ex.get_experiment(name)
    written = ex.write(e, run(outcomes, name), tmp_path, 1.0)
    assert written[-1] == "summary.json"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["figures"] and summary["runs"]
    for f in summary["figures"] + ["run.rrd"]:
        assert (tmp_path / f).stat().st_size > 1000


def test_ch10_smc_step(outcomes):
    o = run(outcomes, "kugle-ch10-smc-step")
    (s0, v0), (s1, v1), (sat, vs), (rate, vr), (yaw, vy), (_, vq), (off, vo), (lag, vl) = measured(o)
    assert s0 == pytest.approx(0.285, abs=0.01) and s1 == pytest.approx(0.545, abs=0.01)
    assert sat == pytest.approx(0.549, abs=0.01) and rate == pytest.approx(3.0, abs=0.05)
    assert yaw == pytest.approx(92.3, abs=1.0) and lag == pytest.approx(-0.011, abs=0.01)
    assert {v0, v1, vs, vr, vy, vq, vl} == {ex.AGREES}
    # "its error grows until roll and pitch have almost settled": at the yaw peak they are still 5.5 deg off,
    # within 1 deg only from 0.74 s (the number the claim's reason prints)
    assert off == pytest.approx(5.50, abs=0.1) and vo == ex.DIFFERS
    assert o.details["roll_pitch_within_1_from_s"] == pytest.approx(0.74, abs=0.01)
    assert f"{o.details['roll_pitch_within_1_from_s']:.2f} s" in o.claims[6].reason
    # the thesis's motor model (1.6 N m clip only) reproduces the analytic model's tube entries
    clip = o.details["clip_only"]
    assert clip["tube_entry_s"][:2] == pytest.approx([0.27, 0.505], abs=0.01)
    assert clip["peak_yaw_deg"] == pytest.approx(100.4, abs=1.0)


def test_ch10_changed_plant(outcomes):
    o = run(outcomes, "kugle-ch10-changed-plant")
    assert all(v == ex.AGREES for _, v in measured(o))
    assert o.claims[1].measured == pytest.approx(95.6, abs=1.0)  # peak |yaw|, changed plant
    n, c = o.details["nominal"], o.details["changed"]
    assert c["tube_entry_s"][:2] == pytest.approx([0.40, 1.00], abs=0.01)
    assert n["tube_entry_s"][:2] == pytest.approx([0.285, 0.545], abs=0.01)
    assert n["roll_pitch_within_0.1_from_s"] == pytest.approx(0.97, abs=0.05)
    assert c["asked_torque_last_saturated_s"] == pytest.approx(1.254, abs=0.02)
    assert n["asked_torque_last_saturated_s"] == pytest.approx(0.549, abs=0.01)
    assert c["peak_yaw_deg"] == pytest.approx(95.6, abs=1.0)
    assert c["roll_pitch_within_0.1_from_s"] == pytest.approx(1.58, abs=0.05)


def test_ch10_sine(outcomes):
    o = run(outcomes, "kugle-ch10-sine")
    (err, v_err), (err_c, v_c), (gap, v_gap), (_, v_tube), (_, v_tr) = measured(o)
    assert err == pytest.approx(0.1558, abs=2e-3) and v_err == ex.DIFFERS           # K3
    assert err_c == pytest.approx(0.3266, abs=2e-3) and v_c == ex.DIFFERS           # K3, on the changed plant
    assert o.details["changed_over_nominal_roll_error"] == pytest.approx(2.10, abs=0.05)
    assert gap == pytest.approx(0.171, abs=0.01) and v_gap == ex.NOT_COMPARABLE
    assert f"{gap:.2f} deg gap" in o.claims[2].reason
    assert v_tube == v_tr == ex.AGREES
    # the transient: the plants' roll parts by 0.22 deg in the first 2 s, by 0.17 after
    assert o.details["roll_gap_deg"]["first_2s"] == pytest.approx(0.220, abs=0.01)
    assert o.details["in_tube_prediction_deg"]["changed"] == pytest.approx(0.3266, abs=1e-3)
    # K3's cause on MuJoCo: with the reference acceleration fed forward (not the thesis's law) 0.003 deg
    assert o.details["peak_roll_error_deg"]["nominal_feedforward"] < 0.01


def test_ch10_chirp(outcomes):
    o = run(outcomes, "kugle-ch10-chirp")
    (sat, v_sat), (peak, v_peak), (pitch, v_pitch), (_, v_cap) = measured(o)
    assert sat == pytest.approx(16.65, abs=0.3) and v_sat == ex.DIFFERS              # K5
    assert peak == pytest.approx(18.1, abs=0.5) and v_peak == ex.DIFFERS
    assert pitch == pytest.approx(19.76, abs=0.5) and v_pitch == ex.DIFFERS
    assert v_cap == ex.AGREES
    assert o.details["applied_torque_first_saturated_s"] == pytest.approx(17.0, abs=0.5)
    assert o.details["roll_error_above_1_deg_from_s"] == pytest.approx(21.6, abs=0.5)


def test_ch10_com_misalignment(outcomes):
    o = run(outcomes, "kugle-ch10-com-misalignment")
    (ay, v_ay), (ax, v_ax), (ay_sim, v_sim), (c, v_c), (_, v_up), (_, v_lin) = measured(o)
    assert ay == ay_sim == pytest.approx(-0.05536, abs=1e-4) and v_ay == ex.AGREES
    assert ax == pytest.approx(-3.449e-4, rel=0.01) and v_ax == ex.DIFFERS          # K2
    assert v_sim == ex.DIFFERS and c == pytest.approx(7.265, abs=5e-3) and v_c == ex.AGREES
    assert v_up == v_lin == ex.AGREES
    assert o.details["com_in_plant_only"]["ratio_to_10_5"] == pytest.approx([1.078, 1.078], abs=2e-3)


def test_ch13_sine(outcomes):
    o = run(outcomes, "kugle-ch13-sine")
    verdicts = [v for _, v in measured(o)]
    assert verdicts == [ex.AGREES, ex.AGREES, ex.DIFFERS, ex.NOT_COMPARABLE]
    assert o.details["lqr_over_smc_roll_error"] == pytest.approx(1.53, abs=0.05)     # K5
    assert o.claims[3].measured == o.details["lqr_over_smc_roll_error"]
    assert o.details["smc"]["peak_roll_error_deg"] == pytest.approx(0.1558, abs=2e-3)
    assert o.details["lqr"]["peak_roll_error_deg"] == pytest.approx(0.2388, abs=2e-3)
    assert o.details["smc"]["pitch_overshoot_deg"] == pytest.approx(2.24, abs=0.2)
    assert o.details["smc"]["yaw_left_after_2s_deg"] == pytest.approx(12.9, abs=1.0)
    assert o.details["lqr"]["yaw_left_after_2s_deg"] < 0.2


def test_ch13_chirp(outcomes):
    o = run(outcomes, "kugle-ch13-chirp")
    (sat, v_sat), (df, v_df), (_, v_grow) = measured(o)
    assert sat == pytest.approx(15.5, abs=0.3) and v_sat == ex.DIFFERS              # K5
    assert df == pytest.approx(-0.057, abs=0.015) and v_df == ex.DIFFERS
    assert v_grow == ex.AGREES


def test_ch13_changed_plant(outcomes):
    o = run(outcomes, "kugle-ch13-changed-plant")
    assert all(v == ex.AGREES for _, v in measured(o))
    assert o.claims[-1].measured == pytest.approx(1.03, abs=0.05)
    assert o.details["lqr_changed_from_10deg_diverged_at_s"] == pytest.approx(2.29, abs=0.05)
    assert o.details["smc_changed_from_10deg_roll_error_deg"] == pytest.approx(0.324, abs=5e-3)
    assert o.details["peak_roll_error_changed_from_2deg_deg"]["lqr"] == pytest.approx(0.518, abs=5e-3)
    growth = o.details["error_growth_over_nominal"]
    assert growth["smc"] == pytest.approx(2.10, abs=0.05) and growth["lqr"] == pytest.approx(2.16, abs=0.05)
    assert "lqr_zero_reference_recovers_from" not in o.details  # kugle-ch13-start-limits finds the limits


def test_estimators(outcomes):
    """App. M.9 / N.8 on the estimators (MTi-200 noise, seed 0): tilt error after 1 s 0.249 deg (SMC), 0.239 deg
    (velocity LQR); with yaw 0.880 and 0.603 deg: the recovery's yaw swing leaves -0.32 deg by 0.15 s, then a
    constant drift of -0.069 deg/s (SMC; -0.048 velocity LQR), against 0.0014 deg/s from upright. N.8.2's
    pushed run: the ball at up to 0.74 m/s, the VEKF's error 0.0118 m/s."""
    o = run(outcomes, "kugle-estimators")
    (t_s, v1), (t_v, v2), (a_s, v3), (a_v, v4), (v_err, v5), (big, v6) = measured(o)
    assert t_s == pytest.approx(0.249, abs=0.01) and t_v == pytest.approx(0.239, abs=0.01) and v1 == v2 == ex.AGREES
    assert a_s == pytest.approx(0.880, abs=0.02) and a_v == pytest.approx(0.603, abs=0.02)
    assert v3 == v4 == ex.DIFFERS
    assert v_err == pytest.approx(0.0118, abs=1e-3) and v5 == ex.AGREES
    assert big == pytest.approx(2.08, abs=0.05) and v6 == ex.NOT_COMPARABLE
    d = o.details
    pushed = "SMC on the QEKF and VEKF, pushed"
    assert d["peak_true_ball_speed_m_s"][pushed] == pytest.approx(0.74, abs=0.02)
    assert d["peak_true_ball_speed_m_s"]["velocity LQR on the QEKF and VEKF"] == pytest.approx(0.248, abs=0.01)
    assert d["max_velocity_estimation_error_m_s"] == pytest.approx(0.0020, abs=5e-4)  # the velocity LQR's run
    yaw = d["yaw_estimation_error"]
    assert yaw["SMC on the QEKF"]["at_swing_end_deg"] == pytest.approx(-0.32, abs=0.02)
    assert yaw["SMC on the QEKF"]["drift_rate_after_1s_deg_s"] == pytest.approx(-0.069, abs=0.005)
    assert yaw["velocity LQR on the QEKF and VEKF"]["drift_rate_after_1s_deg_s"] == pytest.approx(-0.048, abs=0.005)
    assert abs(yaw["SMC on the QEKF from upright"]["drift_rate_after_1s_deg_s"]) < 0.005
    assert d["max_attitude_estimation_error_deg"]["SMC on the QEKF from upright"] == pytest.approx(0.173, abs=0.01)
