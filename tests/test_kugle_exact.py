"""The Kugle's ``exact`` MuJoCo model (cubli_mj/robots/kugle/exact.py, exact_constraint.c): its mass bookkeeping,
the constraint (the C code against its Python twin, and the accelerations it leaves), energy, and what does not
depend on the ASSUMED split of the locked inertia."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from cubli_mj.robots.kugle import crosscheck, exact
from cubli_mj.robots.kugle import plant as kugle_plant
from cubli_mj.robots.kugle.analytic import KugleAnalytic


def load(*overrides):
    """The exact model's parameters, lumped wheels unless the overrides say otherwise."""
    params = kugle_plant.load(overrides=["model.variant=exact", "model.drivetrain=false", *overrides])
    return params, kugle_plant.KuglePlant.from_params(params)


@pytest.fixture(scope="module")
def lumped():
    params, plant = load()
    return params, plant, exact.compile_xml(exact.to_xml(params))


@pytest.fixture(scope="module")
def native():
    fn = exact.native_constraint()
    assert fn is not None, "the C constraint did not compile (CI has a C compiler)"
    return fn


def constrained_qacc(model, data, fn, qpos, qvel, tau) -> np.ndarray:
    data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, tau
    data.qfrc_applied[:] = 0.0
    mujoco.mj_forward(model, data)
    fn(model, data)
    mujoco.mj_forward(model, data)  # no callback installed: qfrc_applied holds the constraint force
    return data.qacc.copy()


def states(plant, n=40, seed=5, speed=1.0):
    return list(crosscheck.random_states(KugleAnalytic(plant), n, seed, speed=speed, tilt=0.35))


def locked_totals(model, data, first_body: int):
    """Mass, centre of mass and inertia about it (world axes) of the bodies from ``first_body`` on, as one body."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    bodies = range(first_body, model.nbody)
    M = sum(model.body_mass[b] for b in bodies)
    c = sum(model.body_mass[b] * data.xipos[b] for b in bodies) / M
    J = np.zeros((3, 3))
    for b in bodies:
        R = data.ximat[b].reshape(3, 3)
        r = data.xipos[b] - c
        J += R @ np.diag(model.body_inertia[b]) @ R.T + model.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    return M, c, J


@pytest.mark.parametrize("drivetrain", [False, True])
def test_body_and_wheels_locked_are_the_thesis_body(drivetrain):
    params, plant = load(f"model.drivetrain={str(drivetrain).lower()}")
    model = exact.compile_xml(exact.to_xml(params))
    data = mujoco.MjData(model)
    M, c, J = locked_totals(model, data, model.body("body").id)
    assert M == pytest.approx(plant.M_b, rel=1e-12)
    np.testing.assert_allclose(c - data.xpos[model.body("body").id], plant.p_COM, atol=1e-12)
    np.testing.assert_allclose(J, plant.J_b, atol=1e-12)
    assert model.nv == (11 if drivetrain else 8) and model.nu == 3


def test_the_c_constraint_equals_its_python_twin_and_holds(lumped, native):
    params, plant, model = lumped
    data = mujoco.MjData(model)
    for x, tau, _ in states(plant, 20):
        qpos, qvel = exact.mujoco_state(plant, x)
        a_c = constrained_qacc(model, data, native, qpos, qvel, tau)
        a_py = constrained_qacc(model, data, exact.apply_constraint, qpos, qvel, tau)
        assert np.abs(a_c - a_py).max() < 1e-11 * np.abs(a_py).max()
        G, gdot_v = exact.constraint_rows(model, data)
        assert np.abs(G @ data.qvel).max() < 1e-12  # the state is on the constraint ...
        assert np.abs(G @ a_c + gdot_v).max() < 1e-10  # ... and the accelerations keep it there


def test_gdot_v_is_the_derivative_of_the_rows_along_the_motion(lumped):
    params, plant, model = lumped
    data = mujoco.MjData(model)
    x, _, _ = states(plant, 1, seed=9)[0]
    qpos, qvel = exact.mujoco_state(plant, x)
    h = 1e-6

    def rows_at(sign):
        data.qpos[:] = qpos
        mujoco.mj_integratePos(model, data.qpos, qvel, sign * h)
        data.qvel[:] = qvel
        mujoco.mj_kinematics(model, data)
        return exact.constraint_rows(model, data)

    G_plus, _ = rows_at(1.0)
    G_minus, _ = rows_at(-1.0)
    _, gdot_v = rows_at(0.0)
    np.testing.assert_allclose((G_plus - G_minus) @ qvel / (2 * h), gdot_v, atol=1e-7)


def test_accelerations_do_not_depend_on_the_assumed_split(native):
    params, plant = load("model.drivetrain=true")
    base = exact.compile_xml(exact.to_xml(params))
    other = exact.compile_xml(exact.to_xml(params, transverse_fraction=1.3, rotor_mass=0.2))
    assert not np.allclose(base.body_inertia, other.body_inertia)
    d1, d2 = mujoco.MjData(base), mujoco.MjData(other)
    for x, tau, _ in states(plant, 20, seed=11):
        qpos, qvel = exact.mujoco_state(plant, x, rotors=True)
        a1 = constrained_qacc(base, d1, native, qpos, qvel, tau)
        a2 = constrained_qacc(other, d2, native, qpos, qvel, tau)
        assert np.abs(a1 - a2).max() < 1e-10 * np.abs(a1).max()


def test_without_wheel_inertia_it_is_the_thesis_model(native):
    """The thesis's model is exact when the wheels have no spin inertia: the difference vanishes with J_w, linearly
    (at J_w = 1e-10 kg m^2, 3e-8 of J_w = 3.19e-3, it is below 1e-8 relative; measured 8e-9)."""
    params, plant = load("wheels.inertia=1e-10", "motor.rotor_inertia=0", "motor.gear_inertia=0")
    model = exact.compile_xml(exact.to_xml(params))
    data = mujoco.MjData(model)
    analytic = KugleAnalytic(plant)
    for x, tau, _ in states(plant, 30, seed=13):
        qacc = constrained_qacc(model, data, native, *exact.mujoco_state(plant, x), tau)
        a = exact.thesis_accelerations(data.qpos, data.qvel, qacc)
        b = analytic.accelerations(x, tau)
        assert np.abs(a - b).max() < 1e-8 * np.abs(b).max()


def test_energy_is_conserved_at_zero_torque_over_10_s(lumped, native):
    """RK4 at 1 ms with the constraint at every stage: measured 1.1e-11 relative drift, constraint residual 5e-7
    rad/s at most (the Baumgarte rate 50/s holds RK4's drift there)."""
    params, plant, model = lumped
    data = mujoco.MjData(model)
    x = KugleAnalytic.state((0.1, 0.2), (0.98, 0.1, 0.05, 0.1), (0.3, -0.2), (0.4, -0.3, 1.5))
    data.qpos[:], data.qvel[:] = exact.mujoco_state(plant, x)
    E0 = exact.energy(model, data)
    worst = 0.0
    mujoco.set_mjcb_control(native.native)
    try:
        for _ in range(10):
            mujoco.mj_step(model, data, 1000)
            worst = max(worst, float(np.abs(exact.residual(model, data)).max()))
    finally:
        mujoco.set_mjcb_control(None)
    assert abs(exact.energy(model, data) - E0) < 1e-9 * abs(E0)
    assert worst < 1e-5


def test_the_file_says_what_plain_mujoco_lacks(lumped):
    """models/generated/kugle.xml (the default exact model) loads in plain MuJoCo, which cannot express the
    omniwheel constraint: the file says so at its top, and without the callback the wheels do slip."""
    from cubli_mj.resources import model_file

    params, _, _ = lumped
    assert exact.to_xml(params).startswith("<!--")
    path = model_file("generated/kugle.xml")
    text = path.read_text()
    assert text.startswith("<!--") and "slip freely" in text.split("-->")[0]
    readme = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    assert "Plain MuJoCo loads `kugle.xml` but, without that callback, lets the wheels slip freely" in readme
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.ctrl[:] = 1.0
    mujoco.mj_step(model, data, 100)  # no constraint: the motors spin the wheels, the body barely reacts
    assert np.abs(exact.residual(model, data)).max() > 1.0


def test_the_three_way_check_is_in_the_crosscheck_and_has_teeth(lumped):
    """``cubli-mj crosscheck kugle`` holds exact MuJoCo = corrected Ch. 5 = Newton-Euler at 300 moving states to
    1e-8 (measured 1.3e-13) and the energy to 1e-9 (5e-12), for both drivetrain settings, and the thesis MuJoCo
    model = the thesis's energy by d'Alembert (7e-5, the contact); the same comparison with the cross term left
    out of the analytic model misses by far more than that."""
    from cubli_mj.robots.kugle import crosscheck, crosscheck_exact
    from cubli_mj.robots.kugle.exact_analytic import KugleExactAnalytic

    results = [r for r in crosscheck.run_all(kugle_plant.load())
               if r.name.startswith(("exact MuJoCo", "corrected")) or "Lagrange-d'Alembert (the thesis" in r.name]
    assert len(results) == 11 and all(r.passed for r in results), [(r.name, r.error) for r in results]
    params, plant, model = lumped
    data = mujoco.MjData(model)
    without = KugleExactAnalytic(plant, cross_term=False)
    for x, tau in crosscheck_exact.moving_states(5, seed=3):
        a = crosscheck_exact.mujoco_accelerations(plant, model, data, exact.apply_constraint, x, tau, rotors=False)
        b = without.accelerations(x, tau)
        assert np.abs(a - b).max() > 1e-3 * np.abs(b).max()


def test_linearize_shows_the_exact_model_beside_the_thesis():
    """`cubli-mj linearize kugle`: the exact model's A and B from MuJoCo's finite differences equal the corrected
    Ch. 5's (measured 3.9e-6 and 1e-14: truncation only, there is no contact), and both differ from the thesis's
    where the cross term acts: the yaw row of B (-6.36 against -6.89 with the geared rotors)."""
    from cubli_mj import api

    report = api.linearize("kugle")
    e = report["json"]["exact_model"]
    assert e["max_abs_A_exact_mujoco_minus_analytic"] < 2e-5 and e["max_abs_B_exact_mujoco_minus_analytic"] < 1e-9
    B_exact, B_thesis = np.array(e["B"]["exact_analytic"]), np.array(e["B"]["thesis_analytic"])
    assert np.all(np.abs(B_exact[11] / B_thesis[11] - 1) > 0.05)  # yaw: the wheels' spin now carries the body's
    assert e["yaw_inertia_kg_m2"]["exact"] > 1.05 * e["yaw_inertia_kg_m2"]["thesis"]
    assert "The exact model" in report["text"]


def test_without_a_c_compiler_the_constraint_runs_in_python(monkeypatch, capsys):
    """No compiler: the same equations in Python for the single path (with a one-time notice), a clear refusal in
    a fleet, whose threads cannot call Python."""
    import cubli_mj
    from cubli_mj import ccompile, native
    from cubli_mj.fleet import Fleet
    from cubli_mj.params import ParamError

    monkeypatch.setenv("CC", "no-such-compiler-here")
    monkeypatch.setenv("CUBLI_MJ_CACHE", "/nonexistent-cache-dir")  # nothing compiled before may be reused
    native.library.cache_clear()
    ccompile.library.cache_clear()
    monkeypatch.setattr(exact, "_warned", [])
    try:
        sim = cubli_mj.make("kugle", overrides=["model.variant=exact"])
        assert sim.simulation.constraint is exact.apply_constraint
        assert "runs in Python" in capsys.readouterr().err
        assert not sim.run(0.2).summary["diverged"]
        with pytest.raises(ParamError, match="C compiler"):
            Fleet("kugle", 2, overrides=["model.variant=exact"])
    finally:
        native.library.cache_clear()
        ccompile.library.cache_clear()
