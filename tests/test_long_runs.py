"""Flat memory and bounded files (issue 13, item 4): a run streamed to disk in chunks gives the same summary
and files as one kept in memory, its memory does not grow with the duration, and its output size is estimated
before it starts."""

import json
import tracemalloc

import numpy as np
import pytest

import cubli_mj
from cubli_mj.cli import main
from cubli_mj.run import expected_output_bytes
from cubli_mj.simulation import CHUNK_ROWS

DURATION = 1.25 * CHUNK_ROWS / 1000.0  # two chunks of the 1 kHz record rate


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The same run kept in memory and streamed to disk, both saved."""
    base = tmp_path_factory.mktemp("long")
    sim = cubli_mj.make("cubli", estimator="complementary")  # the estimated state is streamed too
    memory = sim.run(DURATION, tilt_deg=8.0)
    memory.save(base / "memory")
    disk = sim.run(DURATION, tilt_deg=8.0, record_to=base / "spool")
    disk.save(base / "disk")
    return memory, disk, base


def test_a_streamed_run_has_the_same_summary_and_trajectory(two_runs):
    memory, disk, base = two_runs
    assert disk.spooled and not memory.spooled
    a, b = (json.loads((base / k / "summary.json").read_text()) for k in ("memory", "disk"))
    for s in (a, b):
        s.pop("wall_time_s"), s.pop("realtime_factor")
    assert a == b and a["samples"] == round(DURATION * 1000) + 1
    za, zb = (np.load(base / k / "trajectory.npz") for k in ("memory", "disk"))
    assert sorted(za.files) == sorted(zb.files)
    for key in za.files:
        assert np.array_equal(za[key], zb[key]), key


def test_a_streamed_run_logs_the_same_rerun_data(two_runs):
    """The chunked rerun log holds the same time series and 3D frames as the one written from memory."""
    from test_rerun_log import read_chunks, temporal

    _, _, base = two_runs
    a, b = (read_chunks(base / k / "run.rrd") for k in ("memory", "disk"))
    assert set(a) == set(b)
    checked = 0
    for entity, chunks in a.items():
        components = {name for c in chunks if not c.is_static for name in c.to_record_batch().schema.names
                      if ":" in name}
        for component in components:
            ta, va = temporal(a, entity, component)
            tb, vb = temporal(b, entity, component)
            assert np.array_equal(ta, tb) and np.array_equal(va, vb), (entity, component)
            checked += 1
    assert checked > 20


def test_memory_stays_flat_when_the_run_is_streamed(tmp_path):
    """Python's peak allocations (numpy's included) of a streamed run and of writing its trajectory do
    not grow with the duration: a run three times as long peaks at about the same (chunks of the same size),
    not by the size of its longer trajectory."""
    sim = cubli_mj.make("cubli")
    sim.run(0.5, record_to=tmp_path / "warm").save(tmp_path / "warm-out", rerun=False)  # imports, caches
    peaks, samples = [], []
    for chunks in (1, 3):
        tracemalloc.start()
        try:
            run = sim.run(chunks * CHUNK_ROWS / 1000.0, record_to=tmp_path / f"spool{chunks}")
            run.save(tmp_path / f"out{chunks}", rerun=False, plot=False)
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
        samples.append(run.summary["samples"])
    m = sim.model
    extra = (samples[1] - samples[0]) * 8 * (1 + m.nq + m.nv + 3 * m.nu)  # what kept in memory would add
    assert peaks[1] < peaks[0] + 0.25 * extra, (peaks, extra)


def test_the_expected_output_size_bounds_the_files(two_runs):
    memory, _, base = two_runs
    sim = cubli_mj.make("cubli", estimator="complementary")
    sizes = expected_output_bytes(sim, DURATION)
    for name in ("trajectory.npz", "run.rrd"):
        actual = (base / "memory" / name).stat().st_size
        assert 0.5 * sizes[name] < actual <= sizes[name], (name, actual, sizes[name])


def test_a_run_beyond_max_output_is_refused_before_it_starts(tmp_path, capsys):
    code = main(["simulate", "cubli", "--duration", "100", "--max-output", "50M", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--max-output" in err and "pass --max-output" in err
    assert not (tmp_path / "o").exists()
    assert main(["simulate", "cubli", "--duration", "1", "--max-output", "50M", "--no-rerun", "--no-plot",
                 "--out", str(tmp_path / "o")]) == 0
