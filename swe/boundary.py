"""Boundaries of the long-wave grid: walls, open (radiating) edges and sponge layers."""

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import jax.numpy as jnp
import numpy as np

from swe.grid import Grid, config_from_mapping

WALL = "wall"
OPEN = "open"
SPONGE = "sponge"
KINDS = (WALL, OPEN, SPONGE)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Boundaries:
    """What each edge of the grid does: ``"wall"`` (no flux), ``"open"`` (radiating) or ``"sponge"``.

    A sponge edge is an open edge behind a layer ``sponge_cells`` wide in which fluxes and elevation are
    damped at a rate rising quadratically from 0 to ``sponge_rate`` (1/s) at the edge. For a transect only
    ``west`` and ``east`` matter.
    """

    west: str = WALL
    east: str = WALL
    south: str = WALL
    north: str = WALL
    sponge_cells: int = 0
    sponge_rate: float = 0.05

    def __post_init__(self):
        for side in ("west", "east", "south", "north"):
            if getattr(self, side) not in KINDS:
                raise ValueError(f"Boundaries.{side} must be one of {KINDS}, got {getattr(self, side)!r}")
        if not isinstance(self.sponge_cells, int) or self.sponge_cells < 0:
            raise ValueError(f"Boundaries.sponge_cells must be an integer >= 0, got {self.sponge_cells!r}")
        if not math.isfinite(self.sponge_rate) or self.sponge_rate < 0:
            raise ValueError(f"Boundaries.sponge_rate must be a finite rate >= 0 (1/s), got {self.sponge_rate!r}")
        if self.sponge_cells == 0 and SPONGE in (self.west, self.east, self.south, self.north):
            raise ValueError("Boundaries.sponge_cells must be >= 1 when an edge is a sponge")

    @classmethod
    def from_dict(cls, mapping: Mapping[str, Any]) -> "Boundaries":
        """The boundaries described by ``mapping``; unknown keys are refused (ValueError)."""
        return config_from_mapping(cls, mapping)

    def check_fits(self, grid: Grid) -> None:
        """Refuse sponge layers that would leave fewer than 3 undamped cells across the grid (ValueError)."""
        axes = [("x", grid.nx, ("west", "east"))]
        if not grid.is_transect:
            axes.append(("y", grid.ny, ("south", "north")))
        for axis, cells, sides in axes:
            layers = sum(getattr(self, side) == SPONGE for side in sides)
            if layers and cells - layers * self.sponge_cells < 3:
                raise ValueError(
                    f"Boundaries.sponge_cells = {self.sponge_cells} is too wide for the grid: {layers} sponge "
                    f"layer(s) along {axis} leave {cells - layers * self.sponge_cells} of {cells} cells undamped "
                    "(need >= 3)"
                )


def _ramp(count: int, cells: int, rate: float, low: bool, high: bool, faces: bool) -> np.ndarray:
    """Damping rate (1/s) along one axis at cell centres (``faces=False``) or faces."""
    position = np.arange(count + 1.0) if faces else np.arange(count) + 0.5
    sigma = np.zeros(position.shape)
    for active, distance in ((low, position), (high, count - position)):
        if active and cells > 0:
            sigma = np.maximum(sigma, rate * np.clip((cells - distance) / cells, 0.0, 1.0) ** 2)
    return sigma


def sponge_factors(boundaries: Boundaries, grid: Grid, time_step: float) -> tuple[np.ndarray, ...]:
    """Per-step damping factors ``1 / (1 + sigma dt)`` for cells ``(ny, nx)``, x-faces and y-faces."""
    cells, rate = boundaries.sponge_cells, boundaries.sponge_rate
    west, east = boundaries.west == SPONGE, boundaries.east == SPONGE
    south, north = boundaries.south == SPONGE, boundaries.north == SPONGE
    if grid.is_transect:
        south = north = False
    sx_cells = _ramp(grid.nx, cells, rate, west, east, faces=False)
    sx_faces = _ramp(grid.nx, cells, rate, west, east, faces=True)
    sy_cells = _ramp(grid.ny, cells, rate, south, north, faces=False)
    sy_faces = _ramp(grid.ny, cells, rate, south, north, faces=True)
    sigma_cells = np.maximum(sx_cells[None, :], sy_cells[:, None])
    sigma_x_faces = np.maximum(sx_faces[None, :], sy_cells[:, None])
    sigma_y_faces = np.maximum(sx_cells[None, :], sy_faces[:, None])
    return tuple(1.0 / (1.0 + sigma * time_step) for sigma in (sigma_cells, sigma_x_faces, sigma_y_faces))


def has_sponge(boundaries: Boundaries, grid: Grid) -> bool:
    """Whether any edge that matters for ``grid`` is a sponge."""
    sides = ("west", "east") if grid.is_transect else ("west", "east", "south", "north")
    return any(getattr(boundaries, side) == SPONGE for side in sides)


def edge_velocity(kind: str, sign: float, elevation, total_depth, gravity: float, minimum_depth: float):
    """Velocity (m/s) on an outer face: zero at a wall; at an open or sponge edge the outgoing long wave
    ``u = sign * eta * sqrt(g / D)`` of the adjacent cell (zero there when it is dry); ``sign`` is -1 on the
    low (west, south) edge and +1 on the high one."""
    if kind == WALL:
        return jnp.zeros_like(elevation)
    wet = total_depth > minimum_depth
    safe = jnp.where(wet, total_depth, 1.0)
    return jnp.where(wet, sign * elevation * jnp.sqrt(gravity / safe), 0.0)
