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

The sections live by concern and are re-exported here: the key checking (:mod:`coupling.scene_keys`), the
long-wave section (:mod:`coupling.scene_swe`), the particle stages and constant inflow
(:mod:`coupling.scene_stages`), how the sections combine (:mod:`coupling.scene_rules`); the deck, whose
geometry is a ``coupling.bridge.BridgeSpan`` when that module exists (:func:`bridge_span_class`), the scene
and :func:`load_scene` are here.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from . import scene_rules
from .scene_keys import NAME, SceneError, build_section, check_fields, is_number, key, section, within
from .scene_rules import RESERVED_STAGE_NAMES
from .scene_stages import (
    ISPH_OPTIONS,
    MIN_CELLS_ALONG,
    MIN_CELLS_UP,
    PARAMS_OPTIONS,
    ConstantInflowConfig,
    ParticleStageConfig,
    WaterBlock,
)
from .scene_swe import FaultConfig, InterfaceConfig, SWEStageConfig

__all__ = [
    "ISPH_OPTIONS",
    "MIN_CELLS_ALONG",
    "MIN_CELLS_UP",
    "PARAMS_OPTIONS",
    "RESERVED_STAGE_NAMES",
    "RIGID_OPTIONS",
    "ConstantInflowConfig",
    "DeckConfig",
    "FaultConfig",
    "InterfaceConfig",
    "ParticleStageConfig",
    "SWEStageConfig",
    "SceneConfig",
    "SceneError",
    "WaterBlock",
    "bridge_span_class",
    "load_scene",
]


# ---------------------------------------------------------------------------------------------- the deck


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
        if not (isinstance(key, str) and NAME.match(key)):
            raise SceneError("geometry", f"keys must be lower-case names, got {key!r}")
        if not is_number(item) or not math.isfinite(item):
            raise SceneError(f"geometry.{key}", f"must be a finite number, got {item!r}")
    return tuple(sorted((key, float(item)) for key, item in overrides.items())) or None


RIGID_OPTIONS = ("relative_tolerance", "absolute_tolerance", "max_substeps", "differentiation")


@dataclasses.dataclass(frozen=True, kw_only=True)
class DeckConfig:
    """The bridge deck as one rigid body in the finest particle stage: centre ``x`` (and ``y`` in 3D, the
    stage's mid-width when absent) in that stage's frame (m), material, Hertz contact with the piers and
    ground (``wall_*``, Hunt–Crossley ``damping``), the body ODE's solver options, and the span's geometry."""

    x: float = key("number", unit="m")
    y: float | None = key("number", None, unit="m")
    density: float = key("number", 2450.0, low=0.0, high=20_000.0, open_low=True, unit="kg/m^3")
    young_modulus: float = key("number", 3.0e10, low=1.0e5, high=1.0e13, unit="Pa")
    poisson_ratio: float = key("number", 0.2, low=0.0, high=0.5, open_high=True)
    wall_young_modulus: float = key("number", 3.0e10, low=1.0e5, high=1.0e13, unit="Pa")
    wall_poisson_ratio: float = key("number", 0.2, low=0.0, high=0.5, open_high=True)
    damping: float = key("number", 0.0, low=0.0, high=100.0, unit="s/m")
    relative_tolerance: float = key("number", 1e-6, low=0.0, high=1.0, open_low=True, open_high=True)
    absolute_tolerance: float = key("number", 1e-9, low=0.0, high=1.0, open_low=True, open_high=True)
    max_substeps: int = key("integer", 4096, low=1)
    differentiation: str = key("choice", "reverse", choices=("reverse", "forward"))
    geometry: Any = None

    def __post_init__(self):
        check_fields(self)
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
    with within(f"particles[{index}]"):
        return build_section(ParticleStageConfig, value)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SceneConfig:
    """A whole scene: its name (names the outputs), particle dimension (2: vertical slice, 3), the finest
    stage's simulated time ``duration`` (s) and the stages it builds; combination rules in docs/scenes.md."""

    name: str = key("text")
    dim: int = key("integer", 2, low=2, high=3)
    duration: float = key("number", low=0.0, high=86_400.0, open_low=True, unit="s")
    swe: SWEStageConfig | None = section(SWEStageConfig, None)
    inflow: ConstantInflowConfig | None = section(ConstantInflowConfig, None)
    particles: tuple[ParticleStageConfig, ...] = ()
    deck: DeckConfig | None = section(DeckConfig, None)

    def __post_init__(self):
        header = ("name", "dim", "duration")
        with within("scene"):
            check_fields(self, header)
        check_fields(self, ("swe", "inflow", "deck"))
        stages = self.particles
        if isinstance(stages, Mapping):  # a single [particles] table
            stages = [stages]
        if isinstance(stages, (str, bytes)) or not isinstance(stages, Sequence):
            raise SceneError("particles", f"must be an array of tables ([[particles]]), got {stages!r}")
        stages = tuple(_stage(stage, i) for i, stage in enumerate(stages))
        object.__setattr__(self, "particles", stages)
        scene_rules.check_combination(self)
        for index, stage in enumerate(stages):
            with within(f"particles[{index}]"):
                scene_rules.check_stage(self, index, stage)
        if self.inflow is not None:
            with within("inflow"):
                scene_rules.check_inflow(self.inflow, stages[0])
        if self.swe is not None and stages:
            with within("swe.interface"):
                object.__setattr__(self, "swe", scene_rules.with_interface_bed(self.swe, stages[0]))
        object.__setattr__(self, "swe", scene_rules.with_swe_duration(self))
        if self.deck is not None:
            with within("deck"):
                object.__setattr__(self, "deck", scene_rules.placed_deck(self))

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
        return build_section(cls, values)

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
