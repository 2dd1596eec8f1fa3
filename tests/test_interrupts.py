"""SIGINT, SIGTERM and SIGKILL at several moments of a run (issue 13, item 2): an interrupted run writes nothing
(its folder keeps the previous run's complete set), exits 130 / 143 with one line and no traceback, and leaves
nothing behind; what a kill -9 leaves, the next run cleans."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cubli_mj import fileio, rerun_log
from cubli_mj.cli import main

CLI = [sys.executable, "-m", "cubli_mj.cli"]
LONG = ["simulate", "cubli", "--duration", "600", "--no-rerun", "--no-plot"]


def hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(fileio.STAGING_PREFIX)
                  or p.name.endswith(".partial") or p.name == fileio.OWNER_NAME)


@pytest.fixture
def previous(tmp_path, capsys):
    """A folder holding a complete earlier run: its summary and its file names."""
    out = tmp_path / "R"
    assert main(["simulate", "cubli", "--duration", "0.3", "--out", str(out)]) == 0
    capsys.readouterr()
    return out, (out / "summary.json").read_text(), sorted(p.name for p in out.iterdir() if p.name[0] != ".")


def staging_appears(out: Path, proc, timeout: float = 60.0) -> None:
    """Wait until ``proc`` holds the folder and is simulating (its staging folder exists)."""
    t0 = time.monotonic()
    while not any(p.name.startswith(fileio.STAGING_PREFIX) for p in out.iterdir()):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout
        time.sleep(0.02)
    time.sleep(0.3)  # well inside the simulation


def assert_unchanged(out: Path, summary: str, names: list[str]) -> None:
    assert (out / "summary.json").read_text() == summary
    assert sorted(p.name for p in out.iterdir() if p.name[0] != ".") == names
    assert not hidden(out)


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_during_the_simulation_writes_nothing(previous, signum, code):
    out, summary, names = previous
    proc = subprocess.Popen(CLI + LONG + ["--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    staging_appears(out, proc)
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    assert stderr.count("\n") == 1 and "Traceback" not in stderr
    assert f"interrupted by {signal.Signals(signum).name} at t = " in stderr and "nothing of this run" in stderr
    assert_unchanged(out, summary, names)


def test_sigint_during_start_up_is_one_line(tmp_path):
    out = tmp_path / "new"
    proc = subprocess.Popen(CLI + LONG + ["--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.8)  # inside the imports and the model build
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and stderr.count("\n") == 1 and "Traceback" not in stderr, stderr
    assert not out.exists()


def test_a_signal_during_the_interpreters_exit_is_quiet(tmp_path):
    """After the command (rerun's exit handler, the interpreter's shutdown), a signal ends the process at once
    with 128 + its number and no traceback."""
    script = ("import atexit, os, signal, sys, time\nfrom cubli_mj.cli import main\n"
              "sys.argv = ['cubli-mj', 'simulate', 'cubli', '--duration', '0.2', '--out', sys.argv[1]]\n"
              "code = main()\n"
              "atexit.register(lambda: (os.kill(os.getpid(), signal.SIGINT), time.sleep(5)))\n"
              "sys.exit(code)\n")
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path / "R")], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 130 and "Traceback" not in proc.stderr, proc.stderr
    assert json.loads((tmp_path / "R" / "summary.json").read_text())["duration_s"] == 0.2


def test_an_interrupt_while_writing_keeps_the_previous_set(previous, capsys, monkeypatch):
    """A KeyboardInterrupt while the files are being written (here: in the rerun log) leaves the old set."""
    out, summary, names = previous

    def interrupted(path, *args, **kwargs):
        Path(path).write_bytes(b"half a recording")
        raise KeyboardInterrupt

    monkeypatch.setattr(rerun_log, "write_runs_rrd", interrupted)
    assert main(["simulate", "cubli", "--duration", "0.4", "--out", str(out)]) == 130
    assert "nothing of this run was written" in capsys.readouterr().err
    assert_unchanged(out, summary, names)


def test_kill_9_during_the_simulation_leaves_the_old_set_and_the_next_run_cleans(previous, capsys):
    out, summary, names = previous
    proc = subprocess.Popen(CLI + LONG + ["--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    staging_appears(out, proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    assert (out / "summary.json").read_text() == summary
    assert any(name.startswith(fileio.STAGING_PREFIX) for name in hidden(out))  # what the kill left
    assert main(["simulate", "cubli", "--duration", "0.2", "--no-rerun", "--out", str(out)]) == 0
    assert not hidden(out) and not (out / "run.rrd").exists()
