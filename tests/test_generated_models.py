"""models/generated/ is what the builders write from the default parameters, and every generated scene runs."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from cubli_mj.robots import ROBOTS, get_robot

GENERATED = Path(__file__).resolve().parents[1] / "models" / "generated"


@pytest.mark.parametrize("name", list(ROBOTS))
def test_generated_files_are_fresh(name):
    robot = get_robot(name)
    params = robot.load_params()
    writers = {"mjcf": ("xml", robot.mjcf_xml), "urdf": ("urdf", robot.urdf_xml)}
    for suffix, write in (writers[f] for f in robot.formats):
        text = write(params)
        path = GENERATED / f"{name}.{suffix}"
        assert path.exists(), f"{path} missing: run `cubli-mj build --all`"
        assert path.read_text() == text, f"{path} is stale: run `cubli-mj build --all` and commit it"


@pytest.mark.parametrize("name", list(ROBOTS))
def test_generated_scene_steps_with_random_controls_without_warnings(name):
    """Menagerie's smoke test: compile, step 1 s with random controls inside ctrlrange, no warnings."""
    model = get_robot(name).model_from_file(GENERATED / f"{name}.xml")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    for _ in range(int(1.0 / model.opt.timestep)):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [mujoco.mjtWarning(i).name for i, w in enumerate(data.warning) if w.number]
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()


def test_stable_names_and_layout(cubli, cubli_params):
    from cubli_mj.robots.cubli import builder

    m = builder.compile_model(cubli_params)
    assert [m.joint(j).name for j in range(m.njnt)] == ["pivot", "wheel_1", "wheel_2", "wheel_3"]
    assert [m.actuator(a).name for a in range(m.nu)] == ["motor_1", "motor_2", "motor_3"]
    assert (m.nq, m.nv, m.nu) == (7, 6, 3)
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_BALL and np.allclose(m.body_pos[1], 0)  # pivot at O
    for i in range(3):
        assert np.allclose(m.jnt_axis[1 + i], np.eye(3)[i])
    # positive ctrl accelerates wheel i positively about axis i; the reaction turns the structure the other way
    d = mujoco.MjData(m)
    d.ctrl[:] = [0.1, 0, 0]
    mujoco.mj_forward(m, d)
    assert d.qacc[3] > 0 and d.qacc[0] < 0
    # geoms carry no mass: the body masses are exactly the parameter file's
    assert np.allclose(m.body_mass[1:], [0.40, 0.15, 0.15, 0.15], rtol=0, atol=1e-15)


def test_friction_switch(cubli_params):
    from cubli_mj.robots.cubli import builder

    on = builder.compile_model(cubli_params)
    off = builder.compile_model(cubli_params, friction=False)
    assert np.allclose(on.dof_frictionloss[3:], 2.46e-3) and np.allclose(on.dof_damping[3:], 1.06e-5)
    assert not off.dof_frictionloss.any() and not off.dof_damping.any()
