"""The coupled fluid–body step is differentiable: the floating body's displacement after 50 steps against the body
density and the water's initial velocity, reverse mode against central differences in float64."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import pytest

from coupling.fluid import CoupledConfig, make_coupled_step
from coupling.scenes import floating_rectangle

STEPS = 50


@pytest.fixture(scope="module")
def displacement():
    with jax.enable_x64(True):
        state, params, config = floating_rectangle(500.0)
        config = CoupledConfig(
            fluid=dataclasses.replace(config.fluid, ppe_rtol=1e-12), rigid=config.rigid, body_slots=config.body_slots
        )
        state = jax.tree_util.tree_map(
            lambda x: x.astype(jnp.float64) if jnp.issubdtype(x.dtype, jnp.floating) else x, state
        )
        step = make_coupled_step(config)
        start = state.bodies.position[0]

        def moved(density, speed):
            p = eqx.tree_at(lambda q: q.rigid.density, params, jnp.reshape(density, (1,)))
            fluid = state.fluid.particles
            velocity = jnp.where(fluid.is_fluid[:, None], jnp.asarray([1.0, 0.0]) * speed, fluid.velocity)
            s = eqx.tree_at(lambda s: s.fluid.particles.velocity, state, velocity)
            final, _ = jax.lax.scan(lambda c, _: step(c, p), s, None, length=STEPS)
            return jnp.sum(final.bodies.position[0] - start)

        yield moved


@pytest.mark.parametrize("argument, step", [(0, 1e-3), (1, 1e-5)], ids=["body_density", "water_velocity"])
def test_coupled_gradient_matches_central_differences(displacement, argument, step):
    with jax.enable_x64(True):
        point = [500.0, 0.1]
        analytic = float(jax.jit(jax.grad(displacement, argnums=argument))(*point))
        f = jax.jit(displacement)
        plus, minus = list(point), list(point)
        plus[argument] += step
        minus[argument] -= step
        numeric = (float(f(*plus)) - float(f(*minus))) / (2 * step)
        assert abs(numeric) > 1e-6
        assert analytic == pytest.approx(numeric, rel=1e-3)
