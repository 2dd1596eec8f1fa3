"""cubli_mj.rerun_log: the .rrd of a run, read back with rerun's own chunk reader (``rr.chunk.RrdReader``:
the recording's chunks by entity, and the blueprint's)."""

from __future__ import annotations

import uuid

import mujoco
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from cubli_mj import rerun_log
from cubli_mj.robots import get_robot
from cubli_mj.simulation import Trajectory

DURATION_S = 0.5
TITLE = "cubli, nonlinear, 10 deg"
PANELS = {
    "tilt [deg]": "tilt_deg",
    "body rates [rad/s]": "body_rates_rad_s",
    "wheel speeds [rad/s]": "wheel_speeds_rad_s",
    "torques [N m]": "torques_n_m",
}


def read_chunks(path) -> dict[str, list]:
    """Every chunk of the file's recording, by entity path."""
    chunks: dict[str, list] = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        chunks.setdefault(chunk.entity_path, []).append(chunk)
    return chunks


def _values(column: pa.Array) -> np.ndarray:
    """One component per row (a list of one scalar or one fixed-size vector) as an (n,) or (n, k) array."""
    flat = column.flatten()
    if pa.types.is_fixed_size_list(flat.type):
        return flat.flatten().to_numpy().reshape(len(flat), flat.type.list_size)
    return flat.to_numpy(zero_copy_only=False)


def temporal(chunks, entity: str, component: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time [s], values) of ``component`` of ``entity`` over all its temporal chunks, in time order."""
    batches = [c.to_record_batch() for c in chunks[entity] if not c.is_static]
    batches = [b for b in batches if component in b.schema.names]
    times = np.concatenate([b.column(rerun_log.TIMELINE).to_numpy() / np.timedelta64(1, "s") for b in batches])
    values = np.concatenate([_values(b.column(component)) for b in batches])
    order = np.argsort(times, kind="stable")
    return times[order], values[order]


def static(chunks, entity: str, component: str) -> np.ndarray:
    """The static value of ``component`` of ``entity``."""
    for chunk in chunks[entity]:
        batch = chunk.to_record_batch()
        if chunk.is_static and component in batch.schema.names:
            return _values(batch.column(component))[0]
    raise KeyError(f"{entity} has no static {component}")


def cubli_series(robot, tr: Trajectory) -> dict[str, dict[str, np.ndarray]]:
    return {
        "tilt [deg]": {"tilt": np.degrees([robot.tilt_rad(q) for q in tr.qpos])},
        "body rates [rad/s]": {n: tr.qvel[:, i] for i, n in enumerate(("omega_x", "omega_y", "omega_z"))},
        "wheel speeds [rad/s]": {n: tr.qvel[:, 3 + i] for i, n in enumerate(("omega_1", "omega_2", "omega_3"))},
        "torques [N m]": {n: tr.ctrl[:, i] for i, n in enumerate(("tau_1", "tau_2", "tau_3"))},
    }


@pytest.fixture(scope="module")
def cubli_run():
    robot = get_robot("cubli")
    params = robot.load_params()
    sim = robot.make_simulation(params, robot.make_controller("nonlinear", params))
    qpos, qvel = robot.initial_state(params, 10.0, None)
    sim.set_state(qpos, qvel)
    tr = sim.run(DURATION_S)
    return sim.model, tr, cubli_series(robot, tr)


@pytest.fixture(scope="module")
def cubli_rrd(cubli_run, tmp_path_factory):
    model, tr, series = cubli_run
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    rerun_log.write_rrd(path, model, tr, series, TITLE)
    return path


def test_entity_layout(cubli_run, cubli_rrd):
    model, _, series = cubli_run
    chunks = read_chunks(cubli_rrd)
    bodies = [f"/world/{model.body(b).name}" for b in range(1, model.nbody)]
    assert bodies == ["/world/cubli", "/world/wheel_1", "/world/wheel_2", "/world/wheel_3"]
    geoms = ["/world/floor/floor", "/world/cubli/structure", "/world/cubli/pivot_vertex"] + [
        f"/world/wheel_{i}/wheel_{i}_{part}" for i in (1, 2, 3) for part in ("disc", "spoke")
    ]
    lines = [f"/plots/{PANELS[panel]}/{line}" for panel, panel_lines in series.items() for line in panel_lines]
    for entity in ["/world", *bodies, *geoms, *lines]:
        assert entity in chunks, entity
    assert static(chunks, "/plots/body_rates_rad_s/omega_y", "SeriesLines:names") == "omega_y"
    assert static(chunks, "/world/wheel_2/wheel_2_disc", "Cylinders3D:lengths") == pytest.approx(0.005)
    reader = rr.chunk.RrdReader(cubli_rrd)
    assert [r.application_id for r in reader.recordings()] == ["cubli-mj"]
    assert len(reader.blueprints()) == 1
    assert static(chunks, "/__properties", "RecordingInfo:name") == TITLE


def test_every_sample_is_plotted(cubli_run, cubli_rrd):
    _, tr, series = cubli_run
    n = len(tr.t)
    assert n == round(DURATION_S * 1000) + 1
    t, tilt = temporal(read_chunks(cubli_rrd), "/plots/tilt_deg/tilt", "Scalars:scalars")
    assert len(tilt) == n
    np.testing.assert_allclose(t, tr.t, atol=1e-9)
    np.testing.assert_array_equal(tilt, series["tilt [deg]"]["tilt"])


def test_scene_is_subsampled_and_posed_by_mujoco(cubli_run, cubli_rrd):
    model, tr, _ = cubli_run
    frames = rerun_log.frame_indices(tr.t)
    assert len(frames) == int(DURATION_S * rerun_log.MAX_SCENE_FPS) + 1  # 1 kHz samples: one per 1/60 s
    chunks = read_chunks(cubli_rrd)
    t, translation = temporal(chunks, "/world/wheel_1", "Transform3D:translation")
    _, quaternion = temporal(chunks, "/world/wheel_1", "Transform3D:quaternion")
    assert len(t) == len(frames)
    np.testing.assert_allclose(t, tr.t[frames], atol=1e-9)
    data = mujoco.MjData(model)
    wheel = model.body("wheel_1").id
    for k in (0, len(frames) // 2, len(frames) - 1):
        data.qpos[:] = tr.qpos[frames[k]]
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(translation[k], data.xpos[wheel], atol=1e-6)  # rerun stores float32
        w, x, y, z = data.xquat[wheel]
        np.testing.assert_allclose(quaternion[k], [x, y, z, w], atol=1e-6)


def test_no_partial_file_is_left(cubli_rrd):
    assert sorted(p.name for p in cubli_rrd.parent.iterdir()) == ["run.rrd"]


def test_a_bad_series_leaves_the_previous_file_untouched(cubli_run, tmp_path):
    model, tr, series = cubli_run
    path = tmp_path / "run.rrd"
    rerun_log.write_rrd(path, model, tr, series, TITLE)
    before = path.read_bytes()
    with pytest.raises(ValueError, match="tilt"):
        rerun_log.write_rrd(path, model, tr, {"tilt [deg]": {"tilt": np.zeros(3)}}, TITLE)
    with pytest.raises(ValueError, match="both map"):
        rerun_log.write_rrd(path, model, tr, {"a b": {}, "a-b": {}}, TITLE)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["run.rrd"]


def test_a_failure_while_logging_removes_the_partial_file(cubli_run, tmp_path, monkeypatch):
    model, tr, series = cubli_run

    def fail(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(rerun_log, "_log_series", fail)
    with pytest.raises(RuntimeError, match="disk full"):
        rerun_log.write_rrd(tmp_path / "run.rrd", model, tr, series, TITLE)
    assert list(tmp_path.iterdir()) == []


SHAPES_XML = """
<mujoco>
  <asset>
    <mesh name="tetra" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1"/>
    <hfield name="terrain" nrow="2" ncol="2" size="1 1 0.1 0.1"/>
  </asset>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1"/>
    <geom name="terrain" type="hfield" hfield="terrain"/>
    <body name="rig" pos="0 0 1">
      <freejoint/>
      <geom name="box" type="box" size="0.1 0.2 0.3"/>
      <geom name="rod" type="cylinder" size="0.05 0.4" pos="0 0 0.5" euler="0 90 0"/>
      <geom name="pill" type="capsule" size="0.05 0.2"/>
      <geom name="ball" type="sphere" size="0.1" rgba="1 0 0 0.5"/>
      <geom name="egg" type="ellipsoid" size="0.1 0.2 0.3"/>
      <geom name="tetra" type="mesh" mesh="tetra"/>
      <geom name="collision_only" type="box" size="0.1 0.1 0.1" group="3"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_every_drawable_geom_type(tmp_path):
    model = mujoco.MjModel.from_xml_string(SHAPES_XML)
    t = np.arange(250) / 250.0  # 1 s at 250 Hz
    qpos = np.tile(model.qpos0, (len(t), 1))
    qpos[:, 0] = t  # the rig slides along x
    tr = Trajectory(t=t, qpos=qpos, qvel=np.zeros((len(t), model.nv)), ctrl=np.zeros((len(t), 0)),
                    controller_ctrl=np.zeros((len(t), 0)), wheel_speed=np.zeros((len(t), 0)), joint_names=[""],
                    actuator_names=[], diverged=False,
                    divergence_reason="", wall_time_s=0.0)
    path = tmp_path / "shapes.rrd"
    with pytest.warns(UserWarning, match="terrain"):
        rerun_log.write_rrd(path, model, tr, {"x [m]": {"x": t}}, "shapes", application_id="shapes-test")
    chunks = read_chunks(path)
    assert static(chunks, "/world/floor/ground", "Boxes3D:half_sizes")[:2] == pytest.approx([model.stat.extent] * 2)
    assert static(chunks, "/world/rig/box", "Boxes3D:half_sizes") == pytest.approx([0.1, 0.2, 0.3])
    assert static(chunks, "/world/rig/rod", "Cylinders3D:lengths") == pytest.approx(0.8)
    assert static(chunks, "/world/rig/rod", "Cylinders3D:radii") == pytest.approx(0.05)
    np.testing.assert_allclose(static(chunks, "/world/rig/rod", "Transform3D:quaternion"),
                               [0.0, np.sqrt(0.5), 0.0, np.sqrt(0.5)], atol=1e-6)
    assert static(chunks, "/world/rig/pill", "Capsules3D:lengths") == pytest.approx(0.4)
    assert static(chunks, "/world/rig/ball", "Ellipsoids3D:half_sizes") == pytest.approx([0.1] * 3)
    assert static(chunks, "/world/rig/egg", "Ellipsoids3D:half_sizes") == pytest.approx([0.1, 0.2, 0.3])
    assert len(static(chunks, "/world/rig/tetra", "Mesh3D:triangle_indices")) == 3
    assert "/world/floor/terrain" not in chunks and "/world/rig/collision_only" not in chunks
    times, x = temporal(chunks, "/world/rig", "Transform3D:translation")
    assert len(times) == 60
    np.testing.assert_allclose(x[:, 0], t[rerun_log.frame_indices(t)], atol=1e-6)


def test_frame_indices_hold_the_frame_rate_on_uneven_sampling():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(1e-4, 4e-2, size=2000))
    frames = rerun_log.frame_indices(t, max_fps=30.0)
    assert frames[0] == 0
    assert np.all(np.diff(np.floor((t[frames] - t[0]) * 30.0)) >= 1)  # never two frames in one 1/30 s interval
    assert len(frames) <= (t[-1] - t[0]) * 30.0 + 1


# --- read-back of each kind of .rrd: `cubli-mj simulate` of every robot, and a multi-run experiment ---------

SIM_DURATION_S = 0.3
VECTOR_NAMES = ("angular_momentum", "gravity", "com", "scales")
KIND = rr.blueprint.components.ContainerKind  # the blueprint's container kinds, as stored


def blueprint(path) -> dict[str, dict]:
    """The blueprint's entities (``/view/<id>``, ``/container/<id>``, ``/time_panel``...) with their
    components as Python values (one row each)."""
    reader = rr.chunk.RrdReader(path)
    (store,) = reader.blueprints()
    entities: dict[str, dict] = {}
    for chunk in reader.stream(store=store):
        batch = chunk.to_record_batch()
        entities.setdefault(chunk.entity_path, {}).update(
            {n: batch.column(n).to_pylist()[-1] for n in batch.schema.names if ":" in n})
    return entities


def layout(entities: dict[str, dict], ref: str | None = None):
    """The blueprint's tree from ``ref`` (the viewport's root container by default): a view as
    ``(class, name, origin)``, a container as ``(ContainerKind, name, [children])``."""
    if ref is None:  # the root container's id, stored as 16 bytes
        ref = f"container/{uuid.UUID(bytes=bytes(entities['/viewport']['ViewportBlueprint:root_container'][0]))}"
    c = entities["/" + ref]
    name = (c.get("ViewBlueprint:display_name") or c.get("ContainerBlueprint:display_name") or [None])[0]
    if ref.startswith("view/"):
        return c["ViewBlueprint:class_identifier"][0], name, c["ViewBlueprint:space_origin"][0]
    children = [layout(entities, r) for r in c["ContainerBlueprint:contents"]]
    return KIND(c["ContainerBlueprint:container_kind"][0]), name, children


def views(tree) -> list[tuple[str, str, str]]:
    """Every view of a layout tree, depth first."""
    if isinstance(tree[2], str):
        return [tree]
    return [v for child in tree[2] for v in views(child)]


def arrows(chunks, entity):
    """(times, origins, vectors) of an Arrows3D entity."""
    t, origins = temporal(chunks, entity, "Arrows3D:origins")
    t2, vectors = temporal(chunks, entity, "Arrows3D:vectors")
    np.testing.assert_array_equal(t, t2)
    return t, origins, vectors


def scales(chunks, root=""):
    entity = f"/{root}world/vectors/scales"
    return {name: float(static(chunks, entity, name))
            for name in ("torque_n_m_per_m", "angular_momentum_n_m_s_per_m", "gravity_n_per_m")}


def expected_entities(model, series, root="") -> list[str]:
    """The entities a run of ``model`` with plot ``series`` must have under ``root``."""
    names = [model.body(b).name for b in range(model.nbody)]
    bodies = [f"/{root}world/{names[b]}" for b in range(1, model.nbody)]
    geoms = [f"/{root}world/{names[model.geom_bodyid[g]] if model.geom_bodyid[g] else 'floor'}/{model.geom(g).name}"
             for g in range(model.ngeom) if model.geom_group[g] < rerun_log.FIRST_HIDDEN_GEOM_GROUP
             and int(model.geom_type[g]) not in (mujoco.mjtGeom.mjGEOM_HFIELD, mujoco.mjtGeom.mjGEOM_SDF)]
    lines = [f"/{root}plots/{rerun_log.slug(panel)}/{line}" for panel, ls in series.items() for line in ls]
    vectors = [f"/{root}world/vectors/{n}" for n in
               [*(f"torque_{i + 1}" for i in range(model.nu)), *VECTOR_NAMES]]
    return [f"/{root}world", *bodies, *geoms, *lines, *vectors]


def direct_angular_momentum(model, data, point) -> np.ndarray:
    """sum over bodies of I_b w_b + m_b (x_b - point) x v_b (world frame), independently of mj_subtreeVel."""
    total = np.zeros(3)
    for b in range(1, model.nbody):
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
        rot = data.ximat[b].reshape(3, 3)
        total += rot @ np.diag(model.body_inertia[b]) @ rot.T @ vel[:3]
        total += model.body_mass[b] * np.cross(data.xipos[b] - point, vel[3:])
    return total


def check_run(chunks, model, tr, series, root=""):
    """Entities, sample counts and values of one logged run."""
    for entity in expected_entities(model, series, root):
        assert entity in chunks, entity
    frames = rerun_log.frame_indices(tr.t)
    n_frames = len(frames)
    panel, lines = next(iter(series.items()))
    line = next(iter(lines))
    t, values = temporal(chunks, f"/{root}plots/{rerun_log.slug(panel)}/{line}", "Scalars:scalars")
    assert len(t) == len(tr.t)
    np.testing.assert_array_equal(values, lines[line])
    for b in range(1, model.nbody):
        t, _ = temporal(chunks, f"/{root}world/{model.body(b).name}", "Transform3D:translation")
        assert len(t) == n_frames
    vec = f"/{root}world/vectors"
    for name in [*(f"torque_{i + 1}" for i in range(model.nu)), "angular_momentum", "gravity"]:
        t, origins, vectors = arrows(chunks, f"{vec}/{name}")
        assert len(t) == n_frames and origins.shape == vectors.shape == (n_frames, 3), name
        np.testing.assert_allclose(t, tr.t[frames], atol=1e-9)
    t, com = temporal(chunks, f"{vec}/com", "Points3D:positions")
    assert len(t) == n_frames

    s = scales(chunks, root)
    text = static(chunks, f"{vec}/scales", "TextDocument:text")
    assert f"{s['torque_n_m_per_m']:g} N m/m" in text and f"{s['gravity_n_per_m']:g} N/m" in text
    root_body = 1
    mass = model.body_subtreemass[root_body]
    _, g_origin, gravity = arrows(chunks, f"{vec}/gravity")
    np.testing.assert_allclose(gravity, np.tile(np.array([0.0, 0.0, -mass * np.linalg.norm(model.opt.gravity)])
                                                / s["gravity_n_per_m"], (n_frames, 1)), rtol=1e-6, atol=1e-7)
    # a full-scale arrow is about VECTOR_LENGTH_FRACTION of the model's extent
    length = rerun_log.VECTOR_LENGTH_FRACTION * model.stat.extent
    assert 0.1 * length < np.linalg.norm(gravity[0]) <= length * (1 + 1e-6)
    np.testing.assert_allclose(g_origin, com, atol=1e-6)

    _, t_origin, torque = arrows(chunks, f"{vec}/torque_1")
    _, _, momentum = arrows(chunks, f"{vec}/angular_momentum")
    data = mujoco.MjData(model)
    joint = model.actuator_trnid[0, 0]
    wheel = model.jnt_bodyid[joint]
    pivot_joint = model.body_jntadr[root_body]
    for k in (0, n_frames // 2, n_frames - 1):
        i = frames[k]
        data.qpos[:], data.qvel[:] = tr.qpos[i], tr.qvel[i]
        mujoco.mj_forward(model, data)
        if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_HINGE:
            axis = data.xaxis[joint] * model.actuator_gear[0, 0]
        else:  # the Kugle: gear[:3] in the body frame of the ball joint's child
            axis = data.xmat[wheel].reshape(3, 3) @ model.actuator_gear[0, :3]
        np.testing.assert_allclose(torque[k], tr.ctrl[i, 0] * axis / s["torque_n_m_per_m"], atol=1e-6)
        np.testing.assert_allclose(t_origin[k], data.xpos[wheel], atol=1e-6)
        np.testing.assert_allclose(com[k], data.subtree_com[root_body], atol=1e-6)
        if int(model.jnt_type[pivot_joint]) not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_BALL):
            point = data.subtree_com[root_body]  # free-floating or translating (the exact Kugle): about the COM
        else:
            point = data.xanchor[pivot_joint]
        expected = direct_angular_momentum(model, data, point) / s["angular_momentum_n_m_s_per_m"]
        np.testing.assert_allclose(momentum[k], expected, atol=1e-6)


def check_view(tree, root, series):
    """A run's view: the 3D scene of ``<root>world`` left, then one row per panel group in the fixed order."""
    assert tree[0] == KIND.Horizontal
    scene, column = tree[2]
    assert scene[0] == "3D" and scene[2] == f"/{root}world"
    groups = rerun_log.group_panels(list(series))
    assert column[0] == KIND.Vertical and len(column[2]) == len(groups)
    for row, (group, titles) in zip(column[2], groups.items()):
        row_views = views(row)
        assert [v[1] for v in row_views] == titles, group
        assert [v[2] for v in row_views] == [f"/{root}plots/{rerun_log.slug(p)}" for p in titles]
        assert all(v[0] == "TimeSeries" for v in row_views)
        if len(titles) > 1:
            assert row[0] == KIND.Horizontal and row[1] == group


ROBOT_GROUPS = {
    "cubli": ["attitude", "rates", "wheels", "torques"],
    "pendulum6dof": ["attitude", "rates", "wheels", "torques"],
    "kugle": ["attitude", "wheels", "torques", "other"],
}


@pytest.fixture(scope="module", params=list(ROBOT_GROUPS))
def simulated(request, tmp_path_factory):
    """`cubli-mj simulate ROBOT` (through cubli_mj.make and Run.save) for a short run, with its model and series."""
    from pathlib import Path

    from cubli_mj.sim import make

    robot = get_robot(request.param)
    params = robot.load_params()
    out = Path(tmp_path_factory.mktemp(request.param))
    sim = make(request.param, params=params)
    result = sim.run(SIM_DURATION_S, tilt_deg=5.0, seed=0)
    result.save(out, plot=False)
    model = sim.model
    return request.param, model, result.trajectory, robot.log_series(params, result.trajectory), out / "run.rrd"


def test_simulate_rrd_reads_back(simulated):
    name, model, tr, series, path = simulated
    assert len(tr.t) == round(SIM_DURATION_S / model.opt.timestep) + 1
    chunks = read_chunks(path)
    check_run(chunks, model, tr, series)
    entities = blueprint(path)
    tree = layout(entities)
    check_view(tree, "", series)
    assert list(rerun_log.group_panels(list(series))) == ROBOT_GROUPS[name]
    assert entities["/time_panel"]["TimePanelBlueprint:timeline"] == [rerun_log.TIMELINE]


def test_experiment_rrd_reads_back(tmp_path):
    from cubli_mj import experiments as ex
    from cubli_mj.robots.cubli.experiments import EXPERIMENTS  # not all robots': only the Cubli's are needed

    (experiment,) = [e for e in EXPERIMENTS if e.name == "mirante-4.5.2"]
    outcome = experiment.run()
    ex.write(experiment, outcome, tmp_path, 0.0)
    path = tmp_path / "run.rrd"
    assert len(outcome.runs) == 3
    chunks = read_chunks(path)
    roots = [f"{rerun_log.slug(run.label)}/" for run in outcome.runs]
    for run, root in zip(outcome.runs, roots):
        check_run(chunks, run.model, run.trajectory, run.series, root)
    assert not any(e.startswith(("/world", "/plots")) for e in chunks)  # everything is under a run's root
    tree = layout(blueprint(path))
    assert tree[0] == KIND.Tabs and len(tree[2]) == 3  # one tab per run
    for tab, run, root in zip(tree[2], outcome.runs, roots):
        assert tab[1] == run.label
        check_view(tab, root, run.series)


@pytest.mark.parametrize("title, group", [
    ("tilt [deg]", "attitude"), ("q_e (vector part)", "attitude"), ("Euler angles [deg]", "attitude"),
    ("roll, pitch, yaw [deg]", "attitude"), ("body rates [rad/s]", "rates"), ("Euler rates [rad/s]", "rates"),
    ("wheel speeds [rad/s]", "wheels"), ("motor torques [N m]", "torques"), ("ball position [m]", "other"),
])
def test_panel_groups(title, group):
    assert rerun_log.panel_group(title) == group
