"""The Kugle's ``rollers`` MuJoCo variant (issue 4, item 2; issue 12, item 4): omniwheels with passive rollers in
frictional contact with the ball, the body on its own free joint, stock MuJoCo, the wheels' and rotors' spin inertia
on bodies (with the cross term). Compared with ``exact`` (the same drivetrain setting) under the SMC, and with both
``exact`` and ``thesis`` in a yaw drive, which tells them apart; wheel, ball and gear slip measured."""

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
from cubli_mj.robots.kugle import exact, rollers
from cubli_mj.robots.kugle.plant import KuglePlant, load
from cubli_mj.robots.kugle.robot import VARIANTS


@pytest.fixture(scope="module")
def params():
    return load(overrides=["model.variant=rollers", "model.drivetrain=true"])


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


def _locked_inertia(m, d, root: int) -> np.ndarray:
    """Inertia [kg m^2] of body ``root``'s subtree locked, about its centre of mass, world axes."""
    c, J = d.subtree_com[root], np.zeros((3, 3))
    for i in range(m.nbody):
        j = i
        while j > 0 and j != root:
            j = int(m.body_parentid[j])
        if j != root:
            continue
        R, r = d.ximat[i].reshape(3, 3), d.xipos[i] - c
        J += R @ np.diag(m.body_inertia[i]) @ R.T + m.body_mass[i] * (r @ r * np.eye(3) - np.outer(r, r))
    return J


@pytest.mark.parametrize("drivetrain", [True, False])
def test_locked_totals_are_the_thesis_and_the_spin_inertia_is_on_bodies(params, plant, model, drivetrain):
    """Body + wheels + rollers (+ rotors) locked: exactly Table 2.1's M_b, p_COM and J_b. No joint has armature;
    the mass matrix couples each wheel's rate with the body's angular velocity by its spin inertia along the shaft,
    M[wheel_i, w_B] = J a_i^T (the cross term; with hinge armature it would be only the hub's and rollers' share),
    with J = J_ow and a rotor coupled by (J_m + J_g) a_i^T, held at n_gear x the wheel by a joint equality, or
    lumped J = J_w (D.9) without the drivetrain."""
    m = model if drivetrain else rollers.compile_rollers_model(params.with_overrides({"model.drivetrain": False}))
    assert rollers.has_rotors(m) == drivetrain and m.nv == 12 + 3 * (rollers.N_ROLLERS + 1) + 3 * drivetrain
    d = mujoco.MjData(m)
    d.qpos[:], _ = rollers.initial_state(params, m, (1, 0, 0, 0))
    mujoco.mj_forward(m, d)
    b = m.body("body").id
    assert math.isclose(m.body_subtreemass[b], plant.M_b, rel_tol=1e-12)
    assert np.allclose(d.subtree_com[b] - d.xpos[b], plant.p_COM, atol=1e-12)
    assert np.allclose(_locked_inertia(m, d, b), plant.J_b, rtol=0, atol=1e-12)
    assert not m.dof_armature.any()
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    J = plant.J_ow if drivetrain else plant.J_w
    for i in range(3):
        w = m.body(f"wheel_{i + 1}").id
        assert np.allclose(d.xmat[w].reshape(3, 3)[:, 2], plant.C[i], atol=1e-12)  # shaft along C's row
        assert np.allclose(d.xpos[w] - d.xpos[b], plant.wheel_centres[i], atol=1e-12)
        k = rollers.wheel_qvel_index(m)[i]
        assert math.isclose(M[k, k], J, rel_tol=1e-12)
        assert np.allclose(M[k, 9:12], J * plant.C[i], rtol=0, atol=1e-15)
        if drivetrain:
            r = rollers.rotor_qvel_index(m)[i]
            assert math.isclose(M[r, r], plant.J_m + plant.J_g, rel_tol=1e-12)
            assert np.allclose(M[r, 9:12], (plant.J_m + plant.J_g) * plant.C[i], rtol=0, atol=1e-15)
            assert M[r, k] == 0.0
            e = m.equality(f"gear_{i + 1}")
            assert (e.obj1id[0], e.obj2id[0]) == (m.joint(f"rotor_{i + 1}").id, m.joint(f"wheel_{i + 1}").id)
            assert np.allclose(e.data[:5], [0.0, plant.n_gear, 0.0, 0.0, 0.0])
    assert math.isclose(exact.cross_term_coefficient(plant, drivetrain),
                        J + (plant.n_gear * (plant.J_m + plant.J_g) if drivetrain else 0.0), rel_tol=1e-12)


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
        d.qpos[rollers.rotor_qpos_index(model)] = plant.n_gear * angle  # the gear's equality holds
        for _ in range(100):  # 0.1 s settle under gravity, zero torque: the body drops by at most the ripple
            mujoco.mj_step(model, d)
        fn, count = _wheel_normal_forces(model, d)
        assert count.min() >= 1 and fn.min() > 50.0, (angle, count, fn)
        assert np.abs(d.qpos[rollers.wheel_qpos_index(model)] - angle).max() < 0.05  # cogging <= 0.02 rad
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


class _Constant:
    """Constant motor torques from t0 on (zero before)."""

    def __init__(self, tau, t0=0.0):
        self.tau, self.t0 = list(tau), t0

    def reset(self):
        pass

    def __call__(self, t, qpos, qvel):
        return self.tau if t >= self.t0 - 1e-9 else [0.0, 0.0, 0.0]


def _final_body_rate(params, variant, tau, seconds, model=None, settle=0.0):
    """The body's angular velocity w_B (body axes) after ``seconds`` of constant torques from rest, upright."""
    p = params.with_overrides({"model.variant": variant})
    sim = get_robot("kugle").make_simulation(p, _Constant(tau, settle), model=model)
    sim.set_state(*VARIANTS[variant].rest_state(p, (1.0, 0.0, 0.0, 0.0)))
    tr = sim.run(settle + seconds)
    assert not tr.diverged, tr.divergence_reason
    x = np.asarray(VARIANTS[variant].thesis_state(tr.qpos[-1], tr.qvel[-1]), dtype=float)
    return 2.0 * quat.multiply(quat.conjugate(x[2:6]), x[8:12])[1:], tr


@pytest.mark.parametrize("drivetrain", [True, False])
def test_a_yaw_drive_follows_exact_not_thesis(params, plant, model, drivetrain):
    """0.3 N m on each motor for 0.5 s from rest turns the body about its axis, where the wheels' cross term
    matters most (J_bz = 0.1 kg m^2). Yaw rate after 0.5 s [rad/s], measured: drivetrain: rollers -5.685, exact
    -5.726 (0.7 % apart), thesis -6.205 (8 %); lumped: rollers -5.204, exact -5.228 (0.5 %), thesis -6.205 (16 %).
    (With the wheels' spin inertia as hinge armature, before issue 12, rollers gave -6.096, near thesis.)
    Stated: within 2 % of exact, more than 5 % from thesis; the rotor's gear residual below 0.05 rad/s."""
    p = params.with_overrides({"model.drivetrain": drivetrain})
    m = model if drivetrain else rollers.compile_rollers_model(p)
    tau = [0.3, 0.3, 0.3]
    w_r, tr = _final_body_rate(p, "rollers", tau, 0.5, model=m, settle=0.1)  # settled onto the rollers first
    w_e, _ = _final_body_rate(p, "exact", tau, 0.5)
    w_t, _ = _final_body_rate(p, "thesis", tau, 0.5)
    assert w_e[2] < -5.0 and np.abs(w_e[:2]).max() < 1e-9
    assert abs(w_r[2] - w_e[2]) < 0.02 * abs(w_e[2])
    assert abs(w_r[2] - w_t[2]) > 0.05 * abs(w_t[2])
    assert np.abs(w_r[:2]).max() < 1e-3
    if drivetrain:
        assert np.abs(rollers.gear_error(m, tr.qpos, tr.qvel, plant)[1]).max() < 0.05


@pytest.fixture(scope="module")
def smc_runs(params, plant, model):
    """SMC from (3, -3, 3) deg for 30 s on the rollers model and on the exact model (drivetrain both)."""
    a = math.radians(3.0)
    q0 = quaternion_from_euler(a, -a, a)
    robot = get_robot("kugle")
    sim = robot.make_simulation(
        params, rollers.on_rollers_state(SlidingModeController.from_params(params, reference=ConstantReference())),
        model=model)
    sim.set_state(*rollers.initial_state(params, model, q0))
    tr = sim.run(30.0)
    pe = params.with_overrides({"model.variant": "exact"})
    reference = robot.make_simulation(pe, robot.make_controller("smc", pe))
    reference.set_state(*exact.rest_state(pe, q0))
    te = reference.run(30.0)
    return tr, te


def test_smc_balances_the_rollers_model_for_30_s(params, smc_runs):
    tr, _ = smc_runs
    assert not tr.diverged, tr.divergence_reason
    assert tr.t[-1] == pytest.approx(30.0)
    rpy = np.degrees([euler_from_quaternion(q[10:14]) for q in tr.qpos])
    assert np.allclose(rpy[0], [3.0, -3.0, 3.0], atol=1e-9)
    late = tr.t > 2.0
    assert np.abs(rpy[late, :2]).max() < 0.1    # roll/pitch chatter from the rollers: ~0.027 deg
    assert np.abs(rpy[late, 2]).max() < 1.0
    assert np.abs(tr.ctrl).max() <= params.motor.torque_limit + 1e-12


def test_rollers_deviation_from_exact_and_slip(params, plant, model, smc_runs):
    """Against ``exact`` (drivetrain), measured: roll/pitch RMS difference 0.0137 / 0.0152 deg, max 0.234 deg (in
    the saturated first 0.3 s, RMS 0.11 deg there, while a wheel is unloaded and slips); after 2 s RMS 0.0073 /
    0.0104 deg, max 0.027 deg (the rollers' chatter); ball path 0.32 m from exact's after 30 s (10 % of its
    3.13 m: a ball that is not held drifts); rim slip RMS 0.021 m/s (up to 1.16 m/s in the first 0.21 s), <= 2.4
    mm/s after 1 s; ball-floor slip 1.1e-6 m/s, yaw 6.5e-6 rad/s; gear residual (rotor - n_gear wheel) 0.33 rad/s
    max at the saturated start, 0.0021 RMS, 0.0031 after 1 s, angle 4.5e-4 rad. Stated tolerances: RMS < 0.03 deg,
    max < 0.3 deg, after 2 s RMS < 0.02 deg and max < 0.05 deg, path < 15 %, rim slip RMS < 0.03 m/s and < 5 mm/s
    after 1 s, ball slip < 1e-5 m/s and yaw < 1e-4 rad/s, gear residual < 0.6 rad/s, < 0.01 rad/s after 1 s and
    angle < 2e-3 rad.

    Against ``thesis`` (not run here) the same run gives RMS 0.0147 / 0.0150 deg, max 0.238 deg: exact and thesis
    themselves differ by only 0.0012 / 0.0004 deg RMS under this SMC, ten times less than the rollers' own
    deviation, so this comparison cannot tell them apart (test_a_yaw_drive_follows_exact_not_thesis does)."""
    tr, te = smc_runs
    n = min(len(tr.t), len(te.t))
    assert n == len(tr.t) == len(te.t)
    rpy = np.degrees([euler_from_quaternion(q[10:14]) for q in tr.qpos[:n]])
    rpy_e = np.degrees([euler_from_quaternion(np.asarray(exact.body_quaternion(q))) for q in te.qpos[:n]])
    diff = rpy[:, :2] - rpy_e[:, :2]
    assert np.sqrt((diff ** 2).mean(axis=0)).max() < 0.03
    assert np.abs(diff).max() < 0.3
    late = tr.t[:n] > 2.0
    assert np.sqrt((diff[late] ** 2).mean(axis=0)).max() < 0.02
    assert np.abs(diff[late]).max() < 0.05
    path = np.linalg.norm(tr.qpos[n - 1, :2] - te.qpos[n - 1, :2])
    assert path < 0.15 * np.linalg.norm(te.qpos[n - 1, :2])
    ws = np.array([rollers.wheel_slip(model, a, b, plant) for a, b in zip(tr.qpos, tr.qvel)])
    assert np.sqrt((ws ** 2).mean()) < 0.03
    assert np.abs(ws[tr.t > 1.0]).max() < 5e-3
    bs = [rollers.ball_slip(a, b, plant.r_k) for a, b in zip(tr.qpos, tr.qvel)]
    assert max(np.linalg.norm(v) for v, _ in bs) < 1e-5
    assert max(abs(w) for _, w in bs) < 1e-4
    ga, gv = rollers.gear_error(model, tr.qpos, tr.qvel, plant)
    assert np.abs(gv).max() < 0.6 and np.abs(gv[tr.t > 1.0]).max() < 0.01
    assert np.abs(ga).max() < 2e-3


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
    the yaw overshoot past 80 deg and back; rim slip up to 0.14 m/s while saturated."""
    a = math.radians(10.0)
    sim = get_robot("kugle").make_simulation(
        params,
        rollers.on_rollers_state(SlidingModeController.from_params(params, reference=ConstantReference())),
        model=model)
    sim.set_state(*rollers.initial_state(params, model, quaternion_from_euler(a, -a, a)))
    tr = sim.run(6.0)
    assert not tr.diverged, tr.divergence_reason
    rpy = np.degrees([euler_from_quaternion(q[10:14]) for q in tr.qpos])
    assert np.abs(rpy[tr.t > 2.0, :2]).max() < 0.1
    assert rpy[:, 2].max() > 80.0 and np.abs(rpy[tr.t > 5.0, 2]).max() < 1.0
