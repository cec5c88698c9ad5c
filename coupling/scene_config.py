"""Scenes as TOML files, validated into typed, frozen config before anything is built.

A scene names its stages and nothing else is built: a long-wave stage (``[swe]``), one or two particle
stages (``[[particles]]``, coarse first), the water that feeds the first particle stage (``[swe]`` through
its interface, or a constant ``[inflow]``) and an optional bridge deck (``[deck]``) in the finest particle
stage. The format, every key with its unit, default and range, and the rules on how stages combine are in
``docs/scenes.md``.

    scene = load_scene("scenes/utatsu_seed_2d.toml")
    scene.stages                 # ('structure', 'deck')
    SceneConfig.from_dict(dataclasses.asdict(scene)) == scene

Every refusal is a :class:`SceneError` (a ``ValueError``) whose message starts with the dotted path of the
field, e.g. ``particles[1].spacng: unknown key; allowed: ...`` or ``particles[0].spacing: must lie in (0, 10] m,
got -1``. Loading a scene builds no arrays and compiles nothing.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import importlib.util
import itertools
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sphjax import FREE_SURFACE_CONDITIONS
from swe.bathymetry import SyntheticCoast

MISSING = dataclasses.MISSING
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_SCENE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
RESERVED_STAGE_NAMES = ("swe", "inflow", "deck")
MIN_CELLS_ALONG = 8  # a particle stage spans at least this many spacings downstream of its face
MIN_CELLS_UP = 4  # ... and this many in height (and width)


class SceneError(ValueError):
    """A scene refused: ``field`` is the dotted path of the offending key (``particles[1].spacing``)."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)


@contextlib.contextmanager
def _within(path: str):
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


def _field(kind: str, default=MISSING, **spec):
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


def _is_number(value) -> bool:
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
    if not _is_number(value) or not math.isfinite(value):
        raise SceneError(name, f"must be a finite number; {_range_text(spec)}, got {value!r}")
    if not _in_range(value, spec):
        raise SceneError(name, f"{_range_text(spec)}, got {value!r}")
    return float(value)


def _numbers(name: str, value, spec: _Spec, what: str) -> tuple[float, ...]:
    if _is_number(value) or isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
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
        if kind == "name" and not _NAME.match(value):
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
        if _is_number(value):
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
        with _within(name):
            return _build(spec.section, value)
    if kind == "coast":
        return _coast(name, value)
    raise AssertionError(kind)


def _check_fields(config, names: Sequence[str] | None = None) -> None:
    """Check and convert the fields ``names`` (all by default) of the dataclass ``config`` that carry a spec."""
    for field in dataclasses.fields(config):
        if names is not None and field.name not in names:
            continue
        spec = field.metadata.get("spec")
        value = getattr(config, field.name)
        if spec is None or (value is None and field.default is None):
            continue
        object.__setattr__(config, field.name, _coerce(field.name, value, spec))


def _build(cls, mapping):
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
        if not _is_number(item):
            raise SceneError(f"{name}.{key}", f"must be a number (m), got {item!r}")
    try:
        return SyntheticCoast(**{key: float(item) for key, item in values.items()})
    except ValueError as error:
        match = re.match(r"^SyntheticCoast\.(\w+) (.*)$", str(error), re.DOTALL)
        if match is None:
            raise SceneError(name, str(error)) from None
        raise SceneError(f"{name}.{match.group(1)}", match.group(2)) from None


def bridge_span_class():
    """``coupling.bridge.BridgeSpan`` when that module exists, else None (geometry then stays plain numbers)."""
    if importlib.util.find_spec("coupling.bridge") is None:
        return None
    return getattr(importlib.import_module("coupling.bridge"), "BridgeSpan", None)


_FIELD_MESSAGE = re.compile(r"^(\w+): (.*)$", re.DOTALL)


def _geometry(value, density: float):
    """The deck's geometry: a ``BridgeSpan`` (defaults, the ``[deck.geometry]`` overrides and the deck's density)
    when ``coupling.bridge`` exists; else the overrides as sorted ``(key, value)`` pairs, or None without any."""
    span = bridge_span_class()
    if span is not None and isinstance(value, span):
        value = dataclasses.asdict(value)
    if value is None:
        value = {}
    if isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        try:
            value = dict(value)  # the plain form, (key, value) pairs, as asdict leaves it
        except (TypeError, ValueError):
            raise SceneError("geometry", f"must be a table of numbers, got {value!r}") from None
    if not isinstance(value, Mapping):
        raise SceneError("geometry", f"must be a table, got {value!r}")
    overrides = dict(value)
    if "density" in overrides and overrides.pop("density") != density:
        raise SceneError("geometry.density", f"give the deck's density as deck.density ({density:g} kg/m^3)")
    if span is not None:
        try:
            return span.from_dict({**overrides, "density": density})
        except (TypeError, ValueError) as error:
            match = _FIELD_MESSAGE.match(str(error))
            if match is None:
                raise SceneError("geometry", str(error)) from None
            key, message = match.groups()
            if key == "density":
                raise SceneError("density", f"{message} (the span's range)") from None
            message = message.replace("unknown BridgeSpan key", "unknown key")
            raise SceneError(f"geometry.{key}", message) from None
    for key, item in overrides.items():
        if not (isinstance(key, str) and _NAME.match(key)):
            raise SceneError("geometry", f"keys must be lower-case names, got {key!r}")
        if not _is_number(item) or not math.isfinite(item):
            raise SceneError(f"geometry.{key}", f"must be a finite number, got {item!r}")
    return tuple(sorted((key, float(item)) for key, item in overrides.items())) or None


def _section(cls, default=MISSING):
    return _field("section", default, section=cls)


# ---------------------------------------------------------------------------------------------- sections


@dataclasses.dataclass(frozen=True, kw_only=True)
class FaultConfig:
    """One rectangular fault (the fields of ``swe.Fault``), in the long-wave grid's frame; build the
    pytree with ``swe.Fault(**dataclasses.asdict(fault))``."""

    x: float = _field("number", unit="m")
    y: float = _field("number", unit="m")
    depth: float = _field("number", low=0.0, high=700_000.0, open_low=True, unit="m")
    strike: float = _field("number", low=0.0, high=360.0, unit="deg")
    dip: float = _field("number", low=0.0, high=90.0, open_low=True, unit="deg")
    rake: float = _field("number", low=-180.0, high=180.0, unit="deg")
    slip: float = _field("number", low=0.0, high=100.0, unit="m")
    length: float = _field("number", low=0.0, high=2_000_000.0, open_low=True, unit="m")
    width: float = _field("number", low=0.0, high=1_000_000.0, open_low=True, unit="m")
    opening: float = _field("number", 0.0, low=0.0, high=100.0, unit="m")

    def __post_init__(self):
        _check_fields(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class InterfaceConfig:
    """Where the first particle stage starts, in the long-wave grid's frame: the face at ``(x, y)``, water
    entering along ``normal``; ``z_bed`` the particle frame's bed height at the face (particle z = z_bed + h + eta
    at the surface; filled in from the stage's bed when absent); ``start`` the long-wave time (s) that is particle
    time 0."""

    x: float = _field("number", unit="m")
    y: float = _field("number", unit="m")
    z_bed: float | None = _field("number", None, low=-1000.0, high=1000.0, unit="m")
    start: float = _field("number", low=0.0, high=86_400.0, unit="s")
    normal: str = _field("choice", "-x", choices=("-x", "+x", "-y", "+y"))

    def __post_init__(self):
        _check_fields(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SWEStageConfig:
    """The long-wave stage on the built-in synthetic coast with an Okada fault. ``extent`` is
    ``(x_min, x_max, y_min, y_max)`` (m); ``duration`` (s) is filled in by :class:`SceneConfig` when absent."""

    cell_size: float = _field("number", low=10.0, high=5000.0, unit="m")
    manning: float = _field("number", 0.025, low=0.0, high=0.2, unit="s/m^(1/3)")
    duration: float | None = _field("number", None, low=0.0, high=86_400.0, open_low=True, unit="s")
    courant: float = _field("number", 0.8, low=0.0, high=1.0, open_low=True)
    extent: tuple[float, float, float, float] = _field(
        "numbers", (0.0, 60_000.0, -15_000.0, 15_000.0), count=4, unit="m"
    )
    transect: bool = _field("flag", False)
    coast: SyntheticCoast = _field("coast", SyntheticCoast())
    fault: FaultConfig = _section(FaultConfig)
    interface: InterfaceConfig | None = _section(InterfaceConfig, None)

    def __post_init__(self):
        _check_fields(self)
        x_min, x_max, y_min, y_max = self.extent
        if (x_max - x_min) < 3 * self.cell_size or (not self.transect and (y_max - y_min) < 3 * self.cell_size):
            raise SceneError(
                "extent", f"must span at least 3 cells of {self.cell_size:g} m each way, got {list(self.extent)}"
            )
        for section, (x, y) in (("fault", (self.fault.x, self.fault.y)),) + (
            (("interface", (self.interface.x, self.interface.y)),) if self.interface else ()
        ):
            if not x_min <= x <= x_max:
                raise SceneError(f"{section}.x", f"must lie in the grid's [{x_min:g}, {x_max:g}] m, got {x:g}")
            if not self.transect and not y_min <= y <= y_max:
                raise SceneError(f"{section}.y", f"must lie in the grid's [{y_min:g}, {y_max:g}] m, got {y:g}")
        if self.interface and self.duration is not None and not self.interface.start < self.duration:
            raise SceneError(
                "interface.start",
                f"must lie before the end of the run ({self.duration:g} s), got {self.interface.start:g}",
            )


@dataclasses.dataclass(frozen=True, kw_only=True)
class ConstantInflowConfig:
    """A steady water body feeding the first particle stage (the seed case): surface height (m above the
    particle datum) and velocity (m/s, into the domain) at the face; water past x = ``front`` (m, the
    reservoir's front in the stage's frame) keeps the inflow velocity."""

    surface: float = _field("number", low=0.0, high=1000.0, open_low=True, unit="m")
    velocity: float = _field("number", low=0.0, high=100.0, open_low=True, unit="m/s")
    front: float = _field("number", unit="m")

    def __post_init__(self):
        _check_fields(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class WaterBlock:
    """Water at rest at t = 0, filling the box ``x`` × ``z`` (× ``y`` in 3D; the whole width when absent)
    above the bed, in the stage's frame (m)."""

    x: tuple[float, float] = _field("pair", unit="m")
    z: tuple[float, float] = _field("pair", unit="m")
    y: tuple[float, float] | None = _field("pair", None, unit="m")

    def __post_init__(self):
        _check_fields(self)


ISPH_OPTIONS = (
    "kernel",
    "smoothing_ratio",
    "neighbor_capacity",
    "cell_capacity",
    "ppe_rtol",
    "ppe_max_iterations",
    "free_surface_threshold",
    "free_surface",
    "cfl_limit",
)
PARAMS_OPTIONS = ("density", "viscosity", "relaxation")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ParticleStageConfig:
    """One stabilized-ISPH stage in its own frame: x along the flow from 0 to ``length``, z up from the datum
    to ``height``, and in 3D y across from 0 to ``width`` (m). Coordinates are ordered (x, z) in 2D and
    (x, y, z) in 3D; the stage is 3D exactly when ``width`` is given. ``origin`` places a fine stage's frame in
    the coarse stage's frame and ``start`` (s) is the coarse time of the fine stage's t = 0."""

    name: str = _field("name")
    spacing: float = _field("number", low=0.0, high=10.0, open_low=True, unit="m")
    length: float = _field("number", low=0.0, high=20_000.0, open_low=True, unit="m")
    height: float = _field("number", low=0.0, high=1000.0, open_low=True, unit="m")
    width: float | None = _field("number", None, low=0.0, high=20_000.0, open_low=True, unit="m")
    face: float = _field("number", 0.0, low=0.0, unit="m")
    outflow: float | None = _field("number", None, low=0.0, open_low=True, unit="m")
    origin: tuple[float, ...] | None = _field("point", None, unit="m")
    start: float = _field("number", 0.0, low=0.0, high=86_400.0, unit="s")
    bed: tuple[tuple[float, float], ...] | None = _field("profile", None, unit="m")
    initial_water: WaterBlock | None = _section(WaterBlock, None)
    cfl: float = _field("number", 0.2, low=0.0, high=1.0, open_low=True)
    velocity_scale: float | None = _field("number", None, low=0.0, high=1000.0, open_low=True, unit="m/s")
    kernel: str = _field("choice", "cubic", choices=("cubic", "wendland"))
    smoothing_ratio: float = _field("number", 1.3, low=1.0, high=2.0)
    neighbor_capacity: int = _field("integer", 0, low=0)
    cell_capacity: int = _field("integer", 0, low=0)
    ppe_rtol: float = _field("number", 1e-3, low=0.0, high=1.0, open_low=True, open_high=True)
    ppe_max_iterations: int = _field("integer", 2000, low=1)
    free_surface_threshold: float = _field("number", 0.75, low=0.0, high=1.0, open_low=True, open_high=True)
    free_surface: str = _field("choice", "held", choices=FREE_SURFACE_CONDITIONS)
    cfl_limit: float = _field("number", 0.25, low=0.0, high=1.0, open_low=True)
    density: float = _field("number", 1000.0, low=0.0, high=5000.0, open_low=True, unit="kg/m^3")
    viscosity: float = _field("number", 1.0e-6, low=0.0, high=1.0, unit="m^2/s")
    relaxation: float = _field("number", 0.1, low=0.0, high=1.0)

    def __post_init__(self):
        _check_fields(self)
        dim = self.dim
        origin = self.origin or (0.0,)
        if len(origin) == 1:
            origin = origin + (0.0,) * (dim - 1)
        if len(origin) != dim:
            raise SceneError("origin", f"must be x or {dim} coordinates {self._axes} (m), got {list(self.origin)}")
        object.__setattr__(self, "origin", origin)
        end = self.outflow if self.outflow is not None else self.length
        if self.outflow is not None and self.outflow > self.length:
            raise SceneError(
                "outflow", f"must lie in (face, length] = ({self.face:g}, {self.length:g}] m, got {self.outflow:g}"
            )
        if end - self.face < MIN_CELLS_ALONG * self.spacing:
            what = "outflow" if self.outflow is not None else "face"
            raise SceneError(
                what,
                f"leaves {end - self.face:g} m between face and outflow, under {MIN_CELLS_ALONG} spacings "
                f"({MIN_CELLS_ALONG * self.spacing:g} m)",
            )
        for name in ("height",) + (("width",) if dim == 3 else ()):
            if getattr(self, name) < MIN_CELLS_UP * self.spacing:
                raise SceneError(
                    name,
                    f"must be at least {MIN_CELLS_UP} spacings ({MIN_CELLS_UP * self.spacing:g} m), "
                    f"got {getattr(self, name):g}",
                )
        if self.cfl > self.cfl_limit:
            raise SceneError("cfl", f"must not exceed cfl_limit ({self.cfl_limit:g}), got {self.cfl:g}")
        for i, (x, z) in enumerate(self.bed or ()):
            if not 0.0 <= x <= self.length:
                raise SceneError(f"bed[{i}]", f"x must lie in [0, length] = [0, {self.length:g}] m, got {x:g}")
            if not 0.0 <= z < self.height:
                raise SceneError(f"bed[{i}]", f"z must lie in [0, height) = [0, {self.height:g}) m, got {z:g}")
        water = self.initial_water
        if water is not None:
            if dim == 2 and water.y is not None:
                raise SceneError("initial_water.y", "only in 3D (a stage with a width)")
            for axis, (lo, hi), top in (("x", water.x, self.length), ("z", water.z, self.height)) + (
                (("y", water.y, self.width),) if water.y is not None else ()
            ):
                if lo < 0.0 or hi > top:
                    raise SceneError(f"initial_water.{axis}", f"must lie in [0, {top:g}] m, got [{lo:g}, {hi:g}]")

    @property
    def dim(self) -> int:
        """2 (vertical slice) or 3: 3 exactly when the stage has a ``width``."""
        return 2 if self.width is None else 3

    @property
    def _axes(self) -> str:
        return "(x, z)" if self.dim == 2 else "(x, y, z)"

    @property
    def extent(self) -> tuple[float, ...]:
        """The upper corner of the stage's box in its frame, (length, height) or (length, width, height) (m)."""
        return (self.length, self.height) if self.width is None else (self.length, self.width, self.height)

    @property
    def end(self) -> float:
        """x (m) past which water leaves: ``outflow``, or ``length`` for a closed end."""
        return self.length if self.outflow is None else self.outflow

    def bed_height(self, x: float) -> float:
        """Bed height z (m) at ``x``: linear between the ``bed`` points, held beyond them; 0 without a bed."""
        points = self.bed or ((0.0, 0.0),)
        if x <= points[0][0]:
            return points[0][1]
        for (x0, z0), (x1, z1) in itertools.pairwise(points):
            if x <= x1:
                return z0 + (z1 - z0) * (x - x0) / (x1 - x0)
        return points[-1][1]

    def isph_options(self) -> dict[str, Any]:
        """The ``sphjax.ISPHConfig`` fields this stage sets beyond dim, spacing, domain, dt and velocity scale."""
        return {name: getattr(self, name) for name in ISPH_OPTIONS}

    def params_options(self) -> dict[str, float]:
        """Keyword arguments of ``sphjax.default_params`` (density, viscosity, relaxation)."""
        return {name: getattr(self, name) for name in PARAMS_OPTIONS}


RIGID_OPTIONS = ("relative_tolerance", "absolute_tolerance", "max_substeps", "differentiation")


@dataclasses.dataclass(frozen=True, kw_only=True)
class DeckConfig:
    """The bridge deck as one rigid body in the finest particle stage: centre ``x`` (and ``y`` in 3D, the
    stage's mid-width when absent) in that stage's frame (m), material, Hertz contact with the piers and
    ground (``wall_*``, Hunt–Crossley ``damping``), the body ODE's solver options, and the span's geometry."""

    x: float = _field("number", unit="m")
    y: float | None = _field("number", None, unit="m")
    density: float = _field("number", 2450.0, low=0.0, high=20_000.0, open_low=True, unit="kg/m^3")
    young_modulus: float = _field("number", 3.0e10, low=1.0e5, high=1.0e13, unit="Pa")
    poisson_ratio: float = _field("number", 0.2, low=0.0, high=0.5, open_high=True)
    wall_young_modulus: float = _field("number", 3.0e10, low=1.0e5, high=1.0e13, unit="Pa")
    wall_poisson_ratio: float = _field("number", 0.2, low=0.0, high=0.5, open_high=True)
    damping: float = _field("number", 0.0, low=0.0, high=100.0, unit="s/m")
    relative_tolerance: float = _field("number", 1e-6, low=0.0, high=1.0, open_low=True, open_high=True)
    absolute_tolerance: float = _field("number", 1e-9, low=0.0, high=1.0, open_low=True, open_high=True)
    max_substeps: int = _field("integer", 4096, low=1)
    differentiation: str = _field("choice", "reverse", choices=("reverse", "forward"))
    geometry: Any = None

    def __post_init__(self):
        _check_fields(self)
        object.__setattr__(self, "geometry", _geometry(self.geometry, self.density))

    def rigid_params_options(self) -> dict[str, float]:
        """Keyword arguments of ``coupling.rigid_params`` (material and contact)."""
        return {
            "density": self.density,
            "young_modulus": self.young_modulus,
            "poisson_ratio": self.poisson_ratio,
            "wall_young_modulus": self.wall_young_modulus,
            "wall_poisson_ratio": self.wall_poisson_ratio,
            "contact_damping": self.damping,
        }

    def rigid_config_options(self) -> dict[str, Any]:
        """Keyword arguments of ``coupling.RigidConfig`` beyond dimension, body count and spacing."""
        return {name: getattr(self, name) for name in RIGID_OPTIONS}

    def geometry_values(self) -> dict[str, float]:
        """The geometry as a plain dict: every BridgeSpan field, or the plain overrides (empty without any)."""
        if self.geometry is None:
            return {}
        if isinstance(self.geometry, tuple):
            return dict(self.geometry)
        return dataclasses.asdict(self.geometry)


# ---------------------------------------------------------------------------------------------- the scene


def _stage(value, index: int) -> ParticleStageConfig:
    if isinstance(value, ParticleStageConfig):
        return value
    with _within(f"particles[{index}]"):
        return _build(ParticleStageConfig, value)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SceneConfig:
    """A whole scene: its name (names the outputs), particle dimension (2: vertical slice, 3), the finest
    stage's simulated time ``duration`` (s) and the stages it builds; combination rules in docs/scenes.md."""

    name: str = _field("text")
    dim: int = _field("integer", 2, low=2, high=3)
    duration: float = _field("number", low=0.0, high=86_400.0, open_low=True, unit="s")
    swe: SWEStageConfig | None = _section(SWEStageConfig, None)
    inflow: ConstantInflowConfig | None = _section(ConstantInflowConfig, None)
    particles: tuple[ParticleStageConfig, ...] = ()
    deck: DeckConfig | None = _section(DeckConfig, None)

    def __post_init__(self):
        header = ("name", "dim", "duration")
        with _within("scene"):
            _check_fields(self, header)
        _check_fields(self, ("swe", "inflow", "deck"))
        stages = self.particles
        if isinstance(stages, Mapping):  # a single [particles] table
            stages = [stages]
        if isinstance(stages, (str, bytes)) or not isinstance(stages, Sequence):
            raise SceneError("particles", f"must be an array of tables ([[particles]]), got {stages!r}")
        stages = tuple(_stage(stage, i) for i, stage in enumerate(stages))
        object.__setattr__(self, "particles", stages)
        self._check_combination()
        for index, stage in enumerate(stages):
            with _within(f"particles[{index}]"):
                self._check_stage(index, stage)
        if self.inflow is not None:
            with _within("inflow"):
                self._check_inflow(stages[0])
        if self.swe is not None and stages:
            with _within("swe.interface"):
                self._check_interface(stages[0])
        self._check_durations()
        if self.deck is not None:
            with _within("deck"):
                self._check_deck()

    def _check_combination(self):
        if self.swe is None and not self.particles:
            raise SceneError("scene", "no stage: give [swe] and/or [[particles]]")
        if len(self.particles) > 2:
            raise SceneError("particles", f"at most two particle stages (coarse, then fine), got {len(self.particles)}")
        if self.inflow is not None and not self.particles:
            raise SceneError("inflow", "feeds a particle stage: add [[particles]]")
        if self.inflow is not None and self.swe is not None:
            raise SceneError("inflow", "the first particle stage takes its water from [swe] or from [inflow], not both")
        if self.swe is not None and self.particles and self.swe.interface is None:
            raise SceneError("swe.interface", "required: where the particle stage starts in the long-wave grid")
        if self.swe is not None and not self.particles and self.swe.interface is not None:
            raise SceneError("swe.interface", "only with [[particles]] to feed")
        if self.deck is not None and not self.particles:
            raise SceneError("deck", "needs a particle stage: the deck sits in the finest [[particles]] stage")
        names = [stage.name for stage in self.particles]
        for index, name in enumerate(names):
            if name in RESERVED_STAGE_NAMES:
                raise SceneError(
                    f"particles[{index}].name", f"{name!r} is reserved ({', '.join(RESERVED_STAGE_NAMES)})"
                )
            if name in names[:index]:
                raise SceneError(f"particles[{index}].name", f"{name!r} is already the name of particles[0]")

    def _check_stage(self, index: int, stage: ParticleStageConfig):
        if stage.dim != self.dim:
            if self.dim == 3:
                raise SceneError("width", "required in 3D: the stage's extent across the flow (m)")
            raise SceneError("width", f"only in 3D (scene.dim = 3), got {stage.width:g}")
        if index == 0:
            if any(stage.origin):
                raise SceneError("origin", "only a fine stage (particles[1]) has an origin in the coarse stage's frame")
            if stage.start != 0.0:
                raise SceneError("start", "only a fine stage (particles[1]) starts later on the coarse stage's clock")
            if self.swe is None and self.inflow is None and stage.initial_water is None:
                raise SceneError(
                    "initial_water", "required: without [swe] or [inflow] the stage's only water is this block"
                )
            return
        coarse = self.particles[0]
        if not stage.spacing < coarse.spacing:
            raise SceneError(
                "spacing", f"must be smaller than particles[0].spacing ({coarse.spacing:g} m), got {stage.spacing:g}"
            )
        lo, hi = stage.origin, tuple(o + e for o, e in zip(stage.origin, stage.extent))
        if any(a < -1e-9 for a in lo) or any(b > e + 1e-9 for b, e in zip(hi, coarse.extent)):
            box = " × ".join(f"[{a:g}, {b:g}]" for a, b in zip(lo, hi))
            domain = " × ".join(f"[0, {e:g}]" for e in coarse.extent)
            raise SceneError("origin", f"the stage's box {box} m must lie inside particles[0]'s domain {domain} m")
        x0, z0 = stage.origin[0], stage.origin[-1]
        samples = {0.0, stage.length} | {x for x, _ in stage.bed or ()}
        samples |= {x - x0 for x, _ in coarse.bed or () if 0.0 <= x - x0 <= stage.length}
        for x in sorted(samples):
            fine, below = stage.bed_height(x), coarse.bed_height(x0 + x) - z0
            if abs(fine - below) > 0.5 * coarse.spacing:
                raise SceneError(
                    "bed",
                    f"lies at z = {fine:g} m at x = {x:g} m, where particles[0]'s bed lies at {below:g} m in this "
                    f"frame; the beds must agree within half the coarse spacing ({0.5 * coarse.spacing:g} m)",
                )
        face = x0 + stage.face
        if not coarse.face <= face < coarse.end:
            raise SceneError(
                "face",
                f"at x = {face:g} m in particles[0]'s frame must lie where it has water, "
                f"in [{coarse.face:g}, {coarse.end:g}) m",
            )

    def _check_inflow(self, stage: ParticleStageConfig):
        inflow = self.inflow
        if not stage.face < inflow.front <= stage.end:
            raise SceneError(
                "front",
                f"must lie in (face, outflow] = ({stage.face:g}, {stage.end:g}] m of particles[0], "
                f"got {inflow.front:g}",
            )
        bed = stage.bed_height(stage.face)
        if not bed < inflow.surface < stage.height:
            raise SceneError(
                "surface",
                f"must lie above the bed at the face ({bed:g} m) and below the stage's height "
                f"({stage.height:g} m), got {inflow.surface:g}",
            )

    def _check_interface(self, stage: ParticleStageConfig):
        interface = self.swe.interface
        bed = stage.bed_height(stage.face)
        if interface.z_bed is None:
            interface = dataclasses.replace(interface, z_bed=bed)
            object.__setattr__(self, "swe", dataclasses.replace(self.swe, interface=interface))
        elif abs(interface.z_bed - bed) > 0.5 * stage.spacing:
            raise SceneError(
                "z_bed",
                f"must match particles[0]'s bed at its face ({bed:g} m, within half a spacing), "
                f"got {interface.z_bed:g}",
            )

    def _check_durations(self):
        particle_time = self.duration + (self.particles[1].start if len(self.particles) == 2 else 0.0)
        if self.swe is None:
            return
        if not self.particles:
            needed, what = self.duration, "scene.duration"
        else:
            needed, what = self.swe.interface.start + particle_time, "interface.start + the particle stages' time"
        if self.swe.duration is None:
            with _within("swe"):
                object.__setattr__(self, "swe", dataclasses.replace(self.swe, duration=needed))
        elif not self.particles and self.swe.duration != needed:
            raise SceneError(
                "swe.duration",
                f"is the scene's duration in a long-wave-only scene ({needed:g} s), got {self.swe.duration:g}",
            )
        elif self.swe.duration < needed - 1e-9:
            raise SceneError("swe.duration", f"must cover {what} ({needed:g} s), got {self.swe.duration:g}")

    def _check_deck(self):
        stage = self.particles[-1]
        if not stage.face < self.deck.x < stage.end:
            raise SceneError(
                "x",
                f"must lie between the face and the outflow of {stage.name!r}, ({stage.face:g}, {stage.end:g}) m, "
                f"got {self.deck.x:g}",
            )
        if self.dim == 2 and self.deck.y is not None:
            raise SceneError("y", "only in 3D")
        if self.dim == 3:
            if self.deck.y is None:
                object.__setattr__(self, "deck", dataclasses.replace(self.deck, y=0.5 * stage.width))
            elif not 0.0 < self.deck.y < stage.width:
                raise SceneError("y", f"must lie in (0, width) = (0, {stage.width:g}) m, got {self.deck.y:g}")
        if self.deck.geometry is not None and not isinstance(self.deck.geometry, tuple):
            self._check_deck_fits(stage, self.deck.geometry)

    def _check_deck_fits(self, stage: ParticleStageConfig, span):
        """The span's section (and in 3D its length) inside the finest stage, its top below the stage's lid."""
        deck = self.deck
        half = 0.5 * getattr(span, "deck_width", 0.0)
        if not (stage.face < deck.x - half and deck.x + half < stage.end):
            raise SceneError(
                "x",
                f"the deck, {2 * half:g} m wide, spans [{deck.x - half:g}, {deck.x + half:g}] m; it must lie between "
                f"the face and the outflow of {stage.name!r}, ({stage.face:g}, {stage.end:g}) m",
            )
        parts = ("deck_bottom_height", "girder_depth", "slab_thickness", "curb_height")
        if all(hasattr(span, name) for name in parts):
            top = stage.bed_height(deck.x) + sum(getattr(span, name) for name in parts)
            if not top < stage.height:
                raise SceneError(
                    "geometry",
                    f"the deck's top at z = {top:g} m (bed + deck_bottom_height + girder_depth + slab_thickness "
                    f"+ curb_height) must lie below {stage.name!r}'s height ({stage.height:g} m)",
                )
        if self.dim == 3 and hasattr(span, "span_length"):
            half_span = 0.5 * span.span_length
            if not (deck.y - half_span >= 0.0 and deck.y + half_span <= stage.width):
                raise SceneError(
                    "y",
                    f"the span, {span.span_length:g} m long, covers [{deck.y - half_span:g}, {deck.y + half_span:g}] m "
                    f"across; it must lie in {stage.name!r}'s width [0, {stage.width:g}] m",
                )

    @classmethod
    def from_dict(cls, mapping: Mapping[str, Any]) -> SceneConfig:
        """The scene described by ``mapping``: either the TOML layout (a ``scene`` table holding name, dim and
        duration beside the ``swe``, ``inflow``, ``particles`` and ``deck`` sections) or the flat layout of
        ``dataclasses.asdict(scene)``. Raises SceneError naming the field."""
        if not isinstance(mapping, Mapping):
            raise SceneError("", f"a scene must be a table, got {mapping!r}")
        values = dict(mapping)
        if "scene" in values:
            header = values.pop("scene")
            if not isinstance(header, Mapping):
                raise SceneError("scene", f"must be a table, got {header!r}")
            allowed = ("dim", "duration", "name")
            for key in header:
                if key not in allowed:
                    raise SceneError(f"scene.{key}", f"unknown key; allowed: {', '.join(allowed)}")
                if key in values:
                    raise SceneError(f"scene.{key}", "given twice (in [scene] and at the top level)")
            values.update(header)
        sections = ("deck", "inflow", "particles", "swe")
        for key in values:
            if key not in sections + ("dim", "duration", "name"):
                raise SceneError(str(key), f"unknown section; allowed: scene, {', '.join(sections)}")
        for key in ("name", "duration"):
            if values.get(key) is None:
                raise SceneError(f"scene.{key}", "required key missing")
        return _build(cls, values)

    @property
    def stages(self) -> tuple[str, ...]:
        """The stages built, in order: 'swe', the particle stages' names, 'deck'."""
        return (
            (("swe",) if self.swe is not None else ())
            + tuple(stage.name for stage in self.particles)
            + (("deck",) if self.deck is not None else ())
        )

    @property
    def source(self) -> str | None:
        """What feeds the first particle stage: 'swe', 'inflow', or None (only its initial water)."""
        if not self.particles:
            return None
        return "swe" if self.swe is not None else "inflow" if self.inflow is not None else None

    @property
    def finest(self) -> ParticleStageConfig | None:
        """The last (finest) particle stage, where the deck sits; None without particles."""
        return self.particles[-1] if self.particles else None

    def stage_duration(self, index: int) -> float:
        """Simulated time (s) particle stage ``index`` runs: the fine stage ``duration``, the coarse one also
        the fine stage's ``start``."""
        if index == len(self.particles) - 1:
            return self.duration
        return self.particles[index + 1].start + self.duration


def load_scene(source: str | Path) -> SceneConfig:
    """The scene in a TOML file (a Path, or a str ending in .toml without a line break) or in TOML text.

    Raises:
        SceneError: for invalid TOML, unknown keys, wrong types, out-of-range values and disallowed
            combinations of stages, naming the field.
        FileNotFoundError: when the file does not exist.
    """
    if isinstance(source, Path) or (
        isinstance(source, str) and "\n" not in source and source.strip().endswith(".toml")
    ):
        path = Path(source)
        text, where = path.read_text(encoding="utf-8"), str(path)
    else:
        text, where = source, "scene text"
    try:
        mapping = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SceneError("", f"{where}: invalid TOML: {error}") from None
    return SceneConfig.from_dict(mapping)
