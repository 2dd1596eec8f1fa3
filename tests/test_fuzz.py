"""Property tests (hypothesis) of the parameter loader and of the option parsers: whatever the input, the
result is a value or a ParamError (the one line the command line prints, exit 2), never another exception
(a traceback). Some 2,000 generated inputs in all, a few seconds."""

import argparse
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cubli_mj
from cubli_mj.cli import _disturbances
from cubli_mj.disturbances import parse_motor_offset, parse_push
from cubli_mj.params import ParamError, parse_override
from cubli_mj.robots import get_robot

#: no example database: nothing written into the checkout, the same generated inputs on every machine
FAST = settings(max_examples=300, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])

#: numbers as a user types them, the awkward ones included
NUMBER = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**30, 10**30).map(str),
    st.sampled_from(["nan", "inf", "-inf", "1e200", "-1e-320", "0", "-0", "1e", ".", "", " ", "0x10", "1_000",
                     "+", "--1", "1e308", "1e309", "١"]),
)
TEXT = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=["Cs"]), max_size=40)


def joined(parts, separators):
    return st.lists(parts, min_size=0, max_size=7).flatmap(
        lambda xs: st.lists(st.sampled_from(separators), min_size=len(xs), max_size=len(xs)).map(
            lambda seps: "".join(x + s for x, s in zip(xs, seps))))


def keys_of(robot: str) -> list[str]:
    """Every section.key of the robot's shipped parameter file."""
    params = get_robot(robot).load_params()
    return [f"{section}.{key}" for section, values in params.as_dict().items() if isinstance(values, dict)
            for key in values]


def only_param_errors(call, *args, **kwargs):
    try:
        return call(*args, **kwargs)
    except ParamError as exc:
        message = str(exc)
        assert message and "Traceback" not in message
        return None


@FAST
@given(TEXT)
def test_parse_override_of_any_text(text):
    only_param_errors(parse_override, text)


@pytest.mark.parametrize("robot", ["cubli", "pendulum6dof", "kugle"])
@settings(FAST, max_examples=200)
@given(data=st.data())
def test_set_on_every_key_of_every_robot(robot, data):
    key = data.draw(st.sampled_from(keys_of(robot)))
    value = data.draw(st.one_of(NUMBER, TEXT, st.sampled_from(["true", "false", "[]", "[1,2,3]", "[nan]", "{}",
                                                               "'q_u'", '"x"', "[[1]]", "1979-05-27"])))
    only_param_errors(get_robot(robot).load_params, None, [f"{key}={value}"])


@pytest.mark.parametrize("robot", ["cubli", "kugle"])
@settings(FAST, max_examples=150)
@given(data=st.data())
def test_a_parameter_file_with_one_value_changed(robot, data):
    """The shipped file with one value replaced by generated TOML text (a syntax error, another type, a range)."""
    spec = get_robot(robot)
    lines = Path(spec.load_params().source.split(" + ")[0]).read_text().splitlines()  # the shipped file
    candidates = [i for i, line in enumerate(lines) if "=" in line and not line.lstrip().startswith("#")]
    i = data.draw(st.sampled_from(candidates))
    value = data.draw(st.one_of(NUMBER, TEXT, st.sampled_from(["[1, 2", '"unterminated', "true", "[]", "-1"])))
    key = lines[i].split("=", 1)[0]
    lines[i] = f"{key}= {value}"
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"{robot}.toml"
        path.write_text("\n".join(lines) + "\n")
        only_param_errors(spec.load_params, path)


VALUE = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20), st.floats(), TEXT),
                     lambda inner: st.lists(inner, max_size=4) | st.dictionaries(TEXT, inner, max_size=3),
                     max_leaves=6)


@FAST
@given(data=st.data())
def test_a_parameter_mapping_of_any_values(data):
    robot = "cubli"
    sections = get_robot(robot).load_params().as_dict()
    section = data.draw(st.sampled_from([s for s, v in sections.items() if isinstance(v, dict)] + ["nosuch"]))
    key = data.draw(st.sampled_from(list(sections.get(section, {"k": 0})) + ["nosuch"]))
    only_param_errors(get_robot(robot).load_params, {section: {key: data.draw(VALUE)}})


@pytest.fixture(scope="module")
def sims():
    return {robot: cubli_mj.make(robot) for robot in ("cubli", "kugle")}


def options(push=(), motor_offset=(), sensor_offset=None):
    return argparse.Namespace(push=list(push), motor_offset=list(motor_offset), sensor_offset=sensor_offset)


PUSH = st.one_of(TEXT, joined(NUMBER, [":", ","]))
OFFSET = st.one_of(TEXT, joined(NUMBER, [",", "@", ":"]))


@settings(FAST, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(push=PUSH, motor=OFFSET, sensor=st.one_of(st.none(), OFFSET))
def test_disturbance_options_parsed_and_applied(sims, push, motor, sensor):
    """--push, --motor-offset and --sensor-offset as the command line reads them and puts them on the Cubli
    (and the Kugle, which has no sensor offset): a Disturbances or a ParamError."""
    only_param_errors(parse_push, push)
    only_param_errors(parse_motor_offset, motor)
    d = only_param_errors(_disturbances, options([push], [motor], sensor))
    if d is not None:
        for sim in sims.values():
            only_param_errors(sim.reset, None, disturbances=d)
            assert all(math.isfinite(v) for v in sim.state[0])
