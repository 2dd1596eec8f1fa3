"""MuJoCo's warnings stop a run at the first one (issue 13, item 3): its automatic reset after a huge value
would otherwise continue from the reset state with time back at 0."""

import json

import numpy as np

from cubli_mj.cli import main


def test_the_automatic_reset_ends_the_run_before_the_step_that_raised_it(tmp_path, capsys):
    code = main(["simulate", "pendulum6dof", "--duration", "1", "--push", "0.5:0.01:1e200,1e200,0", "--no-rerun",
                 "--no-plot", "--out", str(tmp_path)])
    assert code == 1
    capsys.readouterr()
    summary = json.loads((tmp_path / "summary.json").read_text())
    traj = np.load(tmp_path / "trajectory.npz")
    assert np.all(np.diff(traj["t"]) > 0)  # time never goes backwards
    assert traj["t"][-1] == summary["simulated_s"] and abs(traj["t"][-1] - 0.5) < 1e-9  # the last state before it
    assert summary["diverged"] and "QACC" in summary["divergence_reason"] and "t = 0.5000 s" in summary["divergence_reason"]
    assert summary["mujoco_warnings"] == {"mjWARN_BADQACC": 1}
    # the summary describes the run up to the push, not the reset state (which is upright, at rest)
    assert summary["final_tilt_deg"] == traj["tilt_deg"][-1] and summary["final_tilt_deg"] > 0.5
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
