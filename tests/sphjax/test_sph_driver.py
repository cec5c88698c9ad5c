"""The run driver: overflow is redone with more room, numerical trouble stops the run with the step, particle
and last good state."""

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from sphjax import SimulationError, make_step, simulate
from sphjax.scenes import hydrostatic_tank

SCENE = hydrostatic_tank(spacing=0.05, depth=0.3, width=0.3)


def test_neighbor_overflow_is_redone_with_larger_capacity():
    small = dataclasses.replace(SCENE.config, neighbor_capacity=8)
    state, config, diagnostics = simulate(SCENE.state, SCENE.params, small, steps=4, chunk=2, progress=False)
    assert config.capacities[0] > 8
    assert not diagnostics["neighbor_overflow"].any()
    assert int(state.step) == 4
    reference, _, _ = simulate(SCENE.state, SCENE.params, config, steps=4, chunk=2, progress=False)
    np.testing.assert_allclose(state.particles.position, reference.particles.position, atol=1e-6)


def test_particle_leaving_the_domain_stops_the_run_with_step_particle_and_last_good_state():
    particles = SCENE.state.particles
    top = float(SCENE.config.domain_hi[-1])
    escaping = 3
    position = particles.position.at[escaping].set(jnp.asarray([0.15, top - 0.02]))
    velocity = particles.velocity.at[escaping].set(jnp.asarray([0.0, 5.0]))
    state = eqx.tree_at(lambda s: (s.particles.position, s.particles.velocity), SCENE.state, (position, velocity))
    with pytest.raises(SimulationError, match=rf"outside the domain at step \d+ .* particle {escaping}") as caught:
        simulate(state, SCENE.params, SCENE.config, steps=20, chunk=5, progress=False)
    assert caught.value.particle == escaping
    assert 1 <= caught.value.step <= 5
    assert int(caught.value.state.step) == 0


def test_non_finite_state_is_flagged_by_the_step_and_refused_by_the_driver():
    velocity = SCENE.state.particles.velocity.at[7, 0].set(jnp.nan)
    state = eqx.tree_at(lambda s: s.particles.velocity, SCENE.state, velocity)
    _, diagnostics = make_step(SCENE.config)(state, SCENE.params)
    assert bool(diagnostics.nonfinite)
    with pytest.raises(ValueError, match="particles.velocity"):
        simulate(state, SCENE.params, SCENE.config, steps=1, progress=False)
