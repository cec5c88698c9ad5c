"""Uniform grids for the long-wave stage: a 1D transect (``ny == 1``) or a 2D plane, one code path.

Cell ``(j, i)`` covers ``x0 + i dx .. x0 + (i + 1) dx`` and ``y0 + j dy .. y0 + (j + 1) dy`` (metres);
row ``j = 0`` is the southern edge. Fields at cell centres have shape ``(ny, nx)``, x-face fluxes
``(ny, nx + 1)`` and y-face fluxes ``(ny + 1, nx)``.
"""

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def config_from_mapping(cls: type, mapping: Mapping[str, Any]):
    """Build the frozen dataclass ``cls`` from a mapping, refusing keys that ``cls`` does not have.

    Raises:
        ValueError: naming the unknown key and the allowed ones.
    """
    allowed = {field.name for field in dataclasses.fields(cls)}
    for key in mapping:
        if key not in allowed:
            raise ValueError(f"unknown key {key!r} for {cls.__name__}; allowed keys: {', '.join(sorted(allowed))}")
    return cls(**mapping)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Grid:
    """A uniform grid of ``nx`` by ``ny`` cells of ``dx`` by ``dy`` metres whose south-west corner is ``(x0, y0)``.

    ``ny == 1`` is a 1D transect along x (the y direction carries no flux).
    """

    nx: int
    ny: int = 1
    dx: float
    dy: float | None = None
    x0: float = 0.0
    y0: float = 0.0

    def __post_init__(self):
        if self.dy is None:
            object.__setattr__(self, "dy", self.dx)
        for name in ("nx", "ny"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"Grid.{name} must be an integer >= 1, got {value!r}")
        if self.nx < 3:
            raise ValueError(f"Grid.nx must be >= 3 cells, got {self.nx}")
        for name in ("dx", "dy", "x0", "y0"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"Grid.{name} must be a finite number, got {value!r}")
        for name in ("dx", "dy"):
            if getattr(self, name) <= 0:
                raise ValueError(f"Grid.{name} must be > 0 m, got {getattr(self, name)!r}")

    @classmethod
    def from_dict(cls, mapping: Mapping[str, Any]) -> "Grid":
        """The grid described by ``mapping``; unknown keys are refused (ValueError)."""
        return config_from_mapping(cls, mapping)

    @property
    def is_transect(self) -> bool:
        """True for a 1D transect (one row of cells)."""
        return self.ny == 1

    @property
    def shape(self) -> tuple[int, int]:
        """Shape ``(ny, nx)`` of a cell-centred field."""
        return (self.ny, self.nx)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the grid in metres."""
        return (self.x0, self.x0 + self.nx * self.dx, self.y0, self.y0 + self.ny * self.dy)

    def x_centres(self) -> np.ndarray:
        """x of the cell centres (m), shape ``(nx,)``."""
        return self.x0 + (np.arange(self.nx) + 0.5) * self.dx

    def y_centres(self) -> np.ndarray:
        """y of the cell centres (m), shape ``(ny,)``."""
        return self.y0 + (np.arange(self.ny) + 0.5) * self.dy

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates ``(x, y)`` in metres, each of shape ``(ny, nx)``."""
        return np.meshgrid(self.x_centres(), self.y_centres(), indexing="xy")

    def contains(self, x: float, y: float) -> bool:
        """Whether the point ``(x, y)`` (m) lies inside the grid (for a transect, y is not checked)."""
        x_min, x_max, y_min, y_max = self.extent
        inside_x = x_min <= x <= x_max
        return inside_x if self.is_transect else inside_x and y_min <= y <= y_max
