"""Thacker's planar oscillation in a parabolic bowl: the moving shoreline case with an exact solution."""

import jax.numpy as jnp
import numpy as np
import pytest

from swe import Gauges, Grid, SWEConfig, SWEParams, initial_state, simulate

GRAVITY = 9.81
CENTRE_DEPTH = 10.0
HALF_WIDTH = 1000.0
SPEED = 0.5
OMEGA = np.sqrt(2.0 * GRAVITY * CENTRE_DEPTH) / HALF_WIDTH
PERIOD = 2.0 * np.pi / OMEGA
GAUGE_X = 0.5 * HALF_WIDTH


def thacker_elevation(x, t):
    """Exact elevation (m) in the bowl h = h0 (1 - x²/a²) for the water moving as u = U sin(omega t)."""
    return -(SPEED * OMEGA / GRAVITY) * np.cos(OMEGA * t) * x + SPEED**2 * np.sin(OMEGA * t) ** 2 / (2.0 * GRAVITY)


@pytest.fixture(scope="module")
def oscillation():
    dx = 10.0
    grid = Grid(nx=240, dx=dx, x0=-1200.0)
    x = grid.x_centres()
    depth = CENTRE_DEPTH * (1.0 - x**2 / HALF_WIDTH**2)
    config = SWEConfig(
        grid=grid, time_step=0.5 * dx / np.sqrt(GRAVITY * CENTRE_DEPTH * 1.1), friction=False, minimum_depth=1e-4
    )
    params = SWEParams(depth=jnp.asarray(depth[None, :], jnp.float32), manning=jnp.asarray(0.0))
    state = initial_state(config, params, jnp.asarray(thacker_elevation(x, 0.0)[None, :], jnp.float32))
    steps = int(3 * PERIOD / config.time_step)
    _, records = simulate(config, params, state, steps, Gauges(points=((GAUGE_X, 0.0),)))
    times = config.time_step * np.arange(1, steps + 1)
    return times, np.asarray(records.point_elevation[:, 0])


def test_thacker_period_and_amplitude(oscillation):
    """Over three periods the gauge at x = a/2 oscillates with the exact period and amplitude, each within 5 %
    (the amplitude measured in the third period, so numerical damping counts)."""
    times, elevation = oscillation
    signal = elevation - elevation.mean()
    up = np.where((signal[:-1] < 0) & (signal[1:] >= 0))[0]
    crossings = times[up] - signal[up] * (times[up + 1] - times[up]) / (signal[up + 1] - signal[up])
    assert len(crossings) >= 2
    period = np.diff(crossings).mean()
    exact = thacker_elevation(GAUGE_X, times)
    third = times > 2.0 * PERIOD
    amplitude = 0.5 * (elevation[third].max() - elevation[third].min())
    exact_amplitude = 0.5 * (exact[third].max() - exact[third].min())
    assert period == pytest.approx(PERIOD, rel=0.05)
    assert amplitude == pytest.approx(exact_amplitude, rel=0.05)
    assert np.abs(elevation - exact).max() < 0.1 * exact_amplitude
