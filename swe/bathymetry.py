"""Still-water depth ``h`` (m, positive below the datum, negative on land): a synthetic coast and file loaders."""

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from swe.grid import Grid, config_from_mapping

EARTH_RADIUS = 6_371_000.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class SyntheticCoast:
    """A straight coast facing east with a continental shelf and slope offshore and a V-shaped bay (a ria).

    Distances in metres, depths in metres below the datum, ``land_slope`` as rise over run. The ocean lies
    at ``x > coast_x``; the bay cuts ``bay_length`` into the land along ``y = bay_axis_y`` (the grid's middle
    row when None); its width and axis depth grow linearly from zero at the head to ``bay_mouth_width`` and
    ``bay_mouth_depth`` at the coast, with a V-shaped cross-section.
    """

    coast_x: float = 10_000.0
    shelf_width: float = 20_000.0
    shelf_depth: float = 150.0
    slope_width: float = 10_000.0
    ocean_depth: float = 1_500.0
    land_slope: float = 0.02
    bay_length: float = 8_000.0
    bay_mouth_width: float = 3_000.0
    bay_mouth_depth: float = 40.0
    bay_axis_y: float | None = None

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if value is None:
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"SyntheticCoast.{field.name} must be a finite number, got {value!r}")
            if field.name not in ("coast_x", "bay_axis_y") and value <= 0:
                raise ValueError(f"SyntheticCoast.{field.name} must be > 0, got {value!r}")
        if self.ocean_depth < self.shelf_depth:
            raise ValueError(
                f"SyntheticCoast.ocean_depth must be >= shelf_depth ({self.shelf_depth}), got {self.ocean_depth}"
            )

    @classmethod
    def from_dict(cls, mapping: Mapping[str, Any]) -> "SyntheticCoast":
        """The coast described by ``mapping``; unknown keys are refused (ValueError)."""
        return config_from_mapping(cls, mapping)


def synthetic_coast(grid: Grid, coast: SyntheticCoast = SyntheticCoast()) -> np.ndarray:
    """Still-water depth (m) of the synthetic coast on ``grid``, shape ``(ny, nx)``.

    For a transect (``ny == 1``) the single row lies on the bay axis, giving a profile from the bay head
    across the shelf and slope into the deep ocean.
    """
    x, y = grid.mesh()
    axis = (grid.y0 + 0.5 * grid.ny * grid.dy) if coast.bay_axis_y is None else coast.bay_axis_y
    if grid.is_transect:
        y = np.full_like(y, axis)
    across = np.abs(y - axis)

    offshore = x - coast.coast_x
    slope_fraction = np.clip((offshore - coast.shelf_width) / coast.slope_width, 0.0, 1.0)
    smooth = slope_fraction * slope_fraction * (3.0 - 2.0 * slope_fraction)
    shelf = np.where(
        offshore < coast.shelf_width,
        coast.shelf_depth * offshore / coast.shelf_width,
        coast.shelf_depth + (coast.ocean_depth - coast.shelf_depth) * smooth,
    )

    along = np.clip((x - (coast.coast_x - coast.bay_length)) / coast.bay_length, 0.0, 1.0)
    half_width = 0.5 * coast.bay_mouth_width * along
    safe_half_width = np.where(half_width > 0.0, half_width, 1.0)
    inside_bay = (along > 0.0) & (across < half_width)
    bay = np.where(inside_bay, coast.bay_mouth_depth * along * (1.0 - across / safe_half_width), 0.0)
    to_bay_edge = np.where(along > 0.0, np.maximum(across - half_width, 0.0), np.inf)
    distance_to_water = np.minimum(-offshore, to_bay_edge)
    land = np.where(inside_bay, bay, -coast.land_slope * distance_to_water)

    mouth_half_width = 0.5 * coast.bay_mouth_width
    channel_fade = np.clip(1.0 - offshore / (0.25 * coast.bay_length), 0.0, 1.0)
    channel = coast.bay_mouth_depth * np.clip(1.0 - across / mouth_half_width, 0.0, 1.0) * channel_fade
    return np.where(offshore >= 0.0, np.maximum(shelf, channel), land)


def _depth_from_values(values: np.ndarray, positive: str, source: str) -> np.ndarray:
    if positive == "up":
        return -values
    if positive == "down":
        return values
    raise ValueError(f"positive must be 'up' (elevations) or 'down' (depths), got {positive!r} for {source}")


def load_esri_ascii(path: str | Path, *, positive: str = "up") -> tuple[Grid, np.ndarray]:
    """Read an ESRI ASCII grid (``ncols``, ``nrows``, ``xllcorner``/``xllcenter``, ``cellsize``, ``NODATA_value``).

    Args:
        path: the ``.asc`` file; coordinates in metres.
        positive: ``"up"`` when the file holds elevations (GEBCO, most DEMs), ``"down"`` when it holds depths.

    Returns:
        The grid and the still-water depth (m, positive below the datum), shape ``(nrows, ncols)`` with row 0
        the southern edge (the file lists the northern row first).

    Raises:
        ValueError: a missing header field, a wrong number of values, or NODATA cells (named with their count).
    """
    path = Path(path)
    header: dict[str, float] = {}
    with path.open() as stream:
        lines = stream.read().split("\n")
    row = 0
    for row, line in enumerate(lines):
        parts = line.split()
        if len(parts) == 2 and parts[0][0].isalpha():
            header[parts[0].lower()] = float(parts[1])
        else:
            break
    for key in ("ncols", "nrows"):
        if key not in header:
            raise ValueError(f"{path}: ESRI ASCII header lacks {key!r}")
    if "cellsize" in header:
        dx = dy = header["cellsize"]
    elif "dx" in header and "dy" in header:
        dx, dy = header["dx"], header["dy"]
    else:
        raise ValueError(f"{path}: ESRI ASCII header lacks 'cellsize' (or 'dx' and 'dy')")
    ncols, nrows = int(header["ncols"]), int(header["nrows"])
    if "xllcorner" in header:
        x0 = header["xllcorner"]
    elif "xllcenter" in header:
        x0 = header["xllcenter"] - 0.5 * dx
    else:
        raise ValueError(f"{path}: ESRI ASCII header lacks 'xllcorner' or 'xllcenter'")
    if "yllcorner" in header:
        y0 = header["yllcorner"]
    elif "yllcenter" in header:
        y0 = header["yllcenter"] - 0.5 * dy
    else:
        raise ValueError(f"{path}: ESRI ASCII header lacks 'yllcorner' or 'yllcenter'")
    values = np.array(" ".join(lines[row:]).split(), dtype=np.float64)
    if values.size != ncols * nrows:
        raise ValueError(f"{path}: expected ncols*nrows = {ncols * nrows} values, found {values.size}")
    values = values.reshape(nrows, ncols)[::-1]
    if "nodata_value" in header:
        missing = values == header["nodata_value"]
        if missing.any():
            raise ValueError(f"{path}: {int(missing.sum())} cells hold NODATA_value; fill them before loading")
    grid = Grid(nx=ncols, ny=nrows, dx=dx, dy=dy, x0=x0, y0=y0)
    return grid, _depth_from_values(values, positive, str(path))


def load_gebco_netcdf(
    path: str | Path, *, variable: str = "elevation", positive: str = "up"
) -> tuple[Grid, np.ndarray]:
    """Read a NetCDF-4 bathymetry in the GEBCO layout (1D ``lat``, ``lon`` in degrees; ``variable[lat, lon]``).

    NetCDF-4 files are HDF5 files, so this needs only h5py. The geographic grid is mapped to metres with a
    local equirectangular projection about the mean latitude: ``x = R cos(lat_mean) (lon - lon_west)``,
    ``y = R (lat - lat_south)``, with ``R = 6371 km`` and ``x = y = 0`` at the south-west cell corner.

    Returns:
        The grid and the still-water depth (m, positive below the datum), row 0 the southern edge.

    Raises:
        ValueError: missing variables, non-uniform or unsorted coordinates, fill values in the data.
    """
    import h5py

    path = Path(path)
    with h5py.File(path, "r") as handle:
        for name in ("lat", "lon", variable):
            if name not in handle:
                raise ValueError(f"{path}: NetCDF file lacks variable {name!r}; found {sorted(handle.keys())}")
        lat = np.asarray(handle["lat"][...], dtype=np.float64)
        lon = np.asarray(handle["lon"][...], dtype=np.float64)
        data = handle[variable]
        values = np.asarray(data[...], dtype=np.float64)
        fill = data.attrs.get("_FillValue")
    if values.shape != (lat.size, lon.size):
        raise ValueError(f"{path}: {variable} has shape {values.shape}, expected (lat, lon) = ({lat.size}, {lon.size})")
    if fill is not None:
        missing = values == float(np.asarray(fill).ravel()[0])
        if missing.any():
            raise ValueError(f"{path}: {int(missing.sum())} cells of {variable!r} hold the fill value")
    if lat.size > 1 and lat[0] > lat[-1]:
        lat, values = lat[::-1], values[::-1]
    for name, coordinate in (("lat", lat), ("lon", lon)):
        if coordinate.size < 2:
            raise ValueError(f"{path}: {name} needs at least 2 values")
        steps = np.diff(coordinate)
        if not np.allclose(steps, steps[0], rtol=1e-6) or steps[0] <= 0:
            raise ValueError(f"{path}: {name} must be uniformly spaced and increasing")
    dlat, dlon = lat[1] - lat[0], lon[1] - lon[0]
    metres_per_degree = EARTH_RADIUS * math.pi / 180.0
    dy = dlat * metres_per_degree
    dx = dlon * metres_per_degree * math.cos(math.radians(float(lat.mean())))
    grid = Grid(nx=lon.size, ny=lat.size, dx=float(dx), dy=float(dy))
    return grid, _depth_from_values(values, positive, str(path))
