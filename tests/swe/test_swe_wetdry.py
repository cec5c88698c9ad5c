"""Still water stays still over wet and dry ground, and a closed basin keeps its water."""

import jax.numpy as jnp
import numpy as np
import pytest

from swe import Grid, SWEConfig, SWEParams, initial_state, simulate, stable_time_step, water_volume


def _basin(grid: Grid) -> np.ndarray:
    """A bowl whose rim is dry land, with an island poking out of the water in the middle (m below datum)."""
    x, y = grid.mesh()
    xc, yc = grid.x0 + 0.5 * grid.nx * grid.dx, grid.y0 + 0.5 * grid.ny * grid.dy
    radius = 0.45 * grid.nx * grid.dx
    bowl = 4.0 - 8.0 * ((x - xc) ** 2 + (y - yc) ** 2) / radius**2
    island = 6.0 * np.exp(-((x - xc - 0.15 * radius) ** 2 + (y - yc) ** 2) / (0.15 * radius) ** 2)
    return bowl - island


@pytest.fixture(scope="module", params=["transect", "plane"])
def basin(request):
    grid = Grid(nx=40, ny=1, dx=10.0) if request.param == "transect" else Grid(nx=32, ny=24, dx=10.0)
    params = SWEParams(depth=jnp.asarray(_basin(grid), jnp.float32), manning=jnp.asarray(0.03))
    probe = SWEConfig(grid=grid, time_step=1.0)
    config = SWEConfig(grid=grid, time_step=0.9 * stable_time_step(probe, params))
    return config, params


def test_lake_at_rest_with_dry_land_stays_at_rest(basin):
    """A lake at rest with dry rim and island: over 10 000 steps the wet surface stays within 1e-6 m of the
    datum, velocities below 1e-6 m/s, and dry cells stay dry."""
    config, params = basin
    state = initial_state(config, params)
    depth = np.asarray(params.depth)
    wet = depth > config.minimum_depth
    assert wet.any() and (~wet).any()
    final, _ = simulate(config, params, state, 10_000)
    eta = np.asarray(final.elevation)
    assert int(final.step) == 10_000
    assert np.abs(eta[wet]).max() < 1e-6
    assert np.abs(np.asarray(final.velocity_x)).max() < 1e-6
    assert np.abs(np.asarray(final.velocity_y)).max() < 1e-6
    assert np.all(depth[~wet] + eta[~wet] <= config.minimum_depth)


def test_closed_basin_conserves_mass(basin):
    """A hump of water sloshing over the beaches of a closed basin (walls, wet/dry, friction): the water
    volume changes by less than 1e-6 of itself over 3000 steps while the shoreline moves."""
    config, params = basin
    x, y = config.grid.mesh()
    xc, yc = (
        config.grid.x0 + 0.3 * config.grid.nx * config.grid.dx,
        config.grid.y0 + 0.5 * config.grid.ny * config.grid.dy,
    )
    hump = 0.8 * np.exp(-((x - xc) ** 2 + (y - yc) ** 2) / 40.0**2)
    state = initial_state(config, params, jnp.asarray(hump, jnp.float32))
    before = float(water_volume(config, state, params))
    final, _ = simulate(config, params, state, 3000)
    after = float(water_volume(config, final, params))
    wet_before = np.asarray(params.depth + state.elevation) > config.minimum_depth
    flooded = np.asarray(params.depth + final.maximum_elevation) > config.minimum_depth
    assert np.all(np.isfinite(np.asarray(final.elevation)))
    assert abs(after - before) <= 1e-6 * before
    assert np.abs(np.asarray(final.velocity_x)).max() > 1e-3
    assert np.any(flooded & ~wet_before)
