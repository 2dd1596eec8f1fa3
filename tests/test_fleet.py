"""The fleet engine (cubli_mj/fleet.py): batched laws equal their scalar form, and K runs stepped together on
MuJoCo's threads equal the same K runs through the control-callback path (Sim.run), for every robot and shipped
controller."""

from __future__ import annotations

import numpy as np
import pytest
from fleet_checks import own_laws_run_as_one

import cubli_mj
from cubli_mj.fleet import Elementwise, Fleet, OnePerRun, _RunLimits, limit_torques
from cubli_mj.params import ParamError
from cubli_mj.robots import ROBOTS, get_robot
from cubli_mj.robots.cubli_contact.robot import JUMP_CONTROLLERS
from cubli_mj.simulation import MotorLimits

#: every robot x controller but those that brake (the jump-up: its brakes are Python, which a fleet refuses,
#: tests/test_cubli_jump.py)
PAIRS = [(robot, controller) for robot in ROBOTS for controller in get_robot(robot).controllers
         if controller not in JUMP_CONTROLLERS]
#: the shipped laws written elementwise (run by the fleet as they are); the others run one instance per run
ELEMENTWISE = {(r, c) for r in ("cubli", "cubli-contact")
               for c in ("nonlinear", "nonlinear-angle", "nonlinear-attitude", "linear", "backstepping")} | {
    ("pendulum6dof", c) for c in ("lqr", "lqr-exact", "lqr-exact-wheels")} | {
    ("kugle", c) for c in ("smc", "lqr", "velocity-lqr")}


def random_states(n: int, seed: int = 0):
    """Random states of a body on a ball joint with three wheels (the Cubli's and the pendulum's layout)."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    qpos = np.hstack([q, rng.uniform(-50.0, 50.0, (n, 3))])  # wheel angles [rad]
    qvel = np.hstack([rng.normal(0.0, 3.0, (n, 3)), rng.uniform(-700.0, 700.0, (n, 3))])
    qvel[:10, 3:] = 0.0  # wheels at rest: the friction compensation's sign(0)
    return qpos, qvel


# (the Kugle's state is laid out otherwise: its laws are checked at random states in tests/test_fleet_kugle.py;
# cubli-contact's laws are the Cubli's behind a slice, which the fleet-against-single-runs test covers)
@pytest.mark.parametrize("robot, name, overrides", sorted(
    [(r, c, ()) for r, c in ELEMENTWISE if r not in ("kugle", "cubli-contact")] + [("cubli", c, ("controller.reference=min_jerk_yaw",))
                                            for r, c in ELEMENTWISE if r == "cubli" and c != "backstepping"]))
def test_elementwise_laws_equal_their_scalar_form(robot, name, overrides):
    """At 1,000 random states and times the law on arrays equals the law on floats to 1e-12 (relative to the
    torque's size): the same code, so only the few array functions of cubli_mj/elementwise.py could differ."""
    params = cubli_mj.load_params(robot, overrides=overrides)
    law = get_robot(robot).make_controller(name, params)
    assert law.elementwise
    qpos, qvel = random_states(1000)
    batched = Elementwise(law)
    for t in (0.0, 1.7, 3.2):
        scalar = np.array([list(law(t, q.tolist(), v.tolist())) for q, v in zip(qpos, qvel)])
        together = batched(t, qpos, qvel, np.arange(len(qpos)))
        assert together.shape == (1000, 3)
        assert np.abs(together - scalar).max() <= 1e-12 * max(1.0, np.abs(scalar).max())


@pytest.mark.parametrize("largest_torque, fastest", [(1.0, 900.0), (0.2, 300.0), (0.2852, 300.0), (0.29, 300.0)],
                         ids=["many-limited", "none-limited", "just-within-the-shortcut", "just-past-it"])
def test_batched_motor_limits_equal_the_scalar_ones(largest_torque, fastest):
    """Past the limits, below every one of them (limit_torques' shortcut), and at the edge of the shortcut."""
    limits = MotorLimits(0.5, 702.67)
    rng = np.random.default_rng(1)
    tau = rng.uniform(-largest_torque, largest_torque, (2000, 3))
    speed = rng.uniform(-fastest, fastest, (2000, 3))
    speed[:5] = 0.0
    expected = np.empty_like(tau)
    for k in range(len(tau)):
        row = [0.0] * 3
        limits.apply(tau[k].tolist(), speed[k].tolist(), row)
        expected[k] = row
    assert np.array_equal(limit_torques(limits, tau, speed), expected)
    per_run = _RunLimits(np.full((2000, 1), 0.5), np.full((2000, 1), 702.67))
    assert np.array_equal(limit_torques(per_run, tau, speed), expected)


@pytest.mark.parametrize("robot, controller", PAIRS)
def test_a_fleet_equals_the_same_runs_one_by_one(robot, controller):
    """Three starts (the controller's own, half of it, 1.3 times it) over 5 s: the fleet's qpos at every control
    tick equals Sim.run's to 1e-9, and the same runs diverge (the open-loop ones, and any start too far)."""
    fleet = Fleet(robot, 3, controller=controller, nthread=2)
    start = fleet.robot.start_tilt_deg(controller)
    tilts = [start, 0.5 * start, 1.3 * start]
    result = fleet.run(5.0, tilt_deg=tilts, record=True)
    assert isinstance(fleet.law, Elementwise if (robot, controller) in ELEMENTWISE else OnePerRun)
    for k, tilt in enumerate(tilts):
        single = cubli_mj.make(robot, controller=controller).run(5.0, tilt_deg=tilt)
        assert bool(result.diverged[k]) == single.summary["diverged"]
        at_ticks = single["qpos"][::fleet.steps_per_tick]
        assert np.abs(result.trajectory_qpos[k, :len(at_ticks)] - at_ticks).max() < 1e-9


def test_fleet_metrics_are_the_summaries():
    """At the Cubli's 1 kHz the ticks are the single path's samples: the per-run metrics equal the summary's."""
    tilts = [10.0, 4.0, 25.0]
    result = Fleet("cubli", 3, nthread=2).run(5.0, tilt_deg=tilts)
    for k, tilt in enumerate(tilts):
        s = cubli_mj.make("cubli").run(5.0, tilt_deg=tilt).summary
        assert result.initial_tilt_deg[k] == pytest.approx(s["initial_tilt_deg"], abs=1e-9)
        assert result.final_tilt_deg[k] == pytest.approx(s["final_tilt_deg"], abs=1e-7)
        assert result.max_tilt_deg[k] == pytest.approx(s["max_tilt_deg"], abs=1e-9)
        assert result.settling_time_s[k] == pytest.approx(s["settling_time_s"], abs=1e-9)
        assert result.max_abs_torque_Nm[k] == pytest.approx(s["max_abs_torque_Nm"], abs=1e-9)
        assert result.max_abs_wheel_speed_rad_s[k] == pytest.approx(s["max_abs_wheel_speed_rad_s"], abs=1e-6)
        assert np.allclose(result.final_wheel_speed_rad_s[k], s["final_wheel_speed_rad_s"], atol=1e-6)
    assert result.recovered.tolist() == [True, True, True]


def test_threads_do_not_change_the_numbers():
    states = Fleet("pendulum6dof", 4, nthread=1).initial_states([5.0, 2.0, 8.0, 11.0])
    one = Fleet("pendulum6dof", 4, nthread=1).run(2.0, states=states)
    two = Fleet("pendulum6dof", 4, nthread=2).run(2.0, states=states)
    assert np.array_equal(one.qpos, two.qpos) and np.array_equal(one.diverged, two.diverged)


class UserPD:
    """A user's controller, not written elementwise (too weak to hold the Cubli up: it falls, in both paths)."""

    def reset(self):
        pass

    def __call__(self, t, qpos, qvel):
        return [-(-2.0 * qpos[1 + k] - 0.3 * qvel[k]) - 0.001 * qvel[3 + k] for k in range(3)]


def test_a_users_controller_in_a_fleet():
    """Any controller runs one instance per run (make_controller), equal to the single path; an object alone is
    refused unless elementwise, since a stateful law cannot be shared between runs."""
    made = []

    def make_controller():
        made.append(UserPD())
        return made[-1]

    result = Fleet("cubli", 2, make_controller=make_controller).run(1.0, tilt_deg=[10.0, 5.0], record=True)
    assert len(made) == 3  # one to build the fleet, one per run
    single = cubli_mj.make("cubli", controller=UserPD()).run(1.0, tilt_deg=5.0)
    assert single.summary["diverged"] and result.diverged[1]
    assert np.array_equal(result.trajectory_qpos[1, :len(single["qpos"])], single["qpos"])
    with pytest.raises(ParamError, match="make_controller"):
        Fleet("cubli", 2, controller=UserPD())


def test_per_run_model_values_against_the_nominal_controller():
    """Run i's structure is 10 % heavier or lighter than the controller's model: each run equals a single run of
    that perturbed MuJoCo model under the nominal controller (mj_setConst applied alike)."""
    import mujoco

    fleet = Fleet("cubli", 3, nthread=2)
    body = fleet.model.body("cubli").id
    scale = np.array([0.9, 1.0, 1.1])
    fleet.per_run("body_mass")[:, body] *= scale
    result = fleet.run(2.0, tilt_deg=10.0)
    assert len({round(float(x), 12) for x in result.qpos[:, 4]}) == 3  # the plants differ
    for k in range(3):
        sim = cubli_mj.make("cubli")
        sim.model.body_mass[body] *= scale[k]
        mujoco.mj_setConst(sim.model, sim.data)
        single = sim.run(2.0, tilt_deg=10.0)
        assert np.abs(result.qpos[k] - single["qpos"][-1]).max() < 1e-9


@pytest.mark.parametrize("robot, controller", [("cubli", "nonlinear"), ("kugle", "lqr")])
def test_disturbances_in_a_fleet_equal_the_single_path(robot, controller):
    """Per-run pushes and motor offsets: each run equals Sim.run with the same disturbances, bit for bit. The
    Kugle's 200 Hz ticks span five physics steps, so its push starting off the tick grid (0.2031 s) is set step
    by step within that tick, as the single path sets it at each physics step."""
    from cubli_mj.disturbances import Disturbances, MotorOffset, Push

    both = Disturbances(pushes=(Push(0.5, 0.0725, torque=(0.3, -0.2, 0.1)),),
                        motor_offsets=(MotorOffset((0.05, 0.05, 0.05), 0.3, 0.2),))
    push = Disturbances(pushes=(Push(0.2031, 0.05, torque=(-0.4, 0.1, 0.0)),))
    fleet = Fleet(robot, 3, controller=controller, nthread=2)
    tilts = [2.0, 3.0, 1.0]
    result = fleet.run(1.5, tilt_deg=tilts, disturbances=[both, push, None], record=True)
    for k, (tilt, shock) in enumerate(zip(tilts, [both, push, None])):
        single = cubli_mj.make(robot, controller=controller).run(1.5, tilt_deg=tilt, disturbances=shock)
        at_ticks = single["qpos"][::fleet.steps_per_tick]
        assert np.array_equal(result.trajectory_qpos[k, :len(at_ticks)], at_ticks)
    calm = cubli_mj.make(robot, controller=controller).run(1.5, tilt_deg=tilts[0])
    assert np.abs(result.qpos[0] - calm["qpos"][-1]).max() > 1e-3  # the disturbances made a difference


def test_a_run_mujoco_reset_is_reported_diverged():
    """A push far beyond anything physical makes MuJoCo's acceleration non-finite; MuJoCo then resets that run
    to the model's default state, upright and at rest, which must not count as a recovery."""
    from cubli_mj.disturbances import Disturbances, Push

    hit = Disturbances(pushes=(Push(0.1, 0.002, torque=(1e15, 0.0, 0.0)),))
    result = Fleet("pendulum6dof", 2, nthread=2).run(1.0, tilt_deg=2.0, disturbances=[hit, None])
    assert result.final_tilt_deg[0] < 0.1  # it does look upright
    assert result.diverged.tolist() == [True, False] and not result.recovered[0]
    assert "mjWARN_BADQACC" in result.divergence_reason[0] and result.divergence_reason[1] == ""


def test_a_sensor_offset_is_refused_in_a_fleet():
    from cubli_mj.disturbances import Disturbances, SensorOffset

    with pytest.raises(ParamError, match="sensor offset"):
        Fleet("cubli", 2).run(0.1, disturbances=Disturbances(sensor=SensorOffset((0.01, 0.0, 0.0))))


@pytest.mark.parametrize("controller", ["nonlinear", "linear"])
def test_each_runs_controller_from_its_own_parameters(controller):
    """controller_params: run i's law is built from its own parameter set (here the thesis's and the exact gains,
    and a nominal model 10 % heavier than the plant) while every run's MuJoCo model is the nominal one; the n
    elementwise laws run as one (stack) and each run equals Sim.run with its own law, bit for bit."""
    from cubli_mj.fleet import stack

    base = cubli_mj.load_params("cubli")
    changes = [{"controller.gain_model": "thesis"}, {"controller.gain_model": "exact"}, {"structure.mass": 0.44}]
    own = [base.with_overrides(c) for c in changes]
    result = own_laws_run_as_one("cubli", controller, own, base, 2.0, 8.0)
    assert len({float(x) for x in result.qpos[:, 4]}) == 3  # the three laws differ
    with pytest.raises(ParamError, match="reference"):  # a law's structure cannot vary, only its numbers
        stack([get_robot("cubli").make_controller(controller, base.with_overrides(r))
               for r in ({"controller.reference": "q_u"}, {"controller.reference": "sine_yaw"})])


def test_pendulum_runs_controllers_from_their_own_parameters():
    """The pendulum's LQR skips its gains' exact zeros (PendulumLQR._terms): stacked over runs whose wheel gains
    and phi sensor offsets differ (numbers; its gain matrices cannot vary, stack refuses them), each run still
    equals Sim.run with its own law, bit for bit."""
    base = cubli_mj.load_params("pendulum6dof")
    changes = [{}, {"controller.wheel_gain_fraction": 0.3}, {"controller.phi_sensor_offset_deg": 1.0}]
    own = [base.with_overrides(c) for c in changes]
    result = own_laws_run_as_one("pendulum6dof", "lqr-exact-wheels", own, base, 1.0, 4.0)
    assert len({float(x) for x in result.qpos[:, 4]}) == 3  # the three laws differ
    with pytest.raises(ParamError, match="differs between the runs"):  # another mass: another A and K
        Fleet("pendulum6dof", 2, controller="lqr-exact-wheels",
              controller_params=[base, base.with_overrides({"pendulum.mass": 1.1})])


def test_each_run_on_its_own_plant():
    """plant_params: run i steps the MuJoCo model built from its own parameters (a heavier structure, a centre of
    mass off the diagonal, weaker motors) under the nominal controller; each equals Sim.run of that plant with the
    nominal law, bit for bit, and the weaker motors' limit binds."""
    base = cubli_mj.load_params("cubli")
    changes = [{"structure.mass": 0.44}, {"structure.com_offset": [0.003, -0.002, 0.0]}, {"motor.torque_limit": 0.2}]
    plants = [base.with_overrides(c) for c in changes]
    fleet = Fleet("cubli", 3, plant_params=plants, nthread=2)
    result = fleet.run(2.0, tilt_deg=12.0, record=True)
    for k, plant in enumerate(plants):
        law = fleet.robot.make_controller("nonlinear", base)
        single = cubli_mj.make("cubli", controller=law, params=plant).run(2.0, tilt_deg=12.0)
        assert np.array_equal(result.trajectory_qpos[k, :len(single["qpos"])], single["qpos"])
    assert result.max_abs_torque_Nm[2] == pytest.approx(0.2) and result.max_abs_torque_Nm[0] > 0.25
    with pytest.raises(ParamError, match="plant_params"):
        fleet.per_run("body_mass")


def test_a_fleet_on_the_estimators_equals_the_single_runs():
    """estimator="complementary": every run's controller acts on the firmware's estimates from its own noisy
    sensors (noise seeds 3, 4, 5), in closed loop over 3 s; each run equals Sim.run with that seed, bit for bit,
    and the seeds make the runs differ."""
    tilts, seeds = [8.0, 8.0, 10.0], [3, 4, 5]
    fleet = Fleet("cubli", 3, controller="nonlinear", estimator="complementary", nthread=2)
    result = fleet.run(3.0, tilt_deg=tilts, seeds=seeds, record=True)
    for k, (tilt, seed) in enumerate(zip(tilts, seeds)):
        single = cubli_mj.make("cubli", controller="nonlinear", estimator="complementary").run(3.0, tilt_deg=tilt,
                                                                                               seed=seed)
        assert np.array_equal(result.trajectory_qpos[k], single["qpos"])
    assert not np.array_equal(result.qpos[0], result.qpos[1])  # the same start, other noise
    with pytest.raises(ParamError, match="no form for a fleet"):
        Fleet("kugle", 2, estimator="qekf")


def test_per_run_nominal_models_of_the_kugles_laws():
    """The Kugle's SMC built from three body masses runs as one law (plant constants cached on some runs' plants
    only are left for the stacked one to compute), each run equal to its single run; the LQR's gain matrices
    differ with the mass, which a run axis cannot be added to safely, so that is refused by name."""
    base = cubli_mj.load_params("kugle")
    own = [base.with_overrides({"body.mass": base.body.mass * s}) for s in (0.9, 1.0, 1.15)]
    own_laws_run_as_one("kugle", "smc", own, base, 1.0, 4.0)
    with pytest.raises(ParamError, match="only numbers may vary"):
        Fleet("kugle", 3, controller="lqr", controller_params=own)


def test_the_elementwise_functions_give_nan_for_infinities():
    import math

    from cubli_mj import elementwise

    x = np.array([0.5, np.inf, -np.inf, np.nan])
    for f in (elementwise.sin, elementwise.cos):
        out = f(x)
        assert out[0] == getattr(math, f.__name__)(0.5) and np.isnan(out[1:]).all()


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python-loop"])
def test_the_elementwise_functions_give_libms_bits_on_arrays(compiled, monkeypatch):
    """On an array, each function gives, entry by entry, the bits of the math module on the float (libm's, which
    the single path's laws call), whether through the compiled loops or, without a C compiler, a Python loop; a
    finite value outside the domain raises as math does, an infinite one gives NaN."""
    import math

    from cubli_mj import elementwise

    if not compiled:
        monkeypatch.setattr(elementwise, "_libm", lambda: None)
    else:
        assert elementwise._libm() is not None  # this machine has a compiler: the compiled loops are tested
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.uniform(-1.0, 1.0, 2000), [0.0, -0.0, 1.0, -1.0, 1e-300, 5e-324]])
    wide = np.concatenate([rng.normal(0.0, 1e3, 2000), [1e300, -1e300, 0.0]])
    for f, values in ((elementwise.sin, wide), (elementwise.cos, wide), (elementwise.asin, x),
                      (elementwise.acos, x)):
        expected = np.array([getattr(math, f.__name__)(v) for v in values])
        assert f(values).tobytes() == expected.tobytes(), f.__name__
        assert f(values[:2000].reshape(2, -1)).tobytes() == expected[:2000].tobytes()
    s, c = elementwise.sincos(wide)
    assert s.tobytes() == elementwise.sin(wide).tobytes() and c.tobytes() == elementwise.cos(wide).tobytes()
    assert elementwise.sincos(0.25) == (math.sin(0.25), math.cos(0.25))
    y = rng.normal(size=wide.size)
    expected = np.array([math.atan2(a, b) for a, b in zip(y, wide)])
    assert elementwise.atan2(y, wide).tobytes() == expected.tobytes()
    with pytest.raises(ValueError, match="domain"):
        elementwise.asin(np.array([0.5, 1.0 + 1e-12]))
    assert np.isnan(elementwise.acos(np.array([np.inf, np.nan]))).all()

