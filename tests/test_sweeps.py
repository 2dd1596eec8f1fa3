"""Sweeps (cubli_mj/sweeps.py, `cubli-mj sweep`): a validated sweep file, the runs it declares on the fleet
engine, the table and figures, and the same table whatever the threads or the chunk size."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

import cubli_mj
from cubli_mj.cli import main
from cubli_mj.params import ParamError
from cubli_mj.regions import turned_attitude
from cubli_mj.resources import model_file
from cubli_mj.sweeps import load_spec, run_inputs

SMALL = {"sweep": {"controller": "nonlinear", "duration_s": 3.0, "chunk": 3},
         "axes": {"tilt_deg": {"values": [5.0, 35.0]}, "direction_deg": {"from": 0.0, "to": 180.0, "steps": 3}}}


def test_the_runs_a_file_declares():
    spec = load_spec({"sweep": {"samples": 4, "seed": 7},
                      "axes": {"tilt_deg": {"from": 0, "to": 10, "steps": 3}, "direction_deg": {"uniform": [0, 90]}}})
    inputs = run_inputs(spec)
    assert spec.runs == 12 and inputs["tilt_deg"].tolist() == [0.0] * 4 + [5.0] * 4 + [10.0] * 4
    assert 0.0 <= inputs["direction_deg"].min() and inputs["direction_deg"].max() <= 90.0
    assert np.array_equal(run_inputs(spec)["direction_deg"], inputs["direction_deg"])  # drawn from the seed


@pytest.mark.parametrize("raw, message", [
    ({"sweep": {}, "axes": {}}, "no \\[axes\\]"),
    ({"axes": {"tilt": {"values": [1.0]}}}, "unknown axis 'tilt'"),
    ({"axes": {"tilt_deg": {"values": [1.0], "steps": 2}}}, "exactly one of"),
    ({"axes": {"tilt_deg": {"from": 0, "to": 1, "steps": 0}}}, "steps = 0"),
    ({"axes": {"tilt_deg": {"uniform": [2.0, 1.0]}}, "sweep": {"samples": 2}}, "lo < hi"),
    ({"axes": {"tilt_deg": {"uniform": [0.0, 1.0]}}}, "samples >= 1"),
    ({"axes": {"tilt_deg": {"values": [1.0]}}, "sweep": {"duraton_s": 1.0}}, "unknown key 'duraton_s'"),
    ({"axes": {"tilt_deg": {"values": ["a"]}}}, "finite number"),
    ({"axes": {"tilt_deg": {"values": [1.0]}}, "sweep": {"chunk": 0}}, "chunk"),
])
def test_a_bad_sweep_is_one_line_naming_the_key(raw, message):
    with pytest.raises(ParamError, match=message) as info:
        load_spec(raw)
    assert "\n" not in str(info.value)


def test_a_sweep_is_the_fleet_and_the_single_runs(tmp_path):
    """Each row of the table is the run Sim.run gives from that start (to 1e-9 in the final tilt), whatever the
    chunk size or the threads; the files say what was run."""
    result = cubli_mj.sweep("cubli", SMALL, threads=1, out=tmp_path)
    other = cubli_mj.sweep("cubli", {**SMALL, "sweep": {**SMALL["sweep"], "chunk": 6}}, threads=2)
    for name, column in result.columns.items():
        assert np.array_equal(column, other.columns[name], equal_nan=True), name
    c = result.columns
    assert result.runs == 6 and c["recovered"].tolist() == [True] * 3 + [False] * 3  # 35 deg is beyond the motors
    sim = cubli_mj.make("cubli", controller="nonlinear")
    qpos, qvel = sim.initial_state(5.0)
    qpos[:4] = turned_attitude(qpos[:4], sim.initial_state(0.0)[0][:4], np.pi / 2)  # the tilt pointed 90 deg round
    single = sim.run(3.0, state=(qpos, qvel)).summary
    assert c["final_tilt_deg"][1] == pytest.approx(single["final_tilt_deg"], abs=1e-9)
    # the visible files (the hidden ones are the output folder's lock and manifest)
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == [
                                                          "metric_distributions.png", "region_of_attraction.png",
                                                          "results.csv", "results.parquet", "settling_times.png",
                                                          "summary.json", "worst_runs.rrd"]
    table = pq.read_table(tmp_path / "results.parquet")
    assert table.num_rows == 6 and "final_wheel_speed_3_rad_s" in table.column_names
    meta = {k.decode(): json.loads(v) for k, v in table.schema.metadata.items()}
    assert meta["controller"] == "nonlinear" and meta["mujoco_version"] and meta["git_revision"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["recovered"] == 3
    # the worst runs, re-simulated on the single path: the three that fell (35 deg), the earliest fall first
    assert len(summary["worst_runs"]) == 5 and all("tilt_deg 35" in label for label in summary["worst_runs"][:3])
    import rerun as rr

    from cubli_mj.rerun_log import slug

    entities = {chunk.entity_path for chunk in rr.chunk.RrdReader(tmp_path / "worst_runs.rrd").stream()}
    for label in summary["worst_runs"]:  # every re-simulated run under its own root, with its plots
        assert any(e.strip("/").startswith(slug(label) + "/plots") for e in entities), label


def test_the_cli_and_the_shipped_sweep_files(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[axes]\ntilt = {values = [1.0]}\n")
    assert main(["sweep", "cubli", str(bad), "--out", str(tmp_path / "x")]) == 2
    assert "unknown axis 'tilt'" in capsys.readouterr().err and not (tmp_path / "x").exists()
    for name in ("cubli-region-of-attraction", "cubli-robustness", "pendulum6dof-recovery", "kugle-start-angles"):
        assert load_spec(model_file(f"sweeps/{name}.toml")).runs > 10
    small = tmp_path / "small.toml"
    small.write_text('[sweep]\nduration_s = 0.5\n[axes]\ntilt_deg = {values = [3.0, 6.0]}\n'
                     'wheel_speed_rad_s = {values = [0.0, 100.0]}\n')
    assert main(["sweep", "pendulum6dof", str(small), "--out", str(tmp_path / "p")]) == 0
    assert "4 runs" in capsys.readouterr().out
    with pytest.raises(ParamError, match="no wheel-rate state"):
        cubli_mj.sweep("kugle", small)


def test_without_ray_nothing_imports_it(tmp_path):
    """Ray is an optional extra: a sweep (the CLI's too) and the package never import it unless asked to."""
    code = ("import sys\nfrom cubli_mj.cli import main\nimport cubli_mj.bench\n"
            "assert main(['sweep', 'cubli', sys.argv[1], '--out', sys.argv[2], '--worst', '0']) == 0\n"
            "assert 'ray' not in sys.modules, 'ray was imported'\n")
    small = tmp_path / "small.toml"
    small.write_text("[sweep]\nduration_s = 0.2\n[axes]\ntilt_deg = {values = [3.0, 6.0]}\n")
    done = subprocess.run([sys.executable, "-c", code, str(small), str(tmp_path / "out")], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_ray_missing_is_one_line_saying_what_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError, as when it is not installed
    small = tmp_path / "small.toml"
    small.write_text("[axes]\ntilt_deg = {values = [3.0]}\n")
    assert main(["sweep", "cubli", str(small), "--out", str(tmp_path / "x"), "--ray"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'cubli-mj[ray]'" in err and err.count("\n") == 1 and not (tmp_path / "x").exists()
    with pytest.raises(ParamError, match="cubli-mj\\[ray\\]"):
        cubli_mj.sweep("cubli", small, ray="auto")
    assert main(["sweep", "cubli", str(small), "--workers", "2"]) == 2  # --workers is for a local Ray only
    assert "--workers 2: needs --ray" in capsys.readouterr().err


def test_a_sweep_replaces_the_previous_one_as_a_set(tmp_path, monkeypatch):
    """The files of a sweep are staged and swapped in with summary.json last: one that fails while writing leaves
    the previous sweep's complete set, and no file of the previous sweep that the new one does not write stays."""
    from cubli_mj import sweeps

    def spec(tilts):
        return {"sweep": {"duration_s": 0.2}, "axes": {"tilt_deg": {"values": tilts}}}

    first = cubli_mj.sweep("cubli", spec([2.0, 4.0]), out=tmp_path, worst=1)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if not p.name.startswith(".")}
    assert "worst_runs.rrd" in before and set(first.written) == set(before)

    def fail(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(sweeps.SweepResult, "figures", fail)
    with pytest.raises(RuntimeError, match="disk full"):
        cubli_mj.sweep("cubli", spec([2.0, 6.0]), out=tmp_path, worst=1)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if not p.name.startswith(".")} == before
    monkeypatch.undo()
    second = cubli_mj.sweep("cubli", spec([2.0, 4.0]), out=tmp_path, worst=0)
    assert "worst_runs.rrd" not in second.written and not (tmp_path / "worst_runs.rrd").exists()
