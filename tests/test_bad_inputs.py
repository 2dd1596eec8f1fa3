"""Bad inputs across every subcommand and robot (issue 13, items 4, 5, 7 and 8): each exits 2 with one line on
stderr naming what is wrong, no traceback, and leaves no output folder behind; checked before anything runs."""

import json
import os

import pytest

from cubli_mj.cli import main

ROBOTS = ["cubli", "pendulum6dof", "kugle"]
MISSING = "absent.toml"

#: (argv after ``simulate ROBOT``, a piece of the message); {tmp} is the test's folder
SIMULATE = [
    (["--out", ""], "empty path"),
    (["--controller", ""], "empty name"),
    (["--controller", "  "], "empty name"),
    (["--estimator", ""], "empty name"),
    (["--controller", "pid"], "unknown controller 'pid'"),
    (["--estimator", "kalman"], "estimator"),
    (["--set", "simulation.record_rate_hz=1e-9"], "record_rate_hz"),
    (["--set", "simulation.record_rate_hz=0.1", "--duration", "2"], "1/duration"),
    (["--tilt", "360"], "--tilt 360"),
    (["--tilt", "180"], "--tilt 180"),
    (["--tilt", "-500"], "--tilt -500"),
    (["--tilt", "inf"], "--tilt"),
    (["--tilt", "nan"], "--tilt"),
    (["--tilt", "ten"], "--tilt"),
    (["--duration", "1e9"], "--max-output"),
    (["--duration", "100000"], "--max-output"),
    (["--duration", "1e308"], "duration"),
    (["--duration", "0"], "--duration"),
    (["--duration", "-1"], "--duration"),
    (["--duration", "nan"], "--duration"),
    (["--duration", "inf"], "--duration"),
    (["--duration", "1e-9"], "shorter than one physics step"),
    (["--duration", "2", "--max-output", "1k"], "--max-output"),
    (["--max-output", "lots"], "--max-output"),
    (["--max-output", "0"], "--max-output"),
    (["--max-output", "-2G"], "--max-output"),
    (["--seed", "-1"], "--seed"),
    (["--seed", "1.5"], "--seed"),
    (["--push", "1:2"], "push"),
    (["--push", "a:b:c,d,e"], "push"),
    (["--push", "0:1:1,2"], "push"),
    (["--push", "0:-1:1,1,1"], "push"),
    (["--push", "nan:1:0,0,0"], "push"),
    (["--motor-offset", "1,2"], "motor"),
    (["--motor-offset", "1,2,3@x"], "motor"),
    (["--motor-offset", "1,2,inf"], "motor"),
    (["--sensor-offset", "1,2"], "--sensor-offset"),
    (["--sensor-offset", "1,2,3:4"], "--sensor-offset"),
    (["--set", "nokey"], "--set"),
    (["--set", "nosuch.key=1"], "nosuch"),
    (["--set", "simulation.timestep=abc"], "simulation.timestep"),
    (["--set", "simulation.timestep=-1"], "simulation.timestep"),
    (["--params", ""], "empty path"),
    (["--params", f"{{tmp}}/{MISSING}"], MISSING),
    (["--params", "{tmp}"], "is not a file"),
    (["--params", "{tmp}/new\nline.toml"], "new\\nline.toml"),
    (["--out", "{tmp}/afile"], "not a directory"),
    (["--out", "{tmp}/afile/sub"], "afile"),
    (["--out", "{tmp}/ro/sub"], "not writable"),
]

#: other subcommands: (argv, a piece of the message)
OTHERS = [
    (["build", "cubli", "-o", ""], "empty path"),
    (["build", "cubli", "-o", "{tmp}"], "-o"),
    (["build", "cubli", "--set", "x"], "--set"),
    (["build", "pendulum9dof"], "unknown robot"),
    (["build", "--all", "cubli"], "--all"),
    (["linearize", "cubli", "--set", "wheel.mass=-1"], "wheel.mass"),
    (["linearize", "kugle", "--params", f"{{tmp}}/{MISSING}"], MISSING),
    (["crosscheck", "pendulum6dof", "--params", ""], "empty path"),
    (["crosscheck", "cubli", "--set", "structure.com_offset=[0.005,0,0]"], "com_offset"),
    (["lqr", "cubli"], "has no LQR design"),
    (["bench", "cubli", "--duration", "1e9"], "--duration"),
    (["bench", "pendulum6dof", "--duration", "nan"], "--duration"),
    (["bench", "cubli", "--repeats", "0"], "--repeats"),
    (["bench", "kugle", "--controller", ""], "empty name"),
    (["bench", "cubli", "--fleet", "0"], "--fleet"),
    (["experiment", "nope"], "unknown experiment"),
    (["experiment", "bobrow-fig63", "--out", ""], "empty path"),
    (["experiment", "bobrow-fig63", "--out", "{tmp}/afile"], "not a directory"),
    (["experiment", "--list", "bobrow-fig63"], "--list"),
    (["sweep", "cubli", f"{{tmp}}/{MISSING}"], MISSING),
    (["sweep", "cubli", ""], "empty path"),
    (["view", "{tmp}/nothing"], "nothing"),
    (["view", "{tmp}/afile"], "not a rerun recording"),
    (["view", "{tmp}/new\nline"], "new\\nline"),
    (["nosuchcommand"], "invalid choice"),
]


@pytest.fixture
def place(tmp_path):
    (tmp_path / "afile").write_text("mine")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    yield tmp_path
    ro.chmod(0o700)


def check(capsys, place, argv):
    argv = [a.replace("{tmp}", str(place)) for a in argv]
    before = sorted(p.name for p in place.iterdir())
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    _, err = capsys.readouterr()
    assert code == 2, (argv, err)
    assert err.count("\n") == 1 and err.endswith("\n") and "Traceback" not in err, (argv, err)
    assert sorted(p.name for p in place.iterdir()) == before, f"{argv} left {set(place.iterdir()) - set(before)}"
    assert (place / "afile").read_text() == "mine"
    return err


#: the options whose meaning depends on the robot run on every robot; the others each on one, in turn
PER_ROBOT = ("--tilt", "--estimator", "--sensor-offset", "--controller", "--set")
CASES = [(robot, argv, needle) for i, (argv, needle) in enumerate(SIMULATE)
         for robot in (ROBOTS if argv[0] in PER_ROBOT else [ROBOTS[i % len(ROBOTS)]])]


@pytest.mark.parametrize("robot, argv, needle", CASES, ids=[f"{r} {' '.join(a)}" for r, a, _ in CASES])
def test_simulate_bad_input(robot, argv, needle, place, capsys):
    if "--sensor-offset" in argv and robot == "kugle":
        needle = "--sensor-offset"
    if "{tmp}/ro/sub" in argv and os.geteuid() == 0:
        pytest.skip("root writes into a read-only folder")
    out = [] if "--out" in argv else ["--out", "{tmp}/o"]
    err = check(capsys, place, ["simulate", robot, *argv, *out])
    assert needle in err, err


@pytest.mark.parametrize("argv, needle", OTHERS, ids=[" ".join(a) for a, _ in OTHERS])
def test_other_subcommands_bad_input(argv, needle, place, capsys):
    assert needle in check(capsys, place, argv)


def test_rerun_off_in_the_environment_is_refused_before_the_run(place, capsys, monkeypatch):
    """Issue 13 item 5: RERUN=off used to crash the rerun step after the previous summary was deleted."""
    out = place / "R"
    assert main(["simulate", "cubli", "--duration", "0.2", "--out", str(out)]) == 0
    summary = (out / "summary.json").read_text()
    capsys.readouterr()
    monkeypatch.setenv("RERUN", "off")
    err = check(capsys, place, ["simulate", "cubli", "--duration", "0.3", "--out", str(out)])
    assert "RERUN='off'" in err and "--no-rerun" in err and (out / "summary.json").read_text() == summary
    assert main(["simulate", "cubli", "--duration", "0.3", "--no-rerun", "--out", str(out)]) == 0
    assert "experiment" in check(capsys, place, ["experiment", "bobrow-fig63", "--out", str(place / "e")])


def test_a_default_folder_replaced_by_other_inputs_says_so(tmp_path, capsys, monkeypatch):
    """Issue 13 item 7: runs/<robot>-<controller> is not replaced silently by a run of other inputs."""
    monkeypatch.chdir(tmp_path)
    base = ["simulate", "cubli", "--duration", "0.2", "--no-rerun", "--no-plot"]
    assert main(base) == 0
    assert "replaced" not in capsys.readouterr().out
    assert main(base) == 0  # the same inputs: nothing to say
    assert "replaced" not in capsys.readouterr().out
    assert main(base + ["--tilt", "5", "--set", "friction.enabled=false"]) == 0
    line = [x for x in capsys.readouterr().out.splitlines() if "replaced" in x]
    assert len(line) == 1 and "requested_tilt_deg 10.0 -> 5.0" in line[0] and "friction.enabled=false" in line[0]
    summary = json.loads((tmp_path / "runs" / "cubli-nonlinear" / "summary.json").read_text())
    assert summary["requested_tilt_deg"] == 5.0


def test_an_output_error_while_writing_exits_2_naming_the_path(tmp_path, capsys, monkeypatch):
    """Issue 13 item 5: an output error exited 1 (reserved for divergence) without the path."""
    from cubli_mj import run as run_module

    def full(self, path):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(run_module.Run, "_write_npz", full)
    code = main(["simulate", "cubli", "--duration", "0.2", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "No space left on device" in err and "trajectory.npz" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name", ["a; echo hi", "it's here", "new\nline $(x)"])
def test_view_prints_commands_that_are_safe_to_paste(name, tmp_path, monkeypatch):
    """Issue 13 item 8: view's suggested commands printed paths unquoted (`; echo hi` would run)."""
    import subprocess

    from cubli_mj import view

    folder = tmp_path / name
    folder.mkdir()
    (folder / "run.rrd").write_bytes(b"")
    monkeypatch.setattr(view, "has_display", lambda: False)
    monkeypatch.setattr(view, "viewer_executable", lambda: "/opt/rerun here/rerun")
    status, message = view.view(folder)
    assert status == 0 and len(message.splitlines()) == 3  # a newline in the path does not split a command
    for line in message.splitlines()[1:]:
        command = line.split(":", 1)[1].split("  (then")[0].strip()
        # the shell splits the printed command into its words: the path comes back whole, nothing else runs
        echoed = subprocess.run(["bash", "-c", f"set -- {command}; printf '%s\\0' \"$@\""], capture_output=True,
                                text=True).stdout.split("\0")[:-1]
        assert echoed[-1] == str(folder / "run.rrd") and "hi" not in echoed
