"""Cell-list neighbour search into a fixed-capacity neighbour list.

Particles are binned into cubic cells no smaller than the cut-off radius and sorted by cell; each
particle then scans the 3^d cells around its own, as 3^(d-1) rows of three cells that are
consecutive in the sorted order. The result has a fixed shape: ``capacity`` neighbour slots per
particle. When a row of three cells holds more than ``cell_capacity`` particles or a particle has
more than ``capacity`` neighbours, entries are dropped and ``overflow`` is set: the caller must
rebuild with larger capacities (``sphjax.simulate`` does). Work and memory are O(n).

A :class:`NeighborCache` holds a list built with a larger radius (cut-off + skin) and the
positions it was built at, so that it can be reused (Verlet's list): :func:`refresh` rebuilds it,
inside the compiled loop, only once some particle has moved more than half the skin since the
build or the set of active particles has changed.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int


@dataclass(frozen=True, kw_only=True)
class CellGrid:
    """A regular grid of cells covering the box ``[lo, hi]`` (metres) with cells of side >= ``cutoff``."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    cutoff: float

    def __post_init__(self):
        if len(self.lo) != len(self.hi) or len(self.lo) not in (2, 3):
            raise ValueError(f"domain: lo and hi must both have 2 or 3 coordinates, got {self.lo} and {self.hi}")
        if self.cutoff <= 0:
            raise ValueError(f"cutoff: must be > 0, got {self.cutoff}")
        for k, (a, b) in enumerate(zip(self.lo, self.hi)):
            if not b > a:
                raise ValueError(f"domain: hi[{k}] = {b} must exceed lo[{k}] = {a}")

    @property
    def dim(self) -> int:
        return len(self.lo)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(max(1, int(math.floor((b - a) / self.cutoff))) for a, b in zip(self.lo, self.hi))

    @property
    def cell_size(self) -> tuple[float, ...]:
        return tuple((b - a) / m for a, b, m in zip(self.lo, self.hi, self.shape))

    @property
    def cell_count(self) -> int:
        return int(np.prod(self.shape))


class NeighborList(eqx.Module):
    """For each particle, the indices of the particles within the cut-off (itself excluded).

    Unused slots hold the particle's own index and are ``False`` in ``mask``.
    """

    indices: Int[Array, "n k"]
    mask: Bool[Array, "n k"]
    count: Int[Array, " n"]
    cell_occupancy_max: Int[Array, ""]
    overflow: Bool[Array, ""]
    out_of_domain: Bool[Array, " n"]


def _ravel(index: Int[Array, "n d"], shape: tuple[int, ...]) -> Int[Array, " n"]:
    strides = np.cumprod((1,) + shape[:0:-1])[::-1].astype(np.int32)
    return jnp.sum(index * jnp.asarray(strides)[None, :], axis=1)


def build_neighbor_list(
    position: Float[Array, "n d"],
    active: Bool[Array, " n"],
    grid: CellGrid,
    capacity: int,
    cell_capacity: int,
) -> NeighborList:
    """Neighbours within ``grid.cutoff`` of each active particle (inactive particles have none).

    The cells are numbered with the last axis fastest, so the three cells of a row along it that
    surround a particle's cell hold consecutive particles once sorted by cell; each particle scans
    the 3^(d-1) such rows, ``cell_capacity`` candidates from each (the capacity of a row of three
    cells).
    """
    n, dim = position.shape
    shape = grid.shape
    lo = jnp.asarray(grid.lo, dtype=position.dtype)
    size = jnp.asarray(grid.cell_size, dtype=position.dtype)
    upper = jnp.asarray(shape, dtype=jnp.int32)
    cell_index = jnp.floor((position - lo[None, :]) / size[None, :]).astype(jnp.int32)
    out_of_domain = active & jnp.any((cell_index < 0) | (cell_index >= upper[None, :]), axis=1)
    cell_index = jnp.clip(cell_index, 0, upper[None, :] - 1)
    cell = jnp.where(active, _ravel(cell_index, shape), grid.cell_count)
    order = jnp.argsort(cell)
    start = jnp.searchsorted(cell[order], jnp.arange(grid.cell_count + 1), side="left")
    slots = jnp.arange(cell_capacity)
    own = jnp.arange(n)
    cutoff2 = grid.cutoff**2
    last = cell_index[:, -1]
    first_cell = jnp.maximum(last - 1, 0) - last
    end_cell = jnp.minimum(last + 1, upper[-1] - 1) - last

    def scan_row(carry, offset):
        indices, count, fullest = carry
        neighbour = cell_index + offset[None, :]
        inside = jnp.all((neighbour >= 0) & (neighbour < upper[None, :]), axis=1)
        row_cell = _ravel(jnp.clip(neighbour, 0, upper[None, :] - 1), shape)
        begin = start[row_cell + first_cell]
        filled = jnp.where(inside & active, start[row_cell + end_cell + 1] - begin, 0)
        slot = jnp.minimum(begin[:, None] + slots[None, :], n - 1)
        candidate = order[slot]
        separation = position[:, None, :] - position[candidate]
        valid = (
            (slots[None, :] < filled[:, None])
            & (jnp.sum(separation**2, axis=-1) < cutoff2)
            & (candidate != own[:, None])
        )
        place = count[:, None] + jnp.cumsum(valid, axis=1, dtype=jnp.int32) - 1
        place = jnp.where(valid & (place < capacity), place, capacity)
        indices = indices.at[own[:, None], place].set(candidate, mode="drop")
        count = count + jnp.sum(valid, axis=1, dtype=jnp.int32)
        return (indices, count, jnp.maximum(fullest, jnp.max(filled))), None

    rows = [offset + (0,) for offset in itertools.product((-1, 0, 1), repeat=dim - 1)]
    offsets = jnp.asarray(rows, dtype=jnp.int32)
    initial = (jnp.broadcast_to(own[:, None], (n, capacity)), jnp.zeros(n, dtype=jnp.int32), jnp.int32(0))
    (indices, count, occupancy_max), _ = jax.lax.scan(scan_row, initial, offsets)
    overflow = (occupancy_max > cell_capacity) | jnp.any(count > capacity)
    mask = jnp.arange(capacity)[None, :] < jnp.minimum(count, capacity)[:, None]
    return NeighborList(
        indices=indices,
        mask=mask,
        count=count,
        cell_occupancy_max=occupancy_max,
        overflow=overflow,
        out_of_domain=out_of_domain,
    )


def suggested_capacities(dim: int, cutoff_over_spacing: float, cell_size_over_spacing: float) -> tuple[int, int]:
    """Neighbour and row capacities (a row: three cells along the last axis) for particles near
    lattice spacing, with room for 50 % compression."""
    ball = math.pi * cutoff_over_spacing**2 if dim == 2 else 4.0 / 3.0 * math.pi * cutoff_over_spacing**3
    row = 3.0 * cell_size_over_spacing**dim
    return int(math.ceil(1.5 * ball / 8.0) * 8), int(math.ceil(1.5 * row / 4.0) * 4) + 4


class NeighborCache(eqx.Module):
    """A neighbour list built at ``reference`` with the grid's cut-off (the interaction cut-off plus
    a skin), the active set it was built for, and the number of builds so far."""

    neighbors: NeighborList
    reference: Float[Array, "n d"]
    active: Bool[Array, " n"]
    builds: Int[Array, ""]


def build_cache(
    position: Float[Array, "n d"], active: Bool[Array, " n"], grid: CellGrid, capacity: int, cell_capacity: int
) -> NeighborCache:
    """A fresh :class:`NeighborCache` at ``position`` (``grid.cutoff`` is the list's radius)."""
    return NeighborCache(
        neighbors=build_neighbor_list(position, active, grid, capacity, cell_capacity),
        reference=jax.lax.stop_gradient(position),
        active=active,
        builds=jnp.ones((), dtype=jnp.int32),
    )


def refresh(
    cache: NeighborCache,
    position: Float[Array, "n d"],
    active: Bool[Array, " n"],
    grid: CellGrid,
    capacity: int,
    cell_capacity: int,
    skin: float,
) -> tuple[NeighborCache, Bool[Array, ""]]:
    """``cache`` if it still lists every pair closer than ``grid.cutoff - skin`` at ``position``, else
    a rebuilt one; and whether it was rebuilt.

    No pair can have closed in by more than the skin while no particle has moved more than half of
    it since the build, so a pair within the interaction cut-off now was within the list's radius
    then; a particle that became active (or inactive) since is not in (or still in) the list.
    """
    moved = jnp.max(jnp.where(active, jnp.sum((position - cache.reference) ** 2, axis=1), 0.0))
    stale = (moved > (0.5 * skin) ** 2) | jnp.any(active != cache.active)

    def rebuild(cache):
        fresh = build_cache(position, active, grid, capacity, cell_capacity)
        return eqx.tree_at(lambda c: c.builds, fresh, cache.builds + 1)

    return jax.lax.cond(stale, rebuild, lambda cache: cache, cache), stale
