"""The failure record of ``sphjax.rollout``: kind, first step and particle of a failure injected at a known
step, in a single run and in one ``jax.vmap`` whose other members do not fail; the state held at the last good one.

The injection moves particles at the start of step ``AT[member]``: a NaN position (non-finite), a jump out of the
tank's domain (out of the domain, the particle an edge cell would otherwise hold), and far particles piled onto
one (more neighbours than the list holds).
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sphjax import FailureKind, describe, make_step, rollout
from sphjax.scenes import hydrostatic_tank

STEPS = 8
CAPACITY = 32
PARTICLE = 27
HEALTHY, NONFINITE, ESCAPE, CROWD = range(4)
AT = (STEPS + 10, 5, 3, 6)

SCENE = hydrostatic_tank(spacing=0.04, depth=0.32, width=0.32)
CONFIG = dataclasses.replace(SCENE.config, neighbor_capacity=CAPACITY, cell_capacity=64)


def _shifts():
    position = np.asarray(SCENE.state.particles.position)
    fluid = np.flatnonzero(np.asarray(SCENE.state.particles.is_fluid))
    shifts = np.zeros((4,) + position.shape)
    shifts[NONFINITE, PARTICLE] = np.nan
    shifts[ESCAPE, PARTICLE, 1] = 10.0
    distance = np.linalg.norm(position[fluid] - position[PARTICLE], axis=1)
    far = fluid[distance > 1.2 * CONFIG.cutoff][-20:]
    offsets = 0.1 * CONFIG.spacing * np.stack([np.cos(np.arange(20)), np.sin(np.arange(20))], axis=1)
    shifts[CROWD, far] = position[PARTICLE] + offsets - position[far]
    return jnp.asarray(shifts, dtype=position.dtype)


def _injected(step):
    def injected(state, injection):
        at, shift = injection
        hit = state.step + 1 == at
        moved = state.particles.position + jnp.where(hit, shift, 0.0)
        return step(eqx.tree_at(lambda s: s.particles.position, state, moved), SCENE.params)

    return injected


@pytest.fixture(scope="module")
def runs():
    shifts = _shifts()
    step = _injected(make_step(CONFIG))
    run = jax.jit(lambda injection: rollout(step, SCENE.state, injection, STEPS))
    batch = (jnp.asarray(AT, dtype=jnp.int32), shifts)
    single = [run((batch[0][m], shifts[m])) for m in range(4)]
    return single, jax.jit(jax.vmap(lambda injection: rollout(step, SCENE.state, injection, STEPS)))(batch)


def _records(runs, member):
    single, (final, _, failure) = runs
    batched = jax.tree_util.tree_map(lambda leaf: int(leaf[member]), failure)
    one = jax.tree_util.tree_map(int, single[member][2])
    assert (one.kind, one.step, one.index) == (batched.kind, batched.step, batched.index)
    healthy = jax.tree_util.tree_map(lambda leaf: int(leaf[HEALTHY]), failure)
    assert (healthy.kind, healthy.step, healthy.index) == (FailureKind.NONE, -1, -1)
    return one, jax.tree_util.tree_map(lambda leaf: leaf[member], final)


def test_healthy_run_reports_no_failure_and_runs_every_step(runs):
    single, (final, _, failure) = runs
    assert int(single[HEALTHY][0].step) == STEPS
    assert describe(failure)[HEALTHY] == "no failure"
    assert failure.kind.dtype == jnp.int32 and failure.kind.shape == (4,)


def test_nan_position_is_reported_at_its_step_and_particle_and_the_last_good_state_kept(runs):
    failure, final = _records(runs, NONFINITE)
    assert (failure.kind, failure.step, failure.index) == (FailureKind.NONFINITE, AT[NONFINITE], PARTICLE)
    assert int(final.step) == AT[NONFINITE] - 1
    assert np.all(np.isfinite(np.asarray(final.particles.position)))
    sentence = f"non-finite position, velocity or pressure at step 5, particle {PARTICLE}"
    assert describe(runs[1][2])[NONFINITE] == sentence


def test_particle_outside_the_grid_is_reported_not_clipped_silently(runs):
    failure, final = _records(runs, ESCAPE)
    assert (failure.kind, failure.step, failure.index) == (FailureKind.OUT_OF_DOMAIN, AT[ESCAPE], PARTICLE)
    assert int(final.step) == AT[ESCAPE] - 1


def test_crowded_neighbour_list_is_reported_at_its_step_with_the_first_overfull_particle(runs):
    failure, final = _records(runs, CROWD)
    assert (failure.kind, failure.step) == (FailureKind.NEIGHBOR_OVERFLOW, AT[CROWD])
    position = np.asarray(final.particles.position) + np.asarray(_shifts()[CROWD])
    distance = np.linalg.norm(position[:, None] - position[None], axis=-1)
    count = np.sum(distance < CONFIG.cutoff, axis=1) - 1
    assert count.max() > CAPACITY
    assert failure.index == int(np.flatnonzero(count > CAPACITY)[0])
