"""Bobrow §4.5's validation simulations as experiments (cubli_mj/robots/cubli/experiments/validation.py)."""

import json
import math
import re

import numpy as np
import pytest

from cubli_mj import experiments as ex
from cubli_mj.robots.cubli import conventions
from cubli_mj.robots.cubli.experiments import validation
from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.robots.cubli.robot import ROBOT

NAMES = ("bobrow-4.5-invariants", "bobrow-4.5-static-equilibria", "bobrow-4.5-dynamic-equilibria",
         "bobrow-4.5-poinsot")
_CACHE = {}


def outcome(name):
    """Each experiment runs once per test session (about 20 s for the four)."""
    if name not in _CACHE:
        _CACHE[name] = next(e for e in validation.EXPERIMENTS if e.name == name).run()
    return _CACHE[name]


def plant(overrides=validation.FREE):
    return CubliPlant.from_params(ROBOT.load_params(None, overrides), friction=False)


def claim(out, start):
    found = [c for c in out.claims if c.claim.startswith(start)]
    assert len(found) == 1, start
    return found[0]


def test_the_four_groups_are_registered_and_cover_figs_22_to_36():
    assert [e.name for e in validation.EXPERIMENTS] == list(NAMES)
    for name in NAMES:
        assert ex.get_experiment(name).robot == "cubli"
    covered = set()
    for e in validation.EXPERIMENTS:
        for first, last, other in re.findall(r"Figs?\. (\d+)(?:-(\d+)| and (\d+))?", e.run.__doc__):
            covered |= set(range(int(first), int(last or first) + 1)) | ({int(other)} if other else set())
    assert set(range(22, 37)) <= covered


@pytest.mark.parametrize("name", NAMES)
def test_each_writes_its_artefacts(tmp_path, name):
    experiment = next(e for e in validation.EXPERIMENTS if e.name == name)
    out = outcome(name)
    written = ex.write(experiment, out, tmp_path, 1.0)
    assert written[-2:] == ["run.rrd", "summary.json"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["experiment"] == name and sum(summary["verdicts"].values()) == len(out.claims)
    for stem in out.figures:
        assert (tmp_path / f"{stem}.png").stat().st_size > 10_000
    assert (tmp_path / "run.rrd").stat().st_size > 0
    assert len({r.label for r in out.runs}) == len(out.runs)


def test_invariants_energy_momentum_and_the_pendulum_period():
    out = outcome("bobrow-4.5-invariants")
    d = out.details
    # the kinetic energy peaks where the centre of mass hangs straight down: m g |r_c| (cos(pi - phi_u) + 1) below
    # q = identity, where r_c makes the angle pi - phi_u with the hanging direction
    drop = plant().gravity_stiffness * (1 + math.cos(conventions.PHI_UP))
    assert d["energy_drift_J"] < 1e-8 and d["max_kinetic_energy_J"] == pytest.approx(drop, rel=1e-4)
    assert d["period_s"] == pytest.approx(d["pendulum_period_s"], rel=1e-5)
    assert d["pendulum_period_s"] == pytest.approx(1.08009, abs=1e-4)
    assert d["H_z_drift_Nms"] < 1e-10 and d["H_zp_drift_Nms"] < 1e-12
    assert max(d["wheels_on_structure_drifts_Nms"]) < 1e-10
    assert ex.verdict_counts(out.claims) == {ex.AGREES: 5, ex.DIFFERS: 0, ex.NOT_COMPARABLE: 1}
    assert set(out.figures) == {"fig22", "fig23", "fig24"}


def test_static_equilibria_hold_and_q_u_leaves_at_the_open_loop_pole():
    out = outcome("bobrow-4.5-static-equilibria")
    d = out.details
    assert d["q_s_drift_rad"] < 1e-14 and d["q_u_drift_2s_rad"] < 1e-12
    p = plant()
    assert d["open_loop_pole_rad_s"] == pytest.approx(math.sqrt(p.gravity_stiffness / p.I_tilt), rel=1e-12)
    assert d["q_u_growth_rate_per_s"] == pytest.approx(d["open_loop_pole_rad_s"], rel=1e-3)
    assert d["open_loop_pole_rad_s"] * math.sqrt(2) == pytest.approx(11.69, abs=5e-3)  # the thesis's (5.7), E1
    # rounding (~1e-16 rad) grows at the pole: 1 deg after about ln(0.0175 / 1e-16) / 8.27 = 4.5 s or later
    assert 4.0 < d["q_u_time_to_1_deg_s"] < 9.0 and d["q_u_drift_rad"] > math.radians(1.0)
    # Simulation 4 over its whole 10 s differs (the drift passes 1 deg), everything else agrees
    assert [c.verdict for c in out.claims] == [ex.AGREES, ex.AGREES, ex.DIFFERS, ex.AGREES]
    assert set(out.figures) == {"fig25", "fig26", "fig27", "fig28"}


def test_dynamic_equilibria_numbers_against_the_thesis():
    out = outcome("bobrow-4.5-dynamic-equilibria")
    d = out.details
    assert d["spin_rate_sim5_rad_s"] == pytest.approx(2 * math.pi, abs=1e-9)
    assert d["nutation_sim5_rad"] < 1e-10
    # Simulation 6 against the symmetric top (4.141) integrated on its own, from the same start
    p = plant()
    t = np.linspace(0.0, 5.0, 5001)
    top = validation.top_equations(p.I_tilt, p.I_spin, p.gravity_stiffness,
                                   [0.0, validation.NUTATION, 0.0, 0.0, 0.0, validation.SPIN_6], t)
    lo, hi = d["nutation_range_sim6_deg"]
    assert lo == pytest.approx(10.0, abs=1e-6) and hi == pytest.approx(math.degrees(top[:, 1].max()), abs=1e-3)
    assert d["phi_rate_sim6_rad_s"] < 20 * math.pi
    assert d["psi_rate_sim6_rad_s"] == pytest.approx(np.polyfit(t, top[:, 0], 1)[0], rel=1e-4)
    assert d["sim7_max_angle_error_rad"] < 1e-4 and d["sim7_printed_third_equation_error_rad"] > 1.0
    # E3/E4: (4.145) with the corrected moments, and the thesis's omega_c(0) off steady precession
    assert d["psi_dot_4_145_rad_s"] == pytest.approx([4.575, 21.323], abs=1e-3)
    assert d["psi_dot_wheels_locked_rad_s"] == pytest.approx([4.355, 22.403], abs=1e-3)
    assert np.allclose(d["omega_from_thesis_psi1"], [38.47, 38.47, 39.40], atol=0.005)
    ranges = d["nutation_range_sim8_deg"]
    assert ranges["simulation 8 (psi_1 of (4.145))"] < 1e-4
    assert ranges["simulation 8b (psi_2 of (4.145))"] < 1e-3
    assert d["precession_rates_sim8_rad_s"]["simulation 8b (psi_2 of (4.145))"] == pytest.approx(21.323, abs=1e-3)
    # the thesis's omega_c(0) in Euler rates at q_ne: omega = psi' Z + theta' N + phi' e3 (Z the vertical, e3 the
    # diagonal, N = Z x e3 the line of nodes, all in the body frame); the top (4.141) from there gives the range
    from cubli_mj import quaternion as quat

    w = np.array(validation.THESIS_PRECESSION_OMEGA)
    e3 = conventions.DIAGONAL
    Z = quat.to_matrix(conventions.q_tilted(validation.NUTATION)).T @ np.array([0.0, 0.0, 1.0])
    Z_perp = Z - (Z @ e3) * e3
    N = np.cross(Z, e3) / np.linalg.norm(np.cross(Z, e3))
    dpsi = float(w @ Z_perp) / float(Z_perp @ Z_perp)
    t3 = np.linspace(0.0, 3.0, 3001)
    off = validation.top_equations(p.I_tilt, p.I_spin, p.gravity_stiffness, [0.0, validation.NUTATION, 0.0, dpsi,
                                   float(w @ N), float(w @ e3) - dpsi * float(Z @ e3)], t3)
    assert ranges["simulation 8, thesis omega_c(0)"] == pytest.approx(math.degrees(np.ptp(off[:, 1])), rel=1e-3)
    differs = [c.claim for c in out.claims if c.verdict == ex.DIFFERS]
    assert len(differs) == 4
    assert claim(out, "(4.142): I = I_xx - I_xy").measured == pytest.approx(3.7675e-3, rel=1e-4)
    assert claim(out, "§4.5.2.2: steady precession needs psi_1").verdict == ex.DIFFERS
    assert set(out.figures) == {f"fig{k}" for k in range(29, 36)}


def test_poinsot_polhodes_stay_on_the_sphere_and_the_ellipsoid():
    out = outcome("bobrow-4.5-poinsot")
    d = out.details
    assert d["max_relative_sphere_deviation"] < 1e-9 and d["max_relative_energy_deviation"] < 1e-9
    assert d["max_H3_drift_Nms"] < 1e-12 and d["max_wheel_absolute_spin_rad_s"] < 1e-10
    h, w = d["H_space_semi_axes_Nms"], d["omega_space_semi_axes_rad_s"]
    assert h[2] < h[0] and w[2] > w[0]  # oblate in H-space, prolate in omega-space
    assert claim(out, "Fig. 36b").verdict == ex.DIFFERS
    assert len(out.runs) == 2 * len(validation.POINSOT_POLAR_DEG)
    assert set(out.figures) == {"fig36", "fig36-polhode"}
