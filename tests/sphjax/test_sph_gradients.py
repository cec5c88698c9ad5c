"""Differentiability of the ISPH step: reverse mode against finite differences, and vmap against a loop."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sphjax import make_step, rollout
from sphjax.scenes import hydrostatic_tank

STEPS = 50


@pytest.fixture(scope="module")
def scene64():
    with jax.enable_x64(True):
        scene = hydrostatic_tank(spacing=0.05, depth=0.3, width=0.4)
        config = dataclasses.replace(scene.config, ppe_rtol=1e-12)
        state = jax.tree_util.tree_map(
            lambda x: x.astype(jnp.float64) if jnp.issubdtype(x.dtype, jnp.floating) else x, scene.state
        )
        yield state, scene.params, config


def final_height(gravity, initial_speed, state, params, config):
    particles = state.particles
    kick = jnp.where(particles.is_fluid[:, None], jnp.asarray([1.0, 0.0]) * initial_speed, 0.0)
    state = eqx.tree_at(lambda s: s.particles.velocity, state, particles.velocity + kick)
    params = eqx.tree_at(lambda p: p.gravity, params, jnp.asarray([0.0, -1.0]) * gravity)
    final, _, _ = rollout(make_step(config), state, params, STEPS)
    fluid = final.particles.is_fluid
    weights = jnp.where(fluid, 1.0, 0.0) * (1.0 + final.particles.position[:, 0])
    return jnp.sum(weights * final.particles.position[:, 1]) / jnp.sum(weights)


@pytest.mark.parametrize("argument", [0, 1], ids=["gravity", "initial_velocity"])
def test_reverse_mode_gradient_matches_central_differences(scene64, argument):
    with jax.enable_x64(True):
        state, params, config = scene64
        point = [9.81, 0.05]
        f = jax.jit(lambda g, u: final_height(g, u, state, params, config))
        analytic = float(jax.grad(f, argnums=argument)(*map(jnp.asarray, point)))
        step = 1e-4
        plus, minus = list(point), list(point)
        plus[argument] += step
        minus[argument] -= step
        numeric = (float(f(*plus)) - float(f(*minus))) / (2 * step)
        assert abs(numeric) > 1e-6
        assert analytic == pytest.approx(numeric, rel=1e-4)


def test_vmap_over_relaxation_equals_loop(scene64):
    with jax.enable_x64(True):
        state, params, config = scene64
        step = make_step(config)

        def run(alpha):
            final, diagnostics, _ = rollout(step, state, eqx.tree_at(lambda p: p.relaxation, params, alpha), 10)
            return final.particles.position, diagnostics.ppe_iterations

        alphas = jnp.asarray([0.0, 0.01, 0.1, 0.5])
        batched_position, _ = jax.jit(jax.vmap(run))(alphas)
        single = jax.jit(run)
        for k, alpha in enumerate(alphas):
            np.testing.assert_allclose(batched_position[k], single(alpha)[0], rtol=0, atol=1e-9)
