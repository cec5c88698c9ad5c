"""Solitary-wave run-up on a plane beach against Synolakis' (1987) run-up law."""

import jax.numpy as jnp
import numpy as np
import pytest

from swe import Boundaries, Grid, SWEConfig, SWEParams, initial_state, simulate
from swe.runup import synolakis

GRAVITY = 9.81
DEPTH = 1.0
COTANGENT = 19.85


def run_up(height, dx):
    """Maximum run-up (m above the datum) of a solitary wave of ``height`` (m) on the 1:19.85 beach, on a grid of ``dx`` (m)."""
    grid = Grid(nx=int(round(75.0 / dx)), dx=dx, x0=-5.0)
    x = grid.x_centres()
    depth = np.minimum(x / COTANGENT, DEPTH)
    decay = np.sqrt(3.0 * height / (4.0 * DEPTH**3))
    toe = DEPTH * COTANGENT
    centre = toe + np.arccosh(np.sqrt(20.0)) / decay
    faces = grid.x0 + np.arange(grid.nx + 1) * dx
    elevation = height / np.cosh(decay * (x - centre)) ** 2
    velocity = -np.sqrt(GRAVITY / DEPTH) * height / np.cosh(decay * (faces - centre)) ** 2
    config = SWEConfig(
        grid=grid,
        time_step=0.5 * dx / np.sqrt(GRAVITY * (DEPTH + height)),
        friction=False,
        minimum_depth=1e-4,
        boundaries=Boundaries(east="open"),
    )
    params = SWEParams(depth=jnp.asarray(depth[None, :], jnp.float32), manning=jnp.asarray(0.0))
    state = initial_state(
        config, params, jnp.asarray(elevation[None, :], jnp.float32), jnp.asarray(velocity[None, :], jnp.float32)
    )
    final, _ = simulate(config, params, state, int(30.0 / config.time_step))
    highest = np.asarray(final.maximum_elevation[0])
    flooded = highest > -depth + config.minimum_depth
    return highest[flooded & (x < toe)].max()


@pytest.fixture(scope="module")
def run_ups():
    return {dx: run_up(0.019 * DEPTH, dx) for dx in (0.1, 0.025)}


def test_solitary_wave_run_up_matches_synolakis(run_ups):
    """H/d = 0.019 on a 1:19.85 beach: the maximum run-up is within 5 % of Synolakis' R/d = 0.0890 at
    dx = d/40, and closer than at dx = d/10."""
    expected = synolakis(0.019 * DEPTH, COTANGENT)
    assert run_ups[0.025] == pytest.approx(expected, rel=0.05)
    assert abs(run_ups[0.025] - expected) < abs(run_ups[0.1] - expected)
