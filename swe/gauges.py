"""Point gauges and the interface line: what the long-wave stage records and hands over to the particle stage."""

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from swe.grid import Grid, config_from_mapping
from swe.leapfrog import SWEConfig, SWEParams, SWEState, cell_velocity


@dataclasses.dataclass(frozen=True, kw_only=True)
class Gauges:
    """Where and how often to record.

    ``points``: point gauges ``((x, y), ...)`` (m) recording the elevation. ``line_start``, ``line_end``
    (m) and ``line_points``: the interface line, sampled at ``line_points`` equally spaced points, recording
    elevation and depth-averaged velocity. ``cadence``: record every ``cadence`` steps. Values are bilinear
    interpolations of the cell-centre fields (linear along x for a transect, where y is ignored).
    """

    points: tuple[tuple[float, float], ...] = ()
    line_start: tuple[float, float] | None = None
    line_end: tuple[float, float] | None = None
    line_points: int = 0
    cadence: int = 1

    def __post_init__(self):
        object.__setattr__(self, "points", tuple(tuple(float(c) for c in point) for point in self.points))
        for name in ("line_start", "line_end"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, tuple(float(c) for c in value))
        if not isinstance(self.cadence, int) or self.cadence < 1:
            raise ValueError(f"Gauges.cadence must be an integer >= 1 step, got {self.cadence!r}")
        if not isinstance(self.line_points, int) or self.line_points < 0:
            raise ValueError(f"Gauges.line_points must be an integer >= 0, got {self.line_points!r}")
        if self.line_points and (self.line_start is None or self.line_end is None):
            raise ValueError("Gauges.line_start and Gauges.line_end are required when line_points > 0")
        if self.line_points == 1:
            raise ValueError("Gauges.line_points must be 0 (no line) or >= 2")

    @classmethod
    def from_dict(cls, mapping: Mapping[str, Any]) -> "Gauges":
        """The gauges described by ``mapping``; unknown keys are refused (ValueError)."""
        return config_from_mapping(cls, mapping)

    def line_positions(self) -> np.ndarray:
        """Positions (m) of the interface points, shape ``(line_points, 2)``."""
        if not self.line_points:
            return np.zeros((0, 2))
        fraction = np.linspace(0.0, 1.0, self.line_points)[:, None]
        return np.asarray(self.line_start)[None, :] * (1.0 - fraction) + np.asarray(self.line_end)[None, :] * fraction

    def check_inside(self, grid: Grid) -> None:
        """Refuse gauges outside the grid (ValueError naming the gauge)."""
        for index, (x, y) in enumerate(self.points):
            if not grid.contains(x, y):
                raise ValueError(f"Gauges.points[{index}] = ({x}, {y}) m lies outside the grid {grid.extent}")
        for name in ("line_start", "line_end"):
            value = getattr(self, name)
            if self.line_points and not grid.contains(*value):
                raise ValueError(f"Gauges.{name} = {value} m lies outside the grid {grid.extent}")


class GaugeRecord(eqx.Module):
    """One sample (or a time series of them along a leading axis): ``point_elevation`` (m) at the point
    gauges; ``line_elevation`` (m), ``line_velocity_x`` and ``line_velocity_y`` (m/s) along the interface."""

    point_elevation: Float[Array, "*time points"]
    line_elevation: Float[Array, "*time line"]
    line_velocity_x: Float[Array, "*time line"]
    line_velocity_y: Float[Array, "*time line"]


def _stencil(grid: Grid, positions: np.ndarray):
    """Bilinear interpolation stencil: indices ``(j0, j1, i0, i1)`` and weights ``(wy, wx)``."""

    def axis(coordinate, origin, spacing, count):
        fractional = np.clip((coordinate - origin) / spacing - 0.5, 0.0, count - 1.0)
        low = np.minimum(np.floor(fractional).astype(int), max(count - 2, 0))
        weight = fractional - low if count > 1 else np.zeros_like(fractional)
        return low, np.minimum(low + 1, count - 1), weight

    i0, i1, wx = axis(positions[:, 0], grid.x0, grid.dx, grid.nx)
    if grid.is_transect:
        j0 = j1 = np.zeros_like(i0)
        wy = np.zeros_like(wx)
    else:
        j0, j1, wy = axis(positions[:, 1], grid.y0, grid.dy, grid.ny)
    return j0, j1, i0, i1, wy, wx


def interpolate(grid: Grid, field: Float[Array, "ny nx"], positions: np.ndarray) -> Float[Array, " points"]:
    """Bilinear interpolation of a cell-centre field at ``positions`` (m, shape ``(n, 2)``)."""
    j0, j1, i0, i1, wy, wx = _stencil(grid, np.asarray(positions, dtype=np.float64).reshape(-1, 2))
    wx, wy = jnp.asarray(wx, field.dtype), jnp.asarray(wy, field.dtype)
    south = field[j0, i0] * (1.0 - wx) + field[j0, i1] * wx
    north = field[j1, i0] * (1.0 - wx) + field[j1, i1] * wx
    return south * (1.0 - wy) + north * wy


def sample(config: SWEConfig, gauges: Gauges, state: SWEState, params: SWEParams) -> GaugeRecord:
    """The gauges' readings for ``state``."""
    grid = config.grid
    points = np.asarray(gauges.points, dtype=np.float64).reshape(-1, 2)
    line = gauges.line_positions()
    u, v = cell_velocity(config, state, params)
    return GaugeRecord(
        point_elevation=interpolate(grid, state.elevation, points),
        line_elevation=interpolate(grid, state.elevation, line),
        line_velocity_x=interpolate(grid, u, line),
        line_velocity_y=interpolate(grid, v, line),
    )


def _attributes(value) -> str:
    def default(item):
        if dataclasses.is_dataclass(item):
            return dataclasses.asdict(item)
        return str(item)

    return json.dumps(dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value, default=default)


class GaugeFile:
    """An HDF5 file of gauge series that grows chunk by chunk (schema in docs/output.md, "Long-wave stage").

    Use as a context manager: ``append(times, records)`` after each chunk, ``finish(state, params)`` at the end.
    """

    def __init__(
        self, path: str | Path, config: SWEConfig, gauges: Gauges, params: SWEParams, extra: Mapping | None = None
    ):
        import h5py

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._config = config
        self._file = h5py.File(path, "w")
        handle = self._file
        handle.attrs["schema"] = "swe-gauges/1"
        handle.attrs["config"] = _attributes(config)
        handle.attrs["gauges"] = _attributes(gauges)
        manning = np.asarray(params.manning)
        handle.attrs["manning"] = float(manning) if manning.ndim == 0 else float(manning.mean())
        for key, value in (extra or {}).items():
            handle.attrs[key] = value if isinstance(value, (int, float, str)) else json.dumps(value)
        count = len(gauges.points)
        points = np.asarray(gauges.points, dtype=np.float64).reshape(-1, 2)
        line = gauges.line_positions()
        distance = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))]) if len(line) else line[:, 0]
        datasets = {
            "time": dict(shape=(0,), maxshape=(None,), units="s"),
            "points/position": dict(data=points, units="m"),
            "points/still_water_depth": dict(
                data=np.asarray(interpolate(config.grid, params.depth, points)), units="m"
            ),
            "points/elevation": dict(shape=(0, count), maxshape=(None, count), units="m"),
            "interface/position": dict(data=line, units="m"),
            "interface/distance": dict(data=distance, units="m"),
            "interface/still_water_depth": dict(
                data=np.asarray(interpolate(config.grid, params.depth, line)), units="m"
            ),
            "interface/elevation": dict(shape=(0, len(line)), maxshape=(None, len(line)), units="m"),
            "interface/velocity_x": dict(shape=(0, len(line)), maxshape=(None, len(line)), units="m/s"),
            "interface/velocity_y": dict(shape=(0, len(line)), maxshape=(None, len(line)), units="m/s"),
        }
        for name, spec in datasets.items():
            units = spec.pop("units")
            handle.create_dataset(name, dtype="f8", **spec)
            handle[name].attrs["units"] = units

    def append(self, times: np.ndarray, records: GaugeRecord) -> None:
        """Append a chunk of samples taken at ``times`` (s)."""
        times = np.asarray(times, dtype=np.float64)
        start = self._file["time"].shape[0]
        stop = start + times.size
        targets = (
            ("time", times),
            ("points/elevation", records.point_elevation),
            ("interface/elevation", records.line_elevation),
            ("interface/velocity_x", records.line_velocity_x),
            ("interface/velocity_y", records.line_velocity_y),
        )
        for name, values in targets:
            dataset = self._file[name]
            dataset.resize(stop, axis=0)
            dataset[start:stop] = np.asarray(values, dtype=np.float64)

    def finish(self, state: SWEState, params: SWEParams) -> None:
        """Write the final and maximum elevation maps and the depth, then close the file."""
        fields = self._file.create_group("fields")
        grid = self._config.grid
        fields.attrs["x0"], fields.attrs["y0"], fields.attrs["dx"], fields.attrs["dy"] = (
            grid.x0,
            grid.y0,
            grid.dx,
            grid.dy,
        )
        for name, values in (
            ("still_water_depth", params.depth),
            ("final_elevation", state.elevation),
            ("maximum_elevation", state.maximum_elevation),
        ):
            fields.create_dataset(name, data=np.asarray(values, dtype=np.float64), compression="gzip")
            fields[name].attrs["units"] = "m"
        self.close()

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._file.id.valid:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
