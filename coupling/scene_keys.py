"""The key checking under the scene files (:mod:`coupling.scene_config`): typed, ranged fields of frozen
dataclasses, unknown and missing keys refused, every refusal a :class:`SceneError` naming its dotted field.

A section is a frozen dataclass whose fields carry a spec (``key("number", default, low=..., unit=...)``);
its ``__post_init__`` calls :func:`check_fields`, which checks and converts each value (ints to floats,
lists to tuples, tables to nested sections) or raises ``SceneError(field, "must lie in (0, 10] m, got -1")``.
:func:`build_section` makes a section from a table after refusing unknown and missing keys, and
:func:`within` prefixes the fields of errors raised inside it (``particles[1].`` + ``spacing``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from swe.bathymetry import SyntheticCoast

MISSING = dataclasses.MISSING
NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_SCENE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class SceneError(ValueError):
    """A scene refused: ``field`` is the dotted path of the offending key (``particles[1].spacing``)."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)


@contextlib.contextmanager
def within(path: str):
    """Re-raise SceneErrors from inside with ``path`` prefixed to their field."""
    try:
        yield
    except SceneError as error:
        field = f"{path}.{error.field}" if error.field and path else (path or error.field)
        raise SceneError(field, error.message) from None


# ---------------------------------------------------------------------------------------------- field specs


@dataclasses.dataclass(frozen=True)
class _Spec:
    kind: str  # number, integer, text, name, choice, flag, pair, point, numbers, profile, section, coast
    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False
    unit: str = ""
    choices: tuple[str, ...] = ()
    section: Any = None
    count: int = 0


def key(kind: str, default=MISSING, **spec):
    """A dataclass field checked as ``kind`` (see :class:`_Spec`) with range, unit and choices ``spec``."""
    return dataclasses.field(default=default, metadata={"spec": _Spec(kind, **spec)})


def _g(value: float) -> str:
    return f"{value:g}"


def _range_text(spec: _Spec) -> str:
    unit = f" {spec.unit}" if spec.unit else ""
    if spec.low is not None and spec.high is not None:
        left, right = "(" if spec.open_low else "[", ")" if spec.open_high else "]"
        return f"must lie in {left}{_g(spec.low)}, {_g(spec.high)}{right}{unit}"
    if spec.low is not None:
        return f"must be {'>' if spec.open_low else '>='} {_g(spec.low)}{unit}"
    if spec.high is not None:
        return f"must be {'<' if spec.open_high else '<='} {_g(spec.high)}{unit}"
    return f"must be a finite number{unit}"


def is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _in_range(value: float, spec: _Spec) -> bool:
    if spec.low is not None and (value <= spec.low if spec.open_low else value < spec.low):
        return False
    return not (spec.high is not None and (value >= spec.high if spec.open_high else value > spec.high))


def _number(name: str, value, spec: _Spec, integer: bool = False):
    if integer:
        if not isinstance(value, int) or isinstance(value, bool):
            raise SceneError(name, f"must be an integer; {_range_text(spec)}, got {value!r}")
        if not _in_range(value, spec):
            raise SceneError(name, f"{_range_text(spec)}, got {value!r}")
        return value
    if not is_number(value) or not math.isfinite(value):
        raise SceneError(name, f"must be a finite number; {_range_text(spec)}, got {value!r}")
    if not _in_range(value, spec):
        raise SceneError(name, f"{_range_text(spec)}, got {value!r}")
    return float(value)


def _numbers(name: str, value, spec: _Spec, what: str) -> tuple[float, ...]:
    if is_number(value) or isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise SceneError(name, f"must be {what}, got {value!r}")
    return tuple(_number(f"{name}[{i}]", v, spec) for i, v in enumerate(value))


def _coerce(name: str, value, spec: _Spec):
    """The value of field ``name`` checked against ``spec`` and converted (ints to floats, lists to tuples)."""
    kind = spec.kind
    if kind == "number":
        return _number(name, value, spec)
    if kind == "integer":
        return _number(name, value, spec, integer=True)
    if kind == "flag":
        if not isinstance(value, bool):
            raise SceneError(name, f"must be true or false, got {value!r}")
        return value
    if kind in ("text", "name", "choice"):
        if not isinstance(value, str):
            raise SceneError(name, f"must be a string, got {value!r}")
        if kind == "choice" and value not in spec.choices:
            raise SceneError(name, f"must be one of {', '.join(map(repr, spec.choices))}, got {value!r}")
        if kind == "name" and not NAME.match(value):
            raise SceneError(name, f"must be lower-case letters, digits and '_', starting with a letter, got {value!r}")
        if kind == "text" and not _SCENE_NAME.match(value):
            raise SceneError(name, f"must be letters, digits, '_', '.' or '-' (it names output files), got {value!r}")
        return value
    if kind == "pair":
        pair = _numbers(name, value, spec, "[low, high]")
        if len(pair) != 2 or not pair[0] < pair[1]:
            raise SceneError(name, f"must be [low, high] with low < high ({spec.unit}), got {list(value)!r}")
        return pair
    if kind == "point":
        if is_number(value):
            value = [value]
        return _numbers(name, value, spec, "a number (x) or a list of coordinates")
    if kind == "numbers":
        numbers = _numbers(name, value, spec, f"a list of {spec.count} numbers")
        if len(numbers) != spec.count:
            raise SceneError(name, f"must be a list of {spec.count} numbers ({spec.unit}), got {list(value)!r}")
        return numbers
    if kind == "profile":
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) < 1:
            raise SceneError(name, f"must be a list of [x, z] points (m), got {value!r}")
        points = []
        for i, point in enumerate(value):
            pair = _numbers(f"{name}[{i}]", point, spec, "an [x, z] point (m)")
            if len(pair) != 2:
                raise SceneError(f"{name}[{i}]", f"must be an [x, z] point (m), got {list(point)!r}")
            if points and not pair[0] > points[-1][0]:
                raise SceneError(
                    f"{name}[{i}]", f"x must increase along the profile, got {pair[0]:g} after {points[-1][0]:g}"
                )
            points.append(pair)
        return tuple(points)
    if kind == "section":
        if isinstance(value, spec.section):
            return value
        with within(name):
            return build_section(spec.section, value)
    if kind == "coast":
        return _coast(name, value)
    raise AssertionError(kind)


def check_fields(config, names: Sequence[str] | None = None) -> None:
    """Check and convert the fields ``names`` (all by default) of the dataclass ``config`` that carry a spec."""
    for field in dataclasses.fields(config):
        if names is not None and field.name not in names:
            continue
        spec = field.metadata.get("spec")
        value = getattr(config, field.name)
        if spec is None or (value is None and field.default is None):
            continue
        object.__setattr__(config, field.name, _coerce(field.name, value, spec))


def build_section(cls, mapping):
    """``cls(**mapping)`` after refusing unknown and missing keys; ``None`` values count as absent."""
    if not isinstance(mapping, Mapping):
        raise SceneError("", f"must be a table, got {mapping!r}")
    fields = dataclasses.fields(cls)
    allowed = sorted(field.name for field in fields)
    values = {key: value for key, value in mapping.items() if value is not None}
    for key in values:
        if key not in allowed:
            raise SceneError(str(key), f"unknown key; allowed: {', '.join(allowed)}")
    for field in fields:
        if field.default is MISSING and field.default_factory is MISSING and field.name not in values:
            raise SceneError(field.name, "required key missing")
    return cls(**values)


def _coast(name: str, value) -> SyntheticCoast:
    if isinstance(value, SyntheticCoast):
        return value
    if not isinstance(value, Mapping):
        raise SceneError(name, f"must be a table, got {value!r}")
    allowed = sorted(field.name for field in dataclasses.fields(SyntheticCoast))
    values = {key: item for key, item in value.items() if item is not None}
    for key, item in values.items():
        if key not in allowed:
            raise SceneError(f"{name}.{key}", f"unknown key; allowed: {', '.join(allowed)}")
        if not is_number(item):
            raise SceneError(f"{name}.{key}", f"must be a number (m), got {item!r}")
    try:
        return SyntheticCoast(**{key: float(item) for key, item in values.items()})
    except ValueError as error:
        match = re.match(r"^SyntheticCoast\.(\w+) (.*)$", str(error), re.DOTALL)
        if match is None:
            raise SceneError(name, str(error)) from None
        raise SceneError(f"{name}.{match.group(1)}", match.group(2)) from None


def section(cls, default=MISSING):
    """A field holding the nested section ``cls`` (a table in the file)."""
    return key("section", default, section=cls)

