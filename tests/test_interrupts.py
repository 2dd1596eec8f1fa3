"""SIGINT, SIGTERM and SIGKILL at several moments of a run (issue 13, item 2): an interrupted run writes nothing
(its folder keeps the previous run's complete set), exits 130 / 143 with one line and no traceback, and leaves
nothing behind; what a kill -9 leaves, the next run cleans. The program is run as ``python -m cubli_mj``, the
entry of the installed ``cubli-mj`` too."""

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

CLI = [sys.executable, "-m", "cubli_mj"]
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


#: imports that mark moments of the start-up, in order: the command line's own, MuJoCo's bindings (whose
#: initialisation turns an interrupt into "ImportError: initialization failed"), the model builder's, the last
START_UP = ("cubli_mj.fileio", "mujoco._callbacks", "mujoco", "dm_control.mjcf", "scipy.linalg")


def console_script() -> list[str]:
    """The installed ``cubli-mj`` run by this interpreter (-X options apply), or ``python -m cubli_mj``."""
    script = Path(sys.executable).with_name("cubli-mj")
    return [str(script)] if script.is_file() else ["-m", "cubli_mj"]


@pytest.mark.parametrize("entry", [["-m", "cubli_mj"], console_script()], ids=["module", "console-script"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_start_up_is_one_line(tmp_path, entry, signum):
    """The signal is sent as each import of START_UP completes (python -X importtime reports it on stderr),
    so it lands at the same moments however loaded the machine is."""
    for n, module in enumerate(START_UP):
        out = tmp_path / f"new{n}"
        proc = subprocess.Popen([sys.executable, "-X", "importtime", *entry, *LONG, "--out", str(out)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        for line in proc.stderr:
            if line.startswith("import time:") and line.rsplit("|", 1)[-1].strip() == module:
                break
        else:
            raise AssertionError(f"{module} was never imported ({proc.wait()})")
        proc.send_signal(signum)
        _, rest = proc.communicate(timeout=60)
        said = [line for line in rest.splitlines() if not line.startswith("import time:")]
        assert proc.returncode == 128 + signum and len(said) == 1 and "Traceback" not in rest, (module, rest)
        assert said[0].startswith(f"cubli-mj: interrupted by {signal.Signals(signum).name}"), (module, said)
        assert not out.exists()


def test_a_helper_process_of_the_start_up_runs_to_its_end(tmp_path):
    """glfw probes its library in a child process while MuJoCo is imported: a signal used to cut the probe
    short, and the orphaned child printed a traceback (EOFError) after the command's line. The start-up's
    imports run with the signals held, and the child inherits them held (a Ctrl-C to the terminal's process
    group cannot stop it halfway either)."""
    for attempt in range(5):
        out = tmp_path / f"new{attempt}"
        proc = subprocess.Popen(CLI + LONG + ["--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True)
        children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
        if not children.exists():
            proc.kill()
            pytest.skip("needs Linux's /proc/PID/task/TID/children")
        t0 = time.monotonic()
        while not (child := children.read_text().split()):
            assert proc.poll() is None and time.monotonic() - t0 < 60
            time.sleep(0.001)
        try:
            status = Path(f"/proc/{child[0]}/status").read_text()
        except OSError:  # the probe was over before its status could be read
            status = None
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=60)  # the child's stderr is this pipe too
        assert proc.returncode == 143 and stderr.count("\n") == 1 and "Traceback" not in stderr, stderr
        if status is not None:
            blocked = int(next(line for line in status.splitlines() if line.startswith("SigBlk:")).split()[1], 16)
            assert blocked >> (signal.SIGINT - 1) & 1 and blocked >> (signal.SIGTERM - 1) & 1, hex(blocked)
            return
    raise AssertionError("the probe never lived long enough to be looked at")


EXEC_INTERRUPTED = """import signal, sys
from cubli_mj import cli

def simulate(args):  # a signal handled inside code that exec or eval runs (dataclasses, namedtuple at import)
    exec("import signal\\nsignal.raise_signal(signal.SIGINT)\\nfor _ in range(100):\\n    pass\\n")

cli.COMMANDS["simulate"] = simulate
sys.exit(cli.main())
"""


def test_an_interrupt_inside_exec_still_exits_130(tmp_path):
    """CPython marks a bare KeyboardInterrupt leaving exec'd code as unhandled, caught or not, and under
    python -m then ends the process by SIGINT once it has exited (-2), whatever the exit status: the
    command's interrupt is its own subclass."""
    (tmp_path / "exec_interrupted.py").write_text(EXEC_INTERRUPTED)
    proc = subprocess.run([sys.executable, "-m", "exec_interrupted", "simulate", "cubli"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 130 and proc.stderr == "cubli-mj: interrupted by SIGINT\n", proc.stderr


SWALLOWED = """import signal, sys
from cubli_mj import cli, rerun_log

def swallowing(function):  # what a library that catches every exception does to the interrupt of a signal
    def call(*args, **kwargs):
        try:
            signal.raise_signal(signal.SIGTERM)
        except BaseException:
            pass
        return function(*args, **kwargs)
    return call

out, where = sys.argv[1:]
if where == "writing":  # the run's files, before the swap
    rerun_log.write_runs_rrd = swallowing(rerun_log.write_runs_rrd)
else:  # the summary printed, after the swap
    cli._print_summary = swallowing(cli._print_summary)
sys.argv = ["cubli-mj", "simulate", "cubli", "--duration", "0.2", "--no-plot", "--out", out]
sys.exit(cli.main())
"""


@pytest.mark.parametrize("where, line", [("writing", "nothing of this run was written"),
                                         ("printing", "the run's files were written into")])
def test_a_swallowed_interrupt_still_stops_the_command(tmp_path, where, line):
    """A library swallows the interrupt of a signal: the command still stops, before the swap of the run's
    files (nothing is written) or, after it, at its end, with 143 and its one line."""
    out = tmp_path / "R"
    proc = subprocess.run([sys.executable, "-c", SWALLOWED, str(out), where], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 143 and proc.stderr.count("\n") == 1 and line in proc.stderr, proc.stderr
    assert (out / "summary.json").is_file() == (where == "printing")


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


TEARDOWN = """import os, signal, sys
from cubli_mj.cli import main

class SignalAtTeardown:  # deleted in the teardown of the modules, after the exit handlers
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)

sys.argv = ["cubli-mj", "simulate", "cubli", "--duration", "0.1", "--no-rerun", "--no-plot", "--out", sys.argv[1]]
keep = SignalAtTeardown()
sys.exit(main())
"""


def test_no_signal_lands_in_the_interpreters_teardown(tmp_path):
    """Python resets the signal handlers before it tears its modules down, so that a signal there would kill
    the process (-15): the program ends with its exit status before that teardown."""
    proc = subprocess.run([sys.executable, "-c", TEARDOWN, str(tmp_path / "R")], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, (proc.returncode, proc.stderr)
    assert proc.stdout.startswith("cubli / ") and (tmp_path / "R" / "summary.json").is_file()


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
