"""Ritter's dam break onto a dry bed: front speed, profile and first-order convergence of the L1 error."""

import jax.numpy as jnp
import numpy as np
import pytest

from swe import Gauges, Grid, SWEConfig, SWEParams, initial_state, simulate

GRAVITY = 9.81
HEIGHT = 1.0
LENGTH = 100.0
DURATION = 4.0
THRESHOLD = 1e-3


def ritter_depth(x, t):
    """Ritter (1892): depth (m) at x (m, dam at 0) and time t (s) after a dam of still water HEIGHT breaks onto dry bed."""
    celerity = np.sqrt(GRAVITY * HEIGHT)
    speed = x / t
    fan = (2.0 * celerity - speed) ** 2 / (9.0 * GRAVITY)
    return np.where(speed < -celerity, HEIGHT, np.where(speed < 2.0 * celerity, fan, 0.0))


def _dam_break(cells):
    dx = LENGTH / cells
    grid = Grid(nx=cells, dx=dx, x0=-0.5 * LENGTH)
    config = SWEConfig(grid=grid, time_step=0.5 * dx / np.sqrt(GRAVITY * HEIGHT), friction=False, minimum_depth=1e-5)
    x = grid.x_centres()
    params = SWEParams(depth=jnp.zeros(grid.shape), manning=jnp.asarray(0.0))
    state = initial_state(config, params, jnp.asarray(np.where(x < 0.0, HEIGHT, 0.0)[None, :], jnp.float32))
    samples = 20
    cadence = int(round(DURATION / config.time_step)) // samples
    final = state
    fronts, times = [], []
    for _ in range(samples):
        final, _ = simulate(config, params, final, cadence, Gauges(cadence=cadence))
        depth = np.asarray(final.elevation[0])
        fronts.append(x[depth > THRESHOLD].max())
        times.append(float(final.time))
    return x, np.asarray(final.elevation[0]), float(final.time), np.asarray(times), np.asarray(fronts)


@pytest.fixture(scope="module")
def runs():
    return {cells: _dam_break(cells) for cells in (400, 800, 1600)}


def test_dam_break_front_speed(runs):
    """The wet front (depth > 1 mm) advances at Ritter's speed for that depth, 2 sqrt(g h0) - 3 sqrt(g eps),
    within 3 % on the finest grid, and the error shrinks as the grid is refined."""
    expected = 2.0 * np.sqrt(GRAVITY * HEIGHT) - 3.0 * np.sqrt(GRAVITY * THRESHOLD)
    errors = []
    for cells in (400, 800, 1600):
        _, _, _, times, fronts = runs[cells]
        late = times > 1.5
        speed = np.polyfit(times[late], fronts[late], 1)[0]
        errors.append(abs(speed / expected - 1.0))
    assert errors[-1] < 0.03
    assert errors[0] > errors[1] > errors[2]


def test_dam_break_profile_and_first_order_convergence(runs):
    """The depth profile approaches Ritter's: L1 error below 1.5 % of h0 L0 on 1600 cells and a fitted
    log-log slope of the L1 error against dx of at least 0.75 (first order up to a logarithm: the fan spreads from
    one point; the measured slopes are in docs/accuracy.md)."""
    spacings, errors = [], []
    for cells, (x, depth, time, _, _) in sorted(runs.items()):
        dx = LENGTH / cells
        errors.append(np.abs(depth - ritter_depth(x, time)).sum() * dx)
        spacings.append(dx)
    slope = np.polyfit(np.log(spacings), np.log(errors), 1)[0]
    assert errors[-1] < 0.015 * HEIGHT * LENGTH
    assert slope > 0.75
    assert slope < 1.3
