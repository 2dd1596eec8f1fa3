"""The public API (cubli_mj.make -> Sim -> Run, the listings, experiments with another controller or parameter
set): the README's examples run as written, a user's controller runs exactly like a shipped one, and one
parameter set gives one plant."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import cubli_mj
from cubli_mj.params import ParamError
from cubli_mj.resources import model_file
from cubli_mj.robots.cubli.plant import CubliPlant

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_python_blocks(heading: str = "## Python API") -> list[str]:
    text = README.read_text()
    section = text[text.index(heading):text.index("\n## ", text.index(heading) + 1)]
    return re.findall(r"```python\n(.*?)```", section, re.S)


def test_readme_python_examples_run(tmp_path, monkeypatch):
    """Every code block of the README's "Python API" section, in order, in one namespace (so they cannot drift
    from the code); the values they print are checked here too."""
    blocks = readme_python_blocks()
    assert len(blocks) >= 4
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), namespace)
    assert not namespace["run"].summary["diverged"] and namespace["run"].summary["final_tilt_deg"] < 0.1
    assert sorted(p.name for p in (tmp_path / "runs" / "api-demo").iterdir() if not p.name.startswith(".")) == [
        "plots.png", "run.rrd", "summary.json", "trajectory.npz"]
    assert namespace["summary"]["substituted"]["controller"] == "tilt-pd"
    assert abs(namespace["sim"].time - 1.0) < 1e-9


def test_readme_fleet_example_runs():
    (block,) = readme_python_blocks("## Fleets")
    namespace: dict = {}
    exec(compile(block, str(README), "exec"), namespace)
    recovered = namespace["result"].recovered
    assert recovered[:5].all() and not recovered[-1]  # small tilts recover, 40 deg is beyond the motors


class CountingController:
    """A user's controller that delegates to another and counts its calls."""

    def __init__(self, inner):
        self.inner, self.calls, self.resets = inner, 0, 0

    def reset(self):
        self.resets += 1
        self.inner.reset()

    def __call__(self, t, qpos, qvel):
        self.calls += 1
        return self.inner(t, qpos, qvel)


def test_a_user_controller_runs_exactly_like_a_shipped_one():
    """The shipped law wrapped in a user object, run through make(controller=object), gives the very same
    trajectory as the same law by name: the same callback, the same control rate and hold, the same limits."""
    by_name = cubli_mj.make("cubli", controller="nonlinear").run(1.0)
    params = cubli_mj.load_params("cubli")
    user = CountingController(cubli_mj.make("cubli", params=params).robot.make_controller("nonlinear", params))
    by_object = cubli_mj.make("cubli", controller=user, params=params).run(1.0)
    assert np.array_equal(by_name["qpos"], by_object["qpos"]) and np.array_equal(by_name["ctrl"], by_object["ctrl"])
    assert user.resets == 1 and user.calls == 1000  # 1 kHz over 1 s: one call per control tick, not per RK4 stage
    assert by_object.summary["controller"] == "CountingController"  # no name attribute: the class name


def test_a_user_written_controller_balances_the_cubli_behind_the_motor_limits():
    namespace: dict = {}
    exec(compile(readme_python_blocks()[1].split("\nrun = ")[0], str(README), "exec"), namespace)
    asked = []

    class Recording(namespace["TiltPD"]):
        def __call__(self, t, qpos, qvel):
            tau = super().__call__(t, qpos, qvel)
            asked.append(np.abs(tau).max())
            return tau

    run = cubli_mj.make("cubli", controller=Recording(kp=8.0, kd=0.4)).run(5.0, tilt_deg=10.0)
    assert not run.summary["diverged"] and run.summary["final_tilt_deg"] < 0.05
    # a stiffer law asks for more than the 0.5 N m the motors give; what was applied stayed within it
    assert max(asked) > 0.5 and run.summary["max_abs_torque_Nm"] <= 0.5 + 1e-12


def test_interactive_stepping_is_the_run_path():
    """reset + step(n) in a user's loop reaches the state run() records at the same time, to the bit."""
    sim = cubli_mj.make("cubli", controller="nonlinear")
    run = sim.run(0.5, tilt_deg=8.0)
    sim.reset(tilt_deg=8.0)
    for _ in range(50):
        qpos, qvel = sim.step(10)
    assert sim.time == pytest.approx(0.5)
    assert np.array_equal(qpos, run["qpos"][-1]) and np.array_equal(qvel, run["qvel"][-1])
    assert sim.state[0] is not sim.data.qpos  # a copy
    with pytest.raises(ParamError, match="whole number"):
        sim.step(0)


def test_named_access_to_a_run():
    run = cubli_mj.make("cubli").run(0.3)
    assert run["tilt_deg"][-1] == pytest.approx(run.summary["final_tilt_deg"])
    assert np.array_equal(run.qpos("theta_1"), run["qpos"][:, 4])
    assert np.array_equal(run.qvel("omega_y"), run["qvel"][:, 1])
    assert np.array_equal(run.ctrl("tau_3"), run["ctrl"][:, 2])
    with pytest.raises(KeyError, match="theta_1"):
        run.qpos("theta_9")
    with pytest.raises(KeyError, match="tilt_deg"):
        run["tilt"]
    rollers = cubli_mj.make("kugle", overrides=["model.variant=rollers"]).run(0.05)
    with pytest.raises(KeyError, match="rollers"):  # its qpos is not the thesis variant's layout
        rollers.qpos("x")


def test_run_save_writes_what_simulate_writes(tmp_path):
    run = cubli_mj.make("pendulum6dof").run(0.2)
    assert run.save(tmp_path, rerun=False) == ["trajectory.npz", "plots.png", "summary.json"]
    saved = np.load(tmp_path / "trajectory.npz")
    assert set(saved.files) == set(run.series())
    assert json.loads((tmp_path / "summary.json").read_text()) == run.summary


def test_listings():
    assert list(cubli_mj.list_robots()) == ["cubli", "pendulum6dof", "kugle", "cubli-contact"]
    assert cubli_mj.list_controllers("kugle") == ("smc", "lqr", "velocity-lqr", "none")
    assert cubli_mj.list_estimators("kugle") == ("qekf", "qekf+vekf")
    experiments = cubli_mj.list_experiments()
    assert "bobrow-fig63" in experiments and experiments["bobrow-fig63"]["robot"] == "cubli"
    with pytest.raises(ParamError, match="allowed: cubli, pendulum6dof, kugle, cubli-contact"):
        cubli_mj.make("segway")
    with pytest.raises(ParamError, match="reset"):
        cubli_mj.make("cubli", controller=lambda t, q, v: [0.0, 0.0, 0.0])


def test_one_parameter_set_gives_one_plant(monkeypatch):
    """make() and a run derive the plant constants once (the parameter set is read-only, so they are shared)."""
    calls = []
    derive = CubliPlant._derive.__func__
    monkeypatch.setattr(CubliPlant, "_derive", classmethod(lambda cls, p, f: calls.append(f) or derive(cls, p, f)))
    sim = cubli_mj.make("cubli", controller="nonlinear", params=str(model_file("cubli.toml")))
    sim.run(0.1)
    assert calls == [True]
    assert sim.plant is sim.controller.plant is CubliPlant.from_params(sim.params)


def test_parameters_as_a_dict_and_a_file_missing_optional_keys(tmp_path):
    shipped = cubli_mj.load_params("cubli")
    p = cubli_mj.load_params("cubli", {"controller": {"alpha": 0.3}, "simulation": {"record_rate_hz": 100.0}})
    assert p.controller.alpha == 0.3 and p.simulation.record_rate_hz == 100.0
    assert p.controller.zeta == shipped.controller.zeta and p.structure.mass == shipped.structure.mass
    assert "controller.zeta" in p.defaulted and "controller.alpha" not in p.defaulted
    # a file saved before the [estimator] section and the backstepping gains existed still loads
    text = model_file("cubli.toml").read_text()
    text = text[:text.index("\n[estimator]\n")] + text[text.index("\n[controller]\n"):]
    text = re.sub(r"\nbackstepping_\w+ = [^\n]*", "", text)
    old = tmp_path / "old.toml"
    old.write_text(text)
    loaded = cubli_mj.load_params("cubli", old)
    assert loaded.estimator.as_dict() == shipped.estimator.as_dict()
    assert {"estimator.l_ds", "controller.backstepping_alpha"} <= set(loaded.defaulted)
    assert cubli_mj.make("cubli", controller="backstepping", params=old).run(0.2).summary["params_defaulted"]
    # a file's physical data are never filled in (a dict is a set of changes to the shipped values)
    (tmp_path / "no_mass.toml").write_text(text.replace("mass = 0.40 ", "", 1))
    with pytest.raises(ParamError, match="missing key 'mass'"):
        cubli_mj.load_params("cubli", tmp_path / "no_mass.toml")
    assert cubli_mj.load_params("cubli", {"structure": {"mass": 0.3}}).structure.side_length == 0.15
    with pytest.raises(ParamError, match="unknown key 'mas'"):
        cubli_mj.load_params("cubli", {"structure": {"mas": 0.3}})


def test_an_experiment_with_another_parameter_set():
    """run_experiment(params=...) replaces the base parameters under the experiment's own overrides: a lighter
    structure changes the measured natural frequency of Fig. 63."""
    own = cubli_mj.run_experiment("bobrow-fig63")
    light = cubli_mj.run_experiment("bobrow-fig63", params={"structure": {"mass": 0.3}})
    assert "substituted" not in own and light["substituted"]["params"] == {"structure": {"mass": 0.3}}
    measured = [[c["measured"] for c in s["claims"]] for s in (own, light)]
    assert measured[0] != measured[1]


def test_the_public_names():
    """cubli_mj exports the API's names, none of which is also a submodule's name (a submodule, once imported,
    would shadow it: ``cubli_mj.linearize`` must stay the function)."""
    import pkgutil

    from cubli_mj import api

    assert cubli_mj.__all__ == api.__all__
    assert not set(cubli_mj.__all__) & {m.name for m in pkgutil.iter_modules(cubli_mj.__path__)}
    assert all(callable(getattr(cubli_mj, name)) for name in cubli_mj.__all__)
