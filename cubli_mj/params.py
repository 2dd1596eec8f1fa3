"""Typed, validated robot parameters from TOML files.

Every robot declares a *schema*: sections of named fields, each with a type, a constraint and a unit. A
parameter file must set exactly the schema's keys (unknown keys are rejected, missing ones too), and
``--set section.key=value`` overrides are checked against the same schema. Every problem is reported as a
:class:`ParamError` whose message is one line naming the file, the key and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib


class ParamError(ValueError):
    """A parameter file or override is invalid; the message is one line meant for the user."""


@dataclass(frozen=True)
class Field:
    """One parameter: its type, unit, constraint and meaning.

    ``check`` is one of ``"positive"``, ``"nonnegative"``, ``"any"`` (numbers), or, for strings, a tuple of
    allowed values. ``kind`` is ``float``, ``bool`` or ``str``. An ``optional`` key may be left out of a user's
    parameter file: it then takes the value of the robot's shipped file (options of the simulation, the sensors,
    the estimators and the controllers, so that a file saved before a key or a controller was added keeps
    loading); the robot's physical data are never optional.
    """

    kind: Any
    unit: str = ""
    check: Any = "any"
    doc: str = ""
    optional: bool = False

    def describe(self) -> str:
        if isinstance(self.check, tuple):
            return "one of " + ", ".join(repr(c) for c in self.check)
        if self.kind is bool:
            return "true or false"
        what = {"positive": "a finite number > 0", "nonnegative": "a finite number >= 0"}.get(
            self.check, "a finite number"
        )
        return what + (f" ({self.unit})" if self.unit else "")

    def coerce(self, value: Any, where: str) -> Any:
        """Return ``value`` converted to this field's type, or raise ParamError naming ``where``."""
        bad = ParamError(f"{where} = {value!r}: must be {self.describe()}")
        if self.kind is bool:
            if isinstance(value, bool):
                return value
            raise bad
        if self.kind is str:
            if isinstance(value, str) and (not isinstance(self.check, tuple) or value in self.check):
                return value
            raise bad
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        x = float(value)
        if not math.isfinite(x):
            raise bad
        if self.check == "positive" and not x > 0:
            raise bad
        if self.check == "nonnegative" and not x >= 0:
            raise bad
        return x


@dataclass(frozen=True)
class Vector3Field(Field):
    """A parameter that is three finite numbers, ``[x, y, z]`` in the file or ``--set key=[x, y, z]``."""

    def describe(self) -> str:
        return "three finite numbers [x, y, z]" + (f" ({self.unit})" if self.unit else "")

    def coerce(self, value, where: str):
        bad = ParamError(f"{where} = {value!r}: must be {self.describe()}")
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise bad
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                raise bad
            out.append(float(v))
        return tuple(out)


Schema = Mapping[str, Mapping[str, Field]]


def optional(section: Mapping[str, Field]) -> dict[str, Field]:
    """``section`` with every key optional (see :class:`Field`)."""
    return {key: dataclasses.replace(field, optional=True) for key, field in section.items()}

#: the ``[simulation]`` section every robot has: what the shared runner reads
SIMULATION_SECTION = optional({
    "timestep": Field(float, "s", "positive", "physics timestep"),
    "integrator": Field(str, check=("RK4", "implicitfast", "Euler"), doc="MuJoCo integrator"),
    "divergence_tilt_deg": Field(float, "deg", "positive", "tilt beyond which a run has fallen"),
    "record_rate_hz": Field(float, "Hz", "positive", "trajectory sample rate"),
})


class Section:
    """Read-only attribute access to one section's values (``params.wheel.mass``)."""

    def __init__(self, name: str, values: Mapping[str, Any]):
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_values", dict(values))

    def __getattr__(self, key: str) -> Any:
        try:
            return self._values[key]
        except KeyError:
            raise AttributeError(f"parameter section [{self._name}] has no key {key!r}") from None

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError("parameters are read-only; use Params.with_overrides")

    def as_dict(self) -> dict[str, Any]:
        return dict(self._values)


class Params:
    """A validated parameter set: ``params.<section>.<key>``, plus where it came from.

    ``defaulted`` lists the ``section.key`` entries the source did not set, which were taken from the robot's
    shipped parameter file (so files saved before a key existed keep loading); ``overrides`` the
    ``section.key=value`` changes applied since, in order (what a run's summary records)."""

    def __init__(self, robot: str, schema: Schema, values: Mapping[str, Mapping[str, Any]], source: str,
                 defaulted: Iterable[str] = (), overrides: Iterable[str] = ()):
        self.robot = robot
        self.schema = schema
        self.source = source
        self.defaulted = tuple(defaulted)
        self.overrides = tuple(overrides)
        self._values = {s: dict(v) for s, v in values.items()}
        self._derived: dict = {}
        for s, v in self._values.items():
            setattr(self, s, Section(s, v))

    def derived(self, key, make):
        """``make(self)``, computed once per parameter set (the set is read-only, so whatever is derived from it,
        such as a robot's plant constants, stays valid): every caller asking for ``key`` gets the same object."""
        try:
            return self._derived[key]
        except KeyError:
            value = self._derived[key] = make(self)
            return value

    def as_dict(self) -> dict[str, dict[str, Any]]:
        return {s: dict(v) for s, v in self._values.items()}

    def with_overrides(self, overrides: Mapping[str, Any], texts: Iterable[str] | None = None) -> "Params":
        """A copy with ``{"section.key": value}`` applied (values already parsed); ``texts`` are the overrides as
        the user wrote them (``--set`` strings), recorded in ``overrides`` (default: ``key=value`` of each)."""
        values = self.as_dict()
        for dotted, raw in overrides.items():
            section, key = _split_key(dotted, self.schema, where="--set")
            values[section][key] = self.schema[section][key].coerce(raw, f"--set {dotted}")
        written = tuple(texts) if texts is not None else tuple(f"{k}={_as_text(v)}" for k, v in overrides.items())
        return Params(self.robot, self.schema, values, self.source + " + overrides", self.defaulted,
                      self.overrides + written)


def _as_text(value: Any) -> str:
    """A value as ``--set`` would take it (TOML: true/false, numbers, [x, y, z], bare strings)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_as_text(v) for v in value) + "]"
    return str(value)


def _split_key(dotted: str, schema: Schema, where: str) -> tuple[str, str]:
    if dotted.count(".") != 1:
        raise ParamError(f"{where} {dotted!r}: keys are written section.key, e.g. wheel.mass")
    section, key = dotted.split(".")
    if section not in schema:
        raise ParamError(f"{where} {dotted!r}: unknown section [{section}]; allowed: {', '.join(schema)}")
    if key not in schema[section]:
        raise ParamError(
            f"{where} {dotted!r}: unknown key {key!r} in [{section}]; allowed: {', '.join(schema[section])}"
        )
    return section, key


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``section.key=value``; the value is read as a TOML value, or as a bare string."""
    if "=" not in text:
        raise ParamError(f"--set {text!r}: expected KEY=VALUE, e.g. --set wheel.mass=0.2")
    key, raw = text.split("=", 1)
    key, raw = key.strip(), raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        low = raw.lower()
        if low in ("nan", "+nan", "-nan", "inf", "+inf", "-inf"):
            value = float(low)
        else:
            value = raw
    return key, value


def load_params(robot: str, schema: Schema, path: Path, overrides: Iterable[str] = (),
                defaults: Params | None = None) -> Params:
    """Load ``path`` against ``schema`` and apply ``--set`` style ``overrides``.

    Optional keys (:class:`Field`) the file does not set are taken from ``defaults`` (the robot's shipped
    parameter file) when given, and listed in ``Params.defaulted``; without ``defaults`` every key must be
    present. Raises ParamError (one line,
    naming file and key) on a missing or unreadable file, a TOML syntax error, an unknown or missing key, or a
    value of the wrong type or out of range.
    """
    path = Path(path)
    if not path.exists():
        raise ParamError(f"{path}: parameter file not found")
    if not path.is_file():
        raise ParamError(f"{path}: is not a file (expected a TOML parameter file)")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParamError(f"{path}: not valid TOML ({str(exc).splitlines()[0]})") from None
    except OSError as exc:
        raise ParamError(f"{path}: cannot read the parameter file ({exc.strerror or exc})") from None
    return params_from_mapping(robot, schema, raw, str(path), overrides, defaults)


def params_from_mapping(robot: str, schema: Schema, raw: Mapping[str, Any], source: str,
                        overrides: Iterable[str] = (), defaults: Params | None = None,
                        partial: bool = False) -> Params:
    """Validate ``raw`` (``{section: {key: value}}``, as a TOML file reads) against ``schema``, as
    :func:`load_params` does for a file; ``source`` names it in the messages. With ``partial``, every key
    ``raw`` leaves out (not only the optional ones) is taken from ``defaults``: ``raw`` is a set of changes."""
    values: dict[str, dict[str, Any]] = {}
    defaulted: list[str] = []
    for section in raw:
        if section not in schema:
            raise ParamError(f"{source}: unknown section [{section}]; allowed: {', '.join(schema)}")
    for section, fields in schema.items():
        all_optional = defaults is not None and (partial or all(f.optional for f in fields.values()))
        got = raw.get(section, {} if all_optional else None)
        if not isinstance(got, Mapping):
            raise ParamError(f"{source}: missing section [{section}]" if got is None else
                             f"{source}: [{section}] must be a table of keys, got {got!r}")
        for key in got:
            if key not in fields:
                raise ParamError(
                    f"{source}: unknown key {key!r} in [{section}]; allowed: {', '.join(fields)}"
                )
        values[section] = {}
        for key, field in fields.items():
            if key in got:
                values[section][key] = field.coerce(got[key], f"{source}: [{section}] {key}")
            elif defaults is not None and (partial or field.optional):
                values[section][key] = getattr(getattr(defaults, section), key)
                defaulted.append(f"{section}.{key}")
            else:
                raise ParamError(f"{source}: missing key {key!r} in [{section}] ({field.doc})")
    params = Params(robot, schema, values, source, defaulted)
    overrides = list(overrides)
    parsed = dict(parse_override(o) for o in overrides)
    for key in parsed:
        _split_key(key, schema, where="--set")
    return params.with_overrides(parsed, overrides) if parsed else params


def load_robot_params(robot: str, schema: Schema, shipped: Path, source: Path | str | Mapping | None = None,
                      overrides: Iterable[str] = ()) -> Params:
    """A robot's parameters: its ``shipped`` file (which must set every key) when ``source`` is None; the file
    at ``source``, its optional keys defaulting to the shipped file's; or the mapping ``source`` (``{section:
    {key: value}}``), changes to the shipped file's values. Then the ``--set`` style ``overrides``."""
    if source is None:
        return load_params(robot, schema, shipped, overrides)
    defaults = load_params(robot, schema, shipped)
    if isinstance(source, Mapping):
        return params_from_mapping(robot, schema, source, "parameters given as a dict", overrides, defaults,
                                   partial=True)
    return load_params(robot, schema, Path(source), overrides, defaults)
