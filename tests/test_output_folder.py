"""One run, one consistent folder (issue 13, items 1, 2 and 6): the lock, the staged swap, the manifest, the
clean-up of what a killed run left."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cubli_mj import fileio
from cubli_mj.cli import main
from cubli_mj.fileio import MANIFEST_NAME, OutputError, OutputFolder

CLI = [sys.executable, "-m", "cubli_mj.cli"]


def run_cli(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def hidden(folder: Path) -> list[str]:
    """What a run must not leave: staging folders and partial files."""
    return sorted(p.name for p in folder.iterdir()
                  if p.name.startswith(fileio.STAGING_PREFIX) or p.name.endswith(".partial"))


def wait_for(path: Path, proc=None, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not path.exists():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the process ended ({proc.returncode}) before {path} appeared: "
                                 f"{proc.stderr.read() if proc.stderr else ''}")
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"{path} never appeared")
        time.sleep(0.02)


HOLD = ("import sys\nfrom pathlib import Path\nfrom cubli_mj.fileio import OutputFolder\n"
        "with OutputFolder(Path(sys.argv[1])):\n    print('held', flush=True)\n    sys.stdin.read()\n")


def test_a_second_process_on_the_folder_exits_2_naming_it_and_the_holder(tmp_path, capsys):
    out = tmp_path / "R"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        code, _, err = run_cli(capsys, "simulate", "cubli", "--duration", "0.2", "--no-rerun", "--out", str(out))
        assert code == 2 and err.count("\n") == 1, err
        assert repr(str(out)) in err and f"pid {holder.pid}" in err and "another cubli-mj process" in err
        code, _, err = run_cli(capsys, "experiment", "bobrow-4.5-invariants", "--out", str(out))
        assert code == 2 and f"pid {holder.pid}" in err
        spec = Path(__file__).resolve().parents[1] / "models" / "sweeps" / "cubli-region-of-attraction.toml"
        code, _, err = run_cli(capsys, "sweep", "cubli", str(spec), "--out", str(out))
        assert code == 2 and f"pid {holder.pid}" in err
        assert not (out / "summary.json").exists()
    finally:
        holder.communicate("")
    assert not out.exists()  # the holder made it and committed nothing: removed again
    assert run_cli(capsys, "simulate", "cubli", "--duration", "0.2", "--no-rerun", "--out", str(out))[0] == 0


def test_two_concurrent_writers_leave_one_consistent_set(tmp_path):
    """Issue 13 item 1: two runs of different inputs started together on one --out. Each either runs or is
    refused with exit 2; the folder ends with one run's complete set (the summary describes the trajectory)."""
    out = tmp_path / "R"
    runs = [["simulate", "cubli", "--duration", "1.5", "--no-plot", "--out", str(out)],
            ["simulate", "cubli", "--duration", "1", "--controller", "nonlinear-angle", "--no-plot", "--out", str(out)]]
    procs = [subprocess.Popen(CLI + argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for argv in runs]
    results = [p.communicate(timeout=120) + (p.returncode,) for p in procs]
    codes = [r[2] for r in results]
    assert set(codes) <= {0, 2} and 0 in codes, results
    for stdout, stderr, code in results:
        if code == 2:
            assert stderr.count("\n") == 1 and "another cubli-mj process" in stderr and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    traj = np.load(out / "trajectory.npz")
    assert summary["samples"] == len(traj["t"]) and traj["t"][-1] == pytest.approx(summary["duration_s"])
    assert json.loads((out / MANIFEST_NAME).read_text())["files"] == sorted(["trajectory.npz", "run.rrd",
                                                                            "summary.json"])
    assert not hidden(out)


def test_experiment_never_deletes_a_file_a_foreign_summary_lists(tmp_path, capsys):
    """Issue 13 item 6: a summary.json not written by this project names the user's file under "figures"."""
    (tmp_path / "mine.png").write_bytes(b"the user's figure")
    (tmp_path / "summary.json").write_text(json.dumps({"figures": ["mine.png"]}))
    code, _, err = run_cli(capsys, "experiment", "bobrow-4.5-invariants", "--out", str(tmp_path))
    assert code == 0, err
    assert (tmp_path / "mine.png").read_bytes() == b"the user's figure"
    assert json.loads((tmp_path / "summary.json").read_text())["experiment"] == "bobrow-4.5-invariants"


def test_only_files_the_manifest_lists_are_removed(tmp_path, capsys):
    out = tmp_path
    (out / "notes.txt").write_text("mine")
    assert run_cli(capsys, "simulate", "cubli", "--duration", "0.2", "--out", str(out))[0] == 0
    assert {"run.rrd", "plots.png"} <= {p.name for p in out.iterdir()}
    assert run_cli(capsys, "simulate", "cubli", "--duration", "0.2", "--no-rerun", "--no-plot", "--out",
                   str(out))[0] == 0
    assert not (out / "run.rrd").exists() and not (out / "plots.png").exists()
    assert (out / "notes.txt").read_text() == "mine" and not hidden(out)


def test_leftovers_of_a_killed_run_are_cleaned_by_the_next(tmp_path, capsys):
    stale = tmp_path / f"{fileio.STAGING_PREFIX}999-0123abcd"
    stale.mkdir()
    (stale / "trajectory.npz").write_bytes(b"x" * 1000)
    (tmp_path / ".trajectory.npz.0123abcd.partial").write_bytes(b"x")
    (tmp_path / ".mine.partial").write_text("not ours: no 8-hex-digit token")
    assert run_cli(capsys, "simulate", "cubli", "--duration", "0.2", "--no-rerun", "--out", str(tmp_path))[0] == 0
    assert hidden(tmp_path) == [".mine.partial"]


WRITER = ("import sys\nfrom cubli_mj.fileio import atomic_path\n"
          "with atomic_path(sys.argv[1]) as tmp:\n    tmp.write_text('half a model')\n    print(tmp, flush=True)\n"
          "    sys.stdin.read()\n")


def test_what_a_killed_writer_left_of_a_file_the_next_write_removes(tmp_path, capsys):
    """``build -o FILE`` (and every other atomic_path writer): the temporary file a kill -9 left is removed by
    the next write of FILE; one another live process is writing is left alone, by that write and by a run
    cleaning up the folder."""
    target = tmp_path / "cubli.xml"
    writers = [subprocess.Popen([sys.executable, "-c", WRITER, str(target)], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True) for _ in range(2)]
    killed, live = writers
    partials = [Path(w.stdout.readline().strip()) for w in writers]
    assert all(p.read_text() == "half a model" for p in partials)
    killed.kill()
    killed.wait(timeout=60)
    assert run_cli(capsys, "build", "cubli", "-o", str(target))[0] == 0
    assert not partials[0].exists() and partials[1].exists()
    assert target.read_text().startswith("<mujoco")
    assert run_cli(capsys, "simulate", "cubli", "--duration", "0.1", "--no-rerun", "--no-plot",
                   "--out", str(tmp_path))[0] == 0
    assert partials[1].exists()
    live.communicate("", timeout=60)  # the live writer finishes: its file is renamed into place
    assert live.returncode == 0 and target.read_text() == "half a model" and not hidden(tmp_path)


def test_a_swap_cut_short_leaves_no_summary_and_the_next_run_cleans_up(tmp_path, monkeypatch):
    """A kill in the middle of the swap (simulated by a failing rename) leaves no summary vouching for a mixed
    set; the manifest lists both runs' files, so the next run removes the stale one."""
    with OutputFolder(tmp_path) as f:
        for name in ("a.txt", "old.txt", "summary.json"):
            f.stage(name).write_text("old")
        f.commit(["a.txt", "old.txt", "summary.json"])
    real = os.replace
    calls = []

    def flaky(src, dst):
        calls.append(dst)
        if len(calls) == 3:  # the manifest, a.txt, then b.txt fails
            raise OSError("killed")
        real(src, dst)

    with pytest.raises(OSError):
        with OutputFolder(tmp_path) as f:
            for name in ("a.txt", "b.txt", "summary.json"):
                f.stage(name).write_text("new")
            monkeypatch.setattr(fileio.os, "replace", flaky)
            f.commit(["a.txt", "b.txt", "summary.json"])
    monkeypatch.setattr(fileio.os, "replace", real)
    assert not (tmp_path / "summary.json").exists() and (tmp_path / "a.txt").read_text() == "new"
    assert set(fileio.read_manifest(tmp_path)) == {"a.txt", "old.txt", "b.txt", "summary.json"}
    with OutputFolder(tmp_path) as f:
        for name in ("a.txt", "summary.json"):
            f.stage(name).write_text("next")
        f.commit(["a.txt", "summary.json"])
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == ["a.txt", "summary.json"]


def test_an_unwritable_folder_is_refused_before_anything_runs(tmp_path, capsys):
    if os.geteuid() == 0:
        pytest.skip("root writes anywhere")
    locked = tmp_path / "ro"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="not writable"):
            fileio.check_writable_folder(locked)
    finally:
        locked.chmod(0o700)


def test_a_folder_made_for_a_run_that_fails_is_removed_again(tmp_path):
    out = tmp_path / "a" / "b"
    with pytest.raises(RuntimeError):
        with OutputFolder(out):
            raise RuntimeError("the run failed")
    assert not (tmp_path / "a").exists()
