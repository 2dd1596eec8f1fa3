"""The tasks of the environments, independent of any RL library: what a task is (:class:`Task`), how an episode
starts (:func:`draw_start`, :func:`draw_params`), what the agent observes and how it is rewarded
(:func:`observation`, :func:`reward_terms`, :func:`success`). The Gymnasium environment, the vector
environment on the fleet engine and the dm_env environment all use these functions, so the three give the same
numbers; the reward and observation functions are written row by row over a leading run axis (one row for a
single environment).

Tasks
-----
``balance`` (every robot): hold the balancing body upright from a tilted start at rest.
``velocity`` (the Kugle): balance and drive the ball at a commanded velocity ``v_ref`` [m/s], held for the episode,
given in the heading frame {H} (the world frame turned by the body's yaw, as the thesis's velocity controller
takes it, Ch. 14 / App. R), so that the command means "forward" and "sideways" whatever the heading.

Reward (every step, after the step; documented in docs/envs.md)
----------------------------------------------------------------
``r = 1 - (tilt / tilt_limit)^2 - W_ACTION * mean(a^2) - W_WHEEL * mean((omega_w / omega_max)^2)``
``      [- (|v_H - v_ref| / VELOCITY_SCALE)^2 for the velocity task]``

with the tilt [rad] of the body from upright and ``tilt_limit`` the robot's ``simulation.divergence_tilt_deg``,
``a`` the normalised action (torque / torque limit, in [-1, 1]), ``omega_w`` the wheel rates (MuJoCo's
``actuator_velocity``) and ``omega_max`` the motors' no-load speed at the wheel. A step's reward is at most 1
(upright, no torque, wheels still); an episode that falls ends there (termination) and loses the rest of its
steps' rewards, so the return measures how long and how well the robot balanced. ``info`` carries each term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from cubli_mj.params import ParamError

#: the reward's weights (module docstring)
W_ACTION = 0.05
W_WHEEL = 0.05
#: [m/s] the velocity error that costs as much as the alive bonus
VELOCITY_SCALE = 0.5


@dataclass(frozen=True)
class Task:
    """One environment: a robot, what it should do, and the defaults of its episodes.

    ``tilt_deg``: the default range [lo, hi] of the start's tilt [deg] (in the robot's ``tilt_meaning``; drawn
    uniformly, then pointed in a random direction on robots with a ball-joint attitude and given a random sign on
    the Kugle). ``duration_s``: the time limit (truncation). ``velocity_range``: the velocity task's default
    command range [-v, v] [m/s] per axis of {H}. ``success_tilt_deg``: an episode succeeds when it
    reaches the time limit without falling and ends within this tilt (and, for the velocity task, within
    ``success_velocity`` [m/s] of the command). ``baselines``: the shipped controllers that make sense on it.
    """

    name: str  # the id without namespace and version, e.g. "CubliBalance"
    robot: str
    task: str  # "balance" | "velocity" | "jump-up" (JUMP_TASK)
    tilt_deg: tuple[float, float]
    duration_s: float = 5.0
    velocity_range: float = 0.0
    success_tilt_deg: float = 1.0
    success_velocity: float = 0.05
    description: str = ""

    @property
    def env_id(self) -> str:
        return f"{NAMESPACE}/{self.name}-v0"


NAMESPACE = "cubli_mj"

TASKS: dict[str, Task] = {t.name: t for t in (
    Task("CubliBalance", "cubli", "balance", (0.0, 10.0),
         description="the Cubli balancing on its vertex from a start tilted up to 10 deg, at rest"),
    Task("Pendulum6DofBalance", "pendulum6dof", "balance", (0.0, 5.0),
         description="the 6-DOF reaction-wheel pendulum upright from phi = theta = psi up to 5 deg, at rest"),
    Task("KugleBalance", "kugle", "balance", (0.0, 5.0),
         description="the Kugle ballbot (exact model) balancing from (roll, pitch, yaw) = (a, -a, a), |a| <= 5 deg"),
    Task("KugleVelocity", "kugle", "velocity", (0.0, 3.0), velocity_range=0.2,
         description="the Kugle ballbot driving its ball at a commanded velocity (up to 0.2 m/s per axis of the "
                     "heading frame) from (a, -a, a), |a| <= 3 deg"),
)}

#: the jump-up (cubli_mj/envs/jump.py): the Cubli on a floor, apart from TASKS (whose ids the fleet's vector env
#: steps): its episodes need the wheel brakes at every RK4 stage, Python, and actions of six entries (torques, then
#: brake commands), which its engine ``cubli_mj.envs.jump.JumpTaskRun`` adds
JUMP_TASK = Task("CubliJumpUp", "cubli-contact", "jump-up", (0.0, 0.0), duration_s=4.0, success_tilt_deg=1.0,
                 description="the Cubli on a floor, from lying on a face up onto its vertex with the motors and "
                             "the wheel brakes, balanced there")

#: (robot, task) -> the task's name, for cubli_mj.envs.load (the jump-up's too)
BY_ROBOT_AND_TASK = {(t.robot, t.task): t.name for t in (*TASKS.values(), JUMP_TASK)}


def get_task(name: str) -> Task:
    """The task of an id (``cubli_mj/CubliBalance-v0``) or a name (``CubliBalance``), :data:`JUMP_TASK`'s too."""
    key = name.split("/")[-1]
    key = key[: key.rindex("-v")] if "-v" in key else key
    if key == JUMP_TASK.name:
        return JUMP_TASK
    if key not in TASKS:
        allowed = ", ".join(t.env_id for t in (*TASKS.values(), JUMP_TASK))
        raise ParamError(f"unknown environment {name!r}; allowed: {allowed}")
    return TASKS[key]


def _range(value, what: str) -> tuple[float, float]:
    """A number (a fixed value) or [lo, hi] (a uniform draw) as (lo, hi), checked."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        lo = hi = float(value)
    else:
        try:
            lo, hi = (float(v) for v in value)
        except (TypeError, ValueError):
            raise ParamError(f"options[{what!r}] = {value!r}: a number or [lo, hi]") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ParamError(f"options[{what!r}] = {value!r}: needs finite lo <= hi")
    return lo, hi


def _uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    """A uniform draw in [lo, hi] that always consumes one number of ``rng`` (so that fixing one option does not
    shift the draws of the others)."""
    u = float(rng.random())
    return lo + (hi - lo) * u if hi > lo else lo


#: every option a reset takes (docs/envs.md)
RESET_OPTIONS = ("tilt_deg", "direction_deg", "heading_deg", "state", "velocity", "params", "estimator",
                 "sensor_noise", "sensor_seed", "disturbances")


def draw_params(base, randomize: Mapping, rng: np.random.Generator):
    """``base`` (a :class:`cubli_mj.Params`) with each ``{"section.key": [lo, hi] or value}`` of ``randomize``
    drawn uniformly (in sorted key order, one draw each); ``{"section.key": {"percent": p}}`` draws within +-p %
    of the base value. Returns (params, {key: drawn value})."""
    if not isinstance(randomize, Mapping):
        raise ParamError(f"options['params'] = {randomize!r}: a mapping of 'section.key' to [lo, hi]")
    values = base.as_dict()
    drawn = {}
    for key in sorted(randomize):
        spec = randomize[key]
        section, _, name = key.partition(".")
        if section not in values or name not in values[section]:
            raise ParamError(f"options['params']: unknown parameter {key!r} of the {base.robot} (section.key)")
        nominal = values[section][name]
        if isinstance(nominal, bool) or not isinstance(nominal, (int, float)):
            raise ParamError(f"options['params'][{key!r}]: only numeric parameters can be randomised "
                             f"(its value is {nominal!r})")
        if isinstance(spec, Mapping):
            if set(spec) != {"percent"}:
                raise ParamError(f"options['params'][{key!r}] = {spec!r}: [lo, hi], a value or {{'percent': p}}")
            p = abs(float(spec["percent"])) / 100.0
            lo, hi = sorted((nominal * (1.0 - p), nominal * (1.0 + p)))
        else:
            lo, hi = _range(spec, f"params.{key}")
        drawn[key] = _uniform(rng, lo, hi)
    if not drawn:
        return base, drawn
    return base.with_overrides(drawn), drawn


def draw_start(sim, task: Task, rng: np.random.Generator, options: Mapping):
    """The episode's initial (qpos, qvel) and what was drawn, from ``options`` (each may be left out):

    * ``state``: (qpos, qvel) as given (then the tilt options are refused);
    * ``tilt_deg``: a tilt [deg] or a range [lo, hi] (default the task's), in the robot's ``tilt_meaning``;
    * ``direction_deg`` (robots whose attitude is a ball joint: Cubli, pendulum): which way the tilt points, turned
      about the vertical from the robot's own start [deg], a value or [lo, hi] (default [0, 360]); on the Kugle the
      tilt's sign is drawn instead;
    * ``heading_deg``: the whole start turned about the vertical [deg] (default 0).

    Draws consume ``rng`` in a fixed order whatever is given, so one option never changes another's draw."""
    from cubli_mj import quaternion as quat
    from cubli_mj.regions import turned_attitude

    spec = sim.robot
    unknown = set(options) - set(RESET_OPTIONS)
    if unknown:
        raise ParamError(f"reset options {sorted(unknown)}: unknown; allowed: {', '.join(RESET_OPTIONS)}")
    tilt_lo, tilt_hi = _range(options.get("tilt_deg", task.tilt_deg), "tilt_deg")
    pivot = spec.attitude_is_pivot_ball
    if "direction_deg" in options and not pivot:
        raise ParamError(f"options['direction_deg']: the {spec.name}'s attitude is not a ball joint's; turn its start "
                         "with heading_deg")
    dir_lo, dir_hi = _range(options.get("direction_deg", (0.0, 360.0) if pivot else 0.0), "direction_deg")
    head_lo, head_hi = _range(options.get("heading_deg", 0.0), "heading_deg")
    tilt = _uniform(rng, tilt_lo, tilt_hi)
    direction = _uniform(rng, dir_lo, dir_hi)
    heading = _uniform(rng, head_lo, head_hi)
    sign = 1.0 if rng.random() < 0.5 else -1.0
    drawn = {}
    if options.get("state") is not None:
        if "tilt_deg" in options:
            raise ParamError("reset options: give the initial state or the tilt, not both")
        qpos, qvel = sim.initial_state(state=options["state"])
        return qpos.copy(), qvel.copy(), drawn
    if not pivot and tilt_lo != tilt_hi:
        tilt *= sign  # the Kugle's start (a, -a, a), drawn with both signs (a fixed tilt is taken as given)
    qpos, qvel = sim.initial_state(tilt_deg=tilt)
    qpos, qvel = np.array(qpos, float), np.array(qvel, float)
    drawn["tilt_deg"] = tilt
    if pivot:
        drawn["direction_deg"] = direction
        if direction != 0.0:
            q_up = np.asarray(sim.initial_state(tilt_deg=0.0)[0][:4], float)
            qpos[:4] = turned_attitude(qpos[:4], q_up, math.radians(direction))
    if heading != 0.0:
        drawn["heading_deg"] = heading
        qpos = spec.turn_about_vertical(qpos, quat.from_axis_angle((0.0, 0.0, 1.0), math.radians(heading)))
    return qpos, qvel, drawn


def draw_velocity(task: Task, rng: np.random.Generator, options: Mapping) -> np.ndarray:
    """The velocity task's command v_ref (2,) [m/s] in {H}: ``options["velocity"]`` = (vx, vy), each a value or
    [lo, hi], default [-v, v] with the task's ``velocity_range``; two draws always. Empty for a balance task."""
    v = task.velocity_range
    given = options.get("velocity", ((-v, v), (-v, v)))
    if task.task != "velocity":
        if "velocity" in options:
            raise ParamError(f"options['velocity']: the {task.name} task has no velocity command")
        rng.random(2)
        return np.zeros(0)
    try:
        axes = [_range(g, "velocity") for g in given]
    except TypeError:
        axes = []
    if len(axes) != 2:
        raise ParamError(f"options['velocity'] = {given!r}: (vx, vy) [m/s], each a value or [lo, hi]")
    return np.array([_uniform(rng, *axes[0]), _uniform(rng, *axes[1])])


# --- what the agent sees and what it is paid (row by row: arrays with a leading run axis) ----------------------


def heading_velocity(quaternion: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """The ball velocity (n, 2) in the heading frame {H}: the world velocity (n, 2) turned by minus the body's yaw
    (ZYX yaw of its attitude (n, 4), App. R (R.2))."""
    w, x, y, z = quaternion.T
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * velocity[:, 0] + s * velocity[:, 1], -s * velocity[:, 0] + c * velocity[:, 1]], axis=1)


def observation(qpos: np.ndarray, qvel: np.ndarray, command: np.ndarray) -> np.ndarray:
    """The observation rows (n, nq + nv [+ 2]): the robot's qpos and qvel in its documented layout, then the
    velocity command (velocity task)."""
    return np.concatenate([qpos, qvel, command], axis=1)


def reward_terms(tilt_rad: np.ndarray, tilt_limit_rad: float, action: np.ndarray, wheel_speed: np.ndarray,
                 no_load_speed, velocity_error: np.ndarray | None) -> dict[str, np.ndarray]:
    """The reward of each row and its terms (module docstring): ``action`` (n, nu) normalised, ``wheel_speed``
    (n, nu) [rad/s], ``velocity_error`` (n, 2) [m/s] or None."""
    terms = {
        "alive": np.ones(len(tilt_rad)),
        "tilt": -(tilt_rad / tilt_limit_rad) ** 2,
        "action": -W_ACTION * np.mean(action ** 2, axis=1),
        "wheel_speed": -W_WHEEL * np.mean((wheel_speed / no_load_speed) ** 2, axis=1),
    }
    if velocity_error is not None:
        terms["velocity"] = -np.sum(velocity_error ** 2, axis=1) / VELOCITY_SCALE ** 2
    terms["reward"] = sum(terms.values())
    return terms


def success(task: Task, terminated: np.ndarray, tilt_rad: np.ndarray, velocity_error: np.ndarray | None):
    """Whether episodes that end now succeeded: not fallen, within the task's final tilt (and velocity error)."""
    ok = ~terminated & (np.degrees(tilt_rad) <= task.success_tilt_deg)
    if velocity_error is not None:
        ok &= np.linalg.norm(velocity_error, axis=1) <= task.success_velocity
    return ok
