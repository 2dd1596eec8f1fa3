"""Write a finished run as a rerun recording (``run.rrd``): a 3D replay posed by MuJoCo and the run's plots.

Generic over robots: the scene comes from the compiled ``mujoco.MjModel`` (bodies and their geoms), the poses
from MuJoCo's own forward kinematics of the recorded ``qpos``, and the plots from whatever series the caller
chooses. Everything is sent as whole columns over the timeline ``sim_time`` (simulated seconds, a duration)
after the run, never sample by sample.

Entity layout::

    world                         ViewCoordinates RIGHT_HAND_Z_UP (static)
    world/<body>                  Transform3D over sim_time: the body's world pose (MuJoCo xpos, xquat), for
                                  every body but the world body, subsampled to at most MAX_SCENE_FPS frames
                                  per simulated second
    world/<body>/<geom>           static: the geom's pose in its body (geom_pos, geom_quat) and its shape
    world/floor/<geom>            static: the world body's geoms (the floor plane), posed in the world
    world/vectors/torque_<i>      Arrows3D over sim_time (the scene's frames): the torque actuator i applies to
                                  its wheel, drawn from the wheel's (the driven body's) position
    world/vectors/angular_momentum  Arrows3D: the robot's total angular momentum about its pivot, drawn there
    world/vectors/gravity         Arrows3D: the robot's weight m g, drawn from its centre of mass
    world/vectors/com             Points3D: the robot's centre of mass
    world/vectors/scales          static TextDocument (markdown) and AnyValues: the arrows' scales
    world/contacts/points         Points3D over sim_time (the scene's frames): the contact points of a model with
                                  explicit contact pairs (the Cubli on a floor), from MuJoCo's forward dynamics of
                                  the recorded state, ``ctrl`` and ``qfrc_applied`` (the brakes)
    world/contacts/forces         Arrows3D: the force on each contact's second geom (the cube), drawn from its point
    plots/<panel slug>/<line>     Scalars over sim_time (every sample), named by a static SeriesLines

Several runs of one recording (:func:`write_runs_rrd`) each get this layout under ``<label slug>/``.

The vectors (:func:`scene_vectors`) are computed from the compiled model and the recorded ``qpos``, ``qvel``
and ``ctrl`` at the scene's frames, all in the world frame. The robot is the kinematic tree its actuators
drive (the tree of body 1 if there are none); its root body is the world body's child. Motor torques: for an
actuator on a hinge joint, the joint's world axis x ctrl x gear[0]; on a ball joint, gear[:3] in the frame of
the joint's body (of its parent for ``jointinparent``), rotated to the world, x ctrl; other transmissions get
no arrow. The angular momentum is MuJoCo's ``subtree_angmom`` of the root (about the robot's centre of mass,
from ``mj_subtreeVel``) shifted to the pivot, ``L_p = L_c + (c - p) x m v_c``; the pivot is the anchor of the
root's (hinge or ball) joint, or for a free-floating root (the Kugle's ball) the centre of mass itself. It
holds the bodies' inertia only: inertia modelled as joint armature (the Kugle's wheels) is not in it. The
weight and the centre of mass are the root's ``body_subtreemass`` x ``opt.gravity`` and ``subtree_com``.

Scales: an arrow is its quantity divided by a scale in quantity units per metre of arrow, chosen per run so
that a full-scale value is about ``VECTOR_LENGTH_FRACTION`` of ``model.stat.extent`` long, rounded up to 1, 2
or 5 x 10^k: torques in N m/m (full scale: the largest torque of the run's frames, or if there is none the
largest ``|ctrlrange| x |gear|`` of the actuators), angular momentum in N m s/m (full scale: its largest
value in the run's frames), gravity in N/m (full scale: m |g|) and contact forces in N/m (full scale: the largest
contact force in the run's frames, or m |g| if smaller). They are logged in ``world/vectors/scales``
(its text, and the AnyValues ``torque_n_m_per_m``, ``angular_momentum_n_m_s_per_m`` and ``gravity_n_per_m``)
and returned by :func:`vector_scales`. The torques are those of motor actuators (force = gear x ctrl, the
recorded, applied ``ctrl``). A body named ``vectors`` would share its entity with the vectors.

Shapes: box -> Boxes3D, cylinder -> Cylinders3D (MuJoCo's size is [radius, half-length] along the local z),
capsule -> Capsules3D, sphere and ellipsoid -> Ellipsoids3D, mesh -> Mesh3D, plane -> a thin solid slab whose
top face is the plane (an infinite plane is drawn ``model.stat.extent`` wide). Height fields and SDF geoms
are not drawn (a warning names them), nor are geoms in groups 3 and above, which MuJoCo's viewer hides by
default (collision-only geoms, by convention).

Quaternions are MuJoCo's scalar-first ``[w, x, y, z]`` everywhere in this project; they are converted to
rerun's ``[x, y, z, w]`` here, at the logging boundary, and nowhere else.

The default blueprint (one tab per run when there are several) puts a 3D view of ``world`` (with the vectors)
on the left and the time-series views on the right, one row per group of panels in a fixed order: attitude
(tilt, attitude error, angles), rates, wheels, torques, then any other panel; a group's panels sit side by
side in its row. A panel's group comes from its title (:func:`panel_group`), so every robot's log gets the
same arrangement from its ``log_series``. The time panel shows ``sim_time``. The file is written to a hidden
``.partial`` file and moved onto ``path`` only once it is complete.
"""

from __future__ import annotations

import os
import re
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from cubli_mj.fileio import atomic_path
from cubli_mj.mujoco_runs import contacts_along
from cubli_mj.simulation import Trajectory

TIMELINE = "sim_time"
#: at most this many 3D frames per simulated second (the plots keep every sample)
MAX_SCENE_FPS = 60.0
#: half-thickness [m] of the slab that draws a plane geom
PLANE_HALF_THICKNESS = 0.002
#: geoms in groups at or above this one are not drawn (hidden by default in MuJoCo's viewer)
FIRST_HIDDEN_GEOM_GROUP = 3
WORLD_GEOMS_ENTITY = "world/floor"
VECTORS_ENTITY = "world/vectors"
CONTACTS_ENTITY = "world/contacts"
#: a full-scale vector is drawn about this fraction of ``model.stat.extent`` long
VECTOR_LENGTH_FRACTION = 0.5
#: the groups of plot panels, in the blueprint's order, and the words of a panel title that put it in one
PANEL_GROUPS = {
    "attitude": ("tilt", "attitude", "angle", "euler", "roll", "pitch", "yaw", "q_e", "quaternion", "[deg]"),
    "rates": ("rate", "omega", "velocit", "[rad/s]"),
    "wheels": ("wheel",),
    "torques": ("torque", "[n m]"),
}
#: the group of the panels that match none of PANEL_GROUPS
OTHER_GROUP = "other"
#: the order in which a title is matched against the groups (more specific words first)
_GROUP_MATCH_ORDER = ("torques", "wheels", "rates", "attitude")
_TORQUE_COLORS = [(230, 85, 13), (49, 163, 84), (49, 130, 189), (214, 39, 40), (148, 103, 189), (140, 86, 75)]
_MOMENTUM_COLOR = (170, 50, 200)
_GRAVITY_COLOR = (30, 30, 30)
_COM_COLOR = (255, 200, 0)
_CONTACT_COLOR = (220, 20, 60)


@dataclass
class LoggedRun:
    """One simulation to log: its model, trajectory and plot panels (``{panel: {line: (N,) array}}``), under
    the entity root ``label`` (empty: the recording's root, as a single run is logged)."""

    label: str
    model: mujoco.MjModel
    trajectory: Trajectory
    series: dict[str, dict[str, np.ndarray]]

    def chunks(self) -> Iterable[tuple[Trajectory, dict]]:
        return [(self.trajectory, self.series)]


@dataclass
class ChunkedRun:
    """One simulation to log chunk by chunk, so that memory stays flat however long the run: ``chunks()``
    yields (trajectory chunk, its plot panels) in time order and can be called more than once (the scene's
    arrow scales need a first pass over the whole run)."""

    label: str
    model: mujoco.MjModel
    chunks: Callable[[], Iterable[tuple[Trajectory, dict]]]


def write_rrd(
    path: str | os.PathLike,
    model: mujoco.MjModel,
    trajectory: Trajectory,
    series: dict[str, dict[str, np.ndarray]],
    title: str,
    application_id: str = "cubli-mj",
) -> None:
    """Write ``trajectory`` as a rerun recording at ``path`` (see the module docstring for the layout).

    ``series`` maps a panel name (``"tilt [deg]"``) to its lines, ``{line name: (N,) array}``, N being the
    number of samples of ``trajectory``. ``title`` names the recording and its 3D view. Raises ``ValueError``
    for a series of the wrong length or panel names that give no or clashing entity names, and
    ``RuntimeError`` when rerun logging is disabled (``RERUN=off`` in the environment); in every failure no
    file is left at ``path`` that was not there before, and no partial file at all.
    """
    write_runs_rrd(path, [LoggedRun("", model, trajectory, series)], title, application_id)


def write_runs_rrd(path: str | os.PathLike, runs: Sequence[LoggedRun], title: str,
                   application_id: str = "cubli-mj") -> None:
    """Write several runs into one recording, run ``r`` under ``r.label/world`` and ``r.label/plots`` (one tab
    of the blueprint each); a single run with an empty label gets the layout of :func:`write_rrd`. Errors as
    there, and ``ValueError`` for empty, clashing or unnamed labels of several runs."""
    path = Path(path)
    if not runs:
        raise ValueError("no runs to log")
    roots = [_root(r.label) for r in runs]
    if len(runs) > 1 and (not all(roots) or len(set(roots)) != len(roots)):
        raise ValueError(f"runs logged together need distinct, non-empty labels; got {[r.label for r in runs]}")
    prepared = []
    for run, root in zip(runs, roots):
        first, series = next(iter(run.chunks()))  # the panels' names, and their check, before anything is written
        prepared.append((run, root, _panels(series, len(first.t))))
    recording = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    if not recording.is_enabled():
        raise RuntimeError(f"rerun logging is disabled (RERUN environment variable), cannot write {path}")
    views = [_run_view(run.label or title, root, panels) for run, root, panels in prepared]
    layout = views[0] if len(views) == 1 else rrb.Tabs(*views)
    with atomic_path(path) as partial:
        recording.save(partial, default_blueprint=rrb.Blueprint(layout, rrb.TimePanel(timeline=TIMELINE)))
        try:
            recording.send_recording_name(title)
            for run, root, _ in prepared:
                _log_run(recording, run, root)
            recording.flush()
        finally:
            recording.disconnect()


def logging_enabled() -> bool:
    """Whether rerun can write a recording here: the ``RERUN`` environment variable read as the rerun SDK reads
    it (``off``, ``0``, ``false`` disable it), without making a recording stream (a disabled one
    complains on stderr when it goes)."""
    return os.environ.get("RERUN", "").strip().lower() not in ("off", "0", "false")


def _log_run(recording: rr.RecordingStream, run, root: str) -> None:
    """One run: the static scene, then chunk by chunk the bodies' poses and the vectors at the 3D frames and
    every sample of the plot panels; the arrows' scales come from a first pass over the frames."""
    model = run.model
    _log_static_scene(recording, model, root)
    draw_vectors = model.nbody >= 2
    draw_contacts = draw_vectors and model.npair > 0
    if draw_vectors:
        full = {"torque": 0.0, "angular_momentum": 0.0, "gravity": 0.0}
        contact_full = 0.0
        picker = _FramePicker()
        for part, _ in run.chunks():
            frames = picker.pick(np.asarray(part.t, dtype=float))
            if len(frames):
                v = _vectors_at(model, part, frames)
                for name, values in (("torque", v.torque), ("angular_momentum", v.angular_momentum),
                                     ("gravity", v.gravity)):
                    full[name] = max(full[name], float(np.linalg.norm(values, axis=-1).max(initial=0.0)))
                if draw_contacts:
                    forces = _contacts_at(model, part, frames).forces
                    contact_full = max([contact_full] + [float(np.linalg.norm(f, axis=-1).max(initial=0.0))
                                                         for f in forces])
        scales = _scales(model, full)
        _log_vector_styles(recording, model, scales, root)
        if draw_contacts:
            weight = float(np.linalg.norm(model.body_subtreemass[robot_root(model)] * model.opt.gravity))
            contact_scale = _scales(model, {"torque": 1.0, "angular_momentum": 0.0,
                                            "gravity": max(contact_full, weight)})["gravity"]
            _log_contact_styles(recording, model, contact_scale, root)
    picker = _FramePicker()
    styled = False
    for part, series in run.chunks():
        t = np.asarray(part.t, dtype=float)
        frames = picker.pick(t)
        if len(frames):
            _log_poses(recording, model, t[frames], np.asarray(part.qpos, dtype=float)[frames], root)
            if draw_vectors:
                _log_vector_frames(recording, model, t[frames], _vectors_at(model, part, frames), scales, root)
            if draw_contacts:
                _log_contact_frames(recording, t[frames], _contacts_at(model, part, frames), contact_scale, root)
        _log_series(recording, t, _panels(series, len(t)), root, styles=not styled)
        styled = True
        recording.flush()  # keep rerun's queue short: memory stays flat


def _root(label: str) -> str:
    """The entity prefix of a run's label ("" for none), ending in "/"."""
    part = slug(label)
    return f"{part}/" if part else ""


def frame_indices(t: np.ndarray, max_fps: float = MAX_SCENE_FPS) -> np.ndarray:
    """Indices of the samples of ``t`` that become 3D frames: the first sample in each ``1/max_fps`` interval
    of simulated time, so at most ``max_fps`` frames per second whatever the (possibly uneven) sampling."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=int)
    bins = np.floor((t - t[0]) * max_fps)
    return np.flatnonzero(np.diff(bins, prepend=-1.0) > 0)


class _FramePicker:
    """:func:`frame_indices` across chunks: the first sample in each ``1/max_fps`` interval of the whole run."""

    def __init__(self, max_fps: float = MAX_SCENE_FPS):
        self.max_fps = max_fps
        self.t0 = None
        self.last_bin = -1.0

    def pick(self, t: np.ndarray) -> np.ndarray:
        if t.size == 0:
            return np.zeros(0, dtype=int)
        if self.t0 is None:
            self.t0 = float(t[0])
        bins = np.floor((t - self.t0) * self.max_fps)
        frames = np.flatnonzero(np.diff(bins, prepend=self.last_bin) > 0)
        self.last_bin = float(bins[-1])
        return frames


def slug(panel: str) -> str:
    """The entity-path name of a panel: ``"body rates [rad/s]"`` -> ``"body_rates_rad_s"``."""
    return re.sub(r"[^a-z0-9]+", "_", panel.lower()).strip("_")


def _panels(series: dict[str, dict[str, np.ndarray]], n: int) -> dict[str, tuple[str, dict[str, np.ndarray]]]:
    """Validated series as ``{slug: (panel name, {line name: float array})}``."""
    panels: dict[str, tuple[str, dict[str, np.ndarray]]] = {}
    for panel, lines in series.items():
        key = slug(panel)
        if not key:
            raise ValueError(f"panel name {panel!r} has no letters or digits to name its entity")
        if key in panels:
            raise ValueError(f"panel names {panels[key][0]!r} and {panel!r} both map to plots/{key}")
        arrays = {}
        for line, values in lines.items():
            values = np.asarray(values, dtype=float)
            if values.shape != (n,):
                raise ValueError(f"series {panel!r}/{line!r} has shape {values.shape}, expected ({n},)")
            arrays[line] = values
        panels[key] = (panel, arrays)
    return panels


def panel_group(title: str) -> str:
    """The blueprint group of a plot panel, from the words of its title (see PANEL_GROUPS):
    ``"Euler rates [rad/s]"`` -> ``"rates"``, ``"q_e (vector part)"`` -> ``"attitude"``."""
    lower = title.lower()
    for group in _GROUP_MATCH_ORDER:
        if any(word in lower for word in PANEL_GROUPS[group]):
            return group
    return OTHER_GROUP


def group_panels(titles: Sequence[str]) -> dict[str, list[str]]:
    """``titles`` by :func:`panel_group`, groups in the blueprint's order (empty ones left out), titles in
    their given order within a group."""
    groups: dict[str, list[str]] = {g: [] for g in [*PANEL_GROUPS, OTHER_GROUP]}
    for title in titles:
        groups[panel_group(title)].append(title)
    return {g: members for g, members in groups.items() if members}


def _run_view(name: str, root: str, panels: dict[str, tuple[str, dict]]):
    """The 3D view of ``<root>world`` on the left; on the right one row per panel group (attitude, rates,
    wheels, torques, other), a group's time-series views side by side."""
    keys = {panel: key for key, (panel, _) in panels.items()}
    rows = []
    for group, titles in group_panels(list(keys)).items():
        views = [rrb.TimeSeriesView(origin=f"/{root}plots/{keys[title]}", name=title) for title in titles]
        rows.append(views[0] if len(views) == 1 else rrb.Horizontal(*views, name=group))
    scene = rrb.Spatial3DView(origin=f"/{root}world", name=name)
    return rrb.Horizontal(scene, rrb.Vertical(*rows), column_shares=[3, 2], name=name) if rows else scene


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's scalar-first quaternion(s) in rerun's scalar-last order."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def _name(kind: str, name: str, index: int) -> str:
    """An entity-path part for a MuJoCo object, which may be unnamed."""
    return rr.escape_entity_path_part(name or f"{kind}_{index}")


def _body_entities(model: mujoco.MjModel, root: str) -> list[str]:
    """The entity of each body's geoms, by body id; the world body's geoms go under WORLD_GEOMS_ENTITY."""
    return [root + WORLD_GEOMS_ENTITY] + [f"{root}world/{_name('body', model.body(b).name, b)}"
                                         for b in range(1, model.nbody)]


def _log_static_scene(recording: rr.RecordingStream, model: mujoco.MjModel, root: str = "") -> None:
    """The view coordinates and the static geoms, each posed in its body."""
    recording.log(f"{root}world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    bodies = _body_entities(model, root)
    for g in range(model.ngeom):
        if model.geom_group[g] >= FIRST_HIDDEN_GEOM_GROUP:
            continue
        shape = _shape(model, g)
        if shape is None:
            warnings.warn(f"rerun log: geom {model.geom(g).name or g!r} of type "
                          f"{mujoco.mjtGeom(model.geom_type[g]).name} is not drawn", stacklevel=4)
            continue
        pose = rr.Transform3D(translation=model.geom_pos[g], quaternion=_xyzw(model.geom_quat[g]))
        entity = f"{bodies[model.geom_bodyid[g]]}/{_name('geom', model.geom(g).name, g)}"
        recording.log(entity, pose, shape, static=True)


def _log_poses(recording: rr.RecordingStream, model: mujoco.MjModel, t: np.ndarray, qpos: np.ndarray,
               root: str = "") -> None:
    """Every body's world pose (MuJoCo's forward kinematics of ``qpos``) at the frame times ``t``."""
    bodies = _body_entities(model, root)
    data = mujoco.MjData(model)
    xpos = np.empty((len(t), model.nbody, 3))
    xquat = np.empty((len(t), model.nbody, 4))
    for k in range(len(t)):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        xpos[k] = data.xpos
        xquat[k] = data.xquat
    times = rr.TimeColumn(TIMELINE, duration=t)
    for b in range(1, model.nbody):
        recording.send_columns(
            bodies[b], indexes=[times],
            columns=rr.Transform3D.columns(translation=xpos[:, b], quaternion=_xyzw(xquat[:, b])),
        )


@dataclass
class SceneVectors:
    """The vectors of the 3D scene at K frames, world frame, in SI units (not scaled): ``torque_origin`` and
    ``torque`` (K, A, 3) for the A actuators in ``torque_actuators``, ``pivot``, ``angular_momentum``, ``com``
    and ``gravity`` (K, 3)."""

    torque_actuators: list[int]
    torque_origin: np.ndarray
    torque: np.ndarray
    pivot: np.ndarray
    angular_momentum: np.ndarray
    com: np.ndarray
    gravity: np.ndarray


def robot_root(model: mujoco.MjModel) -> int:
    """The root body (the world body's child) of the tree the actuators drive; body 1's tree if there are no
    actuators on joints."""
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) in (mujoco.mjtTrn.mjTRN_JOINT, mujoco.mjtTrn.mjTRN_JOINTINPARENT):
            return int(model.body_rootid[model.jnt_bodyid[model.actuator_trnid[a, 0]]])
    return 1


def _torque_actuators(model: mujoco.MjModel) -> list[int]:
    """The actuators that apply a torque: on a hinge or a ball joint."""
    joint_trn = (mujoco.mjtTrn.mjTRN_JOINT, mujoco.mjtTrn.mjTRN_JOINTINPARENT)
    torque_joints = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_BALL)
    return [a for a in range(model.nu) if int(model.actuator_trntype[a]) in joint_trn
            and int(model.jnt_type[model.actuator_trnid[a, 0]]) in torque_joints]


def scene_vectors(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray) -> SceneVectors:
    """The motor torques, angular momentum, weight and centre of mass (see the module docstring) for each row
    of ``qpos`` (K, nq), ``qvel`` (K, nv) and ``ctrl`` (K, nu)."""
    qpos, qvel = np.atleast_2d(qpos), np.atleast_2d(qvel)
    ctrl = np.asarray(ctrl, dtype=float).reshape(len(qpos), model.nu)
    root = robot_root(model)
    mass = float(model.body_subtreemass[root])
    joint = int(model.body_jntadr[root]) if model.body_jntnum[root] else -1
    hinge_or_ball = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_BALL)
    pivot_joint = joint >= 0 and int(model.jnt_type[joint]) in hinge_or_ball  # else: about the centre of mass
    actuators = _torque_actuators(model)
    k = len(qpos)
    out = SceneVectors(actuators, np.zeros((k, len(actuators), 3)), np.zeros((k, len(actuators), 3)),
                       np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3)))
    data = mujoco.MjData(model)
    for i in range(k):
        data.qpos[:], data.qvel[:] = qpos[i], qvel[i]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_comVel(model, data)
        mujoco.mj_subtreeVel(model, data)
        for n, a in enumerate(actuators):
            j = model.actuator_trnid[a, 0]
            body = model.jnt_bodyid[j]
            gear = model.actuator_gear[a]
            if int(model.jnt_type[j]) == mujoco.mjtJoint.mjJNT_HINGE:
                axis = data.xaxis[j] * gear[0]
            else:  # ball joint: gear[:3] in the joint's body frame (its parent's for jointinparent)
                in_parent = int(model.actuator_trntype[a]) == mujoco.mjtTrn.mjTRN_JOINTINPARENT
                frame = model.body_parentid[body] if in_parent else body
                axis = data.xmat[frame].reshape(3, 3) @ gear[:3]
            out.torque[i, n] = axis * ctrl[i, a]
            out.torque_origin[i, n] = data.xpos[body]
        com = data.subtree_com[root]
        pivot = data.xanchor[joint] if pivot_joint else com
        out.com[i], out.pivot[i] = com, pivot
        out.angular_momentum[i] = data.subtree_angmom[root] + mass * np.cross(com - pivot, data.subtree_linvel[root])
        out.gravity[i] = mass * model.opt.gravity
    return out


def _nice_ceil(x: float) -> float:
    """The smallest 1, 2 or 5 x 10^k at least ``x`` (> 0)."""
    decade = 10.0 ** np.floor(np.log10(x))
    return float(next(m * decade for m in (1.0, 2.0, 5.0, 10.0) if m * decade >= x * (1 - 1e-12)))


def vector_scales(model: mujoco.MjModel, vectors: SceneVectors) -> dict[str, float]:
    """The arrows' scales (quantity per metre of arrow): ``torque`` [N m/m], ``angular_momentum`` [N m s/m] and
    ``gravity`` [N/m] (see the module docstring)."""
    norms = {name: float(np.linalg.norm(values, axis=-1).max(initial=0.0)) for name, values in
             (("torque", vectors.torque), ("angular_momentum", vectors.angular_momentum), ("gravity", vectors.gravity))}
    return _scales(model, norms)


def _scales(model: mujoco.MjModel, full: dict[str, float]) -> dict[str, float]:
    """:func:`vector_scales` from the full-scale values (the largest norms over the run's frames)."""
    length = VECTOR_LENGTH_FRACTION * (model.stat.extent if model.stat.extent > 0 else 1.0)
    full = dict(full)
    limited = [a for a in _torque_actuators(model) if model.actuator_ctrllimited[a]]
    if full["torque"] == 0.0 and limited:  # no torque in the run: the actuators' range
        full["torque"] = max(np.abs(model.actuator_ctrlrange[a]).max() * np.linalg.norm(model.actuator_gear[a, :3])
                             for a in limited)
    return {name: _nice_ceil(value / length) if value > 0 else 1.0 for name, value in full.items()}


def _vectors_at(model: mujoco.MjModel, part: Trajectory, frames: np.ndarray) -> SceneVectors:
    return scene_vectors(model, np.asarray(part.qpos, dtype=float)[frames], np.asarray(part.qvel, dtype=float)[frames],
                         np.asarray(part.ctrl, dtype=float).reshape(len(part.t), model.nu)[frames])


def _contacts_at(model: mujoco.MjModel, part: Trajectory, frames: np.ndarray):
    """The contacts (``mujoco_runs.Contacts``) at the frames: the recorded state, motor inputs and applied forces."""
    applied = None if part.qfrc_applied is None else np.asarray(part.qfrc_applied, dtype=float)[frames]
    return contacts_along(model, np.asarray(part.qpos, dtype=float)[frames], np.asarray(part.qvel, dtype=float)[frames],
                          np.asarray(part.ctrl, dtype=float).reshape(len(part.t), model.nu)[frames], applied)


def _log_contact_styles(recording: rr.RecordingStream, model: mujoco.MjModel, scale: float, root: str = "") -> None:
    """The contacts' point and arrow styles and their scale [N/m] (static)."""
    base = f"{root}{CONTACTS_ENTITY}"
    radius = 0.01 * (model.stat.extent if model.stat.extent > 0 else 1.0)
    recording.log(f"{base}/scale", rr.TextDocument(f"Contact forces: {scale:g} N/m of arrow (the force on the "
                                                   "cube at each contact point)", media_type=rr.MediaType.MARKDOWN),
                  rr.AnyValues(contact_force_n_per_m=scale), static=True)
    recording.log(f"{base}/points", rr.Points3D.from_fields(colors=[_CONTACT_COLOR], radii=[1.5 * radius]),
                  static=True)
    recording.log(f"{base}/forces", rr.Arrows3D.from_fields(colors=[_CONTACT_COLOR], radii=[0.5 * radius]),
                  static=True)


def _log_contact_frames(recording: rr.RecordingStream, t: np.ndarray, contacts, scale: float, root: str = "") -> None:
    """The contact points and forces at the frame times ``t`` (a different number of points at each)."""
    base = f"{root}{CONTACTS_ENTITY}"
    times = rr.TimeColumn(TIMELINE, duration=t)
    lengths = [len(p) for p in contacts.points]
    points = np.concatenate(contacts.points) if sum(lengths) else np.zeros((0, 3))
    forces = np.concatenate(contacts.forces) if sum(lengths) else np.zeros((0, 3))
    recording.send_columns(f"{base}/points", indexes=[times],
                           columns=rr.Points3D.columns(positions=points).partition(lengths))
    recording.send_columns(f"{base}/forces", indexes=[times],
                           columns=rr.Arrows3D.columns(origins=points, vectors=forces / scale).partition(lengths))


def _arrows(model: mujoco.MjModel):
    """(entity name, label, colour) of each arrow: the torque actuators', then L and m g."""
    out = [(f"torque_{n + 1}", model.actuator(a).name or f"actuator {a}", _TORQUE_COLORS[n % len(_TORQUE_COLORS)])
           for n, a in enumerate(_torque_actuators(model))]
    return out + [("angular_momentum", "L", _MOMENTUM_COLOR), ("gravity", "m g", _GRAVITY_COLOR)]


def _log_vector_styles(recording: rr.RecordingStream, model: mujoco.MjModel, scales: dict[str, float],
                       root: str = "") -> None:
    """The arrows' scales, colours, radii and labels and the centre of mass's point style (static)."""
    base = f"{root}{VECTORS_ENTITY}"
    recording.log(f"{base}/scales", rr.TextDocument(
        "Arrow scales (quantity per metre of arrow):\n\n"
        f"- motor torques `torque_<i>`: {scales['torque']:g} N m/m\n"
        f"- angular momentum about the pivot: {scales['angular_momentum']:g} N m s/m\n"
        f"- gravity (m g at the centre of mass): {scales['gravity']:g} N/m\n", media_type=rr.MediaType.MARKDOWN),
        rr.AnyValues(torque_n_m_per_m=scales["torque"], angular_momentum_n_m_s_per_m=scales["angular_momentum"],
                     gravity_n_per_m=scales["gravity"]), static=True)
    radius = 0.01 * (model.stat.extent if model.stat.extent > 0 else 1.0)
    for name, label, color in _arrows(model):
        recording.log(f"{base}/{name}", rr.Arrows3D.from_fields(colors=[color], radii=[radius], labels=[label]),
                      static=True)
    recording.log(f"{base}/com", rr.Points3D.from_fields(colors=[_COM_COLOR], radii=[2.0 * radius],
                                                        labels=["centre of mass"]), static=True)


def _log_vector_frames(recording: rr.RecordingStream, model: mujoco.MjModel, t: np.ndarray, vectors: SceneVectors,
                       scales: dict[str, float], root: str = "") -> None:
    """The arrows and the centre of mass at the frame times ``t``."""
    base = f"{root}{VECTORS_ENTITY}"
    times = rr.TimeColumn(TIMELINE, duration=t)
    data = [(vectors.torque_origin[:, n], vectors.torque[:, n] / scales["torque"])
            for n in range(len(vectors.torque_actuators))]
    data += [(vectors.pivot, vectors.angular_momentum / scales["angular_momentum"]),
             (vectors.com, vectors.gravity / scales["gravity"])]
    for (name, _, _), (origins, arrow) in zip(_arrows(model), data):
        recording.send_columns(f"{base}/{name}", indexes=[times],
                               columns=rr.Arrows3D.columns(origins=origins, vectors=arrow))
    recording.send_columns(f"{base}/com", indexes=[times], columns=rr.Points3D.columns(positions=vectors.com))


def _shape(model: mujoco.MjModel, g: int):
    """The rerun archetype drawing geom ``g`` in its own frame, or None for a type that is not drawn."""
    kind, size, rgba = model.geom_type[g], model.geom_size[g], model.geom_rgba[g]
    fill = rr.components.FillMode.Solid if rgba[3] >= 1.0 else rr.components.FillMode.TransparentFillMajorWireframe
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=size, colors=rgba, fill_mode=fill)
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=2.0 * size[1], radii=size[0], colors=rgba, fill_mode=fill)
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:  # rerun's capsule runs from its origin along +z
        return rr.Capsules3D(lengths=2.0 * size[1], radii=size[0], translations=[0.0, 0.0, -size[1]],
                             colors=rgba, fill_mode=fill)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=np.full(3, size[0]), colors=rgba, fill_mode=fill)
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=size, colors=rgba, fill_mode=fill)
    if kind == mujoco.mjtGeom.mjGEOM_PLANE:
        half = [s if s > 0.0 else model.stat.extent for s in size[:2]]
        return rr.Boxes3D(half_sizes=[*half, PLANE_HALF_THICKNESS], centers=[0.0, 0.0, -PLANE_HALF_THICKNESS],
                          colors=rgba, fill_mode=fill)
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        m = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
        f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
        return rr.Mesh3D(vertex_positions=model.mesh_vert[v0:v0 + nv], triangle_indices=model.mesh_face[f0:f0 + nf],
                         albedo_factor=rgba)
    return None


def _log_series(recording: rr.RecordingStream, t: np.ndarray, panels: dict[str, tuple[str, dict]],
                root: str = "", styles: bool = True) -> None:
    """Each line of each panel as one column of scalars over every sample (and, with ``styles``, its name)."""
    times = rr.TimeColumn(TIMELINE, duration=t)
    for key, (_, lines) in panels.items():
        for line, values in lines.items():
            entity = f"{root}plots/{key}/{rr.escape_entity_path_part(line)}"
            if styles:
                recording.log(entity, rr.SeriesLines(names=line), static=True)
            recording.send_columns(entity, indexes=[times], columns=rr.Scalars.columns(scalars=values))
