import hypothesis.strategies as st
import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings

from sphjax import CellGrid, build_neighbor_list

CUTOFF = 0.3
GRIDS = {dim: CellGrid(lo=(0.0,) * dim, hi=(1.2,) * dim, cutoff=CUTOFF) for dim in (2, 3)}
SIZE = 40
BUILD = {
    dim: jax.jit(lambda p, a, dim=dim: build_neighbor_list(p, a, GRIDS[dim], capacity=SIZE, cell_capacity=SIZE))
    for dim in (2, 3)
}


def brute_force(position, active):
    distance = np.linalg.norm(position[:, None, :] - position[None, :, :], axis=-1)
    close = (distance < CUTOFF) & active[:, None] & active[None, :]
    np.fill_diagonal(close, False)
    return [set(np.flatnonzero(row)) for row in close]


@settings(max_examples=25, deadline=None)
@given(
    dim=st.sampled_from([2, 3]),
    seed=st.integers(0, 2**31 - 1),
    inactive_fraction=st.sampled_from([0.0, 0.3]),
)
def test_neighbor_list_equals_brute_force(dim, seed, inactive_fraction):
    rng = np.random.default_rng(seed)
    position = rng.uniform(0.0, 1.2, size=(SIZE, dim)).astype(np.float32)
    active = rng.uniform(size=SIZE) >= inactive_fraction
    result = BUILD[dim](jnp.asarray(position), jnp.asarray(active))
    assert not bool(result.overflow)
    indices, mask = np.asarray(result.indices), np.asarray(result.mask)
    expected = brute_force(position.astype(np.float64), active)
    for i in range(SIZE):
        found = indices[i][mask[i]]
        assert len(found) == len(set(found))
        assert set(found) == expected[i]


def test_overflow_is_reported_not_silent():
    position = jnp.asarray(np.random.default_rng(1).uniform(0.0, 0.25, size=(30, 2)), dtype=jnp.float32)
    active = jnp.ones(30, dtype=bool)
    small = build_neighbor_list(position, active, GRIDS[2], capacity=8, cell_capacity=40)
    assert bool(small.overflow)
    crowded_cell = build_neighbor_list(position, active, GRIDS[2], capacity=40, cell_capacity=8)
    assert bool(crowded_cell.overflow)


def test_vmap_equals_loop():
    rng = np.random.default_rng(2)
    batch = jnp.asarray(rng.uniform(0.0, 1.2, size=(3, SIZE, 2)), dtype=jnp.float32)
    active = jnp.ones(SIZE, dtype=bool)
    batched = jax.vmap(lambda p: BUILD[2](p, active))(batch)
    for b in range(3):
        single = BUILD[2](batch[b], active)
        np.testing.assert_array_equal(batched.indices[b], single.indices)
        np.testing.assert_array_equal(batched.count[b], single.count)
