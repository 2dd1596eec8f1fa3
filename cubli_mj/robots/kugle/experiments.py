"""Jespersen (seed 002), the Kugle ballbot: the balance controller's simulations of Chapter 10 and the
sliding-mode / balance-LQR comparison of §13.1, as experiments (see :mod:`cubli_mj.experiments`), on the
``thesis`` MuJoCo model.

Set-up common to all (§10.2, §13): the controller runs at 200 Hz with a zero-order hold behind the 1.6 N m limit
and is built from the NOMINAL parameters (models/kugle.toml, Table 2.1, centre of mass aligned (10.2)); the
simulated plant may differ (the changed plant of §10.3: M_b + 2 kg, J_bx, J_by, J_bz x 2). The SMC uses the
aggressive gains (10.1) and the quaternion-derivative surface (8.20); the LQR the (P.33) weights. Differences
from the thesis's Simulink runs: no friction anywhere (the thesis's plant had 0.001), the controllers see the
true state (the thesis's Ch. 10 runs go through noise-free QEKF/VEKF estimators), and the plant is MuJoCo's.
The thesis's figures were lost in the text conversion: what they show is known from the text and captions only,
so claims about a curve's look are ``not_comparable`` with the measured value reported.

The scenario set-up (references, start states, the changed plant, the controllers, the measurements) lives
here and is what ``tests/test_kugle_scenarios.py`` and ``tests/test_kugle_ch13.py`` assert on; their docstrings
hold the measured tables. Known differences: docs/errata.md K2 (the drift of (10.5)), K3 (the sine's < 0.1 deg),
K5 (Ch. 13's 2x and 20 s).
"""

from __future__ import annotations

import contextvars
import functools
import math
from dataclasses import dataclass

import numpy as np

from cubli_mj import experiments as ex
from cubli_mj.controllers.kugle.lqr import BalanceLQR
from cubli_mj.controllers.kugle.references import ChirpReference
from cubli_mj.controllers.kugle.smc import (
    ConstantReference,
    SineReference,
    SlidingModeController,
    euler_from_quaternion,
    quaternion_from_euler,
)
from cubli_mj.disturbances import Disturbances, Push
from cubli_mj.robots.kugle import crosscheck_exact
from cubli_mj.robots.kugle.analytic import KugleAnalytic
from cubli_mj.robots.kugle.conventions import OnThesisState
from cubli_mj.robots.kugle.exact_analytic import KugleExactAnalytic, yaw_inertia
from cubli_mj.robots.kugle.plant import KuglePlant
from cubli_mj.robots.kugle.robot import ROBOT, variant

SOURCE = "Jespersen"
SINE = dict(amplitude=math.radians(3.0), frequency=0.5)    # §10.4 / §13.1
CHIRP = dict(amplitude=math.radians(2.0), f0=0.5, k=0.05)  # §10.5 / §13.1, (10.3)
START_DEG = 10.0        # §10.3: (roll, pitch, yaw) = (10, -10, 10) deg
SMALL_START_DEG = 2.0   # §13.1.1: (2, -2, 2) deg
STEP_DURATION = 5.0     # s, §10.3
SINE_DURATION = 8.0     # s: four periods after the 2 s transient
CHIRP_DURATION = 24.0   # s: past the thesis's 22.5 s loss of tracking
DRIFT_DURATION = 6.0    # s, §10.6
TRANSIENT = 2.0         # s: the start-up transient; tracking errors are measured after it
DRIFT_FIT = (3.0, 6.0)  # s: window of the acceleration fit (steady from about 1.5 s)


# --- the plant ---------------------------------------------------------------------------------------------------

#: the MuJoCo model the experiments simulate: "thesis" (the thesis's model, its numbers and today's verdicts) or
#: "exact" (the wheels' spin with the body's rotation, docs/errata.md K4); set for a whole experiment by
#: :func:`on_plant`. The controllers are built from the same parameters either way (their model is the thesis's).
PLANT_MODEL = contextvars.ContextVar("kugle_plant_model", default="thesis")


def base_params(overrides=()):
    """models/kugle.toml on the experiments' plant model (:data:`PLANT_MODEL`)."""
    return ex.base_params("kugle", (f"model.variant={PLANT_MODEL.get()}", *overrides))


def on_plant(model: str, experiment):
    """``experiment`` (a function returning an Outcome) run with every plant built as the ``model`` variant."""
    @functools.wraps(experiment)
    def run():
        token = PLANT_MODEL.set(model)
        try:
            return experiment()
        finally:
            PLANT_MODEL.reset(token)
    return run


def body_quaternion(qpos):
    return ROBOT.body_quaternion(qpos)


# --- the scenarios -------------------------------------------------------------------------------------------


def changed_plant(params):
    """§10.3 / §10.4 / §13.1.1's changed plant: M_b + 2 kg, J_bx, J_by, J_bz x 2 ([body] mass, inertia_x/y/z)."""
    b = params.body
    return params.with_overrides({"body.mass": b.mass + 2.0, "body.inertia_x": 2.0 * b.inertia_x,
                                  "body.inertia_y": 2.0 * b.inertia_y, "body.inertia_z": 2.0 * b.inertia_z})


def measured_com(params):
    """§10.6: Table 2.1's centre of mass p_COM = [-0.02, -3.21, 421.2] mm instead of the aligned (10.2)."""
    return params.with_overrides({"body.com": "measured"})


def sine_reference() -> SineReference:
    return SineReference(**SINE)


def chirp_reference() -> ChirpReference:
    return ChirpReference(**CHIRP)


class Logged:
    """:class:`OnThesisState` that also keeps the time and (for the SMC) the sliding variable S of every control
    sample (the runner calls it at the control rate)."""

    def __init__(self, controller, to_thesis_state):
        self.inner = OnThesisState(controller, to_thesis_state)
        self.name, self.gains = self.inner.name, self.inner.gains
        self.t, self.S = [], []

    def reset(self) -> None:
        self.inner.reset()
        self.t, self.S = [], []

    def __call__(self, t, qpos, qvel):
        tau = self.inner(t, qpos, qvel)
        self.t.append(t)
        S = getattr(self.inner.controller, "S", None)
        if S is not None:
            self.S.append(S.copy())
        return tau


def make_controller(name: str, nominal, reference, plant_params) -> Logged:
    """The SMC ("smc": (10.1), (8.20); "smc-ff": the same with the reference acceleration fed forward, ours, not
    the thesis's) or the balance LQR ("lqr": (P.33)) built from ``nominal`` parameters, fed from the model of
    ``plant_params``."""
    to_thesis_state = variant(plant_params).thesis_state
    if name in ("smc", "smc-ff"):
        return Logged(SlidingModeController.from_params(nominal, reference=reference, feedforward=name == "smc-ff"),
                      to_thesis_state)
    if name == "lqr":
        return Logged(BalanceLQR(KuglePlant.from_params(nominal), reference=reference,
                                 rate_hz=nominal.controller.rate_hz), to_thesis_state)
    raise ValueError(f"unknown Kugle controller {name!r} (smc, lqr)")


def start_state(plant_params, start_deg: float):
    """MuJoCo (qpos, qvel) at rest with (roll, pitch, yaw) = (a, -a, a) deg, ball at the origin (§10.3)."""
    a = math.radians(start_deg)
    x0 = KugleAnalytic.state(q=quaternion_from_euler(a, -a, a))
    return variant(plant_params).from_thesis_state(plant_params, x0)


@dataclass
class ScenarioRun:
    """One scenario on MuJoCo: the simulation (trajectory, summary, log), roll/pitch/yaw [deg] per sample, the
    reference, the controller's gains, and per control sample its time ``ts`` and (SMC) sliding variable ``S``
    (None for the LQR)."""

    sim: ex.SimRun
    rpy: np.ndarray
    reference: object
    gains: object
    ts: np.ndarray
    S: np.ndarray | None

    @property
    def traj(self):
        return self.sim.trajectory

    @property
    def t(self):
        return self.sim.trajectory.t

    def roll_reference(self) -> np.ndarray:
        """The reference roll [deg] per sample (0 for a constant reference)."""
        angle = getattr(self.reference, "angle", None)
        return np.degrees([angle(t) for t in self.t]) if angle else np.zeros(len(self.t))


def _panels(reference, keep: dict):
    """The run's plot panels for run.rrd; puts roll/pitch/yaw [deg] into ``keep["rpy"]`` (computed once)."""
    def panels(params, traj):
        rpy = keep["rpy"] = np.degrees([euler_from_quaternion(body_quaternion(q)) for q in traj.qpos])
        angle = getattr(reference, "angle", None)
        roll_ref = np.degrees([angle(t) for t in traj.t]) if angle else np.zeros(len(traj.t))
        return {
            "roll, pitch, yaw [deg]": {"roll": rpy[:, 0], "roll_ref": roll_ref, "pitch": rpy[:, 1], "yaw": rpy[:, 2]},
            "roll error [deg]": {"roll_error": rpy[:, 0] - roll_ref},
            "motor torques [N m]": {f"tau_{k}": traj.ctrl[:, k] for k in range(3)},
            "ball velocity [m/s]": {"vx": traj.qvel[:, 0], "vy": traj.qvel[:, 1]},
            "ball position [m]": {"x": traj.qpos[:, 0], "y": traj.qpos[:, 1]},
        }
    return panels


def run_scenario(label: str, controller: str, plant_params, nominal_params, reference, start_deg: float,
                 duration: float) -> ScenarioRun:
    """The MuJoCo model of ``plant_params`` at rest at (a, -a, a) deg under ``controller`` built from
    ``nominal_params`` tracking ``reference``, for ``duration`` seconds."""
    ctrl = make_controller(controller, nominal_params, reference, plant_params)
    keep = {}
    sim = ex.logged_run("kugle", label, duration, controller_object=ctrl, params=plant_params,
                      state=start_state(plant_params, start_deg), series=_panels(reference, keep))
    return ScenarioRun(sim, keep["rpy"], reference, ctrl.gains, np.array(ctrl.t), np.array(ctrl.S) if ctrl.S else None)


#: the plants and controller models of the scenarios, by name; "clip-only" is the thesis's motor model (§10.2:
#: the 1.6 N m clip and nothing else), without models/kugle.toml's speed-torque line (no-load 145 rad/s at the
#: wheel), which takes up to 15 % off the torque in the (10, -10, 10) deg reaching phase
PLANTS = {"nominal": lambda p: p, "changed": changed_plant, "com": measured_com,
          "clip-only": lambda p: p.with_overrides({"motor.max_speed": 1e9})}
REFERENCES = {"zero": ConstantReference, "sine": sine_reference, "chirp": chirp_reference}


def scenario(controller: str, reference: str, start_deg: float, duration: float, plant: str = "nominal",
             model: str = "nominal") -> ScenarioRun:
    """A named scenario: ``controller`` (see :func:`make_controller`) built from the ``model`` parameters (a :data:`PLANTS`
    name applied to models/kugle.toml) on the ``plant`` ones (as the :data:`PLANT_MODEL` variant), tracking the
    :data:`REFERENCES` ``reference`` from (a, -a, a) deg at rest. Runs are deterministic, so each is computed once
    per process and shared by the experiments and the tests that read it (do not modify the result)."""
    return _scenario(controller, reference, start_deg, duration, plant, model, PLANT_MODEL.get())


@functools.lru_cache(maxsize=None)
def _scenario(controller, reference, start_deg, duration, plant, model, plant_model) -> ScenarioRun:
    base = base_params()
    label = f"{controller} {reference} {plant} plant from {start_deg:g} deg" + (
        f" ({model} model)" if model != "nominal" else "") + ("" if plant_model == "thesis" else f", {plant_model}")
    return run_scenario(label, controller, PLANTS[plant](base), PLANTS[model](base), REFERENCES[reference](),
                        start_deg, duration)


# --- measurements ----------------------------------------------------------------------------------------------


def roll_error(run: ScenarioRun, after: float = TRANSIENT, before: float | None = None) -> float:
    """Peak |roll - roll_ref| [deg] over after <= t < before."""
    m = run.t >= after
    if before is not None:
        m &= run.t < before
    return float(np.abs(run.rpy[m, 0] - run.roll_reference()[m]).max())


def off_axis(run: ScenarioRun, after: float = TRANSIENT) -> float:
    """Peak |pitch|, |yaw| [deg] from ``after`` on (0 for a roll-only reference from upright, by symmetry)."""
    return float(np.abs(run.rpy[run.t >= after, 1:]).max())


def rms_torque(run: ScenarioRun, after: float = TRANSIENT) -> float:
    return float(np.sqrt((run.traj.ctrl[run.t >= after] ** 2).mean()))


def saturated(run: ScenarioRun) -> np.ndarray:
    """Per sample: some motor at the torque limit."""
    limit = run.sim.params.motor.torque_limit
    return np.abs(run.traj.ctrl).max(axis=1) >= limit - 1e-9


def first_saturation(run: ScenarioRun, after: float = TRANSIENT) -> float | None:
    """First time after ``after`` that a motor is at the torque limit (None if never)."""
    hit = saturated(run) & (run.t > after)
    return float(run.t[hit][0]) if hit.any() else None


def last_saturation(run: ScenarioRun) -> float | None:
    hit = saturated(run)
    return float(run.t[hit][-1]) if hit.any() else None


def tube_entries(run: ScenarioRun) -> list[float]:
    """Per sliding variable S_i, the first control sample inside its epsilon-tube [s]."""
    eps = np.array(run.gains.epsilon)
    inside = np.abs(run.S) < eps
    return [float(run.ts[np.argmax(inside[:, i])]) if inside[:, i].any() else None for i in range(3)]


def last_time_above(t, values, bound) -> float:
    """The last time any |value| exceeds ``bound`` (0 if never); ``values`` (N,) or (N, k)."""
    v = np.abs(np.asarray(values)).reshape(len(t), -1)
    bad = np.nonzero(np.any(v > bound, axis=1))[0]
    return 0.0 if len(bad) == 0 else float(t[bad[-1]])


def stabilizes(controller: str, plant: str, start_deg: float, duration: float = 4.0) -> bool:
    """Zero reference (§10.3) from (a, -a, a) on ``plant`` (a :data:`PLANTS` name) under the nominal
    ``controller``: not diverged and roll, pitch within 0.1 deg at the end."""
    run = scenario(controller, "zero", start_deg, duration, plant)
    return (not run.traj.diverged) and float(np.abs(run.rpy[-1, :2]).max()) < 0.1


def steady_acceleration(run: ScenarioRun, window=DRIFT_FIT) -> np.ndarray:
    """Ball acceleration [x'', y''] [m/s^2]: slope of a line fitted to the ball velocity over ``window``."""
    m = (run.t >= window[0]) & (run.t <= window[1])
    return np.array([np.polyfit(run.t[m], run.traj.qvel[m, k], 1)[0] for k in range(2)])


# --- the linear predictions the measurements are checked against -------------------------------------------------


def tilt_gain_and_input_map(params, axis: int):
    """Upright linearization of the analytic model's q-rows for body axis ``axis`` (0 roll, 1 pitch): the gravity
    term a = d(qdd_axis)/d(q_axis) [1/s^2] and the vee(qdd) rows of the input map g at upright (3 x 3)."""
    model = KugleAnalytic(KuglePlant.from_params(params))
    h = 1e-6
    q = np.array([math.cos(h / 2), 0.0, 0.0, 0.0])
    q[1 + axis] = math.sin(h / 2)
    f, _ = model.control_affine(model.state(q=q))
    f0, g0 = model.control_affine(model.state())
    return (f[3 + axis] - f0[3 + axis]) / math.sin(h / 2), g0[3:6]


def roll_sine_error_prediction(nominal_params, plant_params, gains, reference):
    """Peak roll error [deg] of the linear in-tube roll loop; returns (error, rho, a_n, a_p). With
    e = q1 - q1_ref, the nominal law makes the nominal model's qdd1 = -K e' - (eta/eps) S (reference acceleration
    neglected, §9.1); the plant delivers a fraction rho = (g_plant g_nominal^-1)_00 of it on top of its own
    gravity term a_p q1, the law cancelling a_n q1 of the nominal model:
    e'' + rho (K + p) e' + rho K p e - c e = c q1_ref - q1_ref'',  c = a_p - rho a_n, p = eta/eps.
    At rho = 1, a_p = a_n it is the (s + K)(s + p) loop of tests/test_kugle_smc.py (docs/errata.md K3)."""
    a_n, g_n = tilt_gain_and_input_map(nominal_params, 0)
    a_p, g_p = tilt_gain_and_input_map(plant_params, 0)
    rho = (g_p @ np.linalg.inv(g_n))[0, 0]
    K, p = gains.K[0], gains.eta[0] / gains.epsilon[0]
    w = 2 * math.pi * reference.frequency
    Q = math.sin(reference.amplitude / 2)  # q1_ref amplitude
    c = a_p - rho * a_n
    E = abs((c + w * w) * Q) / abs(-w * w + 1j * w * rho * (K + p) + rho * K * p - c)
    return math.degrees(2 * E), rho, a_n, a_p


def tilt_to_acceleration(params) -> float:
    """Steady ball acceleration per radian of COM tilt [m/s^2/rad], from the planar model (K.46)-(K.51) at
    constant tilt: row 1 gives tau = r_w M_11 a, row 2 then a = M_b g l / (M_b l + r_k (M_k + J_k/r_k^2 + M_b))
    (the J_w terms cancel). The thesis's c_q / 2 of (S.10)/(10.5), 7.265 (docs/errata.md K2)."""
    b, k = params.body, params.ball
    l, g = b.com_height, params.environment.gravity
    return b.mass * g * l / (b.mass * l + k.radius * (k.mass + k.inertia / k.radius**2 + b.mass))


def offset_angles(params) -> np.ndarray:
    """The COM's equivalent (roll, pitch) [rad] of (10.4) (twice its quaternion components): asin(-p_y/l),
    asin(p_x/l), with l = |p_COM|."""
    b = params.body
    p = np.array([b.com_measured_x, b.com_measured_y, b.com_measured_z])
    l = np.linalg.norm(p)
    return np.array([math.asin(-p[1] / l), math.asin(p[0] / l)])


def predicted_drift(c: float, roll_pitch) -> np.ndarray:
    """(10.5) with (S.10)'s signs, x'' = c_q q_2, y'' = -c_q q_1 (q_i = angle / 2): [c pitch, -c roll]."""
    return np.array([c * roll_pitch[1], -c * roll_pitch[0]])


# --- figures -----------------------------------------------------------------------------------------------------

ANGLES = ("roll [deg]", "pitch [deg]", "yaw [deg]")
STYLES = ("-", "--", ":")


def _angles(fig_title, runs, names, reference_of=0):
    """Roll (with the reference of run ``reference_of``), pitch, yaw against time, one line per run."""
    fig, axes = ex.figure(3, 1, fig_title, row_height_in=2.0)
    for run, name, style in zip(runs, names, STYLES):
        for k in range(3):
            axes[k, 0].plot(run.t, run.rpy[:, k], style, label=name)
    ref = runs[reference_of]
    if getattr(ref.reference, "angle", None):
        axes[0, 0].plot(ref.t, ref.roll_reference(), color="0.4", linewidth=0.8, label="reference")
    for ax, label in zip(axes[:, 0], ANGLES):
        ax.set_ylabel(label)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize="x-small")
    return fig


def _roll_errors(fig_title, runs, names):
    fig, axes = ex.figure(1, 1, fig_title)
    for run, name, style in zip(runs, names, STYLES):
        axes[0, 0].plot(run.t, run.rpy[:, 0] - run.roll_reference(), style, label=name)
    axes[0, 0].set_ylabel("roll error [deg]")
    axes[0, 0].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize="x-small")
    return fig


def _torques(fig_title, runs, names, marks=()):
    """tau_0..2 (the controller's, before the motor's speed line) per run, green vertical lines at ``marks``."""
    fig, axes = ex.figure(3, 1, fig_title, row_height_in=2.0)
    for run, name, style in zip(runs, names, STYLES):
        for k in range(3):
            axes[k, 0].plot(run.t, run.traj.controller_ctrl[:, k], style, label=name)
    for k, ax in enumerate(axes[:, 0]):
        ax.set_ylabel(f"tau_{k} [N m]")
        for m in marks:
            ax.axvline(m, color="green", linewidth=0.8)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize="x-small")
    return fig


def _sliding(fig_title, runs, names, marks=()):
    fig, axes = ex.figure(3, 1, fig_title, row_height_in=2.0)
    for run, name, style in zip(runs, names, STYLES):
        for k in range(3):
            axes[k, 0].plot(run.ts, run.S[:, k], style, label=name)
    eps = runs[0].gains.epsilon
    for k, ax in enumerate(axes[:, 0]):
        ax.set_ylabel(f"s_{k}")
        for sign in (-1, 1):
            ax.axhline(sign * eps[k], color="red", linewidth=0.8)
        for m in marks:
            ax.axvline(m, color="green", linewidth=0.8)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize="x-small")
    return fig


def _asked_saturated(run: ScenarioRun) -> np.ndarray:
    """Per sample: the controller's torque (before the motor's speed line) at the 1.6 N m clip."""
    return np.abs(run.traj.controller_ctrl).max(axis=1) >= run.sim.params.motor.torque_limit - 1e-9


def asked_first_saturation(run: ScenarioRun, after: float = TRANSIENT) -> float | None:
    hit = _asked_saturated(run) & (run.t > after)
    return float(run.t[hit][0]) if hit.any() else None


def asked_last_saturation(run: ScenarioRun) -> float | None:
    hit = _asked_saturated(run)
    return float(run.t[hit][-1]) if hit.any() else None


def step_measurements(run: ScenarioRun) -> dict:
    """§10.3's numbers of a zero-reference run from (10, -10, 10) deg (times in s, angles in deg)."""
    entries = tube_entries(run)
    out_of_tube = np.abs(run.S[:, 2]) >= run.gains.epsilon[2]
    between = (run.ts > entries[1] + 0.05) & (run.ts < entries[2] - 0.05) & out_of_tube
    return {
        "tube_entry_s": entries,
        "all_in_tube_from_s": last_time_above(run.ts, run.S / np.array(run.gains.epsilon), 1.0),
        "asked_torque_last_saturated_s": asked_last_saturation(run),
        "applied_torque_last_saturated_s": last_saturation(run),
        "s2_decrease_rate": float(-np.polyfit(run.ts[between], np.abs(run.S[between, 2]), 1)[0])
        if between.sum() > 2 else None,
        "roll_pitch_within_0.1_from_s": last_time_above(run.t, run.rpy[:, :2], 0.1),
        "yaw_within_1_from_s": last_time_above(run.t, run.rpy[:, 2], 1.0),
        "peak_yaw_deg": float(np.abs(run.rpy[:, 2]).max()),
        "peak_yaw_at_s": float(run.t[np.argmax(np.abs(run.rpy[:, 2]))]),
        "final_rpy_deg": run.rpy[-1].tolist(),
        "diverged": bool(run.traj.diverged),
    }


# --- §10.3: zero reference from (10, -10, 10) deg -----------------------------------------------------------------

MOTOR_LINE = ("the MuJoCo plant's motors also follow the speed-torque line of models/kugle.toml (no-load 145 rad/s at "
              "the wheel), which the thesis's plant has not: it takes up to 15 % off the applied torque while the "
              "wheels spin up in the reaching phase (the 'clip-only' run in details has the thesis's 1.6 N m clip "
              "alone)")


def ch10_smc_step() -> ex.Outcome:
    run = scenario("smc", "zero", START_DEG, STEP_DURATION)
    clip = scenario("smc", "zero", START_DEG, STEP_DURATION, "clip-only")
    m, mc = step_measurements(run), step_measurements(clip)
    e = m["tube_entry_s"]
    around = "'around 0.5 s' read off the lost Fig. {}: +-0.05 s, half its last digit"
    almost = ("'almost settled' read as within 1 deg: 10 % of the 10 deg start, 10 x the 0.1 deg band that counts "
              "as settled in the claim before")
    within_1 = last_time_above(run.t, run.rpy[:, :2], 1.0)
    at_peak = float(np.abs(run.rpy[np.argmax(np.abs(run.rpy[:, 2])), :2]).max())
    claims = [
        ex.close_to("s_0 dominates until it reaches the epsilon-tube around 0.3 s (§10.3, Fig. 10.4)",
                    "first time |S_0| < epsilon_0 [s]", 0.3, e[0], 0.05,
                    if_agrees="'around 0.3 s' read off the lost Fig. 10.4: +-0.05 s, half its last digit",
                    if_differs=MOTOR_LINE),
        ex.close_to("after around 0.5 s s_1 hits the epsilon-tube (§10.3, Fig. 10.4)", "first time |S_1| < "
                    "epsilon_1 [s]", 0.5, e[1], 0.05, if_agrees=around.format("10.4"), if_differs=MOTOR_LINE),
        ex.close_to("... and the torque is no longer saturated (§10.3, Fig. 10.3)", "last time the controller's "
                    "torque is at the 1.6 N m clip [s]", 0.5, m["asked_torque_last_saturated_s"], 0.05,
                    if_agrees=around.format("10.3"), if_differs=MOTOR_LINE),
        ex.close_to("from then on s_2 decreases at the rate set by the switching gain eta_2 = 3 (9.26)",
                    "d|S_2|/dt between S_1's and S_2's tube entries [1/s^2]", 3.0, m["s2_decrease_rate"], 0.15,
                    if_agrees="tolerance 5 %: the omniwheel terms of docs/errata.md K4 make the "
                    "plant differ from the controller's model by up to 3 % at moving states",
                    if_differs="the reaching law S' = -eta sgn(S) does not hold on the plant"),
        ex.within("the yaw angle has a large overshoot to more than 90 deg (§10.3, Fig. 10.2)", "peak |yaw| [deg]",
                  m["peak_yaw_deg"], lower=90.0, seed_value=90.0,
                  if_differs="the yaw is corrected earlier than in the thesis"),
        ex.holds("roll and pitch settle quickly, the yaw takes longer (§10.3)", "roll, pitch within 0.1 deg "
                 "before yaw within 1 deg", m["roll_pitch_within_0.1_from_s"] < m["yaw_within_1_from_s"],
                 evidence=f"roll, pitch within 0.1 deg from {m['roll_pitch_within_0.1_from_s']:.2f} s, yaw within "
                          f"1 deg from {m['yaw_within_1_from_s']:.2f} s",
                 if_differs="yaw settles first"),
        ex.within("the yaw error grows until roll and pitch have almost settled (§10.3)", "max(|roll|, |pitch|) "
                  "at the peak of |yaw| [deg]", at_peak, upper=1.0, if_agrees=almost,
                  if_differs=f"{almost}: the yaw peaks at {m['peak_yaw_at_s']:.2f} s, while roll and pitch are "
                             f"still that far off (within 1 deg only from {within_1:.2f} s); it peaks when the "
                             "torque leaves the clip (next claim), the cause the thesis gives"),
        ex.close_to("the saturated torque leaves no room to correct the yaw (§10.3): it grows while the torque is "
                    "at the clip", "time of peak |yaw| - last time the controller's torque is at the "
                    "clip [s]", 0.0, m["peak_yaw_at_s"] - m["asked_torque_last_saturated_s"], 0.05,
                    if_agrees="tolerance 0.05 s: the resolution to which the thesis states when the torque leaves "
                              "the clip ('around 0.5 s', half its last digit)",
                    if_differs="the yaw keeps growing after the torque has left the clip"),
    ]
    names = ("MuJoCo thesis", "clip only (thesis's motor)")
    figures = {"fig10-2": _angles("Kugle Fig. 10.2: zero reference from (10, -10, 10) deg (SMC)", [run, clip], names),
               "fig10-3": _torques("Kugle Fig. 10.3: control torque; green: tube crossings", [run, clip], names, e),
               "fig10-4": _sliding("Kugle Fig. 10.4: sliding variables; red: epsilon-tube", [run, clip], names, e)}
    return ex.Outcome(claims, figures, [run.sim.logged, clip.sim.logged],
                      {"mujoco_thesis": m, "clip_only": mc, "roll_pitch_within_1_from_s": within_1,
                       "analytic_model": "tests/test_kugle_smc.py: tube entries 0.27, 0.505, 2.11 s, torque "
                                         "unsaturated from 0.505 s, peak yaw 103.6 deg"})


# --- §10.3 with the changed plant ---------------------------------------------------------------------------------


def ch10_changed_plant() -> ex.Outcome:
    nom = scenario("smc", "zero", START_DEG, STEP_DURATION)
    chg = scenario("smc", "zero", START_DEG, STEP_DURATION, "changed")
    mn, mc = step_measurements(nom), step_measurements(chg)
    sat_n, sat_c = mn["asked_torque_last_saturated_s"], mc["asked_torque_last_saturated_s"]
    claims = [
        ex.holds("with the changed plant (M_b + 2 kg, J_b x 2) under the nominal controller the roll and pitch "
                 "still settle quickly to zero (§10.3, Fig. 10.2)", "roll, pitch within 0.1 deg within 2 s",
                 mc["roll_pitch_within_0.1_from_s"] < 2.0 and not chg.traj.diverged,
                 evidence=f"changed {mc['roll_pitch_within_0.1_from_s']:.2f} s, nominal "
                          f"{mn['roll_pitch_within_0.1_from_s']:.2f} s",
                 if_differs="the nominal SMC does not recover the changed plant from this start"),
        ex.within("the changed plant's yaw also overshoots to more than 90 deg (§10.3)", "peak |yaw| [deg]",
                  mc["peak_yaw_deg"], lower=90.0, seed_value=90.0,
                  if_differs="the yaw is corrected earlier on the changed plant"),
        ex.holds("with the changed plant the torque remains saturated for a much longer time (§10.3, Fig. 10.3)",
                 "last saturation of the controller's torque, changed >= 2 x nominal ('much longer' read as at "
                 "least twice)", sat_c >= 2.0 * sat_n, evidence=f"changed {sat_c:.3f} s, nominal {sat_n:.3f} s",
                 if_differs="the switching torque needs the clip only a little longer on the changed plant"),
        ex.holds("the sliding mode controller is only robust in the sliding phase: the changed parameters affect "
                 "the dynamics until the surface is reached (§10.3)", "S_0, S_1 enter the tube later on the "
                 "changed plant", all(c > n for c, n in zip(mc["tube_entry_s"][:2], mn["tube_entry_s"][:2])),
                 evidence=f"tube entries changed {np.round(mc['tube_entry_s'], 3).tolist()} s, nominal "
                          f"{np.round(mn['tube_entry_s'], 3).tolist()} s",
                 if_differs="the reaching phase is not slowed by the changed plant"),
    ]
    names = ("original parameters", "changed mass and inertia")
    figures = {"fig10-2": _angles("Kugle Fig. 10.2: zero reference, original and changed plant (SMC)", [nom, chg],
                                  names),
               "fig10-3": _torques("Kugle Fig. 10.3: control torque; green: tube crossings (original)", [nom, chg],
                                   names, mn["tube_entry_s"]),
               "fig10-4": _sliding("Kugle Fig. 10.4: sliding variables; red: epsilon-tube", [nom, chg], names,
                                   mn["tube_entry_s"])}
    return ex.Outcome(claims, figures, [nom.sim.logged, chg.sim.logged], {"nominal": mn, "changed": mc})


# --- §10.4: the 0.5 Hz, 3 deg roll sine ---------------------------------------------------------------------------


def ch10_sine() -> ex.Outcome:
    nom = scenario("smc", "sine", 0.0, SINE_DURATION)
    chg = scenario("smc", "sine", 0.0, SINE_DURATION, "changed")
    ff = scenario("smc-ff", "sine", 0.0, SINE_DURATION)
    e_n, e_c, e_ff = roll_error(nom), roll_error(chg), roll_error(ff)
    base = base_params()
    predicted, *_ = roll_sine_error_prediction(base, base, nom.gains, nom.reference)
    predicted_c, rho, a_n, a_p = roll_sine_error_prediction(base, changed_plant(base), chg.gains, chg.reference)
    late = nom.t >= TRANSIENT
    gap = float(np.abs(nom.rpy[late, 0] - chg.rpy[late, 0]).max())
    gap_transient = float(np.abs(nom.rpy[~late, 0] - chg.rpy[~late, 0]).max())
    in_tube = [float(np.abs(r.S[r.ts >= TRANSIENT] / np.array(r.gains.epsilon)).max()) for r in (nom, chg)]
    claims = [
        ex.within("the controller tracks angle references with less than 0.1 deg error on a nominal system "
                  "(conclusion; §10.4, Fig. 10.6)", "peak |roll error| after 2 s, nominal plant [deg]", e_n,
                  upper=0.1, seed_value=0.1,
                  if_differs=f"docs/errata.md K3: the law neglects the reference acceleration (§9.1); inside the "
                             f"tube that drives the linear loop (s + 15)(s + 12) with ~A w^2 / 2, which predicts "
                             f"{predicted:.4f} deg; feeding the reference acceleration forward (not the thesis's "
                             f"law) gives {e_ff:.4f} deg"),
        ex.within("after settling, the original and the changed plant are almost indistinguishable (§10.4), so the "
                  "changed plant too tracks within the conclusion's 0.1 deg", "peak |roll error| after 2 s, changed "
                  "plant [deg]", e_c, upper=0.1, seed_value=0.1,
                  if_differs=f"docs/errata.md K3: on the changed plant the nominal equivalent control delivers "
                             f"only rho = {rho:.3f} of the roll acceleration it commands and the gravity term is "
                             f"{a_p:.2f} instead of {a_n:.2f} 1/s^2; the in-tube loop then predicts "
                             f"{predicted_c:.4f} deg, measured {e_c:.4f} ({e_c / e_n:.2f} x the nominal plant's "
                             f"{e_n:.4f})"),
        ex.not_comparable("Fig. 10.5: the Euler angles of the two plants look alike after the transient",
                          "peak |roll(changed) - roll(nominal)| after 2 s [deg]", None, gap,
                          f"the figure was lost in the text conversion; whether a {gap:.2f} deg gap on a +-3 deg "
                          "plot looks indistinguishable cannot be judged from the text"),
        ex.holds("the small oscillating tracking error is due to oscillations around the sliding manifold "
                 "within the epsilon-tube (§10.4)", "|S_i| < epsilon_i after 2 s, both plants",
                 max(in_tube) < 1.0, evidence=f"max |S/epsilon| nominal {in_tube[0]:.3f}, changed {in_tube[1]:.3f}",
                 if_differs="the sliding variables leave the tube during tracking"),
        ex.holds("the initial transient differs between the plants until the system settles on the sliding "
                 "manifold (§10.4)", "peak |roll(changed) - roll(nominal)| in the first 2 s > after 2 s",
                 gap_transient > gap,
                 evidence=f"first 2 s {gap_transient:.3f} deg, after {gap:.3f} deg; peak roll error in the first "
                          f"2 s: nominal {roll_error(nom, 0.0, TRANSIENT):.3f} deg, changed "
                          f"{roll_error(chg, 0.0, TRANSIENT):.3f} deg",
                 if_differs="the plants part more after settling than in the transient"),
    ]
    names = ("original parameters", "changed mass and inertia")
    figures = {"fig10-5": _angles("Kugle Fig. 10.5: 0.5 Hz, 3 deg roll sine (SMC)", [nom, chg], names),
               "fig10-6": _roll_errors("Kugle Fig. 10.6: roll tracking error", [nom, chg], names)}
    return ex.Outcome(claims, figures, [nom.sim.logged, chg.sim.logged, ff.sim.logged],
                      {"peak_roll_error_deg": {"nominal": e_n, "changed": e_c, "nominal_feedforward": e_ff},
                       "in_tube_prediction_deg": {"nominal": predicted, "changed": predicted_c},
                       "changed_over_nominal_roll_error": e_c / e_n,
                      "roll_gap_deg": {"first_2s": gap_transient, "after_2s": gap},
                      "changed_plant_rho": rho, "gravity_term_1_s2": {"nominal": a_n, "changed": a_p},
                       "peak_pitch_yaw_after_2s_deg": {"nominal": off_axis(nom), "changed": off_axis(chg)},
                       "max_abs_S_over_epsilon_after_2s": in_tube})


# --- §10.5 / §13.1: the chirp -------------------------------------------------------------------------------------


def chirp_measurements(run: ScenarioRun) -> dict:
    """Times [s] of the chirp's loss of tracking; frequencies from f(t) = f0 + k t."""
    after = run.t >= TRANSIENT
    err = np.abs(run.rpy[:, 0] - run.roll_reference())
    pitch = np.abs(run.rpy[:, 1])
    t_sat = asked_first_saturation(run)
    t_err = run.t[after & (err > 1.0)]
    t_pitch = run.t[after & (pitch > 0.1)]
    return {
        "asked_torque_first_saturated_s": t_sat,
        "frequency_at_saturation_hz": run.reference.frequency(t_sat) if t_sat is not None else None,
        "applied_torque_first_saturated_s": first_saturation(run),
        "roll_peak_at_s": float(run.t[after][np.argmax(np.abs(run.rpy[after, 0]))]),
        "pitch_above_0.1_deg_from_s": float(t_pitch[0]) if len(t_pitch) else None,
        "roll_error_above_1_deg_from_s": float(t_err[0]) if len(t_err) else None,
        "roll_peak_2_4_s_deg": float(np.abs(run.rpy[(run.t >= 2.0) & (run.t < 4.0), 0]).max()),
        "roll_peak_12_14_s_deg": float(np.abs(run.rpy[(run.t >= 12.0) & (run.t < 14.0), 0]).max()),
        "diverged": bool(run.traj.diverged),
    }


CHIRP_EARLY = ("docs/errata.md K5: the torque saturates 3-4 s (0.15-0.2 Hz) before the thesis's 20 s / 1.5 Hz; "
               "our chirp starts upright and frictionless, the thesis's start is not stated")


def ch10_chirp() -> ex.Outcome:
    run = scenario("smc", "chirp", 0.0, CHIRP_DURATION)
    m = chirp_measurements(run)
    claims = [
        ex.close_to("saturation (tau_0) starts to occur around 20 s, at 1.5 Hz (§10.5, Fig. 10.8)", "first time "
                    "after 2 s the controller's torque is at the 1.6 N m clip [s]", 20.0,
                    m["asked_torque_first_saturated_s"], 1.0,
                    if_agrees="'around 20 s' read off the lost Fig. 10.8: +-1 s (0.05 Hz)", if_differs=CHIRP_EARLY),
        ex.close_to("around 22.5 s the amplitude of the roll angle starts to go down (§10.5, Fig. 10.7)",
                    "time of the largest |roll| after 2 s [s]", 22.5, m["roll_peak_at_s"], 1.0,
                    if_differs="the bandwidth cap comes earlier, with the earlier saturation (" + CHIRP_EARLY + ")"),
        ex.close_to("around 22.5 s the pitch angle starts to deviate (§10.5, Fig. 10.7)", "first time after 2 s "
                    "|pitch| > 0.1 deg [s] (pitch stays < 1e-3 deg by symmetry while the torque is unsaturated)",
                    22.5, m["pitch_above_0.1_deg_from_s"], 1.0,
                    if_differs="the pitch leaves earlier, with the earlier saturation (" + CHIRP_EARLY + ")"),
        ex.holds("the system tracks the reference after the initial settling even while the frequency grows; the "
                 "bandwidth cap is related to the saturation in torque (§10.5)", "the roll error first exceeds "
                 "1 deg (half the amplitude) only after the torque saturates",
                 m["roll_error_above_1_deg_from_s"] is not None and m["asked_torque_first_saturated_s"] is not None
                 and m["roll_error_above_1_deg_from_s"] > m["asked_torque_first_saturated_s"],
                 evidence=f"saturated from {m['asked_torque_first_saturated_s']:.2f} s, roll error > 1 deg from "
                          f"{m['roll_error_above_1_deg_from_s']:.2f} s",
                 if_differs="tracking is lost before the torque saturates"),
    ]
    figures = {"fig10-7": _angles("Kugle Fig. 10.7: roll chirp, f0 = 0.5 Hz, k = 0.05 Hz/s, +-2 deg (SMC)", [run],
                                  ["SMC"]),
               "fig10-8": _torques("Kugle Fig. 10.8: control torque during the roll chirp", [run], ["SMC"])}
    return ex.Outcome(claims, figures, [run.sim.logged], m)


# --- §10.6: the misaligned centre of mass -------------------------------------------------------------------------


def ch10_com_misalignment() -> ex.Outcome:
    aligned = scenario("smc", "zero", 0.0, DRIFT_DURATION)
    both = scenario("smc", "zero", 0.0, DRIFT_DURATION, "com", "com")
    plant_only = scenario("smc", "zero", 0.0, DRIFT_DURATION, "com")
    base = base_params()
    com = measured_com(base)
    delta = offset_angles(com)
    acc = steady_acceleration(both)
    acc_plant_only = steady_acceleration(plant_only)
    c = tilt_to_acceleration(com)
    predicted = predicted_drift(c, delta)
    coefficient = float(acc[1] / -delta[0])  # y'' = -c roll_offset, (10.5)
    upright = float(np.abs(both.rpy[both.t >= 1.0]).max())
    m = (both.t >= DRIFT_FIT[0]) & (both.t <= DRIFT_FIT[1])
    residual = float(np.abs(np.polyval(np.polyfit(both.t[m], both.traj.qvel[m, 1], 1), both.t[m])
                            - both.traj.qvel[m, 1]).max())
    claims = [
        ex.close_to("the misaligned COM leads to a steady acceleration, predicted by (10.5): y'' = -0.0553 m/s^2",
                    "fitted y'' over 3-6 s [m/s^2]", -0.0553, float(acc[1]), 1e-4,
                    if_agrees="tolerance one printed unit: (10.5) itself gives -0.05537, printed truncated",
                    if_differs="the ball does not accelerate as the equivalent tilt predicts"),
        ex.close_to("(10.5): x'' = +0.0357e-2 m/s^2", "fitted x'' over 3-6 s [m/s^2]", 0.0357e-2, float(acc[0]),
                    0.05e-4, if_differs="docs/errata.md K2: the printed sign is wrong (p_x < 0 gives x'' < 0), and "
                    "with Table 2.1's p_x = -0.02 mm the value is -3.45e-4 (-3.57e-4 needs the unrounded CAD p_x)"),
        ex.close_to("the thesis's simulation: steady acceleration y'' = -0.0563 m/s^2 (§10.6)",
                    "fitted y'' over 3-6 s [m/s^2]", -0.0563, float(acc[1]), 1e-4,
                    if_differs="the thesis attributes its 1.7 % over (10.5) to the 0.001 friction of its plant, "
                               "which the thesis model leaves out; ours equals (10.5) to 0.02 %"),
        ex.close_to("(10.5): acceleration per radian of equivalent tilt c_q / 2 = 7.265 m/s^2 (from (S.10))",
                    "measured y'' / asin(p_y / l) [m/s^2/rad]", 7.265, coefficient, 0.005,
                    if_agrees="docs/errata.md K2: it is not g; the wheel torque also accelerates the ball and the "
                              "body mass at the ball centre",
                    if_differs="the linear relation of (S.10) does not hold on the plant"),
        ex.holds("(10.5) assumes the steady orientation equals the reference (held upright)", "|roll|, |pitch|, "
                 "|yaw| < 1e-6 deg after 1 s, COM in plant and nominal model", upright < 1e-6,
                 evidence=f"max {upright:.2e} deg", if_differs="the controller lets the body lean"),
        ex.holds("the misaligned COM leads to a steady-state acceleration (Fig. 10.9)", "y velocity linear in t "
                 "over 3-6 s (fit residual < 1 % of the velocity at 6 s)",
                 residual < 0.01 * abs(both.traj.qvel[-1, 1]),
                 evidence=f"residual {residual:.2e} m/s, v_y(6 s) = {both.traj.qvel[-1, 1]:.3f} m/s",
                 if_differs="the drift is not a constant acceleration"),
    ]
    fig, axes = ex.figure(2, 1, "Kugle Fig. 10.9: translational velocity, aligned and misaligned COM (SMC)")
    for run, name, style in ((aligned, "aligned COM", "-"), (both, "Table 2.1 COM (plant and model)", "--"),
                             (plant_only, "Table 2.1 COM in the plant only", ":")):
        for k in range(2):
            axes[k, 0].plot(run.t, run.traj.qvel[:, k], style, label=name)
    axes[0, 0].set_ylabel("x velocity [m/s]")
    axes[1, 0].set_ylabel("y velocity [m/s]")
    axes[1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize="x-small")
    lean = np.radians(plant_only.rpy[plant_only.t >= DRIFT_FIT[0], :2].mean(axis=0))
    return ex.Outcome(claims, {"fig10-9": fig}, [aligned.sim.logged, both.sim.logged, plant_only.sim.logged],
                      {"acceleration_m_s2": acc.tolist(), "predicted_10_5_m_s2": predicted.tolist(),
                       "equivalent_tilt_rad": delta.tolist(), "planar_coefficient_m_s2_rad": c,
                       "com_in_plant_only": {
                           "acceleration_m_s2": acc_plant_only.tolist(),
                           "ratio_to_10_5": (acc_plant_only / predicted).tolist(),
                           "lean_deg": np.degrees(lean).tolist(),
                           "note": "the controller does not know the offset: the SMC sits off-centre in its tube "
                                   "and the body leans 7.8 % of the offset further towards it, so the drift is "
                                   "7.8 % faster (tests/test_kugle_scenarios.py)"}})


# --- §13.1: SMC against balance LQR -------------------------------------------------------------------------------


def ch13_sine_measurements(smc: ScenarioRun, lqr: ScenarioRun) -> dict:
    out = {}
    for name, run in (("smc", smc), ("lqr", lqr)):
        out[name] = {"peak_roll_error_deg": roll_error(run), "pitch_overshoot_deg": float(run.rpy[:, 1].max()),
                     "yaw_left_after_2s_deg": float(np.abs(run.rpy[run.t >= TRANSIENT, 2]).max()),
                     "peak_yaw_deg": float(np.abs(run.rpy[:, 2]).max()), "rms_torque_Nm": rms_torque(run),
                     "diverged": bool(run.traj.diverged)}
    out["lqr_over_smc_roll_error"] = out["lqr"]["peak_roll_error_deg"] / out["smc"]["peak_roll_error_deg"]
    return out


def ch13_sine() -> ex.Outcome:
    smc = scenario("smc", "sine", START_DEG, SINE_DURATION)
    lqr = scenario("lqr", "sine", START_DEG, SINE_DURATION)
    m = ch13_sine_measurements(smc, lqr)
    s, q = m["smc"], m["lqr"]
    claims = [
        ex.holds("the LQR's initial response is slightly better on pitch: the SMC overshoots (§13.1, Fig. 13.1)",
                 "pitch overshoot past 0 (from -10 deg), LQR < SMC",
                 q["pitch_overshoot_deg"] < s["pitch_overshoot_deg"],
                 evidence=f"SMC {s['pitch_overshoot_deg']:.2f} deg, LQR {q['pitch_overshoot_deg']:.2f} deg",
                 if_differs="the LQR overshoots pitch more"),
        ex.holds("... and on yaw: the SMC lags a lot on yaw as in §10.3 (§13.1, Fig. 13.1)", "|yaw| left after "
                 "2 s, LQR < SMC", q["yaw_left_after_2s_deg"] < s["yaw_left_after_2s_deg"],
                 evidence=f"SMC {s['yaw_left_after_2s_deg']:.2f} deg, LQR {q['yaw_left_after_2s_deg']:.2f} deg "
                          f"(peak |yaw| SMC {s['peak_yaw_deg']:.1f}, LQR {q['peak_yaw_deg']:.1f} deg)",
                 if_differs="the SMC brings the yaw back first"),
        ex.close_to("the roll tracking with the SMC is about twice as good as with the LQR (§13.1, Fig. 13.2)",
                    "peak roll error after 2 s, LQR / SMC", 2.0, m["lqr_over_smc_roll_error"], 0.15, relative=True,
                    if_agrees="tolerance 15 %: a ratio of two peak errors read off one plot",
                    if_differs=f"docs/errata.md K5: SMC {s['peak_roll_error_deg']:.4f} deg, LQR "
                               f"{q['peak_roll_error_deg']:.4f} deg (the SMC's is the in-tube error of K3); the "
                               f"thesis's 'could just be a matter of tuning' applies"),
        ex.not_comparable("except for the initial difference, the LQR tracks the sine almost as well as the SMC "
                          "(§13.1)", "peak roll error after 2 s, LQR / SMC", None, m["lqr_over_smc_roll_error"],
                          f"'almost as well' is the thesis's reading of the lost Fig. 13.2, whose size the same "
                          f"section gives as 'about twice as good' with the SMC (the claim above): no band of its "
                          f"own; measured SMC {s['peak_roll_error_deg']:.4f} deg, LQR {q['peak_roll_error_deg']:.4f} "
                          f"deg (ratio {m['lqr_over_smc_roll_error']:.2f}), "
                          f"{'one diverged' if s['diverged'] or q['diverged'] else 'neither diverged'}; rms "
                          f"torque 2-8 s SMC "
                          f"{s['rms_torque_Nm']:.3f}, LQR {q['rms_torque_Nm']:.3f} N m"),
    ]
    names = ("sliding mode", "LQR")
    figures = {"fig13-1": _angles("Kugle Fig. 13.1: sine from (10, -10, 10) deg, SMC and LQR", [smc, lqr], names),
               "fig13-2": _roll_errors("Kugle Fig. 13.2: roll tracking error, SMC and LQR", [smc, lqr], names)}
    m["start"] = ("(10, -10, 10) deg at rest: 'the same references and initial conditions' as Fig. 10.5, whose "
                  "pitch overshoot and yaw lag (§13.1) a roll-only sine from upright cannot produce (pitch and yaw "
                  "stay at 0 by symmetry); from upright the roll errors are the same to 2e-3 deg")
    return ex.Outcome(claims, figures, [smc.sim.logged, lqr.sim.logged], m)


def ch13_chirp() -> ex.Outcome:
    smc = scenario("smc", "chirp", 0.0, CHIRP_DURATION)
    lqr = scenario("lqr", "chirp", 0.0, CHIRP_DURATION)
    ms, mq = chirp_measurements(smc), chirp_measurements(lqr)
    claims = [
        ex.close_to("the LQR's overshoot increases until the torque saturates at 20 s, i.e. 1.5 Hz (§13.1, "
                    "Fig. 13.3)", "first time after 2 s the LQR's torque is at the 1.6 N m clip [s]", 20.0,
                    mq["asked_torque_first_saturated_s"], 1.0,
                    if_agrees="'20 s' to its printed 1 s", if_differs=CHIRP_EARLY),
        ex.close_to("the LQR is limited to the same frequency as the SMC (§13.1)", "frequency at first saturation, "
                    "LQR - SMC [Hz]", 0.0, mq["frequency_at_saturation_hz"] - ms["frequency_at_saturation_hz"],
                    0.05, if_agrees="tolerance 0.05 Hz: the 1 s to which the thesis states both saturation times",
                    if_differs=f"the LQR saturates first (LQR {mq['asked_torque_first_saturated_s']:.2f} s, SMC "
                               f"{ms['asked_torque_first_saturated_s']:.2f} s), docs/errata.md K5"),
        ex.holds("the LQR's response is similar to Fig. 10.7: an overshoot that increases with the frequency "
                 "(§13.1)", "peak |roll| 12-14 s > 2-4 s, LQR",
                 mq["roll_peak_12_14_s_deg"] > mq["roll_peak_2_4_s_deg"],
                 evidence=f"{mq['roll_peak_2_4_s_deg']:.3f} deg at 2-4 s, {mq['roll_peak_12_14_s_deg']:.3f} deg at "
                          f"12-14 s (SMC {ms['roll_peak_2_4_s_deg']:.3f}, {ms['roll_peak_12_14_s_deg']:.3f})",
                 if_differs="the LQR's overshoot does not grow"),
    ]
    names = ("sliding mode", "LQR")
    fig, axes = ex.figure(4, 1, "Kugle Fig. 13.3: roll chirp, f0 = 0.5 Hz, k = 0.05 Hz/s, +-2 deg, SMC and LQR",
                          row_height_in=2.0)
    for run, name, style in zip((smc, lqr), names, STYLES):
        for k in range(3):
            axes[k, 0].plot(run.t, run.rpy[:, k], style, label=name)
        axes[3, 0].plot(run.t, np.abs(run.traj.controller_ctrl).max(axis=1), style, label=name)
    axes[0, 0].plot(smc.t, smc.roll_reference(), color="0.4", linewidth=0.8, label="reference")
    for ax, label in zip(axes[:, 0], ANGLES + ("max |tau_i| [N m]",)):
        ax.set_ylabel(label)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize="x-small")
    return ex.Outcome(claims, {"fig13-3": fig}, [smc.sim.logged, lqr.sim.logged], {"smc": ms, "lqr": mq})


def ch13_changed_plant() -> ex.Outcome:
    runs = {(c, start): scenario(c, "sine", start, SINE_DURATION, "changed")
            for c in ("smc", "lqr") for start in (START_DEG, SMALL_START_DEG)}
    nominal = {c: scenario(c, "sine", START_DEG, SINE_DURATION) for c in ("smc", "lqr")}
    far_lqr, far_smc = runs["lqr", START_DEG], runs["smc", START_DEG]
    near = {c: runs[c, SMALL_START_DEG] for c in ("smc", "lqr")}
    err = {c: roll_error(near[c]) for c in near}
    growth = {c: err[c] / roll_error(nominal[c]) for c in near}
    near_ok = {c: (not near[c].traj.diverged) and float(np.abs(near[c].rpy[-1, 1:]).max()) < 0.1 for c in near}
    claims = [
        ex.holds("with the changed plant (M_b + 2 kg, J_b x 2) the LQR cannot stabilize from (10, -10, 10) deg "
                 "(§13.1.1)", "LQR diverges (sine reference)", far_lqr.traj.diverged,
                 evidence=f"{far_lqr.traj.divergence_reason or 'not diverged'} at {far_lqr.t[-1]:.2f} s",
                 if_differs="the nominal LQR holds the changed plant from 10 deg"),
        ex.holds("... while the SMC does (§10.3, §13.1.1)", "SMC tracks the sine on the changed plant from "
                 "(10, -10, 10) deg", not far_smc.traj.diverged and roll_error(far_smc) < 0.5,
                 evidence=f"peak roll error after 2 s {roll_error(far_smc):.4f} deg",
                 if_differs="the SMC loses the changed plant from 10 deg"),
        ex.holds("from (2, -2, 2) deg the LQR stabilizes the changed system (§13.1.1)", "LQR not diverged, pitch "
                 "and yaw within 0.1 deg at 8 s", near_ok["lqr"],
                 evidence=f"peak roll error after 2 s {err['lqr']:.4f} deg", if_differs="it falls from 2 deg too"),
        ex.close_to("on the changed plant the tracking error increases proportionally for both controllers "
                    "(§13.1.1, Fig. 13.4)", "error growth (changed from 2 deg / nominal), LQR / SMC", 1.0,
                    growth["lqr"] / growth["smc"], 0.1,
                    if_agrees=f"tolerance 10 %: 'proportionally' read off one plot; growth SMC "
                              f"{growth['smc']:.2f} x, LQR {growth['lqr']:.2f} x",
                    if_differs="the two controllers' errors grow by different factors"),
    ]
    names = ("sliding mode", "LQR")
    figures = {"fig13-4": _roll_errors("Kugle Fig. 13.4: roll tracking error, changed plant, from (2, -2, 2) deg",
                                       [near["smc"], near["lqr"]], names),
               "fig13-4-start-10deg": _angles("Changed plant from (10, -10, 10) deg: the LQR falls",
                                              [far_smc, far_lqr], names)}
    return ex.Outcome(claims, figures, [r.sim.logged for r in runs.values()],
                      {"peak_roll_error_changed_from_2deg_deg": err, "error_growth_over_nominal": growth,
                       "smc_changed_from_10deg_roll_error_deg": roll_error(far_smc),
                       "lqr_changed_from_10deg_diverged_at_s": float(far_lqr.t[-1]),
                       "rms_torque_changed_from_2deg_Nm": {c: rms_torque(near[c]) for c in near},
                       "note": "docs/errata.md K5: with the zero reference the nominal LQR's region ends at about "
                               "9.9 deg (8.7 deg on the changed plant), so 10 deg is at its limit even nominally; "
                               "kugle-ch13-start-limits finds every controller's limits on both plants"})


# --- App. M.9 / N.8: the controllers on the estimators --------------------------------------------------------------

ESTIMATION_START_DEG = 2.0   # a small start: M.9 reports the error while the robot balances
ESTIMATION_DURATION = 8.0    # s
ESTIMATION_TRANSIENT = 1.0   # s: the error windows start here
#: App. N.8.2's test, the robot moved around while the SMC balances: horizontal pushes on the body [N] for
#: PUSH_S each (the diagonal one twice as long) at 1, 3 and 5 s, which roll the ball at up to ~0.74 m/s
PUSH_N, PUSH_S = 15.0, 0.3
#: the window of the recovery's fast yaw swing in which the QEKF's yaw error appears (M.9's yaw claim)
YAW_SWING_S = 0.15


def pushes() -> Disturbances:
    return Disturbances(pushes=(Push(1.0, PUSH_S, force=(PUSH_N, 0.0, 0.0)),
                                Push(3.0, PUSH_S, force=(0.0, PUSH_N, 0.0)),
                                Push(5.0, 2 * PUSH_S, force=(-PUSH_N, -PUSH_N, 0.0))))


def yaw_of(qpos) -> np.ndarray:
    """Per sample, the body's yaw (ZYX Euler) [deg]."""
    return np.degrees([euler_from_quaternion(body_quaternion(q))[2] for q in qpos])


def estimators_in_the_loop() -> ex.Outcome:
    """App. M.9 (Fig. M.13): "with the controller running, the estimation error stays below +-0.5 deg"; App. N.8:
    the VEKF's velocity error "below 0.2 m/s, mostly +-0.1 m/s" with the controller running. Here the SMC runs on
    the QEKF (``--estimator qekf``) and the velocity LQR on the QEKF and the VEKF (``qekf+vekf``), with the
    MTi-200 noise of (M.19)/(M.20), from (2, -2, 2) deg; the SMC on the QEKF from upright (no recovery: where the
    yaw error comes from) and from Ch. 10's (10, -10, 10) deg; and N.8.2's test: the SMC balancing upright on
    ``qekf+vekf`` (it does not use the velocity; the VEKF estimates alongside) while pushes roll the ball."""
    from cubli_mj.run import estimation_errors

    def run(label, controller, estimator, start, disturbances=None):
        return ex.logged_run("kugle", label, ESTIMATION_DURATION, controller=controller, tilt_deg=start,
                             estimator=estimator, disturbances=disturbances, params=base_params())

    smc = run("SMC on the QEKF", "smc", "qekf", ESTIMATION_START_DEG)
    vlqr = run("velocity LQR on the QEKF and VEKF", "velocity-lqr", "qekf+vekf", ESTIMATION_START_DEG)
    big = run("SMC on the QEKF from 10 deg", "smc", "qekf", START_DEG)
    upright = run("SMC on the QEKF from upright", "smc", "qekf", 0.0)
    pushed = run("SMC on the QEKF and VEKF, pushed", "smc", "qekf+vekf", 0.0, pushes())
    runs = (smc, vlqr, big, upright, pushed)
    errors = {r.label: estimation_errors(ROBOT, r.trajectory) for r in runs}
    late = {r.label: r.trajectory.t > ESTIMATION_TRANSIENT for r in runs}
    tilt_err = {k: float(e["tilt_error"][late[k]].max()) for k, e in errors.items()}
    attitude_err = {k: float(e["attitude_error"][late[k]].max()) for k, e in errors.items()}

    def velocity_error(r):
        return np.abs(r.trajectory.estimated_qvel[:, :2] - r.trajectory.qvel[:, :2])[late[r.label]]

    v_err, v_push = velocity_error(vlqr), velocity_error(pushed)
    speed = {r.label: float(np.hypot(*r.trajectory.qvel[:, :2].T).max()) for r in (vlqr, pushed)}
    # where the yaw error comes from: its value at the end of the recovery's yaw swing, and its rate afterwards
    yaw_origin = {}
    for r in (smc, vlqr, upright):
        yaw, t = yaw_of(r.trajectory.qpos), r.trajectory.t
        d = yaw_of(r.trajectory.estimated_qpos) - yaw  # estimated - true
        after = late[r.label]
        yaw_origin[r.label] = {"true_peak_yaw_deg": float(np.abs(yaw).max()),
                               "at_swing_end_deg": float(d[np.searchsorted(t, YAW_SWING_S)]),
                               "drift_rate_after_1s_deg_s": float(np.polyfit(t[after], d[after], 1)[0]),
                               "at_end_deg": float(d[-1]), "max_abs_deg": float(np.abs(d).max())}
    def yaw_cause(label):
        ys, yu = yaw_origin[label], yaw_origin[upright.label]
        return (f"no sensor here measures the heading, while the thesis's QEKF was given the Vicon heading (App. "
                f"M.9: Vicon yaw at 20 Hz for the first 40 s). The yaw error is born in the recovery: by "
                f"{YAW_SWING_S:g} s, while the (2, -2, 2) deg start swings the yaw (to "
                f"{ys['true_peak_yaw_deg']:.1f} deg) and the QEKF's slow omega state lags the gyro, it is "
                f"{ys['at_swing_end_deg']:.2f} deg; after it, it grows at a constant "
                f"{ys['drift_rate_after_1s_deg_s']:.3f} deg/s (a rate error: the gyro's z bias estimate left off "
                f"by the swing, unobservable upright without a heading) to {ys['at_end_deg']:.2f} deg at "
                f"{ESTIMATION_DURATION:g} s; from upright (no swing, SMC) it stays within "
                f"{yu['max_abs_deg']:.3f} deg and drifts {yu['drift_rate_after_1s_deg_s']:.4f} deg/s. The "
                f"controller acts on the estimated yaw, so the true yaw drifts away unseen")

    claims = [
        ex.within("with the controller running the estimation error stays below +-0.5 deg (App. M.9, Fig. M.13); "
                  "here on roll/pitch only", f"max tilt (roll/pitch) estimation error after "
                  f"{ESTIMATION_TRANSIENT:g} s, SMC on the QEKF [deg]",
                  tilt_err[smc.label], upper=0.5, seed_value=0.5,
                  if_differs="the QEKF's error is larger in the loop than on the robot"),
        ex.within("... the same with the velocity LQR on the QEKF and VEKF; roll/pitch only", "max tilt (roll/pitch) "
                  f"estimation error after {ESTIMATION_TRANSIENT:g} s, velocity LQR [deg]", tilt_err[vlqr.label],
                  upper=0.5, seed_value=0.5, if_differs="the QEKF's error is larger in the loop than on the robot"),
        ex.within("Fig. M.13's error is of the whole quaternion: +-0.5 deg with yaw included (App. M.9)",
                  f"max attitude estimation error (yaw included) after {ESTIMATION_TRANSIENT:g} s, SMC on the "
                  "QEKF [deg]", attitude_err[smc.label], upper=0.5, seed_value=0.5, if_differs=yaw_cause(smc.label)),
        ex.within("... the same with the velocity LQR on the QEKF and VEKF, yaw included", "max attitude estimation "
                  f"error (yaw included) after {ESTIMATION_TRANSIENT:g} s, velocity LQR [deg]",
                  attitude_err[vlqr.label], upper=0.5, seed_value=0.5, if_differs=yaw_cause(vlqr.label)),
        ex.within("with the controller running the VEKF's velocity error is below 0.2 m/s, mostly +-0.1 (App. N.8); "
                  "N.8.2's test: the SMC balances with a zero reference, the VEKF only estimates, the robot is "
                  "moved around", f"max ball-velocity estimation error after {ESTIMATION_TRANSIENT:g} s, SMC on "
                  f"qekf+vekf pushed by {PUSH_N:g} N for {PUSH_S:g} s at 1, 3, 5 s [m/s]", float(v_push.max()),
                  upper=0.2, seed_value=0.2,
                  if_agrees=f"at a peak true speed of {speed[pushed.label]:.2f} m/s, so a zero estimate would "
                            "fail; far below the robot's: the thesis model has exact encoders on "
                            "rolling-without-slip wheels, no vibration and no ball deformation",
                  if_differs=f"the VEKF's error is larger in the loop than on the robot (peak true speed "
                             f"{speed[pushed.label]:.2f} m/s)"),
        ex.not_comparable("(M.9's error bound, from a Ch. 10 start)", "max tilt estimation error, SMC on the QEKF "
                          "from (10, -10, 10) deg [deg]", None, tilt_err[big.label],
                          "the thesis reports the error while balancing, not through a 10 deg recovery, where the "
                          "gravity-only accelerometer model (M.8) and the slow omega state lag (docs/errata.md K7)"),
    ]
    fig, axes = ex.figure(3, 1, "Kugle App. M.9 / N.8: the controllers on the estimators", row_height_in=2.4)
    for r, style in zip((smc, vlqr, big), STYLES):
        axes[0, 0].plot(r.trajectory.t, errors[r.label]["tilt_error"], style, label=f"{r.label}: tilt")
    for r, style in zip((smc, vlqr), STYLES):
        axes[0, 0].plot(r.trajectory.t, errors[r.label]["attitude_error"], style, linewidth=0.8,
                        label=f"{r.label}: with yaw")
    axes[0, 0].axhline(0.5, color="0.4", linestyle=":", label="+-0.5 deg (M.9)")
    axes[0, 0].set_ylabel("attitude estimation error [deg]")
    axes[0, 0].set_ylim(0, 1.5)
    for r, style in zip((vlqr, pushed), STYLES):
        for k, name in enumerate(("x", "y")):
            axes[1, 0].plot(r.trajectory.t, r.trajectory.estimated_qvel[:, k] - r.trajectory.qvel[:, k], style,
                            label=f"{r.label}: {name}")
            axes[2, 0].plot(r.trajectory.t, r.trajectory.qvel[:, k], style, label=f"{r.label}: {name}")
    axes[1, 0].set_ylabel("VEKF error [m/s]")
    axes[2, 0].set_ylabel("ball velocity [m/s]")
    axes[2, 0].set_xlabel("time [s]")
    for ax in axes[:, 0]:
        ax.legend(fontsize="x-small")
    return ex.Outcome(claims, {"figM-13": fig}, [r.logged for r in runs],
                      {"max_tilt_estimation_error_deg": tilt_err,
                       "max_attitude_estimation_error_deg": attitude_err,
                       "yaw_estimation_error": yaw_origin,
                       "max_velocity_estimation_error_m_s": float(v_err.max()),
                       "rms_velocity_estimation_error_m_s": float(np.sqrt(np.mean(v_err ** 2))),
                       "pushed": {"max_velocity_estimation_error_m_s": float(v_push.max()),
                                  "rms_velocity_estimation_error_m_s": float(np.sqrt(np.mean(v_push ** 2)))},
                       "peak_true_ball_speed_m_s": speed,
                       "note": "max_velocity_estimation_error_m_s: the velocity LQR's run from (2, -2, 2) deg, where "
                               "the ball never exceeds the peak speed above, so it cannot test N.8's 0.2 m/s"})


# --- §13.1.1's start-angle limits and the regions of attraction, on the fleet ------------------------------------

#: the k-section of the largest start (X, -X, X) at rest each controller stabilizes (cubli_mj/regions.py): the
#: bracket, LIMIT_POINTS starts per round (the first round also runs the bracket's ends), LIMIT_ROUNDS rounds:
#: the bracket narrows (7 + 1)^2 = 64 times, to 0.22 deg
LIMIT_BRACKET_DEG = (1.0, 15.0)
LIMIT_POINTS, LIMIT_ROUNDS = 7, 2
LIMIT_CONTROLLERS = ("smc", "lqr", "velocity-lqr")
#: the zero reference (§10.3's balance from a start) for :func:`stabilizes`'s 4 s; the sine reference (§13.1.1's
#: own test: the 0.5 Hz, 3 deg roll sine from the start) for SINE_DURATION
LIMIT_TESTS = {"zero": 4.0, "sine": SINE_DURATION}


def _law(controller: str, nominal, reference):
    """The ``controller`` (smc, lqr) built from ``nominal`` tracking ``reference``, fed from the thesis model's
    (qpos, qvel), without :class:`Logged`'s bookkeeping (a fleet calls it on arrays)."""
    from cubli_mj.robots.kugle.robot import variant

    if controller == "smc":
        law = SlidingModeController.from_params(nominal, reference=reference)
    elif controller == "lqr":
        law = BalanceLQR(KuglePlant.from_params(nominal), reference=reference, rate_hz=nominal.controller.rate_hz)
    else:
        raise ValueError(f"{controller!r}: the sine test runs the smc or the lqr")
    return OnThesisState(law, variant(nominal).thesis_state)


def kugle_fleet(controller: str, n: int, plants, reference: str = "zero", nominal=None):
    """A fleet of ``n`` runs of ``controller`` built from the nominal parameters (models/kugle.toml) while run i
    steps the plant ``plants[i]`` (a :data:`PLANTS` name); with the "zero" reference the shipped controller,
    with "sine" the balance controller tracking :func:`sine_reference`."""
    from cubli_mj.fleet import Fleet
    from cubli_mj.regions import NTHREAD

    nominal = base_params() if nominal is None else nominal
    made = {name: PLANTS[name](nominal) for name in set(plants)}  # one parameter set (one model) per plant
    common = dict(params=nominal, plant_params=[made[p] for p in plants], nthread=NTHREAD)
    if reference == "zero":
        return Fleet("kugle", n, controller=controller, **common)
    law = _law(controller, nominal, REFERENCES[reference]())
    if getattr(law, "elementwise", False):
        return Fleet("kugle", n, controller=law, **common)
    return Fleet("kugle", n, make_controller=lambda: _law(controller, nominal, REFERENCES[reference]()), **common)


def final_angles_deg(qpos) -> np.ndarray:
    """(k, 3) roll, pitch, yaw [deg] of the final ``qpos`` (k, nq) of a fleet's runs."""
    return np.degrees([euler_from_quaternion(body_quaternion(q)) for q in qpos])


def fleet_stabilizes(controller: str, starts, reference: str = "zero", duration: float | None = None) -> np.ndarray:
    """Per (plant, X) of ``starts``: from (X, -X, X) at rest on that plant, under the nominal ``controller``,
    not diverged and at the end within 0.1 deg in roll and pitch (the zero reference: :func:`stabilizes`) or
    in pitch and yaw (the sine: ch13-changed-plant's test from (2, -2, 2)); one fleet."""
    duration = LIMIT_TESTS[reference] if duration is None else duration
    nominal = base_params()
    fleet = kugle_fleet(controller, len(starts), [p for p, _ in starts], reference, nominal)
    states = [start_state(PLANTS[p](nominal), x) for p, x in starts]
    result = fleet.run(duration, states=(np.array([q for q, _ in states]), np.array([v for _, v in states])))
    angles = np.abs(final_angles_deg(result.qpos))
    inside = angles[:, :2] if reference == "zero" else angles[:, 1:]
    return ~result.diverged & (inside.max(axis=1) < 0.1)


def start_limits(tests=None, *, points: int = LIMIT_POINTS, rounds: int = LIMIT_ROUNDS) -> dict:
    """{(reference, controller, plant): :class:`cubli_mj.regions.KSection`} of the largest X each controller
    stabilizes from (X, -X, X) on the nominal and the changed plant. ``tests`` lists (reference, controller)
    pairs (default: every controller with the zero reference, the lqr with the sine); each round
    is one fleet per pair, both plants in it."""
    from cubli_mj.regions import KSection, run_searches

    tests = ([("zero", c) for c in LIMIT_CONTROLLERS] + [("sine", "lqr")]) if tests is None else tests
    searches = {(ref, c, plant): KSection(*LIMIT_BRACKET_DEG, points=points)
                for ref, c in tests for plant in ("nominal", "changed")}

    def evaluate(pending):
        out = {}
        for ref, c in dict.fromkeys(k[:2] for k in pending):
            keys = [k for k in pending if k[:2] == (ref, c)]
            starts = [(k[2], float(x)) for k in keys for x in pending[k]]
            ok = iter(fleet_stabilizes(c, starts, ref))
            for k in keys:
                out[k] = np.array([next(ok) for _ in pending[k]])
        return out

    run_searches(searches, evaluate, rounds)
    return searches


def _bracket(search) -> str:
    if search.lo is None:
        return f"none (fails from {search.hi:.2f} deg)"
    return f"{search.lo:.2f} deg (beyond the bracket)" if search.hi is None else f"{search.lo:.2f}-{search.hi:.2f} deg"


def ch13_start_limits() -> ex.Outcome:
    """§13.1.1: how far the start (X, -X, X) can go before the LQR (and the SMC, and the velocity LQR) no longer
    stabilizes the nominal and the changed plant, by k-section on fleets."""
    found = start_limits()
    lq_c, lq_n = found["sine", "lqr", "changed"], found["sine", "lqr", "nominal"]

    def text(ref):
        names = LIMIT_CONTROLLERS if ref == "zero" else ("lqr",)
        return "; ".join(f"{c}: nominal {_bracket(found[ref, c, 'nominal'])}, changed "
                         f"{_bracket(found[ref, c, 'changed'])}" for c in names)

    between = lq_c.lo is not None and lq_c.lo >= SMALL_START_DEG and lq_c.hi is not None and lq_c.hi <= START_DEG
    nominal_ok = lq_n.lo is not None and lq_n.lo >= START_DEG
    zero_lqr = found["zero", "lqr", "nominal"]
    claims = [
        ex.holds("with the changed parameters 'the initial conditions can be reduced to reach a point where the LQR "
                 "controller is again able to stabilize the system' (§13.1.1): that point lies between (2, -2, 2) "
                 "and (10, -10, 10) deg", "the changed plant's largest X stabilized (sine test), 2 <= X < 10 [deg]",
                 between, evidence=f"LQR on the changed plant: {_bracket(lq_c)}",
                 if_differs="the LQR's limit on the changed plant is not between the thesis's two starts"),
        ex.holds("with the nominal parameters the LQR stabilizes from the same initial conditions (10, -10, 10) deg "
                 "(§13.1: 'the same references and initial conditions are used'); the changed plant is what takes "
                 "them out of its reach (§13.1.1)", "the nominal plant's largest X stabilized (sine test) >= 10 deg",
                 nominal_ok, evidence=f"LQR on the nominal plant: {_bracket(lq_n)}, changed {_bracket(lq_c)}",
                 if_differs="the nominal LQR does not reach 10 deg either"),
        ex.not_comparable("(the same limits with the zero reference: the balance from a start of §10.3, the "
                          "controllers as shipped)", "largest X stabilized, zero reference, nominal / changed "
                          "[deg]: smc, lqr, velocity-lqr", None,
                          [[found["zero", c, p].lo for p in ("nominal", "changed")] for c in LIMIT_CONTROLLERS],
                          "the thesis states the starts for its sine test only; with the zero reference: "
                          + text("zero")
                          + f". Without the sine's roll the nominal LQR's limit is {_bracket(zero_lqr)}: the "
                            "(10, -10, 10) start is at its edge even nominally (docs/errata.md K5)"),
    ]
    # the LQR on the changed plant at the edge, on the single path, for the log and the figure
    base = base_params()
    edge = [run_scenario(f"lqr sine changed plant from {x:.2f} deg ({kind})", "lqr", changed_plant(base), base,
                         sine_reference(), x, SINE_DURATION)
            for x, kind in ((lq_c.lo, "largest stabilized"), (lq_c.hi, "smallest lost")) if x is not None]
    fig, axes = ex.figure(1, 2, "Kugle §13.1.1: largest start (X, -X, X) stabilized, by k-section", row_height_in=3.2)
    for k, (ref, ax) in enumerate(zip(("zero", "sine"), axes[0])):
        names = LIMIT_CONTROLLERS if ref == "zero" else ("lqr",)
        for j, plant in enumerate(("nominal", "changed")):
            lo = [found[ref, c, plant].lo or 0.0 for c in names]
            hi = [found[ref, c, plant].hi or LIMIT_BRACKET_DEG[1] for c in names]
            xs = np.arange(len(names)) + (j - 0.5) * 0.35
            ax.bar(xs, lo, width=0.35, label=f"{plant} plant", color=("tab:blue", "tab:orange")[j])
            ax.errorbar(xs, lo, yerr=[np.zeros(len(lo)), np.subtract(hi, lo)], fmt="none", ecolor="k", capsize=3)
        ax.axhline(START_DEG, color="0.4", linestyle=":", label="(10, -10, 10)")
        ax.axhline(SMALL_START_DEG, color="0.4", linestyle="--", label="(2, -2, 2)")
        ax.set_xticks(np.arange(len(names)), names)
        ax.set_ylabel("largest X stabilized [deg]")
        ax.set_title(f"{ref} reference", fontsize="small")
        ax.legend(fontsize="x-small")
    return ex.Outcome(claims, {"start-limits": fig}, [r.sim.logged for r in edge],
                      {"limits_deg": {" / ".join(k): v.as_dict() for k, v in found.items()},
                       "bracket_deg": list(LIMIT_BRACKET_DEG), "points_per_round": LIMIT_POINTS,
                       "rounds": LIMIT_ROUNDS, "durations_s": LIMIT_TESTS})


#: the region of attraction: (X, -X, X) at rest, 0-16 deg in 2 deg steps, its rotation from upright turned about
#: the vertical in 12 directions (cubli_mj/regions.py; the yaw part of the start stays), zero reference, 5 s
#: (the velocity LQR settles in up to ~3.7 s)
ROA_TILTS_DEG = np.arange(0.0, 16.0 + 1e-9, 2.0)
ROA_DIRECTIONS_DEG = np.arange(0.0, 360.0, 30.0)
ROA_DURATION_S = 5.0


def kugle_region(controller: str):
    """The :class:`cubli_mj.regions.Region` of ``controller`` (zero reference) on the nominal plant over the ROA
    grid."""
    from cubli_mj import regions

    nominal = base_params()
    tilts, directions = regions.grid(ROA_TILTS_DEG, ROA_DIRECTIONS_DEG)
    states = []
    for x, d in zip(tilts, directions):
        a = math.radians(x)
        q = regions.turned_attitude(quaternion_from_euler(a, -a, a), np.array([1.0, 0.0, 0.0, 0.0]), math.radians(d))
        states.append(variant(nominal).from_thesis_state(nominal, KugleAnalytic.state(q=q)))
    start = (np.array([s[0] for s in states]), np.array([s[1] for s in states]))
    return regions.run_region(controller, "kugle", controller, tilts, directions, start, duration=ROA_DURATION_S,
                              params=nominal)


def region_of_attraction() -> ex.Outcome:
    """Every Kugle controller's region of attraction from rest (zero reference), nominal plant."""
    from cubli_mj import regions

    names = ROBOT.controllers
    found = {c: kugle_region(c) for c in names}

    grid_text = (f"(X, -X, X) {ROA_TILTS_DEG[0]:g}-{ROA_TILTS_DEG[-1]:g} deg in {ROA_TILTS_DEG[1]:g} deg steps x "
                 f"{len(ROA_DIRECTIONS_DEG)} directions, zero reference, {ROA_DURATION_S:g} s")
    claims = [
        ex.not_comparable("§13.3: 'the inclination operating envelope is fairly small ... the system will always be "
                          "within close proximity of the linearization point', where 'a well-tuned LQR ... will "
                          "perform just as well or even better' than the SMC", "largest X recovered in every "
                          "direction, SMC / LQR [deg]", None,
                          [found["smc"].largest_in_every_direction(), found["lqr"].largest_in_every_direction()],
                          f"the thesis gives the envelope no number; SMC: {found['smc'].describe()}; LQR: "
                          f"{found['lqr'].describe()}; {grid_text}"),
        *[ex.not_comparable(f"(no seed number) the region of attraction of '{c}'", "starts recovered [fraction], "
                            "the largest X recovered in every direction [deg]", None,
                            [found[c].fraction, found[c].largest_in_every_direction()],
                            f"{found[c].describe()}; {grid_text}") for c in names],
    ]
    fig = regions.region_figure("Kugle: regions of attraction from (X, -X, X) at rest\n(X [deg] outwards, the "
                                "direction it is turned to around)", found, columns=2, tilt_max=ROA_TILTS_DEG[-1])
    smc = found["smc"]
    logged = []
    for row, kind in zip(smc.boundary(smc.worst_direction()), ("last recovered", "first failed")):
        if row is not None:
            logged.append(ex.logged_run("kugle", f"smc: {kind}, X = {smc.tilt_deg[row]:g} deg turned "
                                        f"{smc.direction_deg[row]:g} deg", ROA_DURATION_S, controller="smc",
                                        state=(smc.start[0][row], smc.start[1][row]),
                                        params=base_params()).logged)
    return ex.Outcome(claims, {"region-of-attraction": fig}, logged,
                      {"controllers": {c: r.summary() for c, r in found.items()},
                       "grid": {"tilts_deg": ROA_TILTS_DEG.tolist(), "directions_deg": ROA_DIRECTIONS_DEG.tolist(),
                                "duration_s": ROA_DURATION_S}})


# --- what the exact model changes (docs/errata.md K4) -------------------------------------------------------------
#
# The thesis's model of the omniwheels (the energy 1/2 J_w thetad^2 of their spin relative to the body, (5.37),
# substituted into the Lagrangian before Euler-Lagrange) against the exact model (the spin includes the body's
# rotation; d'Alembert), on the same parameters: the yaw inertia, the linearization's B and poles ((J.8), (J.14)),
# the accelerations at moving states, and the divergence of 5 s trajectories under the SMC and under a fixed torque
# profile. The plants are the MuJoCo models "thesis" and "exact" (with the geared rotors of models/kugle.toml); the
# analytic numbers come from exact_analytic.py (cross-checked three ways against MuJoCo, crosscheck_exact.py).

#: (J.14)'s unstable poles as printed [rad/s], (J.8)'s yaw row of B (all three entries) as printed
THESIS_J14_UNSTABLE = (3.7484, 3.7442)
THESIS_J8_YAW = -6.90
MOVING_STATES = 300


def _rpy_deg(qpos) -> np.ndarray:
    return np.degrees([euler_from_quaternion(ROBOT.body_quaternion(q)) for q in qpos])


def open_loop_divergence(torques, dt: float, duration: float) -> dict:
    """The thesis MuJoCo model and the exact one from the same (10, -10, 10) deg start under the same torque
    profile ``torques(t)`` (zero-order hold at the control period ``dt``), open loop: the body's roll, pitch, yaw
    [deg] of each over time."""
    from cubli_mj.sim import make

    out = {}
    for model in ("thesis", "exact"):
        sim = make("kugle", controller=_Replay(torques, dt), overrides=[f"model.variant={model}"])
        run = sim.run(duration, tilt_deg=START_DEG)
        out[model] = (run.trajectory.t, _rpy_deg(run.trajectory.qpos), run)
    return out


class _Replay:
    """A controller that plays back the torque rows ``torques[k]`` at its k-th tick (zero after the last)."""

    name = "replayed torques"

    def __init__(self, torques, dt: float):
        self.torques, self.dt = np.asarray(torques, float), dt
        self.k = 0

    def reset(self) -> None:
        self.k = 0

    def __call__(self, t, qpos, qvel):
        row = self.torques[self.k] if self.k < len(self.torques) else np.zeros(3)
        self.k += 1
        return row.tolist()


def _first_time_beyond(t, a, b, limit_deg: float) -> float | None:
    gap = np.abs(a - b).max(axis=1)
    hit = np.nonzero(gap > limit_deg)[0]
    return float(t[hit[0]]) if len(hit) else None


def exact_against_thesis() -> ex.Outcome:
    params = ex.base_params("kugle")  # the exact model, with the geared rotors of models/kugle.toml
    plant = KuglePlant.from_params(params)
    rotors = bool(params.model.drivetrain)
    thesis, exact_model = KugleAnalytic(plant), KugleExactAnalytic(plant, drivetrain=rotors)
    yaw_thesis, yaw_exact = yaw_inertia(thesis)[0], yaw_inertia(exact_model)[0]
    (A_t, B_t), (A_x, B_x) = thesis.linearize(), exact_model.linearize()
    poles_t = np.sort(np.linalg.eigvals(A_t).real)[::-1][:2]
    poles_x = np.sort(np.linalg.eigvals(A_x).real)[::-1][:2]

    # accelerations at moving states: exact against the thesis's model, and the substitution error alone
    substitution = KugleExactAnalytic(plant, cross_term=False)
    rel_exact, rel_subst = [], []
    for x, tau in crosscheck_exact.moving_states(MOVING_STATES, seed=21):
        a_t = thesis.accelerations(x, tau)
        scale = float(np.abs(a_t).max())
        rel_exact.append(float(np.abs(exact_model.accelerations(x, tau) - a_t).max()) / scale)
        rel_subst.append(float(np.abs(substitution.accelerations(x, tau) - a_t).max()) / scale)
    rel_exact, rel_subst = np.array(rel_exact), np.array(rel_subst)

    # the SMC from Ch. 10's start on both plants (the controller built from the thesis's model either way)
    on_thesis = scenario("smc", "zero", START_DEG, STEP_DURATION)
    on_exact = on_plant("exact", lambda: scenario("smc", "zero", START_DEG, STEP_DURATION))()
    gap = np.abs(on_exact.rpy - on_thesis.rpy)
    # a fixed torque profile: the torques the SMC applied on the thesis model, played back open loop on both
    dt = 1.0 / params.controller.rate_hz
    ticks = on_thesis.traj.ctrl[::max(1, round(dt / (on_thesis.t[1] - on_thesis.t[0])))]
    replay = open_loop_divergence(ticks, dt, STEP_DURATION)
    t_rep, rpy_t, _ = replay["thesis"]
    _, rpy_x, run_x = replay["exact"]
    n = min(len(rpy_t), len(rpy_x))
    apart_1 = _first_time_beyond(t_rep[:n], rpy_t[:n], rpy_x[:n], 1.0)

    yaw_reason = ("the cross term J_c thetad (a.w_B) of the wheels' spin adds 3 J_c sin^2(alpha) r_k/r_w to the "
                  "yaw inertia (docs/errata.md K4)")
    claims = [
        ex.close_to("(5.37): the wheels' kinetic energy is 1/2 J_w |thetad|^2 (their rotation relative to the body), "
                    "so the robot's yaw inertia at rest is J_bz + 3/2 J_w (r_k/r_w)^2", "yaw inertia at rest, "
                    "exact model [kg m^2]", yaw_thesis, yaw_exact, 0.01, relative=True, if_differs=yaw_reason,
                    if_agrees="tolerance 1 %"),
        ex.close_to("(J.8): the yaw row of B is -6.90 for every motor", "d(qdd3)/d(tau_i), exact model at "
                    "upright [1/(kg m^2)]", THESIS_J8_YAW, float(B_x[11, 0]), 0.01, if_differs=yaw_reason,
                    if_agrees="printed to two decimals: half a unit and Table 2.1's rounding of J_w"),
        ex.close_to("(J.14): the open-loop unstable poles are 3.7484 and 3.7442 rad/s", "largest pole, exact model "
                    "[rad/s]", THESIS_J14_UNSTABLE[0], float(poles_x[0]), 1e-3,
                    if_differs="the cross term also couples tilt and wheels: the gravity entries of A fall by "
                               f"{(1 - A_x[6, 4] / A_t[6, 4]) * 100:.2f} % (the thesis's model itself gives "
                               f"{poles_t[0]:.5f}, 4e-4 from the print)",
                    if_agrees="tolerance 1e-3: twice the thesis model's own distance from the print"),
        ex.not_comparable("(no seed number) how much the accelerations of the two models differ at moving states",
                          "max |chidd_exact - chidd_thesis| / max |chidd_thesis|: median, p95 (tilt <= 20 deg, "
                          "rates ~1, yaw rate <= 2 rad/s, torques <= 1.6 N m)", None,
                          [float(np.median(rel_exact)), float(np.percentile(rel_exact, 95))],
                          f"{MOVING_STATES} states; the thesis's substitution error alone (d'Alembert with the "
                          f"thesis's energy): median {np.median(rel_subst):.2g}, p95 "
                          f"{np.percentile(rel_subst, 95):.2g}"),
        ex.not_comparable("(no seed number) the SMC's Ch. 10 run on the exact plant", "max |roll, pitch, yaw "
                          "difference| over 5 s [deg]; peak |yaw| thesis / exact [deg]", None,
                          [float(gap.max()), float(np.abs(on_thesis.rpy[:, 2]).max()),
                           float(np.abs(on_exact.rpy[:, 2]).max())],
                          "the same controller (built from the thesis's model) from (10, -10, 10) deg at rest; "
                          f"roll and pitch differ by at most {gap[:, :2].max():.2f} deg, the yaw by "
                          f"{gap[:, 2].max():.2f} deg"),
        ex.not_comparable("(no seed number) a fixed torque profile on both plants", "time until roll, pitch or "
                          "yaw differ by 1 deg [s]", None, apart_1,
                          "the SMC's torques on the thesis model played back open loop on both from the same "
                          "start: the models part (the exact one " +
                          ("falls" if run_x.summary["diverged"] else "does not fall") + " within 5 s)"),
    ]
    fig, axes = ex.figure(2, 2, "Kugle: the exact model against the thesis's (SMC from (10, -10, 10) deg; "
                                "replayed torques)", row_height_in=2.8)
    for k, name in enumerate(("roll", "pitch", "yaw")):
        ax = axes[0][0] if k < 2 else axes[0][1]
        ax.plot(on_thesis.t, on_thesis.rpy[:, k], label=f"{name}, thesis")
        ax.plot(on_exact.t, on_exact.rpy[:, k], "--", label=f"{name}, exact")
    for ax, title in ((axes[0][0], "roll, pitch under the SMC [deg]"), (axes[0][1], "yaw under the SMC [deg]")):
        ax.set_title(title, fontsize="small")
        ax.legend(fontsize="x-small")
        ax.set_xlabel("t [s]")
    ax = axes[1][0]
    ax.semilogy(t_rep[:n], np.maximum(np.abs(rpy_t[:n] - rpy_x[:n]).max(axis=1), 1e-9))
    ax.set_title("replayed torques, open loop: max |angle difference| [deg]", fontsize="small")
    ax.set_xlabel("t [s]")
    ax = axes[1][1]
    ax.hist([rel_exact, rel_subst], bins=30, label=["exact vs thesis", "substitution error alone"])
    ax.set_title(f"relative acceleration difference, {MOVING_STATES} moving states", fontsize="small")
    ax.legend(fontsize="x-small")
    details = {
        "drivetrain": rotors, "yaw_inertia_kg_m2": {"thesis": yaw_thesis, "exact": yaw_exact},
        "B_acceleration_rows": {"thesis": B_t[6:].tolist(), "exact": B_x[6:].tolist()},
        "unstable_poles_rad_s": {"thesis_model": poles_t.tolist(), "exact": poles_x.tolist(),
                                 "thesis_J14": list(THESIS_J14_UNSTABLE)},
        "gravity_entries": {"thesis": [A_t[6, 4], A_t[7, 3], A_t[9, 3], A_t[10, 4]],
                            "exact": [A_x[6, 4], A_x[7, 3], A_x[9, 3], A_x[10, 4]]},
        "moving_state_relative_difference": {"exact_vs_thesis": {"median": float(np.median(rel_exact)),
                                                                 "p95": float(np.percentile(rel_exact, 95))},
                                             "substitution_only": {"median": float(np.median(rel_subst)),
                                                                   "p95": float(np.percentile(rel_subst, 95))}},
        "smc_max_difference_deg": {"roll_pitch": float(gap[:, :2].max()), "yaw": float(gap[:, 2].max())},
        "replayed_torques_1_deg_apart_s": apart_1,
    }
    logged = [on_thesis.sim.logged, on_exact.sim.logged]
    return ex.Outcome(claims, {"exact-vs-thesis": fig}, logged, details)


EXPERIMENTS = [
    ex.Experiment("kugle-ch10-smc-step", "kugle", f"{SOURCE} §10.3, Figs. 10.2-10.4",
                  "SMC, zero reference from (10, -10, 10) deg", ch10_smc_step),
    ex.Experiment("kugle-ch10-changed-plant", "kugle", f"{SOURCE} §10.3, Figs. 10.2-10.4",
                  "SMC from (10, -10, 10) deg on the changed plant (M_b + 2 kg, J_b x 2)", ch10_changed_plant),
    ex.Experiment("kugle-ch10-sine", "kugle", f"{SOURCE} §10.4, Figs. 10.5-10.6",
                  "SMC tracking a 0.5 Hz, 3 deg roll sine, original and changed plant", ch10_sine),
    ex.Experiment("kugle-ch10-chirp", "kugle", f"{SOURCE} §10.5, Figs. 10.7-10.8",
                  "SMC tracking the roll chirp of (10.3)", ch10_chirp),
    ex.Experiment("kugle-ch10-com-misalignment", "kugle", f"{SOURCE} §10.6, Fig. 10.9, (10.4)-(10.5)",
                  "drift from the misaligned centre of mass", ch10_com_misalignment),
    ex.Experiment("kugle-ch13-sine", "kugle", f"{SOURCE} §13.1, Figs. 13.1-13.2",
                  "SMC against balance LQR on the roll sine", ch13_sine),
    ex.Experiment("kugle-ch13-chirp", "kugle", f"{SOURCE} §13.1, Fig. 13.3",
                  "SMC against balance LQR on the roll chirp", ch13_chirp),
    ex.Experiment("kugle-ch13-changed-plant", "kugle", f"{SOURCE} §13.1.1, Fig. 13.4",
                  "SMC against balance LQR on the changed plant", ch13_changed_plant),
    ex.Experiment("kugle-estimators", "kugle", f"{SOURCE} App. M.9, N.8, Fig. M.13",
                  "the SMC on the QEKF and the velocity LQR on the QEKF and VEKF", estimators_in_the_loop),
    ex.Experiment("kugle-ch13-start-limits", "kugle", f"{SOURCE} §13.1.1",
                  "the largest start each controller stabilizes, nominal and changed plant", ch13_start_limits),
    ex.Experiment("kugle-region-of-attraction", "kugle", f"{SOURCE} §13.3",
                  "every controller's region of attraction from rest", region_of_attraction),
]

#: every experiment again with the plant built as the exact model (the wheels' spin includes the body's rotation;
#: the controllers still built from the thesis's model): what the real robot would do, claim by claim
EXPERIMENTS += [ex.Experiment(f"{e.name}-exact", e.robot, e.source, f"{e.title}; on the exact plant",
                              on_plant("exact", e.run), slow=e.slow, twin_of=e.name) for e in list(EXPERIMENTS)]
EXPERIMENTS.append(
    ex.Experiment("kugle-exact-vs-thesis", "kugle", f"{SOURCE} (5.37), (J.8), (J.14); docs/errata.md K4",
                  "the exact omniwheel model against the thesis's: yaw inertia, B, poles, moving states, 5 s runs",
                  exact_against_thesis))
