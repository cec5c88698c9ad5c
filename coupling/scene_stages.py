"""The particle sections of a scene file: ``[[particles]]`` (one stabilized-ISPH stage) with its
``initial_water``, and the constant ``[inflow]`` that can feed the first one (docs/scenes.md); read by
:mod:`coupling.scene_config`."""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

from sphjax import FREE_SURFACE_CONDITIONS

from .scene_keys import SceneError, check_fields, key, section

MIN_CELLS_ALONG = 8  # a particle stage spans at least this many spacings downstream of its face
MIN_CELLS_UP = 4  # ... and this many in height (and width)


@dataclasses.dataclass(frozen=True, kw_only=True)
class ConstantInflowConfig:
    """A steady water body feeding the first particle stage (the seed case): surface height (m above the
    particle datum) and velocity (m/s, into the domain) at the face; water past x = ``front`` (m, the
    reservoir's front in the stage's frame) keeps the inflow velocity."""

    surface: float = key("number", low=0.0, high=1000.0, open_low=True, unit="m")
    velocity: float = key("number", low=0.0, high=100.0, open_low=True, unit="m/s")
    front: float = key("number", unit="m")

    def __post_init__(self):
        check_fields(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class WaterBlock:
    """Water at rest at t = 0, filling the box ``x`` × ``z`` (× ``y`` in 3D; the whole width when absent)
    above the bed, in the stage's frame (m)."""

    x: tuple[float, float] = key("pair", unit="m")
    z: tuple[float, float] = key("pair", unit="m")
    y: tuple[float, float] | None = key("pair", None, unit="m")

    def __post_init__(self):
        check_fields(self)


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

    name: str = key("name")
    spacing: float = key("number", low=0.0, high=10.0, open_low=True, unit="m")
    length: float = key("number", low=0.0, high=20_000.0, open_low=True, unit="m")
    height: float = key("number", low=0.0, high=1000.0, open_low=True, unit="m")
    width: float | None = key("number", None, low=0.0, high=20_000.0, open_low=True, unit="m")
    face: float = key("number", 0.0, low=0.0, unit="m")
    outflow: float | None = key("number", None, low=0.0, open_low=True, unit="m")
    origin: tuple[float, ...] | None = key("point", None, unit="m")
    start: float = key("number", 0.0, low=0.0, high=86_400.0, unit="s")
    bed: tuple[tuple[float, float], ...] | None = key("profile", None, unit="m")
    initial_water: WaterBlock | None = section(WaterBlock, None)
    cfl: float = key("number", 0.2, low=0.0, high=1.0, open_low=True)
    velocity_scale: float | None = key("number", None, low=0.0, high=1000.0, open_low=True, unit="m/s")
    kernel: str = key("choice", "cubic", choices=("cubic", "wendland"))
    smoothing_ratio: float = key("number", 1.3, low=1.0, high=2.0)
    neighbor_capacity: int = key("integer", 0, low=0)
    cell_capacity: int = key("integer", 0, low=0)
    ppe_rtol: float = key("number", 1e-3, low=0.0, high=1.0, open_low=True, open_high=True)
    ppe_max_iterations: int = key("integer", 2000, low=1)
    free_surface_threshold: float = key("number", 0.75, low=0.0, high=1.0, open_low=True, open_high=True)
    free_surface: str = key("choice", "held", choices=FREE_SURFACE_CONDITIONS)
    cfl_limit: float = key("number", 0.25, low=0.0, high=1.0, open_low=True)
    density: float = key("number", 1000.0, low=0.0, high=5000.0, open_low=True, unit="kg/m^3")
    viscosity: float = key("number", 1.0e-6, low=0.0, high=1.0, unit="m^2/s")
    relaxation: float = key("number", 0.1, low=0.0, high=1.0)

    def __post_init__(self):
        check_fields(self)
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
