"""The Cubli's URDF against its MJCF and against Bobrow's I_c,O = I_c-bar + I_w (4.86)."""

from __future__ import annotations

import io
import logging

import mujoco
import numpy as np
import pytest
import yourdfpy
from link_properties import mujoco_frame, mujoco_mass_properties, quat_mat, urdf_frame, urdf_mass_properties

from cubli_mj.robots import get_robot
from cubli_mj.robots.cubli import builder, urdf
from cubli_mj.robots.cubli.plant import CubliPlant

ROOT = "cubli"

REL = 1e-12
BODIES = ("cubli", "wheel_1", "wheel_2", "wheel_3")
WHEELS = BODIES[1:]


def assert_close(actual, expected, rel=REL):
    """Largest entry-wise error within ``rel`` of the largest entry of ``expected``."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape
    assert np.abs(actual - expected).max() <= rel * np.abs(expected).max(), (actual, expected)


@pytest.fixture(scope="module")
def params():
    return get_robot("cubli").load_params()


@pytest.fixture(scope="module")
def model(params):
    return builder.compile_model(params)


@pytest.fixture(scope="module")
def xml(params):
    return get_robot("cubli").urdf_xml(params)


@pytest.fixture(scope="module")
def robot(xml, tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "cubli.urdf"
    path.write_text(xml)
    return yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)


def test_loads_cleanly_from_file_and_string(robot, xml, caplog):
    assert sorted(robot.link_map) == sorted(BODIES)
    # the root link (base_link is None without a scene graph): the one link that is no joint's child
    assert set(robot.link_map) - {joint.child for joint in robot.robot.joints} == {"cubli"}
    assert robot.validate(), robot.errors
    with caplog.at_level(logging.ERROR, logger="yourdfpy"):
        from_string = yourdfpy.URDF.load(io.BytesIO(xml.encode("utf-8")), build_scene_graph=False,
                                         load_meshes=False)
    assert not caplog.records  # yourdfpy logs an error when it falls back to its recovering parser
    assert from_string == robot


def test_pivot_comment_precedes_robot(xml):
    assert xml.index("<!--") < xml.index("<robot")
    comment = xml[xml.index("<!--"):xml.index("-->")]
    assert "spherical" in comment and "'cubli'" in comment


def test_numbers_round_trip_exactly(params, robot):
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
def test_mass_properties_match_mujoco(model, robot, name):
    mj_mass, mj_com, mj_inertia = mujoco_mass_properties(model, name, ROOT)
    mass, com, inertia = urdf_mass_properties(robot, name, ROOT)
    assert_close(mass, mj_mass)
    assert_close(com, mj_com)
    assert_close(inertia, mj_inertia)


@pytest.mark.parametrize("name", WHEELS)
def test_wheel_joints_match_mujoco(params, model, robot, name):
    joint, urdf_joint = model.joint(name), robot.joint_map[name]
    assert joint.type[0] == mujoco.mjtJoint.mjJNT_HINGE and urdf_joint.type == "continuous"
    rotation, origin = mujoco_frame(model, name, ROOT)
    pose = urdf_frame(robot, name, ROOT)
    assert_close(pose[:3, 3], origin + rotation @ joint.pos)
    assert_close(pose[:3, :3] @ urdf_joint.axis, rotation @ joint.axis)
    dof = joint.dofadr[0]
    assert float(urdf_joint.dynamics.damping) == model.dof_damping[dof]
    assert float(urdf_joint.dynamics.friction) == model.dof_frictionloss[dof]
    motor = model.actuator("motor_" + name[-1])
    assert urdf_joint.limit.effort == motor.ctrlrange[1]
    assert urdf_joint.limit.velocity == params.motor.no_load_speed


@pytest.mark.parametrize("name", BODIES)
def test_visuals_match_mujoco_geoms(model, robot, name):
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
        half = geom.size
        shape = visual.geometry
        if geom.type[0] == mujoco.mjtGeom.mjGEOM_BOX:
            np.testing.assert_array_equal(shape.box.size, 2.0 * half)
        elif geom.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER:
            assert (shape.cylinder.radius, shape.cylinder.length) == (half[0], 2.0 * half[1])
        else:
            assert geom.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE and shape.sphere.radius == half[0]


def test_wheel_discs_are_the_parameter_files(params, robot):
    for i, name in enumerate(WHEELS):
        disc = next(v for v in robot.link_map[name].visuals if v.geometry.cylinder is not None)
        assert disc.geometry.cylinder.radius == params.wheel.visual_radius
        assert disc.geometry.cylinder.length == params.wheel.visual_thickness
        assert_close(disc.origin[:3, 2], builder.AXES[i])  # the cylinder's local z is axis i


def test_total_inertia_about_pivot_is_bobrows(params, robot):
    """Sum of the links' inertias moved to O (4.74), (4.76), (4.79), (4.80) = I_c-bar + I_w (4.86)-(4.88)."""
    plant = CubliPlant.from_params(params)
    total_mass, inertia_O = 0.0, np.zeros((3, 3))
    for name in BODIES:
        mass, com, inertia = urdf_mass_properties(robot, name, ROOT)
        total_mass += mass
        inertia_O += inertia + mass * (com @ com * np.eye(3) - np.outer(com, com))
    I_c_bar = np.full((3, 3), plant.I_bar_xy)
    np.fill_diagonal(I_c_bar, plant.I_bar_xx)
    assert_close(total_mass, plant.m_c)
    assert_close(inertia_O, I_c_bar + plant.I_w * np.eye(3))
