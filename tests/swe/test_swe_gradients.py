"""Differentiability of the whole long-wave stage: fault slip and Manning n through Okada and the rollout."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swe import (
    Boundaries,
    Fault,
    Gauges,
    Grid,
    SWEConfig,
    SWEParams,
    check_inputs,
    initial_elevation,
    initial_state,
    simulate,
)

GRID = Grid(nx=24, ny=16, dx=2000.0, x0=-24e3, y0=-16e3)
CONFIG = SWEConfig(
    grid=GRID,
    time_step=8.0,
    boundaries=Boundaries(west="open", east="sponge", south="wall", north="wall", sponge_cells=4),
)
GAUGES = Gauges(points=((-14e3, 2e3),), cadence=2)
STEPS = 60


def _depth():
    x, y = GRID.mesh()
    return 200.0 + 40.0 * (x - GRID.x0) / 1e3 + 10.0 * np.sin(y / 5e3)


def _fault(slip, strike=10.0, x=4e3):
    return Fault(x=x, y=0.0, depth=10e3, strike=strike, dip=20.0, rake=90.0, slip=slip, length=20e3, width=12e3)


def peak_elevation(slip, manning, strike=10.0, x=4e3):
    """Highest elevation (m) recorded at the gauge over the run for a fault of ``slip`` (m) and Manning ``manning``."""
    depth = jnp.asarray(_depth(), jnp.result_type(float))
    params = SWEParams(depth=depth, manning=manning)
    eta = initial_elevation(_fault(slip, strike, x), GRID)
    state = initial_state(CONFIG, params, eta)
    _, records = simulate(CONFIG, params, state, STEPS, GAUGES)
    return records.point_elevation[:, 0].max()


@pytest.fixture(scope="module")
def gradients():
    check_inputs(CONFIG, SWEParams(depth=jnp.asarray(_depth()), manning=jnp.asarray(0.03)))
    with jax.enable_x64(True):
        slip, manning = jnp.asarray(3.0), jnp.asarray(0.03)
        forward = jax.jit(peak_elevation)
        value, (d_slip, d_manning) = jax.value_and_grad(forward, argnums=(0, 1))(slip, manning)
        step_slip, step_manning = 1e-4 * 3.0, 1e-4 * 0.03
        fd_slip = (forward(slip + step_slip, manning) - forward(slip - step_slip, manning)) / (2 * step_slip)
        fd_manning = (forward(slip, manning + step_manning) - forward(slip, manning - step_manning)) / (
            2 * step_manning
        )
        return float(value), float(d_slip), float(d_manning), float(fd_slip), float(fd_manning)


def test_gradient_of_peak_elevation_wrt_slip_and_manning(gradients):
    """d(max eta at a gauge)/d(slip) and /d(Manning n) by reverse mode match central finite differences in
    float64 to 1e-4 relative; friction lowers the peak and slip raises it."""
    value, d_slip, d_manning, fd_slip, fd_manning = gradients
    assert value > 0.05
    assert d_slip == pytest.approx(fd_slip, rel=1e-4)
    assert d_manning == pytest.approx(fd_manning, rel=1e-4)
    assert d_slip > 0 and d_manning < 0


def test_vmap_over_faults_equals_loop():
    """A batch of faults (slip, strike, position) run through ``vmap`` gives the loop's peaks."""
    slips = jnp.asarray([1.0, 2.5, 4.0])
    strikes = jnp.asarray([0.0, 15.0, 30.0])
    positions = jnp.asarray([0.0, 4e3, 8e3])
    manning = jnp.asarray(0.025)
    batched = jax.jit(jax.vmap(peak_elevation, in_axes=(0, None, 0, 0)))(slips, manning, strikes, positions)
    single = jax.jit(peak_elevation)
    looped = jnp.stack([single(s, manning, k, p) for s, k, p in zip(slips, strikes, positions)])
    np.testing.assert_allclose(batched, looped, rtol=1e-5)
    assert len(set(np.round(np.asarray(looped), 6))) == 3


def test_checkpointed_rollout_gives_the_same_gradient(gradients, x64):
    """Recomputing each cadence block in the backward pass (``checkpoint=True``) changes memory, not the gradient."""
    depth = jnp.asarray(_depth())

    def peak(slip):
        params = SWEParams(depth=depth, manning=jnp.asarray(0.03))
        state = initial_state(CONFIG, params, initial_elevation(_fault(slip), GRID))
        _, records = simulate(CONFIG, params, state, STEPS, GAUGES, checkpoint=True)
        return records.point_elevation[:, 0].max()

    _, d_slip, _, _, _ = gradients
    np.testing.assert_allclose(float(jax.grad(peak)(jnp.asarray(3.0))), d_slip, rtol=1e-12)
