"""Grids and bathymetry: the synthetic ria coast and the ESRI ASCII and GEBCO NetCDF loaders."""

import h5py
import numpy as np
import pytest

from swe import Grid, SyntheticCoast, load_esri_ascii, load_gebco_netcdf, synthetic_coast


def test_grid_geometry():
    """Cell centres sit half a cell in from the south-west corner; a transect has one row."""
    grid = Grid(nx=4, ny=3, dx=10.0, dy=20.0, x0=100.0, y0=-30.0)
    np.testing.assert_allclose(grid.x_centres(), [105.0, 115.0, 125.0, 135.0])
    np.testing.assert_allclose(grid.y_centres(), [-20.0, 0.0, 20.0])
    assert grid.extent == (100.0, 140.0, -30.0, 30.0)
    assert Grid(nx=5, dx=1.0).is_transect and Grid(nx=5, dx=1.0).dy == 1.0


def test_synthetic_coast_has_shelf_slope_and_v_shaped_ria():
    """Deep ocean offshore, a shallow shelf, dry rising land, and a bay whose axis deepens towards the mouth,
    with a V cross-section; the transect follows the bay axis."""
    coast = SyntheticCoast()
    grid = Grid(nx=300, ny=151, dx=200.0, y0=-15_100.0)
    depth = synthetic_coast(grid, coast)
    column = lambda position: int((position - grid.x0) / grid.dx)
    axis_row = grid.ny // 2
    assert depth[axis_row, -1] == pytest.approx(coast.ocean_depth, rel=1e-6)
    shelf = depth[axis_row, column(coast.coast_x + 0.5 * coast.shelf_width)]
    assert 0.0 < shelf < coast.shelf_depth
    assert depth[0, column(coast.coast_x - 2_000.0)] < 0.0
    assert depth[0, column(0.0)] < depth[0, column(coast.coast_x - 2_000.0)]
    inside = column(coast.coast_x - 0.5 * coast.bay_length)
    assert depth[axis_row, inside] == pytest.approx(0.5 * coast.bay_mouth_depth, rel=0.05)
    assert depth[axis_row, inside] > depth[axis_row + 3, inside] > depth[axis_row + 6, inside]
    assert depth[axis_row, column(coast.coast_x - coast.bay_length - 400.0)] < 0.0
    transect = synthetic_coast(Grid(nx=300, dx=200.0), coast)
    np.testing.assert_allclose(transect[0], depth[axis_row])


def test_esri_ascii_round_trip(tmp_path):
    """An ESRI ASCII grid written here comes back with its geometry, north row first turned to south row
    first, elevations turned into depths; NODATA cells are refused."""
    elevation = np.array([[5.0, 2.0, -1.0], [3.0, 0.5, -4.0]])  # north row first
    text = "ncols 3\nnrows 2\nxllcorner 1000\nyllcorner 2000\ncellsize 50\nNODATA_value -9999\n"
    text += "\n".join(" ".join(str(v) for v in row) for row in elevation) + "\n"
    path = tmp_path / "bay.asc"
    path.write_text(text)
    grid, depth = load_esri_ascii(path)
    assert (grid.nx, grid.ny, grid.dx, grid.dy, grid.x0, grid.y0) == (3, 2, 50.0, 50.0, 1000.0, 2000.0)
    np.testing.assert_allclose(depth, -elevation[::-1])
    path.write_text(text.replace("-4.0", "-9999"))
    with pytest.raises(ValueError, match="NODATA"):
        load_esri_ascii(path)


def test_gebco_netcdf_loader(tmp_path):
    """A GEBCO-layout NetCDF-4 (HDF5) file: lat/lon in degrees become metres by the local projection,
    elevations become depths, south row first."""
    lat = np.array([38.60, 38.61, 38.62, 38.63])
    lon = np.array([141.40, 141.41, 141.42])
    elevation = np.arange(12, dtype=np.int16).reshape(4, 3) * 10 - 60
    path = tmp_path / "gebco.nc"
    with h5py.File(path, "w") as handle:
        handle["lat"] = lat[::-1]
        handle["lon"] = lon
        handle["elevation"] = elevation[::-1]
    grid, depth = load_gebco_netcdf(path)
    metres_per_degree = 6_371_000.0 * np.pi / 180.0
    assert (grid.nx, grid.ny) == (3, 4)
    assert grid.dy == pytest.approx(0.01 * metres_per_degree, rel=1e-6)
    assert grid.dx == pytest.approx(0.01 * metres_per_degree * np.cos(np.deg2rad(38.615)), rel=1e-6)
    np.testing.assert_allclose(depth, -elevation)
    with h5py.File(tmp_path / "bad.nc", "w") as handle:
        handle["lat"], handle["lon"] = lat, lon
    with pytest.raises(ValueError, match="'elevation'"):
        load_gebco_netcdf(tmp_path / "bad.nc")
