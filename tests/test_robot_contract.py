"""The contract every robot and every shipped controller keeps (after the dm_control suite's per-task checks):
the model compiles, the layout labels fit it, a short run is deterministic and raises no MuJoCo warning, and each
controller balances from the start ``simulate`` gives it (the robot's default start, or the start its spec states
for that controller); the open-loop ``none`` falls from it, so the start is a real test."""

from __future__ import annotations

import numpy as np
import pytest

import cubli_mj
from cubli_mj.cli import main
from cubli_mj.robots import ROBOTS, get_robot

PAIRS = [(robot, controller) for robot in ROBOTS for controller in get_robot(robot).controllers]
#: the Kugle's second MuJoCo model, checked as far as its layout allows
VARIANTS = [("kugle", ("model.variant=rollers",)), ("kugle", ("model.variant=exact",)),
            ("kugle", ("model.variant=exact", "model.drivetrain=true"))]


def test_every_robot_has_a_controller_and_a_title():
    for robot in ROBOTS:
        spec = get_robot(robot)
        assert spec.controllers and spec.controllers[-1] == "none" and spec.title and spec.tilt_meaning
        assert set(spec.controller_start_tilt_deg) <= set(spec.controllers)


@pytest.mark.parametrize("robot, overrides", [(r, ()) for r in ROBOTS] + VARIANTS)
def test_model_compiles_and_labels_fit(robot, overrides):
    sim = cubli_mj.make(robot, overrides=overrides)
    m, spec = sim.model, sim.robot
    assert [m.actuator(a).name for a in range(m.nu)] == ["motor_1", "motor_2", "motor_3"]
    joints = [m.joint(j).name for j in range(m.njnt)]
    assert {"wheel_1", "wheel_2", "wheel_3"} <= set(joints) or robot == "kugle"
    layout = spec.labels(sim.params)  # the spec knows the labels of each model it builds, or that it has none
    assert layout is None or tuple(map(len, layout)) == (m.nq, m.nv, m.nu)
    assert layout is not None or (robot, tuple(overrides)) == ("kugle", ("model.variant=rollers",))


@pytest.mark.parametrize("robot, overrides, controller",
                         [(r, (), c) for r, c in PAIRS] + [(r, o, get_robot(r).controllers[0]) for r, o in VARIANTS])
def test_short_run_is_deterministic_without_warnings(robot, overrides, controller):
    runs = [cubli_mj.make(robot, controller=controller, overrides=overrides).run(0.2, seed=3) for _ in range(2)]
    for key in ("qpos", "qvel", "ctrl", "ctrl_requested"):
        assert np.array_equal(runs[0][key], runs[1][key]), key
    assert runs[0].summary["mujoco_warnings"] == {} and np.isfinite(runs[0]["qpos"]).all()
    assert len(runs[0]["t"]) == round(0.2 / runs[0].model.opt.timestep) + 1


@pytest.fixture(scope="module")
def default_runs():
    """Every robot x controller from the start `cubli-mj simulate ROBOT --controller NAME` uses, for the robot's
    default duration."""
    return {pair: cubli_mj.make(pair[0], controller=pair[1]).run() for pair in PAIRS}


@pytest.mark.parametrize("robot, controller", [p for p in PAIRS if p[1] != "none"])
def test_each_controller_balances_from_its_start(default_runs, robot, controller):
    run = default_runs[(robot, controller)]
    s = run.summary
    spec = get_robot(robot)
    # it starts away from upright (the jump-up's start, tilt 0 of its face stance, is 54.7 deg from the vertex's)
    assert s["requested_tilt_deg"] == spec.start_tilt_deg(controller) and s["initial_tilt_deg"] > 0
    assert not s["diverged"], s["divergence_reason"]
    assert s["final_tilt_deg"] < 1.0 and s["max_tilt_deg"] == pytest.approx(s["initial_tilt_deg"])


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_the_open_loop_plant_falls_from_the_default_start(default_runs, robot):
    assert default_runs[(robot, "none")].summary["diverged"]


def test_simulate_uses_the_start_a_controller_needs(tmp_path, capsys, monkeypatch):
    """`simulate kugle --controller lqr` (and velocity-lqr) start where their spec says and balance (exit 0);
    --help says what --tilt means for every robot and which starts differ."""
    for controller in ("lqr", "velocity-lqr"):
        out = tmp_path / controller
        assert main(["simulate", "kugle", "--controller", controller, "--duration", "2", "--out", str(out),
                     "--no-rerun", "--no-plot"]) == 0
    monkeypatch.setenv("COLUMNS", "10000")  # one line per option: no wrapping inside the names
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for robot in ROBOTS:
        spec = get_robot(robot)
        assert " ".join(spec.tilt_meaning.split()) in text
        for controller in spec.controllers:
            assert controller in text
    assert "velocity-lqr 3" in text and "lqr 5" in text
