"""Parameter loading: every kind of bad input is one ParamError line that names the file and the key."""

import math
import shutil

import pytest

from cubli_mj.params import ParamError, parse_override
from cubli_mj.robots.cubli import plant
from cubli_mj.robots.cubli.plant import CubliPlant


@pytest.fixture
def toml_copy(tmp_path):
    path = tmp_path / "cubli.toml"
    shutil.copy(plant.DEFAULT_PARAMS, path)
    return path


def edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def error_of(path=None, overrides=()):
    with pytest.raises(ParamError) as info:
        plant.load(path, overrides)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_default_file_loads_with_the_thesis_numbers():
    p = plant.load()
    assert (p.structure.side_length, p.structure.mass, p.wheel.mass) == (0.15, 0.40, 0.15)  # Table 1
    assert (p.friction.coulomb, p.friction.viscous, p.friction.drag) == (2.46e-3, 1.06e-5, 1.70e-8)  # Table 2
    assert p.motor.torque_limit == 0.5
    assert math.isclose(p.motor.torque_constant * p.motor.max_current, 0.5025)  # parameters.h: K_m i_max


def test_missing_file(tmp_path):
    msg = error_of(tmp_path / "nope.toml")
    assert "nope.toml" in msg and "not found" in msg


def test_unknown_key(toml_copy):
    edit(toml_copy, "mass = 0.40 ", "mass = 0.40\nmas = 1.0 ")
    msg = error_of(toml_copy)
    assert "'mas'" in msg and "[structure]" in msg and "allowed" in msg and str(toml_copy) in msg


def test_unknown_section(toml_copy):
    toml_copy.write_text(toml_copy.read_text() + "\n[extras]\nx = 1\n")
    assert "unknown section [extras]" in error_of(toml_copy)


def test_missing_key(toml_copy):
    edit(toml_copy, "mass = 0.40 ", "")
    msg = error_of(toml_copy)
    assert "missing key 'mass'" in msg and "[structure]" in msg


def test_negative_mass(toml_copy):
    edit(toml_copy, "mass = 0.15 ", "mass = -0.15 ")
    msg = error_of(toml_copy)
    assert "[wheel] mass" in msg and "-0.15" in msg and "> 0" in msg


def test_nan_value(toml_copy):
    edit(toml_copy, "inertia_cm = 2.00e-3", "inertia_cm = nan")
    msg = error_of(toml_copy)
    assert "[structure] inertia_cm" in msg and "finite" in msg


def test_wrong_type(toml_copy):
    edit(toml_copy, 'integrator = "RK4"', "integrator = 4")
    assert "[simulation] integrator" in error_of(toml_copy)


def test_bad_choice(toml_copy):
    edit(toml_copy, 'integrator = "RK4"', 'integrator = "leapfrog"')
    msg = error_of(toml_copy)
    assert "'RK4'" in msg and "leapfrog" in msg


def test_syntax_error(toml_copy):
    toml_copy.write_text("[structure\n")
    assert "not valid TOML" in error_of(toml_copy)


def test_impossible_wheel_inertia_needs_explicit_repair(toml_copy):
    edit(toml_copy, "repair_transverse_inertia = true", "repair_transverse_inertia = false")
    msg = error_of(toml_copy)
    assert "inertia_axial" in msg and "triangle inequality" in msg and "repair_transverse_inertia" in msg


def test_physical_wheel_needs_no_repair(toml_copy):
    edit(toml_copy, "repair_transverse_inertia = true", "repair_transverse_inertia = false")
    p = plant.load(toml_copy, ["wheel.inertia_transverse=7e-5"])
    assert plant.physical_wheel_transverse(p) == 7e-5
    assert plant.structure_inertia_cm(p) == p.structure.inertia_cm


def test_repair_keeps_I_c_bar_and_moves_the_difference_out_of_the_structure():
    p = plant.load()
    assert plant.physical_wheel_transverse(p) == pytest.approx(1.25e-4 / 2)
    assert plant.structure_inertia_cm(p) == pytest.approx(2.0e-3 - 2 * (6.25e-5 - 4.0e-5))
    P = CubliPlant.from_params(p)
    # (4.87)-(4.88) with Table 1's numbers, untouched by the repair
    assert P.I_bar_xx == pytest.approx(2.0e-3 + 2 * 4.0e-5 + (0.40 + 0.30) * 0.15**2 / 2)
    assert P.I_bar_xy == pytest.approx(-(0.40 + 0.15) * 0.15**2 / 4)


def test_repair_that_would_need_negative_structure_inertia(toml_copy):
    assert "too small to absorb" in error_of(toml_copy, ["structure.inertia_cm=1e-5"])


def test_overrides_are_typed_and_validated():
    p = plant.load(None, ["wheel.mass=0.2", "friction.enabled=false", "controller.reference=q_ne"])
    assert (p.wheel.mass, p.friction.enabled, p.controller.reference) == (0.2, False, "q_ne")
    assert "--set wheel.mass" in error_of(None, ["wheel.mass=-1"])
    assert "unknown key 'mas'" in error_of(None, ["wheel.mas=1"])
    assert "unknown section" in error_of(None, ["wheels.mass=1"])
    assert "KEY=VALUE" in error_of(None, ["wheel.mass"])
    assert "finite" in error_of(None, ["wheel.mass=nan"])
    assert "section.key" in error_of(None, ["mass=1"])


def test_parse_override_reads_toml_values():
    assert parse_override("a.b=1e-3") == ("a.b", 1e-3)
    assert parse_override("a.b=true") == ("a.b", True)
    assert parse_override("a.b=q_ne") == ("a.b", "q_ne")
    assert parse_override("a.b = [1, 2]") == ("a.b", [1, 2])
