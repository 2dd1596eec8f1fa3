"""The Cubli on a floor's jump-up (issue 14 items 4-6): the brakes' parameters and torque law, the closed-form wheel
speeds and their finite-brake correction, the contact model's smallest rising speeds by bisection, the jump-up run
(state machine, brakes recorded, contact forces in the plots and the rerun log), and the floor cross-checks."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import rerun as rr

import cubli_mj
from cubli_mj.cli import main
from cubli_mj.controllers.cubli.jump import PHASES, UprightNearest
from cubli_mj.mujoco_runs import contacts_along
from cubli_mj.params import ParamError
from cubli_mj.robots.cubli import conventions as pivot_conventions
from cubli_mj.robots.cubli.plant import CubliPlant
from cubli_mj.robots.cubli_contact import analytic, crosscheck
from cubli_mj.robots.cubli_contact import plant as contact_plant
from cubli_mj.robots.cubli_contact.plant import BrakeSettings


@pytest.fixture(scope="module")
def params():
    return contact_plant.load()


@pytest.fixture(scope="module")
def rises(params):
    plant = CubliPlant.from_params(params, friction=False)
    return analytic.Rise.face_to_edge(plant), analytic.Rise.edge_to_corner(plant)


@pytest.fixture(scope="module")
def jump():
    """The jump-up from its face for 4 s, and its simulation."""
    sim = cubli_mj.make("cubli-contact", controller="jump-up")
    return sim, sim.run(4.0)


def test_brake_parameters_are_validated(params):
    brake = BrakeSettings.from_params(params)
    assert (brake.max_torque, brake.engagement_time, brake.stick_time_constant) == (10.0, 0.002, 0.002)
    assert brake.slip_rate == pytest.approx(10.0 * 0.002 / 1.25e-4)  # T_b tau_s / I_w = 160 rad/s
    for override, words in (("brake.max_torque=-1", "brake.max_torque"), ("brake.max_torque=0", "> 0"),
                            ("brake.engagement_time=-0.001", ">= 0"), ("brake.stick_time_constant=0.001", "two "
                                                                                                          "timesteps"),
                            ("brake.lock=1", "unknown key")):
        with pytest.raises(ParamError) as info:
            cubli_mj.make("cubli-contact", overrides=(override,))
        message = str(info.value)
        assert words in message and "\n" not in message, message
    # the pivot model reads the same file and ignores the section's meaning, but not its keys' validity
    assert cubli_mj.make("cubli", overrides=("brake.max_torque=5",)).params.brake.max_torque == 5.0


def test_brake_torque_law(params):
    brake = BrakeSettings.from_params(params)
    assert brake.torque(1.0, 500.0) == -10.0 and brake.torque(1.0, -500.0) == 10.0  # Coulomb above the slip rate
    assert brake.torque(1.0, 80.0) == pytest.approx(-5.0) and brake.torque(0.0, 500.0) == 0.0  # linear below it
    assert brake.torque(0.5, 500.0) == -5.0  # scaled by the engagement
    assert brake.engagement(0.0, 1.0, 0.001) == pytest.approx(0.5) and brake.engagement(0.0, 1.0, 0.01) == 1.0
    assert brake.engagement(1.0, 0.0, 0.0005) == pytest.approx(0.75) and brake.engagement(0.6, 0.0, 1.0) == 0.0


def test_closed_form_speeds(rises, params):
    face, corner = rises
    plant = CubliPlant.from_params(params, friction=False)
    c = plant.m_bar * plant.l / (2.0 * plant.m_c)  # the centre of mass at c (1, 1, 1) from O
    # by hand: Delta h = c (sqrt 2 - 1) about the edge, c (sqrt 3 - sqrt 2) about the vertex
    assert face.height_gain == pytest.approx(c * (math.sqrt(2) - 1), rel=1e-12)
    assert corner.height_gain == pytest.approx(c * (math.sqrt(3) - math.sqrt(2)), rel=1e-12)
    I_face, I_corner = plant.I_bar_xx + plant.I_w, plant.I_bar_xx - plant.I_bar_xy + plant.I_w
    w_face = math.sqrt(2 * plant.m_c * plant.g * face.height_gain * I_face) / plant.I_w
    w_corner = math.sqrt(2 * plant.m_c * plant.g * corner.height_gain * I_corner) / (math.sqrt(2) * plant.I_w)
    assert face.closed_form_speed == pytest.approx(w_face, rel=1e-12) == pytest.approx(524.55, abs=0.01)
    assert corner.closed_form_speed == pytest.approx(w_corner, rel=1e-12) == pytest.approx(371.44, abs=0.01)
    assert face.gravity_torque_at_start == pytest.approx(plant.m_c * plant.g * c, rel=1e-12)  # 0.515 N m
    for rise in rises:  # the inertia that needs a given speed inverts the closed form
        assert rise.wheel_inertia_for(rise.closed_form_speed) == pytest.approx(plant.I_w, rel=1e-12)
        assert rise.wheel_inertia_for(params.motor.no_load_speed) < plant.I_w  # Bobrow's wheel is heavy enough


def test_the_closed_form_is_the_impulsive_brake_limit(rises):
    """The swing with a brake 50x stronger and 20x quicker (no ramp) rises at 1.01 omega* and not at 0.99."""
    fast = BrakeSettings(500.0, 0.0, 1e-4, 500.0 * 1e-4 / 1.25e-4)
    face = rises[0]
    w = face.closed_form_speed
    assert face.swing(1.01 * w, fast, dt=2e-5)[0] < 0.0
    assert face.swing(0.99 * w, fast, dt=2e-5)[0] > 0.0


def test_finite_brake_correction_and_the_analytic_swing(rises, params):
    """The [brake]'s 4.5 ms centroid costs G t_bar / I_w = 18.7 rad/s face to edge; the one-DOF swing's own bisection
    agrees with that first-order correction to 0.1 %."""
    brake = BrakeSettings.from_params(params)
    face = rises[0]
    corrected = face.finite_brake_speed(brake)
    assert corrected - face.closed_form_speed == pytest.approx(18.65, abs=0.05)
    swing = face.smallest_speed(brake, face.closed_form_speed, 1.1 * corrected, tol=0.05)
    assert swing == pytest.approx(corrected, rel=1e-3) and swing > face.closed_form_speed * 1.03


def test_contact_bisection_matches_the_corrected_closed_form(params):
    speeds = crosscheck.jump_speeds(params)
    checks = crosscheck.check_jump(params, speeds)
    assert len(checks) == 2 and all(c.passed for c in checks), [c.as_dict() for c in checks]
    face, corner = speeds["face to edge"], speeds["edge to corner"]
    assert face["contact_rad_s"] == pytest.approx(543.2, abs=0.2) and corner["contact_rad_s"] == pytest.approx(382.0,
                                                                                                                abs=0.2)
    # the pivot holds at mu = 1.5 (microns) and slides at the shipped 0.8 (the impulse needs mu >= cot theta_0)
    assert face["slide_held_m"] < 1e-5 and corner["slide_held_m"] < 1e-5
    assert corner["slide_mu_0.8_m"] > 1e-3


def test_floor_cross_checks(params):
    checks = [*crosscheck.check_free_fall(params), *crosscheck.check_rest_on_face(params),
              crosscheck.check_edge_swing_energy(params)]
    assert len(checks) == 5 and all(c.passed for c in checks), [c.as_dict() for c in checks]
    assert checks[0].details["contacts"] == 0  # the free fall touches nothing
    assert checks[2].details["contacts"] == 4  # the face rests on its four corners
    assert checks[4].details["phi_max_deg"] > 0.0  # the swing went over the top


def test_jump_up_rises_and_balances(jump, params):
    sim, run = jump
    controller = sim.controller.controller
    s = run.summary
    assert not s["diverged"] and s["final_tilt_deg"] < 0.5 and s["stance"] == "face"
    assert s["overrides"] == ["contact.stance=face", "simulation.divergence_tilt_deg=90"]
    assert controller.phase == PHASES[-1] and list(controller.phase_times) == list(PHASES)
    times = list(controller.phase_times.values())
    assert times == sorted(times) and times[1] < 0.4 and times[-1] < 2.5
    # braked at margin x the closed form's speeds, within the motor's no-load speed
    assert controller.edge_speed == pytest.approx(1.08 * 524.55, abs=0.02)
    assert controller.edge_speed < params.motor.no_load_speed
    assert controller.corner_speed == pytest.approx(1.08 * 371.44, abs=0.02)
    brakes = run["qfrc_applied"][:, 6:9]
    assert np.abs(brakes).max(axis=0) == pytest.approx([10.0, 10.0, 10.0])
    assert np.abs(run["qfrc_applied"][:, :6]).max() == 0.0  # only the wheels are braked
    panels = run.panels()
    assert {"brake torques [N m]", "floor contact force [N]", "phi about the edge [deg]"} <= set(panels)
    normal = panels["floor contact force [N]"]["normal"]
    assert normal[0] == pytest.approx(8.3357, rel=2e-3) and normal.max() > 50.0  # the weight, then the brakes' kicks


def test_the_vertex_reference_keeps_the_heading():
    reference = UprightNearest()
    q = pivot_conventions.q_tilted(math.radians(20.0))
    reference.set_from(q)
    r = np.array(reference(0.0)[0])
    assert pivot_conventions.tilt_of(r) == pytest.approx(0.0, abs=1e-12)
    # from a tilt of q_u about a horizontal axis, the nearest upright attitude is q_u itself
    np.testing.assert_allclose(r, pivot_conventions.q_upright(), atol=1e-12)


def test_jump_up_needs_its_stance_and_a_fast_enough_wheel(params):
    with pytest.raises(ParamError, match="cannot jump"):
        cubli_mj.make("cubli-contact", controller="jump-up", overrides=("wheel.inertia_axial=6e-5",))
    with pytest.raises(ParamError, match="jump_speed_margin"):
        cubli_mj.make("cubli-contact", controller="jump-up", overrides=("controller.jump_speed_margin=0.9",))
    with pytest.raises(ParamError, match="stance = face"):
        get = cubli_mj.robots.get_robot("cubli-contact")
        get.make_controller("jump-up", params)
    with pytest.raises(ParamError, match="allowed: 0"):
        cubli_mj.make("cubli-contact", controller="jump-up").run(1.0, tilt_deg=5.0)


def test_contacts_recomputed_along_a_run_carry_the_weight(jump):
    sim, run = jump
    tr = run.trajectory
    c = contacts_along(sim.model, tr.qpos[:3], tr.qvel[:3], tr.ctrl[:3], tr.qfrc_applied[:3])
    weight = sim.model.body_subtreemass[1] * 9.80665
    # lying on its face (its corners settle the uneven load in the first steps: 1.2e-3 of the weight, the rest check)
    assert c.normal[0] == pytest.approx(weight, rel=2e-3) and c.count[0] == 4
    np.testing.assert_allclose(np.array([f.sum(axis=0) for f in c.forces])[:, 2], c.normal)


def test_cli_jump_up_writes_brakes_and_contacts(tmp_path, jump):
    out = tmp_path / "jump"
    assert main(["simulate", "cubli-contact", "--controller", "jump-up", "--duration", "4", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controller"] == "jump-up" and not summary["diverged"] and summary["final_tilt_deg"] < 1.0
    # the run streamed to disk gets the whole run's maxima, as the same run in memory (3.3 mm: the corner's kick)
    for key in ("max_vertex_slip_m", "max_vertex_lift_m", "settling_time_s"):
        assert summary[key] == jump[1].summary[key], key
    assert summary["max_vertex_slip_m"] > 1e-3
    with np.load(out / "trajectory.npz") as npz:
        assert npz["qfrc_applied"].shape == (4001, 9) and np.abs(npz["qfrc_applied"][:, 8]).max() == 10.0
    chunks = {}
    for chunk in rr.chunk.RrdReader(out / "run.rrd").stream():
        chunks.setdefault(chunk.entity_path, []).append(chunk)
    points = [c.to_record_batch() for c in chunks["/world/contacts/points"] if not c.is_static]
    forces = [c.to_record_batch() for c in chunks["/world/contacts/forces"] if not c.is_static]
    assert sum(b.num_rows for b in points) > 100  # the scene's frames
    counts = [len(row) for b in points for row in b.column("Points3D:positions").to_pylist()]
    # the face's four corners, the edge's two, the vertex's one; none in the few frames where a brake's kick makes
    # the cube hop (by 10 um, for a few ms)
    assert max(counts) == 4 and sum(n > 0 for n in counts) > 0.95 * len(counts)
    assert sum(b.num_rows for b in forces) == sum(b.num_rows for b in points)
    assert (out / "plots.png").stat().st_size > 10_000


def test_a_fleet_refuses_a_braking_controller():
    """The brakes are Python at every RK4 stage; a fleet's threads need native code: a one-line refusal."""
    from cubli_mj.fleet import Fleet

    with pytest.raises(ParamError, match="single path") as info:
        Fleet("cubli-contact", 2, controller="jump-up", nthread=1)
    assert "\n" not in str(info.value)
