"""The sweep axes beyond the start (cubli_mj/sweeps.py): the plant's and the controller's parameters run by run
(absolute or in percent), pushes and motor offsets, random draws from a normal distribution; each run of such a
sweep is the single run with the same plant, controller and disturbances."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cubli_mj
from cubli_mj.cli import main
from cubli_mj.disturbances import Disturbances, MotorOffset, Push
from cubli_mj.params import ParamError
from cubli_mj.robots import get_robot
from cubli_mj.sweeps import load_spec, run_inputs


def single_final_wheels(plant=None, controller_params=None, tilt=8.0, disturbances=None, duration=1.5):
    base = cubli_mj.load_params("cubli")
    law = get_robot("cubli").make_controller("nonlinear", controller_params or base)
    run = cubli_mj.make("cubli", controller=law, params=plant or base).run(duration, tilt_deg=tilt,
                                                                           disturbances=disturbances)
    return np.array(run.summary["final_wheel_speed_rad_s"])


def final_wheels(result, row):
    return np.array([result.columns[f"final_wheel_speed_{k}_rad_s"][row] for k in (1, 2, 3)])


def test_plant_and_controller_parameters_run_by_run():
    """"plant.structure.mass" in percent changes the MuJoCo model under the nominal controller;
    "controller.structure.mass" the controller's nominal model over the nominal plant: each row is that single
    run (final wheel speeds to 1e-6, as the fleet's metrics are the summaries')."""
    result = cubli_mj.sweep("cubli", {
        "sweep": {"controller": "nonlinear", "duration_s": 1.5},
        "axes": {"tilt_deg": {"values": [8.0]},
                 "plant.structure.mass": {"values": [-10.0, 10.0], "percent": True},
                 "controller": {"structure": {"mass": {"values": [0.4, 0.5]}}}}})  # a nested table
    base = cubli_mj.load_params("cubli")
    c = result.columns
    assert c["plant.structure.mass"].tolist() == [-10.0, -10.0, 10.0, 10.0]
    rows = {}
    for row in range(4):
        plant = base.with_overrides({"structure.mass": 0.4 * (1 + c["plant.structure.mass"][row] / 100)})
        own = base.with_overrides({"structure.mass": c["controller.structure.mass"][row]})
        expected = single_final_wheels(plant, own)
        assert np.allclose(final_wheels(result, row), expected, atol=1e-6), row
        rows[row] = expected
    assert np.abs(rows[0] - rows[2]).max() > 1e-3 and np.abs(rows[0] - rows[1]).max() > 1e-3  # both axes act


def test_a_vector_parameters_component_and_normal_draws():
    spec = {"sweep": {"controller": "nonlinear", "duration_s": 1.5, "samples": 3, "seed": 4},
            "axes": {"tilt_deg": {"values": [8.0]}, "plant.structure.com_offset[1]": {"normal": [0.0, 0.002]}}}
    result = cubli_mj.sweep("cubli", spec)
    drawn = result.columns["plant.structure.com_offset[1]"]
    assert np.array_equal(drawn, run_inputs(load_spec(spec))["plant.structure.com_offset[1]"])
    assert len(set(drawn.tolist())) == 3
    base = cubli_mj.load_params("cubli")
    for row, offset in enumerate(drawn):
        plant = base.with_overrides({"structure.com_offset": [base.structure.com_offset[0], float(offset),
                                                             base.structure.com_offset[2]]})
        assert np.allclose(final_wheels(result, row), single_final_wheels(plant), atol=1e-6), row


def test_pushes_and_motor_offsets_as_axes(tmp_path):
    """push_Nm about [sweep] push's axis and motor_offset_Nm on its motors, at their times: each row is the
    single run with that disturbance; the robustness table of summary.json groups the runs by each axis."""
    spec = {"sweep": {"controller": "nonlinear", "duration_s": 1.5,
                      "push": {"t_start_s": 0.3, "duration_s": 0.05, "axis": [0.0, 2.0, 0.0]},
                      "motor_offset": {"t_start_s": 0.5, "duration_s": 0.2, "motors": [1.0, 0.0, -1.0]}},
            "axes": {"tilt_deg": {"values": [2.0]}, "push_Nm": {"values": [0.0, 0.4]},
                     "motor_offset_Nm": {"values": [0.0, 0.1]}}}
    result = cubli_mj.sweep("cubli", spec, out=tmp_path, worst=1)
    c = result.columns
    for row in range(4):
        shock = Disturbances(pushes=(Push(0.3, 0.05, torque=(0.0, c["push_Nm"][row], 0.0)),),
                             motor_offsets=(MotorOffset((c["motor_offset_Nm"][row], 0.0,
                                                         -c["motor_offset_Nm"][row]), 0.5, 0.2),))
        expected = single_final_wheels(tilt=2.0, disturbances=shock)
        assert np.allclose(final_wheels(result, row), expected, atol=1e-6), row
    assert len({round(float(x), 6) for x in c["max_tilt_deg"]}) == 4
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [r["runs"] for r in summary["robustness"]["push_Nm"]] == [2, 2]
    assert (tmp_path / "robustness.png").stat().st_size > 0


@pytest.mark.parametrize("axes, sweep, message", [
    ({"plant.structure.weight": {"values": [1.0]}}, {}, "no parameter structure.weight"),
    ({"controller.controller.reference": {"values": [1.0]}}, {}, "not a number to vary"),
    ({"plant.structure.mass[2]": {"values": [1.0]}}, {}, "no component 2"),
    ({"plant.structure.mass": {"values": [-1.0]}}, {}, "structure.mass"),
    ({"tilt_deg": {"values": [1.0], "percent": True}}, {}, "only parameter axes"),
    ({"tilt_deg": {"normal": [1.0, 0.0]}}, {"samples": 2}, "std > 0"),
    ({"tilt_deg": {"values": [1.0]}}, {"push": {"t_start_s": 1.0}}, "no push_Nm axis"),
    ({"push_Nm": {"values": [1.0]}}, {"push": {"axis": [1.0, 0.0]}}, "three numbers"),
    ({"motor_offset_Nm": {"values": [1.0]}}, {"motor_offset": {"motors": [1.0]}}, "one torque per motor"),
    ({"robot.mass": {"values": [1.0]}}, {}, "unknown axis 'robot.mass'"),
])
def test_bad_axes_are_one_line(axes, sweep, message):
    with pytest.raises(ParamError, match=message) as error:
        cubli_mj.sweep("cubli", {"sweep": {"duration_s": 0.1, **sweep}, "axes": axes})
    assert "\n" not in str(error.value)


def test_a_bad_parameter_axis_at_the_cli_is_exit_2(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('[axes]\n"plant.structure.weight" = {values = [1.0]}\n')
    assert main(["sweep", "cubli", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.toml" in err and "structure.weight" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_direction_points_the_tilt_and_heading_turns_the_start():
    """direction_deg points the tilt another way relative to the body (another side down); heading_deg turns the
    whole start about the vertical (the same side down, a heading error): each row is its single run, and the
    two differ; the Kugle, whose attitude is not a ball joint's, takes heading only."""
    from cubli_mj import quaternion as quat
    from cubli_mj.regions import turned_attitude

    result = cubli_mj.sweep("cubli", {"sweep": {"controller": "nonlinear", "duration_s": 1.0},
                                      "axes": {"tilt_deg": {"values": [10.0]}, "direction_deg": {"values": [0.0, 90.0]},
                                               "heading_deg": {"values": [0.0, 90.0]}}})
    sim = cubli_mj.make("cubli", controller="nonlinear")
    up = sim.initial_state(0.0)[0][:4]
    finals = []
    for row, (direction, heading) in enumerate(zip(result.columns["direction_deg"], result.columns["heading_deg"])):
        qpos, qvel = sim.initial_state(10.0)
        qpos[:4] = turned_attitude(qpos[:4], up, np.radians(direction))
        qpos = sim.robot.turn_about_vertical(qpos, quat.from_axis_angle((0.0, 0.0, 1.0), np.radians(heading)))
        single = sim.run(1.0, state=(qpos, qvel)).summary
        assert np.allclose(final_wheels(result, row), single["final_wheel_speed_rad_s"], atol=1e-6), row
        finals.append(final_wheels(result, row))
    assert np.abs(finals[1] - finals[2]).max() > 1.0  # 90 deg of direction is not 90 deg of heading
    with pytest.raises(ParamError, match="heading_deg"):
        cubli_mj.sweep("kugle", {"sweep": {"duration_s": 0.1}, "axes": {"direction_deg": {"values": [0.0, 90.0]}}})


def test_a_tilt_rate_tilts_the_start_at_that_rate():
    """tilt_rate_deg_s turns the body about its tilt's own axis: open loop, 10 ms later the tilt has moved by the
    rate x 10 ms (gravity adds the same small amount to both signs), in any direction of the tilt."""
    result = cubli_mj.sweep("cubli", {"sweep": {"controller": "none", "duration_s": 0.01},
                                      "axes": {"tilt_deg": {"values": [10.0]},
                                               "direction_deg": {"values": [0.0, 120.0]},
                                               "tilt_rate_deg_s": {"values": [-30.0, 30.0]}}})
    final = result.columns["final_tilt_deg"].reshape(2, 2)  # direction x rate
    assert np.allclose((final[:, 1] - final[:, 0]) / 2.0, 30.0 * 0.01, atol=2e-3)
    assert np.allclose(final[0], final[1], atol=1e-9)
    with pytest.raises(ParamError, match="ball joint"):
        cubli_mj.sweep("kugle", {"sweep": {"duration_s": 0.1}, "axes": {"tilt_rate_deg_s": {"values": [1.0]}}})
