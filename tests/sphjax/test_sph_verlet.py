"""Reused neighbour lists (``ISPHConfig.neighbor_skin``): complete at every step against brute force,
rebuilt only when needed, and giving the results of lists built afresh at every step."""

import dataclasses
import functools

import jax
import numpy as np
import pytest

from sphjax import initial_state, make_step, simulate, with_neighbor_list
from sphjax.scenes import dam_break

STEPS = 60


@functools.lru_cache(maxsize=None)
def scene(skin_spacings: float):
    base = dam_break(resolution=10, cfl=0.25)
    config = dataclasses.replace(base.config, neighbor_skin=skin_spacings * base.config.spacing)
    return base, config


@functools.lru_cache(maxsize=None)
def stepped(skin_spacings: float):
    """The states before each step and the states after, stepping one jitted step at a time."""
    base, config = scene(skin_spacings)
    step = jax.jit(make_step(config))
    state = with_neighbor_list(base.state, config)
    before, after, built = [], [], []
    for _ in range(STEPS):
        new, diagnostics = step(state, base.params)
        before.append(state)
        after.append(new)
        built.append(bool(diagnostics.neighbor_build))
        state = new
    return config, before, after, np.asarray(built)


def pairs_within(position, active, radius):
    x = np.asarray(position)[np.asarray(active)]
    index = np.flatnonzero(np.asarray(active))
    distance = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    i, j = np.nonzero((distance < radius) & ~np.eye(len(x), dtype=bool))
    return set(zip(index[i].tolist(), index[j].tolist()))


def listed_pairs(cache):
    indices = np.asarray(cache.neighbors.indices)
    mask = np.asarray(cache.neighbors.mask)
    i, k = np.nonzero(mask)
    return set(zip(i.tolist(), indices[i, k].tolist()))


def test_reused_list_holds_every_pair_within_the_cutoff_at_every_step():
    config, before, after, built = stepped(1.0)
    for k, (start, end) in enumerate(zip(before, after)):
        particles = start.particles
        needed = pairs_within(particles.position, particles.active, config.cutoff)
        missing = needed - listed_pairs(end.neighbors)
        assert not missing, f"step {k + 1}: {len(missing)} pairs within the cut-off are not listed"
    assert not any(bool(s.neighbors.neighbors.overflow) for s in after)


def test_list_is_rebuilt_only_after_half_a_skin_of_motion():
    config, before, after, built = stepped(1.0)
    assert 2 <= built.sum() < STEPS // 2
    for k in range(1, STEPS):
        reference = np.asarray(before[k].neighbors.reference)
        moved = np.max(np.linalg.norm(np.asarray(before[k].particles.position) - reference, axis=1))
        assert built[k] == (moved > 0.5 * config.neighbor_skin)


def test_reused_list_gives_the_results_of_fresh_lists():
    _, _, reused, _ = stepped(1.0)
    base, config = scene(0.0)
    step = jax.jit(make_step(config))
    state = base.state
    for _ in range(STEPS):
        state, _ = step(state, base.params)
    np.testing.assert_allclose(np.asarray(reused[-1].particles.position), np.asarray(state.particles.position), atol=1e-5)
    np.testing.assert_allclose(np.asarray(reused[-1].particles.pressure), np.asarray(state.particles.pressure), atol=0.5)


def test_overflow_of_a_reused_list_enlarges_the_capacities_and_rebuilds_it():
    base, config = scene(1.0)
    small = dataclasses.replace(config, neighbor_capacity=8)
    state, grown, diagnostics = simulate(base.state, base.params, small, steps=4, chunk=2, progress=False)
    assert grown.capacities[0] > 8
    assert grown.capacities[0] >= diagnostics["max_neighbors"].max()
    assert state.neighbors.neighbors.indices.shape[1] == grown.capacities[0]
    assert not diagnostics["neighbor_overflow"].any()


def test_a_state_with_a_list_needs_a_skin():
    base, config = scene(1.0)
    state = initial_state(base.state.particles, config)
    fresh = dataclasses.replace(config, neighbor_skin=0.0)
    with pytest.raises(ValueError, match="state.neighbors: the state carries a neighbour list"):
        make_step(fresh)(state, base.params)
