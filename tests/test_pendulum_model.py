"""The pendulum's generated MJCF and URDF against the lumped numbers of Bobrow & Pereira da Silva (footnote 3).

The joint-space inertia of the paper's model (1) is, with the ball joint's rates in the body frame and the wheel
rates relative to the body,

    M = [[J_bar + J_r 1, J_r 1], [J_r 1, J_r 1]],   J_bar = diag(J_x,O - J_r, J_x,O - J_r, J_z - J_r),

constant in every configuration. MuJoCo's must be that matrix, its mass and centre of mass the paper's, and the
URDF's links the MJCF's bodies.
"""

from __future__ import annotations

import io
import logging
import math

import mujoco
import numpy as np
import pytest
import yourdfpy
from link_properties import mujoco_frame, mujoco_mass_properties, quat_mat, urdf_frame, urdf_mass_properties

from cubli_mj import quaternion as quat
from cubli_mj.params import ParamError
from cubli_mj.robots.pendulum6dof import builder, plant, urdf

ROOT = "pendulum"

REL = 1e-12
BODIES = ("pendulum", "wheel_1", "wheel_2", "wheel_3")
WHEELS = BODIES[1:]

# Footnote 3 of the paper, typed in here so that a mistake in plant.py or the parameter file cannot hide.
PAPER_M = 0.9413  # m [kg]
PAPER_G = 9.81  # g [m/s^2]
PAPER_Z_G = 0.182  # z_G [m]
PAPER_J_X = 2.28e-2  # J_x = J_y [kg m^2], about the centre of mass (docs/errata.md P1)
PAPER_J_Z = 2.30e-3  # J_z [kg m^2]
PAPER_J_R = 2.54e-5  # J_r [kg m^2]


def rel_error(actual, expected) -> float:
    """Largest entry-wise error relative to the largest entry of ``expected``."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape
    return float(np.abs(actual - expected).max() / np.abs(expected).max())


def assert_close(actual, expected, rel=REL):
    err = rel_error(actual, expected)
    assert err <= rel, (err, actual, expected)


def assert_entrywise(actual, expected, rel=REL):
    """Each nonzero entry within ``rel`` of itself, each zero entry within ``rel`` of the largest entry."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape
    scale = np.where(expected != 0.0, np.abs(expected), np.abs(expected).max())
    err = np.abs(actual - expected) / scale
    assert err.max() <= rel, (err.max(), actual, expected)


@pytest.fixture(scope="module")
def params():
    return plant.load()


@pytest.fixture(scope="module")
def model(params):
    return builder.compile_model(params)


def at_keyframe(model) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("upright").id)
    mujoco.mj_forward(model, data)
    return data


def full_inertia(model, data) -> np.ndarray:
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M


def expected_inertia(J_xO: float, J_z: float, J_r: float) -> np.ndarray:
    J = np.diag([J_xO, J_xO, J_z])
    return np.block([[J, J_r * np.eye(3)], [J_r * np.eye(3), J_r * np.eye(3)]])


# --- mass, centre of mass, joint-space inertia -------------------------------------------------------------


def test_total_mass_and_centre_of_mass(params, model):
    data = at_keyframe(model)
    total = model.body_subtreemass[model.body("pendulum").id]
    assert total == pytest.approx(params.pendulum.mass, rel=REL)
    assert total == pytest.approx(PAPER_M, rel=REL)
    assert math.fsum(model.body_mass[1:]) == pytest.approx(PAPER_M, rel=REL)
    com = data.subtree_com[model.body("pendulum").id]
    assert_close(com, [0.0, 0.0, params.pendulum.com_height])
    assert_close(com, [0.0, 0.0, PAPER_Z_G])
    # the same from the bodies' masses and centres of mass in the world frame
    xcom = (model.body_mass[1:, None] * data.xipos[1:]).sum(axis=0) / total
    assert_close(xcom, [0.0, 0.0, PAPER_Z_G])


def test_ball_joint_inertia_is_the_papers(params, model):
    """The ball joint's block of M at upright = diag(J_x,O, J_x,O, J_z) about O."""
    M = full_inertia(model, at_keyframe(model))
    J_xO, J_z = plant.inertia_about_pivot(params), params.pendulum.inertia_axial
    assert_entrywise(M[:3, :3], np.diag([J_xO, J_xO, J_z]))


def test_ball_joint_inertia_against_the_printed_numbers(model):
    """Footnote 3 directly: J_z, and J_x about G = M_xx - m z_G^2 (docs/errata.md P1), with the paper's m, z_G."""
    M = full_inertia(model, at_keyframe(model))
    assert M[2, 2] == pytest.approx(PAPER_J_Z, rel=REL)
    for k in (0, 1):
        assert M[k, k] - PAPER_M * PAPER_Z_G**2 == pytest.approx(PAPER_J_X, rel=1e-11)  # cancellation: 1e-11
    assert_entrywise(M, expected_inertia(PAPER_J_X + PAPER_M * PAPER_Z_G**2, PAPER_J_Z, PAPER_J_R), rel=1e-11)


def test_wheel_blocks_are_J_r(params, model):
    """M = [[J_bar + J_r 1, J_r 1], [J_r 1, J_r 1]]: the wheel-wheel and body-wheel blocks are J_r 1."""
    M = full_inertia(model, at_keyframe(model))
    J_r = params.wheel.inertia_axial
    assert_entrywise(M[3:, 3:], J_r * np.eye(3))
    assert_entrywise(M[:3, 3:], J_r * np.eye(3))
    assert_entrywise(M[3:, :3], J_r * np.eye(3))
    assert PAPER_J_R == J_r
    pp = plant.PendulumPlant.from_params(params)
    J_bar, one = np.diag([pp.J_bar_x, pp.J_bar_x, pp.J_bar_z]), np.eye(3)
    assert_entrywise(M, np.block([[J_bar + J_r * one, J_r * one], [J_r * one, J_r * one]]))


@pytest.mark.parametrize("seed", range(3))
def test_inertia_is_the_same_in_every_configuration(params, model, seed):
    """Body-frame ball-joint rates: M does not depend on the attitude or the wheel angles."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    q = rng.normal(size=4)
    data.qpos[:4] = q / np.linalg.norm(q)
    data.qpos[4:] = rng.uniform(-math.pi, math.pi, size=3)
    mujoco.mj_forward(model, data)
    J_xO = plant.inertia_about_pivot(params)
    assert_entrywise(full_inertia(model, data),
                     expected_inertia(J_xO, params.pendulum.inertia_axial, params.wheel.inertia_axial))


@pytest.mark.parametrize("axis", [0, 1])
def test_gravity_torque_is_m_g_z_G_sin_tilt(model, axis):
    """Static, tilted by a about body x or y: MuJoCo's bias force is the gravity torque -m g z_G sin a."""
    a = 0.3
    data = mujoco.MjData(model)
    data.qpos[:4] = quat.from_axis_angle(np.eye(3)[axis], a)
    mujoco.mj_forward(model, data)
    expected = np.zeros(6)
    expected[axis] = -PAPER_M * PAPER_G * PAPER_Z_G * math.sin(a)
    assert_close(data.qfrc_bias, expected)


# --- names, layout, signs ------------------------------------------------------------------------------------


def test_stable_names_and_layout(params, model):
    assert [model.joint(j).name for j in range(model.njnt)] == ["pivot", "wheel_1", "wheel_2", "wheel_3"]
    assert [model.actuator(a).name for a in range(model.nu)] == ["motor_1", "motor_2", "motor_3"]
    assert [model.body(b).name for b in range(1, model.nbody)] == list(BODIES)
    assert (model.nq, model.nv, model.nu) == (7, 6, 3)
    assert model.jnt_type[0] == mujoco.mjtJoint.mjJNT_BALL
    assert np.array_equal(model.body_pos[1], np.zeros(3)) and np.array_equal(model.jnt_pos[0], np.zeros(3))
    assert np.array_equal(model.body_quat[1], [1.0, 0, 0, 0])  # body frame = world frame at upright
    P = np.array([0.0, 0.0, params.geometry.wheel_height])
    for i, name in enumerate(WHEELS):
        body = model.body(name).id
        assert model.jnt_type[1 + i] == mujoco.mjtJoint.mjJNT_HINGE
        assert np.array_equal(model.jnt_axis[1 + i], np.eye(3)[i])
        assert np.array_equal(model.body_pos[body], P) and np.array_equal(model.body_ipos[body], np.zeros(3))
        assert model.body_parentid[body] == model.body("pendulum").id
        motor = model.actuator(f"motor_{i + 1}")
        assert motor.trnid[0] == model.joint(name).id and motor.gear[0] == 1.0
        assert list(motor.ctrlrange) == [-params.motor.torque_limit, params.motor.torque_limit]
    # the paper models no friction (footnote 2)
    assert not model.dof_damping.any() and not model.dof_frictionloss.any() and not model.dof_armature.any()
    assert list(model.opt.gravity) == [0.0, 0.0, -PAPER_G]
    assert model.opt.timestep == params.simulation.timestep
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert np.array_equal(model.key("upright").qpos, [1.0, 0, 0, 0, 0, 0, 0])
    # geoms draw only: no collisions, no mass (the bodies' masses are exactly mass_properties')
    assert not model.geom_contype.any() and not model.geom_conaffinity.any()
    # (to_xml's precision=16 significant digits, as the Cubli's, rounds some doubles by ~1e-16 relative)
    for name, (mass, com, diag) in builder.mass_properties(params).items():
        body = model.body(name).id
        assert_close(model.body_mass[body], mass, rel=1e-15)
        assert_close(model.body_ipos[body] + model.body_pos[body], com, rel=1e-15)
        assert_close(model.body_inertia[body], diag, rel=1e-15)


@pytest.mark.parametrize("i", range(3))
def test_positive_ctrl_turns_wheel_forward_and_body_back(params, model, i):
    data = at_keyframe(model)
    tau = 0.1
    data.ctrl[i] = tau
    mujoco.mj_forward(model, data)
    pp = plant.PendulumPlant.from_params(params)
    J_bar = (pp.J_bar_x, pp.J_bar_x, pp.J_bar_z)[i]
    assert data.qacc[3 + i] > 0 and data.qacc[i] < 0
    expected = np.zeros(6)
    expected[i] = -tau / J_bar  # the reaction on the body
    expected[3 + i] = tau / pp.J_r + tau / J_bar  # the wheel relative to the body
    assert_close(data.qacc, expected)


def test_discs_do_not_intersect(params, model):
    """Each disc is drawn beyond the others' radius along its own axis (the mass stays at P)."""
    radius, thick = params.wheel.visual_radius, params.wheel.visual_thickness
    for i, name in enumerate(WHEELS):
        geom = model.geom(f"{name}_disc")
        assert np.allclose(geom.pos / np.linalg.norm(geom.pos), np.eye(3)[i])
        assert np.linalg.norm(geom.pos) - thick / 2.0 > radius
        assert tuple(geom.size[:2]) == (radius, thick / 2.0)


def test_steps_with_random_controls_without_warnings(model):
    data = at_keyframe(model)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    for _ in range(int(1.0 / model.opt.timestep)):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning)
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()


# --- impossible parameter files ------------------------------------------------------------------------------


@pytest.mark.parametrize("override, words", [
    ("geometry.wheel_height=2.0", "[geometry] wheel_height"),  # the structure's CoM below the pivot
    ("geometry.wheel_height=0.6", "no rigid structure fits"),  # the structure's inertia would be negative
    ("wheel.mass=0.4", "[wheel] mass"),  # heavier than the whole pendulum
    ("wheel.inertia_transverse=2e-3", "no rigid structure fits"),  # the wheels alone exceed J_z
    ("wheel.inertia_transverse=1e-5", "triangle inequality"),  # J_r > 2 * transverse: no rigid wheel
    ("pendulum.inertia_reference=\"pivot\"", "parallel-axis"),  # J_x about O < m z_G^2
])
def test_unrealizable_geometry_is_a_one_line_error(override, words):
    with pytest.raises(ParamError) as exc:
        plant.load(None, [override])
    message = str(exc.value)
    assert "\n" not in message and words in message, message


def test_unrealizable_parameter_file_names_the_file(tmp_path):
    text = plant.DEFAULT_PARAMS.read_text().replace("wheel_height = 0.30", "wheel_height = 2.0")
    assert text != plant.DEFAULT_PARAMS.read_text()
    path = tmp_path / "tall.toml"
    path.write_text(text)
    with pytest.raises(ParamError) as exc:
        plant.load(path)
    assert "\n" not in str(exc.value) and str(path) in str(exc.value) and "wheel_height" in str(exc.value)


def test_builder_refuses_unrealizable_params(params):
    bad = params.with_overrides({"geometry.wheel_height": 2.0})  # not validated by load()
    with pytest.raises(ParamError):
        builder.build_mjcf(bad)
    with pytest.raises(ParamError):
        urdf.build_urdf(bad)


# --- URDF ----------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def xml(params):
    return urdf.to_urdf(params)


@pytest.fixture(scope="module")
def robot(xml, tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "pendulum6dof.urdf"
    path.write_text(xml)
    return yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)


def test_urdf_loads_cleanly_from_file_and_string(robot, xml, caplog):
    assert sorted(robot.link_map) == sorted(BODIES)
    assert set(robot.link_map) - {joint.child for joint in robot.robot.joints} == {"pendulum"}  # the root
    assert robot.validate(), robot.errors
    with caplog.at_level(logging.ERROR, logger="yourdfpy"):
        from_string = yourdfpy.URDF.load(io.BytesIO(xml.encode("utf-8")), build_scene_graph=False,
                                         load_meshes=False)
    assert not caplog.records
    assert from_string == robot


def test_urdf_ball_joint_comment_precedes_robot(xml):
    assert xml.index("<!--") < xml.index("<robot")
    comment = xml[xml.index("<!--"):xml.index("-->")]
    assert "spherical" in comment and "'pendulum'" in comment and "origin" in comment


def test_urdf_numbers_round_trip_exactly(params, robot):
    built = urdf.build_urdf(params).robot
    for link in built.links:
        parsed = robot.link_map[link.name].inertial
        assert parsed.mass == link.inertial.mass
        assert np.array_equal(parsed.inertia, link.inertial.inertia)
        assert np.array_equal(parsed.origin, link.inertial.origin)
    for joint in built.joints:
        parsed = robot.joint_map[joint.name]
        assert np.array_equal(parsed.origin, joint.origin)
        assert np.array_equal(parsed.axis, joint.axis)


@pytest.mark.parametrize("name", BODIES)
def test_urdf_mass_properties_match_mujoco(model, robot, name):
    mj_mass, mj_com, mj_inertia = mujoco_mass_properties(model, name, ROOT)
    mass, com, inertia = urdf_mass_properties(robot, name, ROOT)
    assert_close(mass, mj_mass)
    assert_close(com, mj_com)
    assert_close(inertia, mj_inertia)


@pytest.mark.parametrize("name", WHEELS)
def test_urdf_wheel_joints_match_mujoco(params, model, robot, name):
    joint, urdf_joint = model.joint(name), robot.joint_map[name]
    assert joint.type[0] == mujoco.mjtJoint.mjJNT_HINGE and urdf_joint.type == "continuous"
    rotation, origin = mujoco_frame(model, name, ROOT)
    pose = urdf_frame(robot, name, ROOT)
    assert_close(pose[:3, 3], origin + rotation @ joint.pos)
    assert_close(pose[:3, :3] @ urdf_joint.axis, rotation @ joint.axis)
    dof = joint.dofadr[0]
    assert float(urdf_joint.dynamics.damping) == model.dof_damping[dof] == 0.0
    assert float(urdf_joint.dynamics.friction) == model.dof_frictionloss[dof] == 0.0
    motor = model.actuator("motor_" + name[-1])
    assert urdf_joint.limit.effort == motor.ctrlrange[1]
    assert urdf_joint.limit.velocity == params.motor.no_load_speed


@pytest.mark.parametrize("name", BODIES)
def test_urdf_visuals_match_mujoco_geoms(model, robot, name):
    body = model.body(name).id
    first = model.body_geomadr[body]
    geoms = [model.geom(g) for g in range(first, first + model.body_geomnum[body])]
    visuals = {visual.name: visual for visual in robot.link_map[name].visuals}
    assert sorted(visuals) == sorted(geom.name for geom in geoms)
    for geom in geoms:
        visual = visuals[geom.name]
        np.testing.assert_allclose(visual.origin[:3, :3], quat_mat(geom.quat), rtol=0, atol=1e-12)
        np.testing.assert_allclose(visual.origin[:3, 3], geom.pos, rtol=0, atol=1e-12)
        np.testing.assert_allclose(visual.material.color.rgba, geom.rgba, rtol=1e-7)
        half, shape = geom.size, visual.geometry
        if geom.type[0] == mujoco.mjtGeom.mjGEOM_BOX:
            np.testing.assert_array_equal(shape.box.size, 2.0 * half)
        elif geom.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER:
            assert (shape.cylinder.radius, shape.cylinder.length) == (half[0], 2.0 * half[1])
        else:
            assert geom.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE and shape.sphere.radius == half[0]


def test_urdf_lumped_values_are_the_papers(params, robot):
    """Sum of the links moved to O: mass m, centre of mass (0, 0, z_G), inertia diag(J_x,O, J_x,O, J_z)."""
    total_mass, first_moment, inertia_O = 0.0, np.zeros(3), np.zeros((3, 3))
    for name in BODIES:
        mass, com, inertia = urdf_mass_properties(robot, name, ROOT)
        total_mass += mass
        first_moment += mass * com
        inertia_O += inertia + mass * (com @ com * np.eye(3) - np.outer(com, com))
    assert total_mass == pytest.approx(PAPER_M, rel=REL)
    assert_close(first_moment / total_mass, [0.0, 0.0, PAPER_Z_G])
    J_xO = PAPER_J_X + PAPER_M * PAPER_Z_G**2
    assert_entrywise(inertia_O, np.diag([J_xO, J_xO, PAPER_J_Z]))
