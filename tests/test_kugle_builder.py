"""The ``thesis`` MuJoCo Kugle (cubli_mj/robots/kugle/builder.py): it compiles and steps without warnings, carries
the parameter file's masses and inertias and the wheels' per-dof armature, its motors map to the wheel rates, the
ball rolls without slip or yaw spin, and its qacc matches the thesis's model (KugleAnalytic) at static states.

Measured (default parameters, 1 ms RK4, 1 s of random torques in ctrlrange): contact-point slip < 1e-7 m/s, ball
yaw rate < 1e-6 rad/s, the ball's centre 2e-8..4e-8 m below r_k (the soft normal direction). The qacc agreement at
static states is ~6e-5 (absolute, accelerations up to ~11): the normal direction's residual acceleration
(1 - d) a0 ~ 4e-4 m/s^2 with solimp d = 0.9999 is what is left; the noslip solver makes the tangential and
torsional rows hard. The tolerance below, 2e-5 of the largest acceleration plus 2e-4, is a few times that.

Moving states: the two models differ by terms of order J_w (r_k/r_w)^2 |omega|^2 (0.17 at ~1 rad/s and 1 m/s),
and agree to the same ~6e-5 once the wheel inertia J_w is set to zero. MuJoCo's armature is the d'Alembert
(nonholonomic) treatment of the wheel constraint theta_dot = (r_k/r_w) C omega_rel; the thesis substitutes it into
the Lagrangian before applying Euler-Lagrange (Ch. 5), which is exact only for integrable constraints.
``test_velocity_terms_differ_only_through_the_wheel_inertia`` pins this.
"""

import math

import mujoco
import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.robots.kugle import builder, conventions, plant
from cubli_mj.robots.kugle.analytic import KugleAnalytic
from cubli_mj.robots.kugle.crosscheck import WHEEL_INERTIA_KEYS, qacc_errors, random_states
from cubli_mj.robots.kugle.plant import KuglePlant

NO_WHEEL_INERTIA = [f"{key}=0" for key in WHEEL_INERTIA_KEYS]


@pytest.fixture(scope="module")
def params():
    return plant.load()


@pytest.fixture(scope="module")
def P(params):
    return KuglePlant.from_params(params)


@pytest.fixture(scope="module")
def xml(params):
    return builder.to_xml(params)


@pytest.fixture(scope="module")
def model(xml):
    return builder.model_from_xml(xml)


def _warnings(data):
    return [mujoco.mjtWarning(i).name for i, w in enumerate(data.warning) if w.number]


# --- structure --------------------------------------------------------------------------------------------------


def test_compiles_without_warnings_and_steps_with_random_controls(model):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    assert not _warnings(data)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    for _ in range(int(round(1.0 / model.opt.timestep))):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    assert not _warnings(data)
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()


def test_names_layout_and_options(model, P):
    assert (model.nq, model.nv, model.nu) == (11, 9, 3)
    ball = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "ball")
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "body")
    assert model.jnt_type[ball] == mujoco.mjtJoint.mjJNT_FREE and model.jnt_dofadr[ball] == 0
    assert model.jnt_type[body] == mujoco.mjtJoint.mjJNT_BALL and model.jnt_dofadr[body] == 6
    assert [model.actuator(i).name for i in range(3)] == ["motor_1", "motor_2", "motor_3"]
    np.testing.assert_array_equal(model.actuator_ctrlrange, [[-1.6, 1.6]] * 3)
    assert (model.actuator_trnid[:, 0] == body).all()
    np.testing.assert_allclose(model.actuator_gear[:, :3], P.ratio * P.C, rtol=0, atol=1e-15)
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and model.opt.noslip_iterations > 0
    assert model.opt.gravity[2] == -P.g
    colliding = [model.geom(i).name for i in range(model.ngeom) if model.geom_contype[i] or model.geom_conaffinity[i]]
    assert sorted(colliding) == ["ball", "floor"]
    ball_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ball")
    assert model.geom_condim[ball_geom] >= 4 and model.geom_size[ball_geom, 0] == P.r_k


def test_masses_and_inertias_equal_the_parameter_file(model, P):
    ball = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "ball")
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "body")
    assert math.isclose(mujoco.mj_getTotalmass(model), P.M_k + P.M_b, rel_tol=1e-14)
    assert model.body_mass[ball] == P.M_k and model.body_mass[body] == P.M_b
    np.testing.assert_allclose(model.body_inertia[ball], [P.J_k] * 3, rtol=1e-14)
    np.testing.assert_allclose(model.body_ipos[ball], 0.0, atol=0)
    np.testing.assert_allclose(model.body_ipos[body], P.p_COM, rtol=1e-14, atol=1e-15)
    # The body's inertia tensor about its centre of mass, in body axes, from MuJoCo's principal form.
    R = quat.to_matrix(model.body_iquat[body])
    np.testing.assert_allclose(R @ np.diag(model.body_inertia[body]) @ R.T, P.J_b, rtol=1e-12, atol=1e-12)


def test_cad_inertia_and_measured_com_are_built_too():
    P = KuglePlant.from_params(plant.load(None, ("body.inertia=cad", "body.com=measured")))
    model = builder.compile_model(plant.load(None, ("body.inertia=cad", "body.com=measured")))
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "body")
    R = quat.to_matrix(model.body_iquat[body])
    np.testing.assert_allclose(R @ np.diag(model.body_inertia[body]) @ R.T, P.J_b, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(model.body_ipos[body], P.p_COM, rtol=1e-14, atol=1e-15)


# --- the wheels: armature and actuators --------------------------------------------------------------------------


def test_armature_on_the_body_dofs(model, P):
    expected = P.J_w * P.ratio**2 * np.diag(P.C.T @ P.C)
    np.testing.assert_allclose(expected, P.J_w * P.ratio**2 * np.array([0.75, 0.75, 1.5]), rtol=1e-14)
    np.testing.assert_allclose(model.dof_armature[6:9], expected, rtol=1e-14)
    assert (model.dof_armature[:6] == 0).all()
    builder.check_armature(model)
    # What the mass matrix carries: the body dofs' block is the body's rotational inertia about the ball centre
    # plus the armature, so removing the armature removes exactly it.
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    J_about_ball = P.J_b + P.M_b * (np.dot(P.p_COM, P.p_COM) * np.eye(3) - np.outer(P.p_COM, P.p_COM))
    np.testing.assert_allclose(M[6:, 6:], J_about_ball + np.diag(expected), rtol=1e-12, atol=1e-12)


def test_saved_xml_recompiles_to_the_same_armature(model, xml, tmp_path):
    path = tmp_path / "kugle.xml"
    path.write_text(xml)
    again = builder.model_from_path(path)
    np.testing.assert_array_equal(again.dof_armature, model.dof_armature)
    # The armature lives in the text (a custom numeric), and a plain load is caught rather than silently wrong.
    assert f'name="{builder.ARMATURE_NUMERIC}"' in xml
    plain = mujoco.MjModel.from_xml_path(str(path))
    np.testing.assert_array_equal(builder.armature_from_model(plain), model.dof_armature[6:9])
    with pytest.raises(ValueError, match="model_from_xml"):
        builder.check_armature(plain)


def test_per_dof_armature_is_not_expressible_in_mjcf():
    """The MuJoCo 4.0.1 facts the builder's design rests on (its module docstring)."""
    with pytest.raises(ValueError, match="too much data"):
        mujoco.MjModel.from_xml_string(
            '<mujoco><worldbody><body><joint type="ball" armature="1 2 3"/>'
            '<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body></worldbody></mujoco>')
    # An actuator armature on a ball joint adds armature * gear[0]^2 to every dof, not armature * g g^T.
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="j" type="ball"/><inertial pos="0 0 0" mass="1" '
        'diaginertia="1 1 1"/></body></worldbody><actuator><motor joint="j" gear="2 0 -1 0 0 0" armature="0.5"/>'
        '</actuator></mujoco>')
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    M = np.zeros((3, 3))
    mujoco.mj_fullM(m, d, M)
    np.testing.assert_allclose(M - np.eye(3), 2.0 * np.eye(3), atol=1e-12)


def test_actuator_velocity_is_the_wheel_rate(model, P):
    """data.actuator_velocity = gear . omega_rel = (r_k/r_w) C omega_rel = theta_dot, and ctrl maps to gear * tau."""
    A = KugleAnalytic(P)
    data = mujoco.MjData(model)
    for x, tau, ball in random_states(A, 5, seed=1, speed=1.0):
        qpos, qvel = builder.mujoco_state(P, x, ball)
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, tau
        mujoco.mj_forward(model, data)
        omega_rel = data.qvel[6:9]
        np.testing.assert_allclose(data.actuator_velocity, P.ratio * P.C @ omega_rel, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(data.actuator_velocity, A.wheel_rates(x), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(data.qfrc_actuator[6:9], P.ratio * P.C.T @ tau, rtol=1e-13, atol=1e-13)
        assert not data.qfrc_actuator[:6].any()


# --- the ball-floor contact --------------------------------------------------------------------------------------


@pytest.mark.parametrize("tilt", [0.0, 0.1])
def test_ball_rolls_without_slip_or_yaw_spin(model, P, tilt):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[7:11] = quat.from_axis_angle([1.0, 0.5, 0.0], tilt)
    rng = np.random.default_rng(2)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    slip = yaw = sink = 0.0
    travelled = 0.0
    for _ in range(1000):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
        w = quat.rotate(data.qpos[3:7], data.qvel[3:6])           # ball angular velocity, world
        v_contact = data.qvel[0:3] + np.cross(w, [0.0, 0.0, -P.r_k])
        slip = max(slip, float(np.linalg.norm(v_contact[:2])))
        yaw = max(yaw, abs(float(w[2])))
        sink = max(sink, P.r_k - float(data.qpos[2]))
        travelled = max(travelled, float(np.linalg.norm(data.qvel[0:2])))
    assert travelled > 0.05        # it did roll
    assert slip < 1e-6             # measured < 6e-8 m/s
    assert yaw < 1e-5              # measured < 2e-7 rad/s
    assert 0.0 < sink < 1e-6       # measured < 3.5e-8 m
    assert not _warnings(data)


# --- against the thesis's model ----------------------------------------------------------------------------------


def test_state_mapping_round_trips(P):
    A = KugleAnalytic(P)
    for x, _, ball in random_states(A, 5, seed=3, speed=1.0):
        qpos, qvel = builder.mujoco_state(P, x, ball)
        np.testing.assert_allclose(conventions.thesis_state(qpos, qvel), x, atol=1e-13)
        # The thesis's ball rolls (4.5)/(4.6) and does not spin about z.
        w = quat.rotate(qpos[3:7], qvel[3:6])
        np.testing.assert_allclose(qvel[0:3] + np.cross(w, [0.0, 0.0, -P.r_k]), 0.0, atol=1e-13)
        assert abs(w[2]) < 1e-13


def test_acceleration_mapping_matches_finite_differences(model, P):
    rng = np.random.default_rng(4)
    qpos = np.concatenate([[0.3, -0.2, P.r_k], quat.from_axis_angle(rng.normal(size=3), 1.0),
                           quat.from_axis_angle(rng.normal(size=3), 0.3)])
    qvel, qacc = rng.normal(size=9), rng.normal(size=9)

    def thesis_velocity(t, n=200):
        qp, v, dt = qpos.copy(), qvel.copy(), t / n
        for _ in range(n):
            mujoco.mj_integratePos(model, qp, v + 0.5 * dt * qacc, dt)
            v = v + dt * qacc
        return conventions.thesis_state(qp, v)[6:]

    h = 1e-6
    fd = (thesis_velocity(h) - thesis_velocity(-h)) / (2 * h)
    np.testing.assert_allclose(conventions.thesis_accelerations(qpos, qvel, qacc), fd, atol=1e-7)


def test_qacc_matches_the_thesis_at_static_states(model, P):
    errs = qacc_errors(P, model, random_states(KugleAnalytic(P), 12, seed=5, speed=0.0))
    worst = max(e for e, _ in errs)
    for err, scale in errs:
        assert err < 2e-5 * scale + 2e-4, (err, scale)
    assert worst < 2e-4  # measured 6e-5


def test_velocity_terms_differ_only_through_the_wheel_inertia():
    """With J_w = 0 the models agree at moving states too; with J_w the difference is O(J_w (r_k/r_w)^2 w^2)."""
    params0 = plant.load(None, NO_WHEEL_INERTIA)
    P0 = KuglePlant.from_params(params0)
    assert P0.J_w == 0.0
    errs = qacc_errors(P0, builder.compile_model(params0), random_states(KugleAnalytic(P0), 8, seed=6, speed=0.7))
    assert max(e for e, _ in errs) < 2e-4
    params = plant.load()
    P = KuglePlant.from_params(params)
    errs = qacc_errors(P, builder.compile_model(params), random_states(KugleAnalytic(P), 8, seed=6, speed=0.7))
    assert max(e for e, _ in errs) > 1e-3  # the nonholonomic wheel terms (module docstring)
