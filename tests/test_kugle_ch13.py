"""Chapter 13 of issue 4 (item 5): the sliding-mode balance controller against the balance LQR of App. P, on the
``thesis`` MuJoCo Kugle, both built from the NOMINAL parameters (models/kugle.toml) and run at 200 Hz behind the
1.6 N m limit. SMC: aggressive gains (10.1), surface (8.20), as in §13 ("compared to the sliding mode controller
using the aggressive gains and the quaternion derivative sliding surface"). LQR: (P.33) weights, gain computed in
code (tests/test_kugle_lqr.py compares it with (P.34)), tau = tau_ss - K x_e.

What §13.1 does, and the set-up here:

* the §10.4 sine (roll, 3 deg, 0.5 Hz, omega_ref its derivative) "with the same references and initial
  conditions" as Fig. 10.5. The thesis's Fig. 13.1 shows a pitch overshoot and a yaw lag of the SMC "as described
  in Section 10.3", which a roll-only reference from upright cannot produce (pitch and yaw then stay at 0 by
  symmetry, < 1e-4 deg here), so the sine runs start from §10.3's (roll, pitch, yaw) = (10, -10, 10) deg at rest;
* the chirp (roll, 2 deg, f0 = 0.5 Hz, k = 0.05 Hz/s, f(t) = f0 + k t, phase 2 pi (f0 t + k t^2 / 2), digest
  §10 item 13), here from upright;
* the changed plant of §10.3 / §13.1.1 (M_b + 2 kg, J_bx, J_by, J_bz x 2) under both nominal controllers: from
  (10, -10, 10) and from (2, -2, 2), then the sine on it.

Measured (no friction anywhere; the thesis's plant had 0.001):

================================================  ==========================  ===========================
                                                  SMC                         LQR
================================================  ==========================  ===========================
sine, nominal, from (10,-10,10): peak roll error  0.1558 deg                  0.2388 deg (1.53 x SMC)
  (2-8 s; from upright: same to 2e-3)
  pitch overshoot past 0 (from -10 deg)           +2.24 deg                   +0.06 deg
  peak |yaw| / |yaw| still left at t = 2 s        91.2 deg / 12.9 deg          96.0 deg / 0.06 deg
  rms torque 2-8 s (late peak)                    0.313 N m (0.64)            0.320 N m (0.64)
chirp, nominal, from upright: first saturation    17.0 s (f = 1.35 Hz)        15.5 s (f = 1.28 Hz)
  (after 2 s); roll error first > 1 deg           21.6 s                      16.8 s
changed plant, from (10,-10,10), sine reference   tracks, 0.3240 deg          diverges (30 deg at 2.29 s)
changed plant, from (2,-2,2), sine: roll error    0.3266 deg (2.10 x nominal)  0.5178 deg (2.16 x nominal)
  rms torque 2-8 s                                0.463 N m                   0.488 N m
zero reference, largest start (a,-a,a) the LQR    -                           9.88-9.94 deg nominal,
  brings within 0.1 deg in 4 s                                                8.69-8.75 deg changed
================================================  ==========================  ===========================

Against the thesis:

* reproduced: the LQR's initial pitch and yaw response is better than the SMC's (the SMC overshoots pitch by
  2.2 deg and still has 12.9 deg of yaw error at 2 s; the LQR 0.06 deg and 0.06 deg); after the transient both
  track the sine and the SMC's roll error is smaller; on the changed plant the LQR cannot stabilize from
  (10, -10, 10) but can from (2, -2, 2), while the SMC does both; on the changed plant both errors grow by the same
  factor (2.10 x and 2.16 x, "increase proportionally"); the chirp saturates the torque near the end of the
  bandwidth for both, the LQR first; torque use in tracking is within 5 % between the two.
* not reproduced as printed: the SMC's roll error is 1.53 x smaller (nominal) and 1.59 x (changed plant), not
  "about twice" (Fig. 13.2). The chirp saturates at 15.5 s / 1.28 Hz (LQR) and 17.0 s / 1.35 Hz (SMC), earlier
  than the thesis's 20 s / 1.5 Hz (our chirp starts upright and frictionless; the thesis's start is not stated).
* the (10, -10, 10) start is marginal for the LQR even on the NOMINAL plant: with the sine reference it recovers,
  with the zero reference of §10.3 it diverges (the stable region ends at 9.9 deg); on the changed plant it ends at
  8.7 deg. So "cannot stabilize the changed plant from 10 deg, can from 2 deg" holds, but 2 deg is far inside the
  limit, and the LQR's margin at 10 deg on the nominal plant is ~1 %, not the robustness gap the chapter implies.

The scenarios (references, start states, the changed plant, the controllers, the measurements) are set up in
cubli_mj/robots/kugle/experiments.py and shared with the experiments kugle-ch13-sine, kugle-ch13-chirp and
kugle-ch13-changed-plant.
"""

from __future__ import annotations

import numpy as np
import pytest

from cubli_mj.robots import get_robot
from cubli_mj.robots.kugle.experiments import (
    CHIRP_DURATION,
    SINE_DURATION,
    SMALL_START_DEG,
    START_DEG,
    TRANSIENT,
    rms_torque,
    roll_error,
    scenario,
    stabilizes,
)

ROBOT = get_robot("kugle")


@pytest.fixture(scope="module")
def nominal():
    return ROBOT.load_params()


@pytest.fixture(scope="module")
def sine_runs():
    """{(plant, start_deg, controller): experiments.ScenarioRun} for the sine runs of §13.1 / §13.1.1 (the
    scenarios live in cubli_mj/robots/kugle/experiments.py, shared with the experiments)."""
    return {(plant, start, name): scenario(name, "sine", start, SINE_DURATION, plant)
            for plant, start in (("nominal", START_DEG), ("changed", START_DEG), ("changed", SMALL_START_DEG))
            for name in ("smc", "lqr")}


@pytest.fixture(scope="module")
def chirp_runs():
    return {name: scenario(name, "chirp", 0.0, CHIRP_DURATION) for name in ("smc", "lqr")}


# --- §13.1: nominal plant, the sine from (10, -10, 10) ---------------------------------------------------------


def test_both_track_the_sine_on_the_nominal_plant_and_the_smc_roll_error_is_smaller(nominal, sine_runs):
    """Peak roll error after 2 s: SMC 0.1558 deg, LQR 0.2388 deg: the SMC is better by 1.53 x, not the "about
    twice" of Fig. 13.2. Torque use in tracking about equal (rms 0.313 vs 0.320 N m), both unsaturated."""
    limit = nominal.motor.torque_limit
    smc, lqr = sine_runs["nominal", START_DEG, "smc"], sine_runs["nominal", START_DEG, "lqr"]
    ts, tl = smc.traj, lqr.traj
    assert not ts.diverged and not tl.diverged
    e_smc, e_lqr = roll_error(smc), roll_error(lqr)
    assert e_smc == pytest.approx(0.1558, abs=3e-3)
    assert e_lqr == pytest.approx(0.2388, abs=5e-3)
    assert 1.4 < e_lqr / e_smc < 1.7          # smaller with the SMC, but not 2 x
    for traj in (ts, tl):
        assert np.abs(traj.ctrl).max() <= limit + 1e-12
        assert np.abs(traj.ctrl[traj.t >= TRANSIENT]).max() < 0.7   # 0.64 N m for both
    assert rms_torque(lqr) == pytest.approx(rms_torque(smc), rel=0.05)
    assert rms_torque(smc) == pytest.approx(0.313, abs=0.01)


def test_the_lqr_initial_pitch_and_yaw_response_is_better(sine_runs):
    """§13.1: "slightly better on pitch and yaw". The SMC overshoots pitch past 0 by 2.24 deg (LQR 0.06) and lags
    on yaw: 12.9 deg of yaw error left at 2 s (LQR 0.06 deg). (Both peak near 90 deg of yaw: SMC 91.2, LQR 96.0.)"""
    smc, lqr = sine_runs["nominal", START_DEG, "smc"], sine_runs["nominal", START_DEG, "lqr"]
    (ts, rs), (tl, rl) = (smc.traj, smc.rpy), (lqr.traj, lqr.rpy)
    assert rs[:, 1].max() == pytest.approx(2.24, abs=0.2)
    assert rl[:, 1].max() < 0.2
    yaw_left_smc = np.abs(rs[ts.t >= TRANSIENT, 2]).max()
    yaw_left_lqr = np.abs(rl[tl.t >= TRANSIENT, 2]).max()
    assert yaw_left_smc == pytest.approx(12.9, abs=1.0)
    assert yaw_left_lqr < 0.2
    assert 85.0 < np.abs(rs[:, 2]).max() < 100.0 and 85.0 < np.abs(rl[:, 2]).max() < 105.0
    # the start leaves nothing behind after the transient: pitch and yaw < 0.02 deg (LQR) from 6 s on; from
    # upright the roll-only sine keeps them < 1e-3 deg (tests/test_kugle_scenarios.py), hence the tilted start
    assert np.abs(rl[tl.t >= 6.0, 1:]).max() < 0.02 and np.abs(rs[ts.t >= 6.0, 1]).max() < 0.2


# --- §13.1: the chirp --------------------------------------------------------------------------------------------


def test_chirp_overshoot_grows_until_the_torque_saturates(nominal, chirp_runs):
    """Both track the ±2 deg chirp with a growing roll amplitude until the torque saturates: first saturation
    after the start-up at 17.0 s (1.35 Hz) for the SMC and 15.5 s (1.28 Hz) for the LQR; the thesis has 20 s /
    1.5 Hz for both (Fig. 13.3, §10.5)."""
    limit = nominal.motor.torque_limit
    first_sat = {}
    for name, run in chirp_runs.items():
        traj, rpy = run.traj, run.rpy
        assert not traj.diverged, traj.divergence_reason
        sat = (np.abs(traj.ctrl).max(axis=1) >= limit - 1e-9) & (traj.t > TRANSIENT)
        first_sat[name] = traj.t[sat][0]
        # overshoot grows with frequency before saturation: roll peak in 2-4 s < in 12-14 s
        early = np.abs(rpy[(traj.t >= 2.0) & (traj.t < 4.0), 0]).max()
        late = np.abs(rpy[(traj.t >= 12.0) & (traj.t < 14.0), 0]).max()
        assert early < late
        assert roll_error(run) > 1.0   # tracking is lost near the end
    assert first_sat["smc"] == pytest.approx(17.0, abs=0.5)
    assert first_sat["lqr"] == pytest.approx(15.5, abs=0.5)
    assert first_sat["lqr"] < first_sat["smc"] < 20.0


# --- §13.1.1: the changed plant under the nominal controllers ---------------------------------------------------


def test_on_the_changed_plant_the_lqr_fails_from_10_deg_and_the_smc_does_not(sine_runs):
    """Sine reference from (10, -10, 10) on M_b + 2 kg, J_b x 2: the LQR falls (30 deg at 2.29 s), the SMC tracks
    (0.3240 deg peak roll error after 2 s)."""
    smc, lqr = sine_runs["changed", START_DEG, "smc"], sine_runs["changed", START_DEG, "lqr"]
    assert lqr.traj.diverged and 1.5 < lqr.t[-1] < 3.0
    assert not smc.traj.diverged
    assert roll_error(smc) == pytest.approx(0.324, abs=0.01)


def test_on_the_changed_plant_both_track_from_2_deg_with_proportionally_larger_errors(nominal, sine_runs):
    """From (2, -2, 2) both stabilize the changed plant and track the sine: SMC 0.3266 deg (2.10 x its nominal
    error), LQR 0.5178 deg (2.16 x): "the tracking error seems to increase proportionally for both"."""
    smc, lqr = sine_runs["changed", SMALL_START_DEG, "smc"], sine_runs["changed", SMALL_START_DEG, "lqr"]
    tl = lqr.traj
    assert not smc.traj.diverged and not tl.diverged
    e_smc, e_lqr = roll_error(smc), roll_error(lqr)
    assert e_smc == pytest.approx(0.3266, abs=5e-3)
    assert e_lqr == pytest.approx(0.5178, abs=1e-2)
    f_smc = e_smc / roll_error(sine_runs["nominal", START_DEG, "smc"])
    f_lqr = e_lqr / roll_error(sine_runs["nominal", START_DEG, "lqr"])
    assert f_smc == pytest.approx(2.10, abs=0.05) and f_lqr == pytest.approx(2.16, abs=0.05)
    assert f_lqr == pytest.approx(f_smc, rel=0.05)
    assert rms_torque(smc) == pytest.approx(0.463, abs=0.015) and rms_torque(lqr) == pytest.approx(0.488, abs=0.015)
    assert np.abs(tl.ctrl[tl.t >= TRANSIENT]).max() < nominal.motor.torque_limit


def test_the_lqr_region_of_attraction_ends_just_below_10_deg_nominal_and_8_7_changed(nominal):
    """Zero reference (§10.3) from (a, -a, a): the nominal LQR recovers from 9.8 deg but not from 10 deg (edge
    9.88-9.94 deg), on the changed plant from 8.6 deg but not 8.8 deg (edge 8.69-8.75 deg). The SMC recovers from
    10 deg on both (tests/test_kugle_mujoco.py, tests/test_kugle_scenarios.py)."""
    assert stabilizes("lqr", "nominal", 9.8)
    assert not stabilizes("lqr", "nominal", START_DEG)
    assert stabilizes("lqr", "changed", 8.6)
    assert not stabilizes("lqr", "changed", 8.8)
    assert stabilizes("smc", "changed", START_DEG)
