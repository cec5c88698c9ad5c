"""The linear option: standing waves in closed basins ring at the analytic seiche frequencies."""

import jax.numpy as jnp
import numpy as np
import pytest

from swe import Gauges, Grid, SWEConfig, SWEParams, initial_state, simulate

GRAVITY = 9.81
DEPTH = 10.0
AMPLITUDE = 0.1


@pytest.mark.parametrize("plane", [False, True], ids=["transect", "plane"])
def test_linear_seiche_period_and_amplitude(plane):
    """Mode (1) of a 10 km transect and mode (1, 1) of a 10 km x 5 km basin, 10 m deep, walls: the period
    matches 2 pi / (pi c sqrt(1/Lx² + 1/Ly²)) within 1 % and the amplitude after three periods within 2 %
    (the leapfrog scheme without friction does not damp)."""
    length_x, length_y = 10_000.0, 5_000.0
    grid = Grid(nx=100, ny=50 if plane else 1, dx=100.0)
    x, y = grid.mesh()
    mode = np.cos(np.pi * x / length_x) * (np.cos(np.pi * y / length_y) if plane else 1.0)
    celerity = np.sqrt(GRAVITY * DEPTH)
    omega = np.pi * celerity * np.sqrt(1.0 / length_x**2 + (1.0 / length_y**2 if plane else 0.0))
    period = 2.0 * np.pi / omega
    config = SWEConfig(grid=grid, time_step=0.5 * grid.dx / (celerity * np.sqrt(2.0)), nonlinear=False, friction=False)
    params = SWEParams(depth=jnp.full(grid.shape, DEPTH, jnp.float32), manning=jnp.asarray(0.0))
    state = initial_state(config, params, jnp.asarray(AMPLITUDE * mode, jnp.float32))
    corner = (grid.x0 + 0.5 * grid.dx, grid.y0 + 0.5 * grid.dy)
    steps = int(3.25 * period / config.time_step)
    _, records = simulate(config, params, state, steps, Gauges(points=(corner,)))
    signal = np.asarray(records.point_elevation[:, 0])
    times = config.time_step * np.arange(1, steps + 1)
    down = np.where((signal[:-1] > 0) & (signal[1:] <= 0))[0]
    crossings = times[down] + signal[down] * (times[down + 1] - times[down]) / (signal[down] - signal[down + 1])
    measured = np.diff(crossings).mean()
    expected_amplitude = AMPLITUDE * mode[0, 0]
    third = times > 2.0 * period
    assert len(crossings) >= 3
    assert measured == pytest.approx(period, rel=0.01)
    assert 0.5 * (signal[third].max() - signal[third].min()) == pytest.approx(expected_amplitude, rel=0.02)
