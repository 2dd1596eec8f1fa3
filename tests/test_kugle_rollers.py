"""The Kugle's ``rollers`` MuJoCo variant (issue 4, item 2): omniwheels with passive rollers in frictional contact
with the ball, the body on its own free joint, stock MuJoCo. Compared with ``thesis`` at looser tolerances; wheel
and ball slip measured."""

import math

import mujoco
import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.controllers.kugle.smc import (
    ConstantReference,
    SlidingModeController,
    euler_from_quaternion,
    quaternion_from_euler,
)
from cubli_mj.robots import get_robot
from cubli_mj.robots.kugle import builder, rollers
from cubli_mj.robots.kugle.analytic import KugleAnalytic
from cubli_mj.robots.kugle.conventions import body_quaternion
from cubli_mj.robots.kugle.plant import KuglePlant, load


@pytest.fixture(scope="module")
def params():
    return load(overrides=["model.variant=thesis"])


@pytest.fixture(scope="module")
def plant(params):
    return KuglePlant.from_params(params)


@pytest.fixture(scope="module")
def model(params):
    return rollers.compile_rollers_model(params)


def _wheel_normal_forces(m, d):
    """Per wheel: (sum of roller-ball normal forces [N], number of roller contacts)."""
    fn, count, f6 = np.zeros(3), np.zeros(3, int), np.zeros(6)
    for c in range(d.ncon):
        con = d.contact[c]
        names = {m.geom(con.geom1).name, m.geom(con.geom2).name}
        if "ball" not in names or "floor" in names:
            continue
        (roller,) = names - {"ball"}
        k = int(roller.split("_")[1]) - 1
        mujoco.mj_contactForce(m, d, c, f6)
        fn[k] += f6[0]
        count[k] += 1
    return fn, count


def _settled(params, model, seconds=0.5, q=(1.0, 0.0, 0.0, 0.0)):
    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:] = rollers.initial_state(params, model, q)
    mujoco.mj_forward(model, d)
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, d)
    return d


def test_mass_and_wheel_inertia_match_the_thesis(params, plant, model):
    """Body + wheels + rollers have the thesis's M_b and p_COM; hub + rollers + hinge armature give J_w about
    each shaft (D.9)."""
    d = mujoco.MjData(model)
    d.qpos[:], _ = rollers.initial_state(params, model, (1, 0, 0, 0))
    mujoco.mj_forward(model, d)
    b = model.body("body").id
    assert math.isclose(model.body_subtreemass[b], plant.M_b, rel_tol=1e-12)
    com = d.subtree_com[b] - d.xpos[b]
    assert np.allclose(com, plant.p_COM, atol=1e-12)
    for k in (1, 2, 3):
        j = model.joint(f"wheel_{k}").id
        assert np.allclose(model.jnt_axis[j], [0, 0, 1])
        w = model.body(f"wheel_{k}").id
        R = d.xmat[w].reshape(3, 3)
        assert np.allclose(R[:, 2], plant.C[k - 1], atol=1e-12)            # shaft along C's row
        assert np.allclose(d.xpos[w] - d.xpos[b], plant.wheel_centres[k - 1], atol=1e-12)
        parts = rollers.wheel_parts(plant)
        about_shaft = parts["hub_I"][2] + rollers.N_ROLLERS * (parts["roller_I"][2] + rollers.ROLLER_MASS
                                                               * parts["rc"] ** 2)
        assert math.isclose(about_shaft + model.dof_armature[model.jnt_dofadr[j]], plant.J_w, rel_tol=1e-12)


def test_a_roller_of_every_wheel_touches_the_ball_at_any_wheel_angle(params, plant, model):
    """N = 12 ellipsoids osculating the r_w circle: envelope ripple 79 um; a contact at every wheel angle."""
    assert rollers.envelope_ripple(plant.r_w) < 1e-4
    half_reach = math.atan(rollers.roller_half_length(rollers.ROLLER_RADIUS, plant.r_w)
                           / (plant.r_w - rollers.ROLLER_RADIUS))
    assert half_reach > math.pi / rollers.N_ROLLERS  # each roller reaches past half the spacing
    d = mujoco.MjData(model)
    base, _ = rollers.initial_state(params, model, (1, 0, 0, 0))
    for angle in np.linspace(0.0, 2 * math.pi / rollers.N_ROLLERS, 13):  # one roller spacing, 2.5 deg apart
        mujoco.mj_resetData(model, d)
        d.qpos[:] = base
        d.qpos[rollers.wheel_qpos_index(model)] = angle
        for _ in range(100):  # 0.1 s settle under gravity, zero torque: the body drops by at most the ripple
            mujoco.mj_step(model, d)
        fn, count = _wheel_normal_forces(model, d)
        assert count.min() >= 1 and fn.min() > 50.0, (angle, count, fn)
        assert np.abs(d.qpos[rollers.wheel_qpos_index(model)] - angle).max() < 0.05  # ripple cogging turns them <= 0.011 rad (spacing 0.52)
        sink = d.qpos[2] - d.qpos[9]
        assert 0.0 < sink < 1.5e-4, sink  # static compression + envelope ripple (<= 79 um)


def test_compiles_and_rests_upright_on_the_ball_with_zero_torque(params, plant, model):
    """0.5 s under gravity, zero torque: no warnings; the ball stays on the floor, the body on the ball (sinks
    ~16 um into the rollers, stays upright), the wheels share its weight and do not turn."""
    assert model.opt.timestep == rollers.TIMESTEP == 0.001
    d = _settled(params, model)
    assert all(d.warning[i].number == 0 for i in range(len(d.warning)))
    assert abs(d.qpos[2] - plant.r_k) < 1e-5
    rel = d.qpos[7:10] - d.qpos[0:3]
    assert np.abs(rel[:2]).max() < 5e-6 and -5e-5 < rel[2] < 0.0
    assert math.degrees(rollers.body_tilt(d.qpos)) < 0.01
    fn, count = _wheel_normal_forces(model, d)
    assert count.min() >= 1
    vertical = plant.M_b * plant.g / (3 * math.cos(plant.alpha))  # 74.8 N each along n_i
    assert np.allclose(fn, vertical, rtol=0.1)
    assert np.abs(d.qvel[rollers.wheel_qvel_index(model)]).max() < 1e-2


def test_wheel_rates_follow_the_omniwheel_kinematics(params, plant, model):
    """The body spun relative to the ball (yaw drive, 0.3 N m on each motor for 0.5 s): theta_dot follows
    (r_k/r_w) C omega_rel; the rim slip is below 0.1 % of the rim speed at the end and 2 % throughout. And an
    imposed omega_rel with the wheels at rest: friction brings the wheels onto the kinematics within 20 ms."""
    d = _settled(params, model, 0.1)
    d.ctrl[:] = [0.3, 0.3, 0.3]
    slip, rim = [], []
    for _ in range(500):
        mujoco.mj_step(model, d)
        slip.append(rollers.wheel_slip(model, d.qpos, d.qvel, plant))
        rim.append(plant.r_w * d.qvel[rollers.wheel_qvel_index(model)])
    slip, rim = np.abs(slip), np.abs(rim)
    assert rim[-1].min() > 0.5  # the body turns at ~6 rad/s relative to the ball
    assert slip[-1].max() < 1e-3 * rim[-1].min()
    assert slip[100:].max() < 0.02 * rim[-1].min()
    assert all(d.warning[i].number == 0 for i in range(len(d.warning)))

    d = _settled(params, model, 0.1)
    d.qvel[9:12] = [0.5, -0.3, 0.8]
    assert np.abs(rollers.wheel_slip(model, d.qpos, d.qvel, plant)).max() > 0.1
    for _ in range(20):
        mujoco.mj_step(model, d)
    expected = plant.r_k * np.abs(plant.C @ rollers.omega_rel(d.qpos, d.qvel))
    assert np.abs(rollers.wheel_slip(model, d.qpos, d.qvel, plant)).max() < 0.01 * expected.max()


@pytest.fixture(scope="module")
def smc_runs(params, plant, model):
    """SMC from (3, -3, 3) deg for 30 s on the rollers model and on the thesis model."""
    a = math.radians(3.0)
    q0 = quaternion_from_euler(a, -a, a)
    sim = get_robot("kugle").make_simulation(
        params.with_overrides({"model.variant": "rollers"}),
        rollers.on_rollers_state(SlidingModeController.from_params(params, reference=ConstantReference())),
        model=model)
    sim.set_state(*rollers.initial_state(params, model, q0))
    tr = sim.run(30.0)
    robot = get_robot("kugle")
    ideal = robot.make_simulation(params, robot.make_controller("smc", params))
    ideal.set_state(*builder.mujoco_state(plant, KugleAnalytic.state(q=q0)))
    ti = ideal.run(30.0)
    return tr, ti


def test_smc_balances_the_rollers_model_for_30_s(params, smc_runs):
    tr, _ = smc_runs
    assert not tr.diverged, tr.divergence_reason
    assert tr.t[-1] == pytest.approx(30.0)
    rpy = np.degrees([euler_from_quaternion(q[10:14]) for q in tr.qpos])
    assert np.allclose(rpy[0], [3.0, -3.0, 3.0], atol=1e-9)
    late = tr.t > 2.0
    assert np.abs(rpy[late, :2]).max() < 0.1    # roll/pitch chatter from the rollers: ~0.03 deg
    assert np.abs(rpy[late, 2]).max() < 1.0
    assert np.abs(tr.ctrl).max() <= params.motor.torque_limit + 1e-12


def test_rollers_deviation_from_thesis_and_slip(params, plant, model, smc_runs):
    """Stated tolerances: roll/pitch RMS difference from thesis < 0.05 deg (measured ~0.013 deg), max < 0.3 deg
    (0.17 deg, the saturated first 0.2 s); ball path within 15 % of thesis's (the slow drift of a ball that is
    not held, ~0.25 m of 3 m); rim slip RMS < 0.03 m/s (0.02; up to 0.9 m/s in the first 0.2 s, when the
    saturated torques unload a wheel), below 5 mm/s after 1 s; ball-floor slip < 1e-5 m/s, yaw < 1e-4 rad/s."""
    tr, ti = smc_runs
    n = min(len(tr.t), len(ti.t))
    rpy = np.degrees([euler_from_quaternion(q[10:14]) for q in tr.qpos[:n]])
    rpy_i = np.degrees([euler_from_quaternion(body_quaternion(q)) for q in ti.qpos[:n]])
    diff = rpy[:, :2] - rpy_i[:, :2]
    assert np.sqrt((diff ** 2).mean(axis=0)).max() < 0.05
    assert np.abs(diff).max() < 0.3
    path = np.linalg.norm(tr.qpos[n - 1, :2] - ti.qpos[n - 1, :2])
    assert path < 0.15 * np.linalg.norm(ti.qpos[n - 1, :2])
    ws = np.array([rollers.wheel_slip(model, a, b, plant) for a, b in zip(tr.qpos, tr.qvel)])
    assert np.sqrt((ws ** 2).mean()) < 0.03
    assert np.abs(ws[tr.t > 1.0]).max() < 5e-3
    bs = [rollers.ball_slip(a, b, plant.r_k) for a, b in zip(tr.qpos, tr.qvel)]
    assert max(np.linalg.norm(v) for v, _ in bs) < 1e-5
    assert max(abs(w) for _, w in bs) < 1e-4


def test_thesis_state_of_a_resting_tilted_body(params, model):
    """The state mapping: the body free joint's quaternion is the thesis's q; at rest qd = 0."""
    a = math.radians(2.0)
    q0 = quaternion_from_euler(a, -a, a)
    qpos, qvel = rollers.initial_state(params, model, q0)
    x = rollers.thesis_state(qpos, qvel)
    assert np.allclose(x[2:6], q0) and np.allclose(x[6:], 0.0)
    qvel[9:12] = [0.1, 0.2, 0.3]
    x = rollers.thesis_state(qpos, qvel)
    assert np.allclose(2.0 * quat.multiply(quat.conjugate(x[2:6]), x[8:12])[1:], [0.1, 0.2, 0.3])


def test_smc_balances_the_rollers_model_from_the_chapter_10_start(params, model):
    """(10, -10, 10) deg for 6 s: settles like the thesis model (roll/pitch within 0.1 deg by 2 s; thesis: 0.9 s),
    the yaw overshoot past 80 deg and back; rim slip up to ~0.15 m/s while saturated."""
    a = math.radians(10.0)
    sim = get_robot("kugle").make_simulation(
        params.with_overrides({"model.variant": "rollers"}),
        rollers.on_rollers_state(SlidingModeController.from_params(params, reference=ConstantReference())),
        model=model)
    sim.set_state(*rollers.initial_state(params, model, quaternion_from_euler(a, -a, a)))
    tr = sim.run(6.0)
    assert not tr.diverged, tr.divergence_reason
    rpy = np.degrees([euler_from_quaternion(q[10:14]) for q in tr.qpos])
    assert np.abs(rpy[tr.t > 2.0, :2]).max() < 0.1
    assert rpy[:, 2].max() > 80.0 and np.abs(rpy[tr.t > 5.0, 2]).max() < 1.0
