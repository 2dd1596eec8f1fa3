"""The runner: the controller runs in MuJoCo's control callback at its own rate with a zero-order hold."""

import math

import mujoco
import numpy as np
import pytest

from cubli_mj.simulation import MotorLimits, control_callback


class CountingController:
    """Records when it was called and returns a small torque that changes with every call."""

    name = "counting"

    def __init__(self):
        self.calls = []

    def reset(self):
        self.calls.clear()

    def __call__(self, t, qpos, qvel):
        self.calls.append(t)
        k = len(self.calls) % 7 - 3  # small, bounded, different from the previous call's
        return [1e-3 * k, -1e-3 * k, 0.0]


def make(cubli, params, controller, **sets):
    # gravity off: the test torques must not topple the Cubli past the divergence limit
    p = params.with_overrides({"friction.enabled": False, "environment.gravity": 0.0, **sets})
    sim = cubli.make_simulation(p, controller)
    qpos, qvel = cubli.initial_state(p, 0.0, None)
    sim.set_state(qpos, qvel)
    return sim


@pytest.mark.parametrize("timestep, rate", [(1e-3, 1000.0), (2.5e-4, 1000.0), (1e-3, 200.0), (5e-4, 100.0)])
def test_control_rate_is_independent_of_the_physics_timestep(cubli, cubli_params, timestep, rate):
    c = CountingController()
    sim = make(cubli, cubli_params, c, **{"simulation.timestep": timestep, "controller.rate_hz": rate,
                                          "simulation.record_rate_hz": 1.0 / timestep})
    traj = sim.run(0.5)
    assert len(c.calls) == round(0.5 * rate)  # ticks at 0, 1/rate, ... < 0.5 s
    assert np.allclose(np.diff(c.calls), 1.0 / rate, atol=1e-9)
    # zero-order hold: ctrl is piecewise constant, changing only at the ticks
    changes = traj.t[1:][np.any(np.diff(traj.ctrl, axis=0) != 0, axis=1)]
    assert np.allclose(changes, np.array(c.calls[1:len(changes) + 1]), atol=1e-9)


def test_every_rk4_stage_sees_the_held_input(cubli, cubli_params):
    """With the input held, the callback-driven run equals an RK4 run with ctrl set before each step."""
    c = CountingController()
    sim = make(cubli, cubli_params, c)
    traj = sim.run(0.05)
    m = sim.model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = traj.qpos[0], traj.qvel[0]
    for k in range(len(traj.t) - 1):
        d.ctrl[:] = traj.ctrl[k]
        mujoco.mj_step(m, d)
        assert np.allclose(d.qpos, traj.qpos[k + 1], atol=1e-14), k


def test_callback_is_cleared_after_a_run_and_after_an_error(cubli, cubli_params):
    class Failing(CountingController):
        def __call__(self, t, qpos, qvel):
            raise ValueError("boom")

    make(cubli, cubli_params, CountingController()).run(0.01)
    assert mujoco.get_mjcb_control() is None
    with pytest.raises(ValueError):
        make(cubli, cubli_params, Failing()).run(0.01)
    assert mujoco.get_mjcb_control() is None
    with control_callback(lambda m, d: None):
        with pytest.raises(RuntimeError):
            with control_callback(lambda m, d: None):
                pass
    assert mujoco.get_mjcb_control() is None


def test_motor_limits():
    lim = MotorLimits(torque_limit=0.5, no_load_speed=700.0)
    out = [0.0] * 3
    lim.apply([2.0, -2.0, 0.1], [0.0, 0.0, 0.0], out)
    assert out == [0.5, -0.5, 0.1]
    lim.apply([2.0, 2.0, -2.0], [350.0, -350.0, -700.0], out)
    assert out == [0.25, 0.5, 0.0]  # accelerating at half the no-load speed: half the torque; braking: full


def test_wheels_cannot_be_driven_past_the_no_load_speed(cubli, cubli_params):
    class FullTorque(CountingController):
        def __call__(self, t, qpos, qvel):
            return [0.5, 0.0, 0.0]

    sim = make(cubli, cubli_params, FullTorque())
    traj = sim.run(3.0)
    w1 = traj.qvel[:, 3]
    assert w1.max() < cubli_params.motor.no_load_speed
    assert w1[-1] > 0.95 * cubli_params.motor.no_load_speed


def test_wheel_drag_is_applied_inside_the_step(cubli, cubli_params):
    """(4.123)'s drag c_d w|w| slows a free wheel, with friction on and gravity off, as integrated exactly."""
    from cubli_mj.controllers.zero import ZeroTorque

    p = cubli_params.with_overrides({"environment.gravity": 0.0, "friction.coulomb": 0.0, "friction.viscous": 0.0})
    sim = cubli.make_simulation(p, ZeroTorque(3))
    w0 = 500.0
    qpos, _ = cubli.initial_state(p, 0.0, None)
    sim.set_state(qpos, np.array([0, 0, 0, w0, 0, 0]))
    traj = sim.run(1.0)
    # absolute wheel spin obeys I_w dW/dt = -c_d w|w| with w the relative rate; with the body nearly still
    # the relative rate ~ W: W(t) = W0 / (1 + c_d W0 t / I_w) to first order in I_w / I_c-bar
    I_w, c_d = p.wheel.inertia_axial, p.friction.drag
    absolute = traj.qvel[-1, 3] + traj.qvel[-1, 0]
    expected = w0 / (1 + c_d * w0 * 1.0 / I_w)
    assert w0 - absolute > 30.0  # a real slowdown (about 33 rad/s)
    assert math.isclose(absolute, expected, rel_tol=2e-2)
