"""Sweeps on Ray (the ``ray`` extra; cubli_mj/sweeps.py): the chunks as Ray tasks give exactly the table of the
threads path, on the Ray this process is connected to, on a running cluster the CLI joins by its address, and
on a local Ray the CLI starts for the sweep and stops after it."""

from __future__ import annotations

import json
import logging
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

import cubli_mj
from cubli_mj.sweeps import load_spec, run_inputs

ray = pytest.importorskip("ray", reason="the ray extra is not installed: pip install -e '.[ray]'")

#: 16 Cubli runs of 0.5 s in chunks of 4 (some fall: 38 deg is beyond the motors)
SPEC = {"sweep": {"controller": "nonlinear", "duration_s": 0.5, "chunk": 4},
        "axes": {"tilt_deg": {"from": 2.0, "to": 38.0, "steps": 4},
                 "direction_deg": {"from": 0.0, "to": 270.0, "steps": 4}}}
SPEC_TOML = """[sweep]
controller = "nonlinear"
duration_s = 0.5
chunk = 4
[axes]
tilt_deg = {from = 2.0, to = 38.0, steps = 4}
direction_deg = {from = 0.0, to = 270.0, steps = 4}
"""


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray of 2 CPUs for this module; yields its address (what ``--ray ADDRESS`` takes)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


@pytest.fixture(scope="module")
def on_threads():
    return cubli_mj.sweep("cubli", SPEC, threads=1)


def assert_same_table(columns, expected):
    assert list(columns) == list(expected)
    for name, column in expected.items():
        assert columns[name].dtype == column.dtype, name
        assert np.array_equal(columns[name], column, equal_nan=True), name


def test_ray_tasks_give_the_threads_table(local_ray, on_threads, tmp_path):
    result = cubli_mj.sweep("cubli", SPEC, ray=True, threads=1, out=tmp_path, worst=1)
    assert result.runs == 16 and 0 < result.columns["diverged"].sum() < 16
    assert_same_table(result.columns, on_threads.columns)
    inputs = run_inputs(load_spec(SPEC))
    assert np.array_equal(result.columns["direction_deg"], inputs["direction_deg"])  # rows in run order
    written = pq.read_table(tmp_path / "results.parquet").to_pydict()
    assert_same_table({k: np.asarray(v) for k, v in written.items()}, on_threads.columns)
    assert ray.is_initialized()  # the sweep did not start this Ray, so it leaves it running


CLI_SCRIPT = """
import json, sys
from contextlib import redirect_stderr
from io import StringIO

from cubli_mj.cli import main

spec, out, address = sys.argv[1:]
report = {}
for name, extra in (("join", ["--ray", address]), ("local", ["--ray", "--workers", "2", "--threads", "1"]),
                    ("bad", ["--ray", "127.0.0.1:1"])):
    err = StringIO()
    with redirect_stderr(err):
        status = main(["sweep", "cubli", spec, "--out", f"{out}/{name}", "--worst", "0", *extra])
    import ray

    report[name] = {"status": status, "stderr": err.getvalue(), "connected_after": ray.is_initialized()}
print(json.dumps(report))
"""


def test_the_cli_joins_a_cluster_starts_a_local_ray_and_rejects_a_bad_address(local_ray, on_threads, tmp_path):
    spec = tmp_path / "small.toml"
    spec.write_text(SPEC_TOML)
    done = subprocess.run([sys.executable, "-c", CLI_SCRIPT, str(spec), str(tmp_path), local_ray],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    for name in ("join", "local"):  # the same table on a running cluster and on a local Ray the sweep started
        assert report[name]["status"] == 0 and not report[name]["connected_after"], report[name]
        table = pq.read_table(tmp_path / name / "results.parquet").to_pydict()
        assert_same_table({k: np.asarray(v) for k, v in table.items()}, on_threads.columns)
    bad = report["bad"]
    assert bad["status"] == 2 and "--ray 127.0.0.1:1: no Ray cluster answers there" in bad["stderr"]
    assert bad["stderr"].count("\n") == 1 and not (tmp_path / "bad").exists()
    assert done.stderr.count("\n") <= 2, done.stderr  # Ray's own logs stay off the terminal


KEEPS_HANDLERS = """
import os, signal, sys, time
import ray
from cubli_mj import sweeps

handled = []
signal.signal(signal.SIGTERM, lambda signum, frame: handled.append(signum))
assert sweeps._connect_ray(ray, sys.argv[1], None, 1)
os.kill(os.getpid(), signal.SIGTERM)
time.sleep(0.2)  # the handler runs in the main thread, at its next check
ray.shutdown()
print(handled)
"""


def test_connecting_to_ray_keeps_the_callers_signal_handlers(local_ray):
    """ray.init puts its own SIGTERM handler in place (sys.exit(15), and its core's stack dump); the sweep puts
    the caller's back, so that SIGTERM stops cubli-mj sweep --ray with 143 and its one line."""
    done = subprocess.run([sys.executable, "-c", KEEPS_HANDLERS, local_ray], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "[15]", (done.returncode, done.stdout, done.stderr)
