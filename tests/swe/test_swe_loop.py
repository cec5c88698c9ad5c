"""`loop_params`: a transect's scalar Manning n as one value per cell, with the same fields and gradients."""

import jax
import jax.numpy as jnp
import numpy as np

from swe import Grid, SWEConfig, SWEParams, initial_state, loop_params, make_step, simulate, stable_time_step


def _beach(dtype, manning=0.03):
    """A raised column of water at the foot of a 1:50 beach whose upper part is dry: friction and a moving shore."""
    grid = Grid(nx=60, dx=1.0)
    x = grid.x_centres()
    depth = jnp.asarray((0.5 - 0.02 * x)[None, :], dtype)
    params = SWEParams(depth=depth, manning=jnp.asarray(manning, dtype))
    config = SWEConfig(grid=grid, time_step=0.5 * stable_time_step(SWEConfig(grid=grid, time_step=1.0), params))
    elevation = jnp.asarray(np.where(x < 8.0, 0.2, 0.0)[None, :], dtype)
    return config, params, initial_state(config, params, elevation)


def test_loop_params_spreads_the_scalar_only_on_a_transect():
    config, params, _ = _beach(jnp.float32)
    spread = loop_params(config, params)
    assert spread.manning.shape == config.grid.shape
    np.testing.assert_array_equal(np.asarray(spread.manning), np.float32(0.03))
    plane = SWEConfig(grid=Grid(nx=8, ny=6, dx=1.0), time_step=0.01)
    flat = SWEParams(depth=jnp.ones((6, 8)), manning=jnp.asarray(0.03))
    assert loop_params(plane, flat) is flat


def test_same_fields_with_scalar_and_spread_manning():
    """200 steps of the bare step in a loop, with the scalar n and with the spread one, give the same fields."""
    config, params, state = _beach(jnp.float32)
    step = make_step(config)
    advance = jax.jit(lambda current, p: jax.lax.fori_loop(0, 200, lambda _, s: step(s, p), current))
    scalar_state, spread_state = advance(state, params), advance(state, loop_params(config, params))
    assert float(jnp.abs(scalar_state.velocity_x).max()) > 0.05
    for field in ("elevation", "velocity_x", "flux_x", "maximum_elevation"):
        np.testing.assert_allclose(
            np.asarray(getattr(spread_state, field)), np.asarray(getattr(scalar_state, field)), rtol=1e-6, atol=1e-7
        )


def test_gradient_through_the_spread_manning():
    """d(peak elevation up the beach)/d(n) through ``simulate`` matches central differences in float64 to 1e-4."""
    with jax.enable_x64(True):
        config, params, state = _beach(jnp.float64)

        def peak(manning):
            final, _ = simulate(config, SWEParams(depth=params.depth, manning=manning), state, 300)
            return final.maximum_elevation[0, 20]

        manning = jnp.asarray(0.03, jnp.float64)
        gradient = float(jax.grad(peak)(manning))
        step = 1e-4
        central = (float(peak(manning + step)) - float(peak(manning - step))) / (2 * step)
    assert abs(central) > 1e-3
    assert abs(gradient / central - 1.0) < 1e-4
