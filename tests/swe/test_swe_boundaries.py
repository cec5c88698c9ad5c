"""Open, sponge and wall edges: what a long wave does when it reaches them."""

import jax.numpy as jnp
import numpy as np
import pytest

from swe import Boundaries, Grid, SWEConfig, SWEParams, initial_state, simulate

GRAVITY = 9.81
DEPTH = 50.0
AMPLITUDE = 0.5


def _pulse_run(boundaries, nonlinear):
    """An eastward Gaussian pulse in a 1D channel of still depth 50 m, run until it should have left through
    the east edge; returns the largest |eta| (m) left in the eastern 60 % of the channel, where a reflection
    from the east edge would be (a weak westward wave from the initial condition is then near the west end)."""
    dx = 50.0
    grid = Grid(nx=200, dx=dx)
    x = grid.x_centres()
    faces = np.arange(grid.nx + 1) * dx
    centre, width = 6000.0, 600.0
    eta = AMPLITUDE * np.exp(-(((x - centre) / width) ** 2))
    velocity = np.sqrt(GRAVITY / DEPTH) * AMPLITUDE * np.exp(-(((faces - centre) / width) ** 2))
    celerity = np.sqrt(GRAVITY * DEPTH)
    config = SWEConfig(
        grid=grid, time_step=0.5 * dx / celerity, friction=False, nonlinear=nonlinear, boundaries=boundaries
    )
    params = SWEParams(depth=jnp.full(grid.shape, DEPTH, jnp.float32), manning=jnp.asarray(0.0))
    state = initial_state(
        config, params, jnp.asarray(eta[None, :], jnp.float32), jnp.asarray(velocity[None, :], jnp.float32)
    )
    travel = (grid.nx * dx - centre + 3 * width) / celerity
    final, _ = simulate(config, params, state, int(1.2 * travel / config.time_step))
    return float(np.abs(np.asarray(final.elevation)[0, x > 4000.0]).max())


@pytest.mark.parametrize("nonlinear", [False, True], ids=["linear", "nonlinear"])
def test_open_edge_lets_a_long_wave_leave(nonlinear):
    """A pulse leaving through an open (radiating) edge reflects less than 2 % of its amplitude."""
    assert _pulse_run(Boundaries(east="open"), nonlinear) < 0.02 * AMPLITUDE


def test_sponge_edge_absorbs_a_long_wave():
    """A pulse entering a 40-cell sponge in front of an open edge sends back less than 0.2 % of its amplitude."""
    assert _pulse_run(Boundaries(east="sponge", sponge_cells=40, sponge_rate=0.1), True) < 0.002 * AMPLITUDE


def test_wall_reflects_a_long_wave():
    """A wall sends the pulse back: after the same time most of its amplitude is still in the channel."""
    assert _pulse_run(Boundaries(east="wall"), True) > 0.8 * AMPLITUDE
