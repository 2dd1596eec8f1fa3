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
    plots/<panel slug>/<line>     Scalars over sim_time (every sample), named by a static SeriesLines

Shapes: box -> Boxes3D, cylinder -> Cylinders3D (MuJoCo's size is [radius, half-length] along the local z),
capsule -> Capsules3D, sphere and ellipsoid -> Ellipsoids3D, mesh -> Mesh3D, plane -> a thin solid slab whose
top face is the plane (an infinite plane is drawn ``model.stat.extent`` wide). Height fields and SDF geoms
are not drawn (a warning names them), nor are geoms in groups 3 and above, which MuJoCo's viewer hides by
default (collision-only geoms, by convention).

Quaternions are MuJoCo's scalar-first ``[w, x, y, z]`` everywhere in this project; they are converted to
rerun's ``[x, y, z, w]`` here, at the logging boundary, and nowhere else.

The default blueprint puts a 3D view of ``world`` on the left and one time-series view per panel, stacked,
on the right. The file is written to a hidden ``.partial`` file and moved onto ``path`` only once it is complete.
"""

from __future__ import annotations

import os
import re
import uuid
import warnings
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from cubli_mj.fileio import atomic_path
from cubli_mj.simulation import Trajectory

TIMELINE = "sim_time"
#: at most this many 3D frames per simulated second (the plots keep every sample)
MAX_SCENE_FPS = 60.0
#: half-thickness [m] of the slab that draws a plane geom
PLANE_HALF_THICKNESS = 0.002
#: geoms in groups at or above this one are not drawn (hidden by default in MuJoCo's viewer)
FIRST_HIDDEN_GEOM_GROUP = 3
WORLD_GEOMS_ENTITY = "world/floor"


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
    path = Path(path)
    t = np.asarray(trajectory.t, dtype=float)
    panels = _panels(series, len(t))
    recording = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    if not recording.is_enabled():
        raise RuntimeError(f"rerun logging is disabled (RERUN environment variable), cannot write {path}")
    with atomic_path(path) as partial:
        recording.save(partial, default_blueprint=_blueprint(title, panels))
        try:
            recording.send_recording_name(title)
            _log_scene(recording, model, t, np.asarray(trajectory.qpos, dtype=float))
            _log_series(recording, t, panels)
            recording.flush()
        finally:
            recording.disconnect()


def frame_indices(t: np.ndarray, max_fps: float = MAX_SCENE_FPS) -> np.ndarray:
    """Indices of the samples of ``t`` that become 3D frames: the first sample in each ``1/max_fps`` interval
    of simulated time, so at most ``max_fps`` frames per second whatever the (possibly uneven) sampling."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=int)
    bins = np.floor((t - t[0]) * max_fps)
    return np.flatnonzero(np.diff(bins, prepend=-1.0) > 0)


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


def _blueprint(title: str, panels: dict[str, tuple[str, dict]]) -> rrb.Blueprint:
    """The 3D view of ``world`` on the left, one time-series view per panel stacked on the right."""
    plots = [rrb.TimeSeriesView(origin=f"/plots/{key}", name=panel) for key, (panel, _) in panels.items()]
    scene = rrb.Spatial3DView(origin="/world", name=title)
    layout = rrb.Horizontal(scene, rrb.Vertical(*plots), column_shares=[3, 2]) if plots else scene
    return rrb.Blueprint(layout, rrb.TimePanel(timeline=TIMELINE))


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's scalar-first quaternion(s) in rerun's scalar-last order."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def _name(kind: str, name: str, index: int) -> str:
    """An entity-path part for a MuJoCo object, which may be unnamed."""
    return rr.escape_entity_path_part(name or f"{kind}_{index}")


def _log_scene(recording: rr.RecordingStream, model: mujoco.MjModel, t: np.ndarray, qpos: np.ndarray) -> None:
    """The static geoms, then every body's world pose at the frames of :func:`frame_indices`."""
    recording.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    # entity of each body's geoms, by body id; the world body's geoms go under WORLD_GEOMS_ENTITY
    bodies = [WORLD_GEOMS_ENTITY] + [f"world/{_name('body', model.body(b).name, b)}" for b in range(1, model.nbody)]
    for g in range(model.ngeom):
        if model.geom_group[g] >= FIRST_HIDDEN_GEOM_GROUP:
            continue
        shape = _shape(model, g)
        if shape is None:
            warnings.warn(f"rerun log: geom {model.geom(g).name or g!r} of type "
                          f"{mujoco.mjtGeom(model.geom_type[g]).name} is not drawn", stacklevel=3)
            continue
        pose = rr.Transform3D(translation=model.geom_pos[g], quaternion=_xyzw(model.geom_quat[g]))
        entity = f"{bodies[model.geom_bodyid[g]]}/{_name('geom', model.geom(g).name, g)}"
        recording.log(entity, pose, shape, static=True)

    frames = frame_indices(t)
    data = mujoco.MjData(model)
    xpos = np.empty((len(frames), model.nbody, 3))
    xquat = np.empty((len(frames), model.nbody, 4))
    for k, i in enumerate(frames):
        data.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, data)
        xpos[k] = data.xpos
        xquat[k] = data.xquat
    times = rr.TimeColumn(TIMELINE, duration=t[frames])
    for b in range(1, model.nbody):
        recording.send_columns(
            bodies[b], indexes=[times],
            columns=rr.Transform3D.columns(translation=xpos[:, b], quaternion=_xyzw(xquat[:, b])),
        )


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


def _log_series(recording: rr.RecordingStream, t: np.ndarray, panels: dict[str, tuple[str, dict]]) -> None:
    """Each line of each panel as one column of scalars over every sample."""
    times = rr.TimeColumn(TIMELINE, duration=t)
    for key, (_, lines) in panels.items():
        for line, values in lines.items():
            entity = f"plots/{key}/{rr.escape_entity_path_part(line)}"
            recording.log(entity, rr.SeriesLines(names=line), static=True)
            recording.send_columns(entity, indexes=[times], columns=rr.Scalars.columns(scalars=values))
