"""Bobrow §9.1 and §9.4 as experiments (cubli_mj/robots/cubli/experiments/ch9_disturbances.py): the measured
numbers they report, and their artefacts."""

import json
import math

import pytest

from cubli_mj import experiments as ex
from cubli_mj.robots.cubli.experiments import EXPERIMENTS
from cubli_mj.robots.cubli.experiments import ch9_disturbances as ch9


def _run_and_write(name, tmp_path):
    """The registered experiment ``name`` run, its artefacts written; (outcome, summary, claims by quantity)."""
    experiment = {e.name: e for e in EXPERIMENTS}[name]
    assert not experiment.slow
    outcome = experiment.run()
    written = ex.write(experiment, outcome, tmp_path, 0.0)
    assert {"summary.json", "run.rrd"} <= set(written) and all((tmp_path / f).stat().st_size > 0 for f in written)
    assert {f"{stem}.png" for stem in outcome.figures} <= set(written)
    labels = [r.label for r in outcome.runs]
    assert len(labels) == len(set(labels))
    summary = json.loads((tmp_path / "summary.json").read_text())
    return outcome, summary, {c.quantity: c for c in outcome.claims}


def test_disturbance_rejection(tmp_path):
    outcome, summary, _ = _run_and_write("bobrow-9.1-disturbance-rejection", tmp_path)
    d = summary["details"]
    assert d["body_settling_s"] == pytest.approx(0.613, abs=0.02)  # < 1 s: agrees
    assert d["wheel_settling_s"] == pytest.approx(4.747, abs=0.05)  # ~5 s: agrees (firmware gains)
    # the factor 5 of 9.1 is the designed pole ratio 1 / alpha; on the true plant the firmware gains give ~11.6
    poles = d["closed_loop_poles_firmware_gains"]
    assert poles["designed_ratio"] == pytest.approx(1 / 0.2, rel=1e-9)
    ratio = next(c for c in outcome.claims if c.quantity.startswith("closed-loop pole ratio"))
    assert ratio.measured == pytest.approx(poles["tilt_re"] / poles["wheel_re"]) == pytest.approx(11.64, abs=0.01)
    assert ratio.verdict == ex.DIFFERS and d["settling_time_ratio"] == pytest.approx(7.74, abs=0.1)
    inc, yaw = d["after_push"]["inclination"], d["after_push"]["yaw"]
    assert inc["peak_tilt_deg"] == pytest.approx(3.91, abs=0.05)
    assert inc["max_asked_torque_Nm"] == pytest.approx(0.314, abs=0.01)  # unsaturated
    # neither push is back within 2 % of its peak before the next event (the slow wheel mode); the lean swings
    # ~half its peak to the other side
    assert inc["settled_after_s"] is None and yaw["settled_after_s"] is None
    assert inc["overshoot"] == pytest.approx(0.49, abs=0.02) and yaw["overshoot"] == pytest.approx(0.12, abs=0.02)
    assert yaw["peak_yaw_deg"] == pytest.approx(4.76, abs=0.05) and abs(yaw["final_yaw_deg"]) < 0.5
    assert yaw["max_asked_torque_Nm"] < 0.1
    off = d["offset_runs"]
    # (6.28) with the firmware gains falls at either 4 deg offset; the wheel speed needed exceeds the motors
    assert off["CoM offset, (6.28) velocity fb"]["fell"] and off["sensor offset, (6.28) velocity fb"]["fell"]
    need = d["velocity_feedback_wheel_speed_needed_rad_s"]
    assert need["thesis"] / math.sqrt(2) > d["no_load_speed_rad_s"] > need["exact"] / math.sqrt(2)
    exact = off["CoM offset, (6.28), exact gains"]
    assert exact["final_true_tilt_deg"] == pytest.approx(4.0, abs=1e-3)
    assert exact["final_wheel_speed_rad_s"] == pytest.approx(need["exact"], rel=1e-3)  # 937 rad/s, for ever
    # (6.37) finds the true equilibrium and brings the wheels to (near) rest, with either offset
    com, sensor = off["CoM offset, (6.37) angle fb"], off["sensor offset, (6.37) angle fb"]
    assert com["final_true_tilt_deg"] == pytest.approx(4.0, abs=0.02)
    assert sensor["final_sensed_tilt_deg"] == pytest.approx(4.0, abs=0.02)
    assert sensor["final_true_tilt_deg"] < 0.03
    assert com["final_wheel_speed_rad_s"] < 2.0 and sensor["final_wheel_speed_rad_s"] < 2.0
    assert summary["verdicts"] == {"agrees": 5, "differs": 5, "not comparable": 1}


def test_linear_vs_nonlinear(tmp_path):
    outcome, summary, _ = _run_and_write("bobrow-9.4-linear-vs-nonlinear", tmp_path)
    rec = summary["details"]["recovery"]
    assert rec["linear, thesis gains"]["peak_tilt_deg"] == pytest.approx(4.77, abs=0.05)
    assert rec["nonlinear, thesis gains"]["peak_tilt_deg"] == pytest.approx(3.87, abs=0.05)
    assert rec["linear, exact gains"]["peak_tilt_deg"] == pytest.approx(8.82, abs=0.05)
    assert rec["nonlinear, exact gains"]["peak_tilt_deg"] == pytest.approx(6.18, abs=0.05)
    assert all(r["recovered"] and not r["fell"] for r in rec.values())  # nothing falls at 0.2 N m x 0.2 s
    # the linear law with the exact gains returns slowly: 0.60 deg at 6 s, not within 2 % of its peak by 8 s
    assert rec["linear, exact gains"]["tilt_at_check_deg"] == pytest.approx(0.60, abs=0.03)
    assert rec["linear, exact gains"]["settled_after_s"] is None
    assert rec["nonlinear, thesis gains"]["settled_after_s"] == pytest.approx(3.18, abs=0.05)
    small = summary["details"]["small_disturbance_peak_tilt_deg"]
    # the peaks' ratio does not shrink with the disturbance: the two laws differ linearly
    assert small["linear"] / small["nonlinear"] == pytest.approx(1.2, abs=0.03)
    assert summary["details"]["small_disturbance_relative_difference"] > 0.5
    assert summary["verdicts"] == {"agrees": 1, "differs": 3, "not comparable": 0}


def test_threshold_sweep(tmp_path):
    outcome, summary, _ = _run_and_write("bobrow-9.4-threshold-sweep", tmp_path)
    d = summary["details"]
    crit = d["critical_torque_Nm"]  # the torque from which the Cubli falls
    assert crit["linear, thesis gains"] == pytest.approx(0.671, abs=0.005)
    assert crit["nonlinear, thesis gains"] == pytest.approx(0.882, abs=0.005)
    assert crit["linear, exact gains"] == pytest.approx(0.304, abs=0.005)
    assert crit["nonlinear, exact gains"] == pytest.approx(0.495, abs=0.005)
    assert all(w < 0.002 for w in d["bracket_width_Nm"].values()) and all(d["monotone_grid"].values())
    for label, failing in d["failing_run"].items():
        assert failing["fell"] and failing["fall_time_s"] < ch9.RECOVERY_TIME_S / 2, label  # falls early
        if crit[label] > ch9.TORQUE_LIMIT_NM:  # beyond the limit the motors are clipped
            assert failing["max_applied_torque_Nm"] == pytest.approx(ch9.TORQUE_LIMIT_NM), label
    verdicts = [c["verdict"] for c in summary["claims"]]
    assert verdicts == ["differs", "differs", "agrees"]  # 0.2 N m is below both controllers' falls


def test_the_fleets_recoveries_are_the_single_runs():
    """The threshold sweep runs on the fleet engine; its per-run record (peak and final tilt, fall time, settling,
    torques, wheel speeds) equals recovery() of the single runs, a recovering and a falling one: the states bit for
    bit, the times to rounding (the fleet counts ticks, the single path accumulates MuJoCo's time)."""
    cases = [(ch9.THESIS_GAINS, 0.3), (ch9.EXACT_GAINS, 0.6)]
    together = ch9.fleet_recoveries("linear", cases)
    for (gains, torque), record in zip(cases, together):
        single = ch9.recovery(ch9.motor_disturbance_run("linear", gains, torque))
        assert record.keys() == single.keys()
        for key, value in single.items():
            if key.endswith("_s") and value is not None:
                assert record[key] == pytest.approx(value, abs=1e-9), key
            else:
                assert record[key] == value, key
    assert [r["recovered"] for r in together] == [True, False]
