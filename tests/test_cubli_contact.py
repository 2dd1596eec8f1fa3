"""The Cubli on a floor (robot cubli-contact, issue 14 item 1): the model is the pivot model's cube as a free body
with its own edge as the collision box, its contact settings are validated, it rests on its vertex with the weight
on the floor, and balancing from 10 deg under the nonlinear law it does what the ideal pivot does (the convergence
criterion), which MuJoCo's default contact does not."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import cubli_mj
from cubli_mj.params import ParamError
from cubli_mj.robots import get_robot
from cubli_mj.robots.cubli import builder as pivot_builder
from cubli_mj.robots.cubli import conventions as pivot_conventions
from cubli_mj.robots.cubli_contact import builder, conventions, crosscheck, plant


@pytest.fixture(scope="module")
def params():
    return plant.load()


@pytest.fixture(scope="module")
def pivot_run():
    return crosscheck.pivot_reference()


def test_the_model_is_the_pivot_models_cube_on_a_free_joint(params):
    m = builder.compile_model(params)
    pivot = pivot_builder.compile_model(cubli_mj.load_params("cubli"))
    assert [m.joint(j).name for j in range(m.njnt)] == ["free", "wheel_1", "wheel_2", "wheel_3"]
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and (m.nq, m.nv, m.nu) == (10, 9, 3)
    assert tuple(map(len, get_robot("cubli-contact").labels(params))) == (m.nq, m.nv, m.nu)
    # the same bodies, masses, inertias and wheel joints as the pivot model
    assert np.array_equal(m.body_mass, pivot.body_mass) and np.array_equal(m.body_inertia, pivot.body_inertia)
    assert np.array_equal(m.body_ipos, pivot.body_ipos) and np.array_equal(m.dof_damping[6:], pivot.dof_damping[3:])
    # the collision box is the structure's cube: edge l = [structure] side_length, vertex O at the body origin
    box = m.geom("structure")
    l = params.structure.side_length
    assert np.allclose(box.size, l / 2, rtol=0, atol=1e-15) and np.allclose(box.pos, l / 2, rtol=0, atol=1e-15)
    assert m.npair == 1 and m.pair_dim[0] == 3 and m.pair_friction[0, 0] == params.contact.floor_friction
    assert tuple(m.pair_solref[0]) == (params.contact.solref_timeconst, params.contact.solref_dampratio)


@pytest.mark.parametrize("override, message", [
    ("contact.solref_timeconst=0.0015", "below two timesteps"),
    ("contact.solimp_d=1.0", "must be < 1"),
    ("contact.solver_iterations=2.5", "whole number"),
    ("contact.cone=round", "one of 'elliptic', 'pyramidal'"),
])
def test_bad_contact_settings_are_refused(override, message):
    with pytest.raises(ParamError, match=message):
        plant.load(overrides=[override])


def test_the_pivot_model_loads_the_same_file_and_ignores_the_contact_section():
    a = cubli_mj.load_params("cubli")
    b = cubli_mj.load_params("cubli", overrides=["contact.floor_friction=0.1"])
    assert pivot_builder.to_xml(a) == pivot_builder.to_xml(b)


def test_rest_on_the_vertex_carries_the_weight(params):
    check = crosscheck.check_rest_on_vertex(params)
    assert check.passed, check
    assert check.details["contacts"] == 1 and 0 < check.details["penetration_m"] < 1e-6


def test_a_tilted_start_rests_on_the_floor_without_a_drop(params):
    """The start's vertex height makes its vertical acceleration zero (the load of a tilted cube at rest is less
    than its weight: its centre of mass starts to fall)."""
    spec = get_robot("cubli-contact")
    qpos, qvel = spec.initial_state(params, 10.0, np.random.default_rng(0))
    m = spec.contact_model(params)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(m, d)
    assert abs(d.qacc[2]) < 1e-9 and d.ncon == 1 and -1e-6 < qpos[2] < 0
    assert math.degrees(conventions.tilt_of(qpos)) == pytest.approx(10.0)
    assert np.array_equal(conventions.pivot_qpos(qpos), pivot_conventions.initial_state(10.0)[0])


def test_balancing_on_the_vertex_converges_to_the_pivot_model(pivot_run):
    """Issue 14's criterion at the shipped settings: tilt within 0.05 deg of the pivot model over 5 s from 10 deg,
    vertex slip below 0.1 mm; MuJoCo's default contact (solref 0.02 s, impedance 0.9, pyramidal) slips 0.16 mm."""
    shipped = crosscheck.study_row("shipped", reference=pivot_run)
    assert shipped.converged, shipped
    assert shipped.tilt_difference_deg < 1e-3 and shipped.vertex_slip_m < 5e-6  # the study's 1.6e-4 deg, 0.9 um
    default = crosscheck.study_row(*crosscheck.STUDY[0], reference=pivot_run)
    assert not default.converged and default.vertex_slip_m > crosscheck.SLIP_TOLERANCE_M
    assert default.tilt_difference_deg > 20 * shipped.tilt_difference_deg


def test_the_estimator_runs_on_the_contact_model():
    """The complementary filter reads the pivot part of the state: on the floor the cube balances on its estimate
    (the estimate's vertex position is zero: not measured)."""
    run = cubli_mj.make("cubli-contact", estimator="complementary").run(3.0)
    assert not run.summary["diverged"] and run.summary["final_tilt_deg"] < 1.0
    assert run.summary["max_vertex_slip_m"] < 1e-4


def test_pushes_and_turns_act_on_the_free_cube(params):
    spec = get_robot("cubli-contact")
    qpos, _ = spec.initial_state(params, 5.0, np.random.default_rng(0))
    turn = np.array([math.cos(0.3), 0.0, 0.0, math.sin(0.3)])  # 0.6 rad about the vertical
    turned = spec.turn_about_vertical(qpos, turn)
    assert np.array_equal(turned[:3], qpos[:3]) and spec.tilt_rad(turned) == pytest.approx(spec.tilt_rad(qpos))


@pytest.mark.slow
def test_the_convergence_study():
    """The study of docs/cubli-contact.md (about 30 s): along the ladder of stiffer contacts and shorter steps the
    tilt difference and the slip fall, and every setting from solref 0.01 s on meets the criterion."""
    rows = crosscheck.convergence_study()
    by = {r.label: r for r in rows}
    ladder = [by[label] for label, _ in crosscheck.STUDY[1:5]]
    diffs, slips = [r.tilt_difference_deg for r in ladder], [r.vertex_slip_m for r in ladder]
    assert diffs == sorted(diffs, reverse=True) and slips == sorted(slips, reverse=True)
    assert all(r.converged for r in rows[2:])
    assert not rows[0].converged
