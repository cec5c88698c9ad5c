"""Bad input is refused before anything is compiled, with a message naming the field."""

import math

import jax.numpy as jnp
import pytest

from swe import Boundaries, Gauges, Grid, SWEConfig, SWEParams, SyntheticCoast, check_inputs, initial_state, run

GRID = Grid(nx=20, ny=10, dx=100.0)


def _params(depth=None, manning=0.025):
    return SWEParams(depth=jnp.full(GRID.shape, 10.0) if depth is None else depth, manning=jnp.asarray(manning))


@pytest.mark.parametrize("bad", [math.nan, -math.inf, math.inf])
def test_refuses_non_finite_depth(bad):
    """NaN or infinite bathymetry is refused, naming SWEParams.depth and the first bad cell."""
    depth = jnp.full(GRID.shape, 10.0).at[3, 7].set(bad)
    with pytest.raises(ValueError, match=r"SWEParams\.depth.*row 3, column 7"):
        initial_state(SWEConfig(grid=GRID, time_step=1.0), _params(depth))


def test_refuses_time_step_above_cfl():
    """A step above the CFL bound dx / (sqrt(2) sqrt(g h)) is refused, naming the bound."""
    bound = 100.0 / (math.sqrt(9.81 * 10.0) * math.sqrt(2.0))
    check_inputs(SWEConfig(grid=GRID, time_step=0.99 * bound), _params())
    with pytest.raises(ValueError, match=r"SWEConfig\.time_step .* exceeds the CFL bound"):
        initial_state(SWEConfig(grid=GRID, time_step=1.01 * bound), _params())


def test_refuses_sponge_wider_than_grid():
    """Sponge layers that leave fewer than 3 undamped cells are refused, naming Boundaries.sponge_cells."""
    with pytest.raises(ValueError, match=r"Boundaries\.sponge_cells"):
        SWEConfig(grid=GRID, time_step=1.0, boundaries=Boundaries(west="sponge", east="sponge", sponge_cells=9))
    SWEConfig(grid=GRID, time_step=1.0, boundaries=Boundaries(west="sponge", east="sponge", sponge_cells=8))


@pytest.mark.parametrize(
    "build, field",
    [
        (lambda: SWEConfig.from_dict({"grid": {"nx": 10, "dx": 1.0}, "time_step": 0.1, "timestep": 1}), "timestep"),
        (lambda: SWEConfig.from_dict({"grid": {"nx": 10, "dx": 1.0, "nz": 3}, "time_step": 0.1}), "nz"),
        (lambda: Boundaries.from_dict({"west": "open", "sponge": 3}), "sponge"),
        (lambda: Gauges.from_dict({"point": ((1.0, 1.0),)}), "point"),
        (lambda: SyntheticCoast.from_dict({"bay_depth": 3.0}), "bay_depth"),
    ],
)
def test_refuses_unknown_keys(build, field):
    """A misspelt key in a config mapping is refused, naming the key."""
    with pytest.raises(ValueError, match=f"unknown key '{field}'"):
        build()


@pytest.mark.parametrize(
    "build, field",
    [
        (lambda: Grid(nx=2, dx=1.0), "Grid.nx"),
        (lambda: Grid(nx=10, dx=-1.0), "Grid.dx"),
        (lambda: SWEConfig(grid=GRID, time_step=0.0), "SWEConfig.time_step"),
        (lambda: SWEConfig(grid=GRID, time_step=1.0, minimum_depth=-1.0), "SWEConfig.minimum_depth"),
        (lambda: Boundaries(east="absorbing"), "Boundaries.east"),
        (lambda: Gauges(cadence=0), "Gauges.cadence"),
        (lambda: SyntheticCoast(ocean_depth=10.0), "SyntheticCoast.ocean_depth"),
    ],
)
def test_refuses_out_of_range_fields(build, field):
    """Out-of-range config fields are refused at construction, naming the field."""
    with pytest.raises(ValueError, match=field):
        build()


def test_refuses_gauge_outside_grid_and_negative_manning():
    """Gauges outside the grid and negative Manning n are refused by ``run`` before compiling."""
    config = SWEConfig(grid=GRID, time_step=1.0)
    state = initial_state(config, _params())
    with pytest.raises(ValueError, match=r"Gauges\.points\[1\]"):
        run(config, _params(), state, steps=10, gauges=Gauges(points=((50.0, 50.0), (5000.0, 50.0))), progress=False)
    with pytest.raises(ValueError, match=r"SWEParams\.manning"):
        run(config, _params(manning=-0.01), state, steps=10, progress=False)
