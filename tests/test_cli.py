"""The CLI's stable interface (design.md): artefacts, keys, exit statuses and one-line errors."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from cubli_mj.cli import main
from cubli_mj.robots.cubli import plant

REQUIRED_SUMMARY_KEYS = {
    "robot", "controller", "duration_s", "timestep_s", "control_rate_hz", "initial_tilt_deg", "final_tilt_deg",
    "max_tilt_deg", "settling_time_s", "max_abs_torque_Nm", "max_abs_wheel_speed_rad_s", "final_wheel_speed_rad_s",
    "diverged", "wall_time_s", "realtime_factor",
}


def run_cli(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_writes_the_three_artefacts(tmp_path, capsys):
    code, out, err = run_cli(capsys, "simulate", "cubli", "--duration", "1", "--out", str(tmp_path))
    assert code == 0, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert REQUIRED_SUMMARY_KEYS <= set(summary)
    assert summary["robot"] == "cubli" and summary["controller"] == "nonlinear" and not summary["diverged"]
    assert summary["initial_tilt_deg"] == pytest.approx(10.0)
    traj = np.load(tmp_path / "trajectory.npz")
    n = len(traj["t"])
    assert n == 1001
    assert traj["qpos"].shape == (n, 7) and traj["qvel"].shape == (n, 6) and traj["ctrl"].shape == (n, 3)
    assert traj["tilt_deg"].shape == (n,)
    assert list(traj["joint_names"]) == ["pivot", "wheel_1", "wheel_2", "wheel_3"]
    assert list(traj["actuator_names"]) == ["motor_1", "motor_2", "motor_3"]
    assert (tmp_path / "run.rrd").stat().st_size > 0
    assert not list(tmp_path.glob("*.partial"))
    assert "cubli / nonlinear" in out and "realtime" in out


def test_simulate_is_deterministic_and_leaves_other_files_alone(tmp_path, capsys):
    keep = tmp_path / "notes.txt"
    keep.write_text("mine")
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        shutil.copy(keep, tmp_path / sub / "notes.txt")
        code, _, err = run_cli(capsys, "simulate", "cubli", "--duration", "0.3", "--seed", "7", "--no-rerun",
                               "--out", str(tmp_path / sub))
        assert code == 0, err
        assert (tmp_path / sub / "notes.txt").read_text() == "mine"
        assert not (tmp_path / sub / "run.rrd").exists()
    a, b = np.load(tmp_path / "a" / "trajectory.npz"), np.load(tmp_path / "b" / "trajectory.npz")
    assert np.array_equal(a["qpos"], b["qpos"]) and np.array_equal(a["ctrl"], b["ctrl"])


def test_a_diverging_run_exits_1_with_its_files(tmp_path, capsys):
    code, out, _ = run_cli(capsys, "simulate", "cubli", "--controller", "none", "--duration", "3", "--no-rerun",
                           "--out", str(tmp_path))
    assert code == 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["diverged"] is True and "tilt" in summary["divergence_reason"]
    assert summary["simulated_s"] < 3.0
    assert (tmp_path / "trajectory.npz").exists()


@pytest.fixture
def bad_files(tmp_path):
    base = plant.DEFAULT_PARAMS.read_text()

    def variant(name, old, new):
        assert old in base
        path = tmp_path / f"{name}.toml"
        path.write_text(base.replace(old, new, 1))
        return path

    return {
        "missing file": (tmp_path / "absent.toml", "absent.toml"),
        "unknown key": (variant("unknown", "mass = 0.40 ", "mass = 0.40\ncolour = 1 "), "colour"),
        "negative mass": (variant("negative", "mass = 0.40 ", "mass = -0.40 "), "mass"),
        "impossible inertia": (variant("inertia", "repair_transverse_inertia = true",
                                       "repair_transverse_inertia = false"), "inertia_axial"),
        "nan": (variant("nan", "side_length = 0.15 ", "side_length = nan "), "side_length"),
    }


@pytest.mark.parametrize("case", ["missing file", "unknown key", "negative mass", "impossible inertia", "nan"])
def test_bad_parameter_files_exit_2_with_one_line(bad_files, case, tmp_path, capsys):
    path, key = bad_files[case]
    code, out, err = run_cli(capsys, "simulate", "cubli", "--params", str(path), "--out", str(tmp_path / "o"))
    assert code == 2
    assert err.count("\n") == 1 and key in err and str(path.name) in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "pendulum9dof"], "unknown robot 'pendulum9dof'"),
    (["simulate", "cubli", "--controller", "pid"], "unknown controller 'pid'"),
    (["simulate", "cubli", "--set", "wheel.mass=-2"], "--set wheel.mass"),
    (["simulate", "cubli", "--tilt", "nan"], "--tilt"),
    (["simulate", "cubli", "--duration", "-1"], "--duration"),
    (["simulate", "cubli", "--duration", "abc"], "--duration"),
    (["build", "cubli", "--format", "sdf"], "--format"),
])
def test_bad_arguments_exit_2_with_one_line(argv, needle, capsys, tmp_path):
    code, _, err = run_cli(capsys, *argv, *(["--out", str(tmp_path / "o")] if argv[0] == "simulate" else []))
    assert code == 2
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err


def test_console_script_exit_status_and_message(tmp_path):
    exe = shutil.which("cubli-mj") or [sys.executable, "-m", "cubli_mj.cli"]
    cmd = ([exe] if isinstance(exe, str) else exe) + ["simulate", "cubli", "--controller", "lqr"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "unknown controller 'lqr'" in proc.stderr


def test_build_prints_mjcf_and_urdf(capsys):
    code, out, _ = run_cli(capsys, "build", "cubli")
    assert code == 0 and out.startswith("<mujoco") and 'name="pivot"' in out
    code, out, _ = run_cli(capsys, "build", "cubli", "--format", "urdf")
    assert code == 0 and "<robot" in out and 'name="wheel_3"' in out


def test_linearize_json(capsys):
    code, out, _ = run_cli(capsys, "linearize", "cubli", "--json")
    assert code == 0
    report = json.loads(out)
    assert np.array(report["A"]["mujoco"]).shape == (12, 12)
    assert len(report["eigenvalues"]["mujoco"]) == 12
    assert report["thesis_5_6_to_5_11"]["omega_n0"] == pytest.approx(11.691, abs=1e-3)


def test_bad_paths_exit_2_with_one_line(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    code, _, err = run_cli(capsys, "simulate", "cubli", "--out", str(afile))
    assert code == 2 and err.count("\n") == 1 and "not a directory" in err
    assert afile.read_text() == "mine"
    code, _, err = run_cli(capsys, "simulate", "cubli", "--params", str(tmp_path))
    assert code == 2 and err.count("\n") == 1 and "is not a file" in err


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "cubli", "--seed", "-1"], "--seed"),
    (["simulate", "cubli", "--set", "environment.gravity=0"], "environment.gravity > 0"),
    (["simulate", "cubli", "--set", "simulation.timestep=0.0003"], "whole number of physics steps"),
    (["simulate", "cubli", "--set", "controller.rate_hz=2000"], "whole number of physics steps"),
    (["simulate", "cubli", "--duration", "1e-6"], "shorter than one physics step"),
    (["simulate", "cubli", "--set", "motor.torque_limit=0.8"], "exceeds what the current limit gives"),
    (["bench", "--controller", "pid"], "unknown controller 'pid'"),
    (["lqr", "cubli"], "has no LQR design"),
])
def test_more_bad_input_exits_2_with_one_line(argv, needle, capsys, tmp_path):
    code, _, err = run_cli(capsys, *argv, *(["--out", str(tmp_path / "o")] if argv[0] == "simulate" else []))
    assert code == 2 and err.count("\n") == 1 and needle in err and "Traceback" not in err


def test_build_output_must_be_a_file_and_out_must_be_creatable(tmp_path, capsys):
    code, _, err = run_cli(capsys, "build", "cubli", "-o", str(tmp_path))
    assert code == 2 and "-o" in err and not list(tmp_path.glob(".*partial"))
    afile = tmp_path / "afile"
    afile.write_text("mine")
    code, _, err = run_cli(capsys, "simulate", "cubli", "--out", str(afile / "sub"))
    assert code == 2 and "cannot create the directory" in err


def test_a_rerun_into_the_same_directory_leaves_nothing_stale(tmp_path, capsys):
    assert run_cli(capsys, "simulate", "cubli", "--duration", "0.2", "--out", str(tmp_path))[0] == 0
    assert (tmp_path / "run.rrd").exists() and (tmp_path / "plots.png").exists()
    assert run_cli(capsys, "simulate", "cubli", "--duration", "0.3", "--no-rerun", "--no-plot",
                   "--out", str(tmp_path))[0] == 0
    assert not (tmp_path / "run.rrd").exists() and not (tmp_path / "plots.png").exists()
    assert json.loads((tmp_path / "summary.json").read_text())["duration_s"] == 0.3


def test_bench_reports_a_diverging_run_in_one_line(capsys):
    code, _, err = run_cli(capsys, "bench", "--controller", "none", "--duration", "1", "--repeats", "1")
    assert code == 1 and err.count("\n") == 1 and "diverged" in err


def test_lqr_pendulum_json_and_table(capsys):
    code, out, _ = run_cli(capsys, "lqr", "pendulum6dof", "--json")
    assert code == 0
    report = json.loads(out)
    assert report["K_paper_20"][0][0] == -3.64
    assert report["K"][0][0] == pytest.approx(-3.636, abs=1e-3)
    code, out, _ = run_cli(capsys, "lqr", "pendulum6dof")
    assert code == 0 and "bound (24)" in out and "tau_x / phi_dot" in out


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "pendulum6dof", "--controller", "pid"], "unknown controller 'pid'"),
    (["simulate", "pendulum6dof", "--set", "pendulum.mass=-1"], "--set pendulum.mass"),
    (["simulate", "pendulum6dof", "--set", "pendulum.inertia_reference=pivot"], "parallel-axis"),
    (["simulate", "pendulum6dof", "--set", "geometry.wheel_height=2.0"], "wheel_height"),
    (["simulate", "pendulum6dof", "--set", "wheel.inertia_axial=nan"], "finite"),
    (["simulate", "pendulum6dof", "--set", "controller.wheel_gain_fraction=1.2"], "Routh-Hurwitz bound"),
    (["simulate", "pendulum6dof", "--tilt", "50"], "beyond simulation.divergence_tilt_deg"),
])
def test_pendulum_bad_input_exits_2_with_one_line(argv, needle, capsys, tmp_path):
    code, _, err = run_cli(capsys, *argv, "--out", str(tmp_path / "o"))
    assert code == 2 and err.count("\n") == 1 and needle in err and "Traceback" not in err


def test_pendulum_simulate_and_divergence(tmp_path, capsys):
    code, out, _ = run_cli(capsys, "simulate", "pendulum6dof", "--duration", "1", "--out", str(tmp_path / "a"))
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert code == 0 and summary["robot"] == "pendulum6dof" and summary["controller"] == "lqr-exact-wheels"
    assert summary["requested_tilt_deg"] == 5.0  # Fig. 7's start by default
    code, _, _ = run_cli(capsys, "simulate", "pendulum6dof", "--controller", "none", "--no-rerun",
                         "--out", str(tmp_path / "b"))
    assert code == 1 and json.loads((tmp_path / "b" / "summary.json").read_text())["diverged"] is True


@pytest.mark.parametrize("robot", ["cubli", "pendulum6dof"])
def test_bench_runs_from_the_robots_default_start(robot, capsys):
    code, out, _ = run_cli(capsys, "bench", robot, "--duration", "0.3", "--repeats", "1", "--json")
    report = json.loads(out)
    # the report is well formed; how the two timings compare is the benchmark's to measure, not a unit test's
    # (with the Cubli's drag now in MuJoCo, 0.3 s of one repeat on a loaded machine can time either way)
    assert code == 0 and report["robot"] == robot
    assert report["overhead_ratio"] == pytest.approx(report["controlled_s"] / report["bare_mj_step_s"])
    assert report["us_per_step"]["bare"] > 0 and report["realtime_factor"] > 0


def test_bench_fleet_alternates_its_repeats(capsys):
    """The fleet bench's report: one ratio per alternating pair, the headline ratio from the best of each kind."""
    code, out, _ = run_cli(capsys, "bench", "pendulum6dof", "--fleet", "4", "--duration", "0.05", "--repeats", "2",
                           "--json")
    report = json.loads(out)
    assert code == 0 and report["repeats"] == 2 and len(report["pair_ratios"]) == 2
    assert report["overhead_ratio"] == pytest.approx(report["controlled_s"] / report["bare_batch_s"])


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "kugle", "--controller", "pid"], "unknown controller 'pid'"),
    (["build", "kugle", "--format", "urdf"], "no URDF export"),
])
def test_kugle_bad_input_exits_2_with_one_line(argv, needle, capsys, tmp_path):
    code, _, err = run_cli(capsys, *argv, *(["--out", str(tmp_path / "o")] if argv[0] == "simulate" else []))
    assert code == 2 and err.count("\n") == 1 and needle in err


def test_kugle_crosscheck_and_linearize(capsys):
    code, out, _ = run_cli(capsys, "crosscheck", "kugle", "--json")
    assert code == 0 and json.loads(out)["passed"] is True
    code, out, _ = run_cli(capsys, "linearize", "kugle")
    assert code == 0 and "J.7" in out


def test_kugle_rollers_variant_from_the_cli_and_divergence(tmp_path, capsys):
    code, _, _ = run_cli(capsys, "simulate", "kugle", "--set", "model.variant=rollers", "--tilt", "3",
                         "--duration", "1", "--no-plot", "--out", str(tmp_path / "r"))
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert code == 0 and not summary["diverged"] and summary["integrator"] == "implicitfast"
    assert summary["max_tilt_deg"] < 5.0 and (tmp_path / "r" / "run.rrd").exists()
    traj = np.load(tmp_path / "r" / "trajectory.npz")
    assert "qpos_labels" not in traj and len(traj["joint_names"]) > 4  # the rollers' own layout
    code, _, _ = run_cli(capsys, "simulate", "kugle", "--controller", "none", "--no-rerun", "--no-plot",
                         "--out", str(tmp_path / "n"))
    assert code == 1 and json.loads((tmp_path / "n" / "summary.json").read_text())["diverged"] is True
