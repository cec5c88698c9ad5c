"""A multilevel (aggregation multigrid) preconditioner for the pressure Poisson equation.

The pressure matrix of a step (``sphjax.isph``) is, on the rows that are not held,
``(A p)_i = row_sum_i p_i - sum_j w_ij p_j`` with symmetric pair weights ``w_ij >= 0`` and
``row_sum_i >= sum_j w_ij`` (the pressure of held neighbours counts as zero), and the identity on
held rows: a graph Laplacian plus a non-negative diagonal shift. Jacobi-preconditioned conjugate
gradients needs a number of iterations that grows like 1 / dx on it; this preconditioner keeps the
count nearly constant under refinement.

The method is aggregation multigrid on the neighbour-search cells:

* level 0 is the particles; the level-1 unknowns are the cells of the neighbour search's
  :class:`~sphjax.neighbors.CellGrid` (side >= the cut-off). A free particle belongs to the cell it
  lies in, held particles to none (their rows stay the identity). Each coarser level merges 2^d
  cells (2 x 2 or 2 x 2 x 2; odd sides get an empty cell).
* Prolongation is piecewise constant (a cell's value is given to all its particles or sub-cells) and
  restriction its transpose; the coarse matrices are the Galerkin products P^T A P, assembled from
  the pair weights by scatter-adds into a stencil over the 3^d neighbouring cells (a pair is
  shorter than the cut-off, so it joins the same or adjacent cells). Each coarse matrix is stored as
  its couplings (>= 0) and its excess (the row sum, >= 0: what held neighbours and the missing
  support add), which keeps it a symmetric diagonally dominant M-matrix without cancellation.
* The coarsest grid (at most ``coarsest_cells`` cells) is solved exactly by a dense inverse.
* One application smooths on the particles, corrects once from level 1, and smooths again; each
  grid level likewise smooths, corrects ``cycle`` times from the next level (2, the default: a
  W-cycle below the particles; 1: a V-cycle) and smooths. Piecewise-constant aggregation needs the
  W-cycle: with the V-cycle the iterations grow as N^0.2 in the 2D dam break, with it as N^0.05.
  The smoother is the Chebyshev polynomial of degree ``sweeps`` in the Jacobi-scaled matrix (degree
  1: damped Jacobi), the same before and after. Gershgorin's bound puts the Jacobi-scaled spectrum
  in (0, 2] and the polynomial damps [2 / SMOOTHING_RANGE, 2], so the smoother converges on all of
  it and the cycle is positive definite.

The result is a fixed linear operator: symmetric, and positive definite whenever A is, so it is a
valid preconditioner for conjugate gradients (``sphjax.solver.solve_spd(..., preconditioner=...)``).
All arrays it is built from are held constant under differentiation: it changes how fast the solve
converges, not what it converges to. Shapes follow from the grid (static), so it works under ``jit``
and ``vmap``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from .neighbors import CellGrid
from .operators import BARRIER_BACKENDS

SMOOTHING_RANGE = 6.0
SPECTRUM_BOUND = 2.0


def _offsets(dim: int) -> np.ndarray:
    """The 3^d offsets between neighbouring cells; reversing the order negates them."""
    return np.asarray(list(itertools.product((-1, 0, 1), repeat=dim)), dtype=np.int32)


def _shift(x: Array, offset) -> Array:
    """y[I] = x[I + offset] on a grid array, zero outside (|offset| <= 1)."""
    padded = jnp.pad(x, 1)
    return padded[tuple(slice(1 + o, 1 + o + m) for o, m in zip(offset, x.shape))]


def _chebyshev(matvec, inverse_diagonal, r, degree):
    """The Chebyshev polynomial approximation of A^-1 r on [lower, SPECTRUM_BOUND] for the Jacobi-scaled A."""
    upper = SPECTRUM_BOUND
    lower = upper / SMOOTHING_RANGE
    theta, delta = (upper + lower) / 2, (upper - lower) / 2
    sigma = theta / delta
    rho = 1.0 / sigma
    direction = inverse_diagonal * r / theta
    x = direction
    residual = r
    for _ in range(degree - 1):
        residual = residual - matvec(direction)
        rho_next = 1.0 / (2.0 * sigma - rho)
        direction = rho_next * rho * direction + (2.0 * rho_next / delta) * inverse_diagonal * residual
        rho = rho_next
        x = x + direction
    return x


class _Grid:
    """One coarse level on a grid of ``shape``: couplings (cells..., 3^d) to the neighbouring cells
    (offsets in the order of :func:`_offsets`) and excess (cells...)."""

    def __init__(self, couplings, excess):
        self.shape = excess.shape
        self.offsets = _offsets(len(self.shape))
        self.couplings = self._symmetrised(couplings)
        self.excess = excess
        diagonal = excess + jnp.sum(self.couplings, axis=-1)
        self.diagonal = jnp.where(diagonal > 0, diagonal, 1.0)

    def _symmetrised(self, couplings):
        mirrored = [
            _shift(couplings[..., len(self.offsets) - 1 - k], offset) for k, offset in enumerate(self.offsets)
        ]
        return 0.5 * (couplings + jnp.stack(mirrored, axis=-1))

    def matvec(self, x):
        neighbours = sum(
            self.couplings[..., k] * _shift(x, offset)
            for k, offset in enumerate(self.offsets)
            if np.any(offset)
        )
        return self.diagonal * x - neighbours

    def coarsened(self) -> "_Grid":
        """The Galerkin matrix on cells merged 2^d at a time (odd sides padded by an empty cell)."""
        dim = len(self.shape)
        coarse_shape = tuple((m + 1) // 2 for m in self.shape)
        pad = [(0, 2 * c - m) for c, m in zip(coarse_shape, self.shape)]
        index = {tuple(o): k for k, o in enumerate(self.offsets)}
        parities = self.offsets[np.all(self.offsets >= 0, axis=1)]
        transfer = np.zeros((len(self.offsets), len(parities), len(self.offsets)), dtype=np.float32)
        for k, offset in enumerate(self.offsets):
            for a, parity in enumerate(parities):
                target = tuple((parity + offset) // 2)
                if any(target):
                    transfer[k, a, index[target]] = 1.0
        couplings = _blocks(jnp.pad(self.couplings, pad + [(0, 0)]), coarse_shape)
        couplings = couplings.reshape(coarse_shape + (len(parities) * len(self.offsets),))
        couplings = couplings @ jnp.asarray(transfer.reshape(-1, len(self.offsets)), dtype=couplings.dtype)
        excess = jnp.sum(_blocks(jnp.pad(self.excess, pad), coarse_shape), axis=-1)
        return _Grid(couplings, excess)

    def restrict(self, x, coarse_shape):
        pad = [(0, 2 * c - m) for c, m in zip(coarse_shape, self.shape)]
        return jnp.sum(_blocks(jnp.pad(x, pad), coarse_shape), axis=-1)

    def prolong(self, x):
        for axis, m in enumerate(self.shape):
            x = jnp.repeat(x, 2, axis=axis)[(slice(None),) * axis + (slice(0, m),)]
        return x

    def dense_inverse(self):
        """The inverse of this level's matrix, assembled densely (for the coarsest level)."""
        count = math.prod(self.shape)
        cells = np.stack(np.meshgrid(*[np.arange(m) for m in self.shape], indexing="ij"), axis=-1)
        cells = cells.reshape(-1, len(self.shape))
        matrix = jnp.diag(self.diagonal.reshape(-1))
        flat = self.couplings.reshape(count, -1)
        for k, offset in enumerate(self.offsets):
            target = cells + offset[None, :]
            inside = np.all((target >= 0) & (target < np.asarray(self.shape)[None, :]), axis=1) & np.any(offset)
            rows = np.flatnonzero(inside)
            cols = np.ravel_multi_index(tuple(target[rows].T), self.shape)
            matrix = matrix.at[rows, cols].add(-flat[rows, k])
        inverse = _inverse(matrix)
        return 0.5 * (inverse + inverse.T)


def _inverse(matrix):
    """Gauss-Jordan inversion without pivoting, stable for the diagonally dominant coarse matrices
    (and on CPU much faster than a LAPACK factorisation at these sizes)."""

    def eliminate(k, a):
        pivot = a[k, k]
        row = a[k] / pivot
        column = a[:, k]
        a = a - column[:, None] * row[None, :]
        a = a.at[k, :].set(row).at[:, k].set(-column / pivot)
        return a.at[k, k].set(1.0 / pivot)

    return jax.lax.fori_loop(0, matrix.shape[0], eliminate, matrix)


def _blocks(x, coarse_shape):
    """Group a grid array (2c_1, ..., 2c_d, ...) into (c_1, ..., c_d, [trailing], 2^d)."""
    dim = len(coarse_shape)
    trailing = x.shape[dim:]
    split = x.reshape(sum(((c, 2) for c in coarse_shape), ()) + trailing)
    order = tuple(range(0, 2 * dim, 2)) + tuple(range(1, 2 * dim, 2))
    moved = jnp.transpose(split, order + tuple(range(2 * dim, 2 * dim + len(trailing))))
    moved = moved.reshape(coarse_shape + (2**dim,) + trailing)
    return jnp.moveaxis(moved, dim, -1)


def multilevel_preconditioner(
    position: Float[Array, "n d"],
    indices: Int[Array, "n k"],
    mask: Bool[Array, "n k"],
    weight: Float[Array, "n k"],
    row_sum: Float[Array, " n"],
    held: Bool[Array, " n"],
    grid: CellGrid,
    *,
    sweeps: int = 1,
    cycle: int = 2,
    coarsest_cells: int = 256,
) -> Callable[[Float[Array, " n"]], Float[Array, " n"]]:
    """Build the preconditioner ``apply(r) -> z`` (z approximates A^-1 r) for one pressure matrix.

    ``indices``, ``mask`` are the neighbour list the pair ``weight`` (V times the Laplacian pair
    weight, >= 0) is laid out on; ``row_sum`` and ``held`` are the pressure matrix's diagonal on free
    rows and its identity rows, as in the step. ``grid`` is the neighbour-search grid the list was
    built on (its cells are no smaller than the cut-off): its cells are the level-1 unknowns.
    ``sweeps`` is the smoother's degree on every level, ``cycle`` the number of coarse corrections on
    each grid level (2: W-cycle, 1: V-cycle), and coarsening stops at a grid of at most
    ``coarsest_cells`` cells, solved exactly.
    """
    if sweeps < 1 or cycle not in (1, 2) or coarsest_cells < 1:
        raise ValueError(f"sweeps >= 1, cycle in (1, 2), coarsest_cells >= 1: got {sweeps}, {cycle}, {coarsest_cells}")
    position, weight, row_sum, held = jax.lax.stop_gradient((position, weight, row_sum, held))
    dim = position.shape[1]
    shape = grid.shape
    size = jnp.asarray(grid.cell_size, dtype=position.dtype)
    cell = jnp.floor((position - jnp.asarray(grid.lo, dtype=position.dtype)[None, :]) / size[None, :]).astype(jnp.int32)
    cell = jnp.clip(cell, 0, jnp.asarray(shape, dtype=jnp.int32)[None, :] - 1)
    strides = jnp.asarray(np.cumprod((1,) + shape[:0:-1])[::-1].astype(np.int32))
    count = math.prod(shape)
    aggregate = jnp.where(held, count, jnp.sum(cell * strides[None, :], axis=1))

    free = ~held
    coupled = mask & free[:, None] & free[indices]
    pair_weight = jnp.where(coupled, weight, 0.0)
    offsets = _offsets(dim)
    offset = cell[indices] - cell[:, None, :]
    stencil = jnp.sum((offset + 1) * jnp.asarray(3 ** np.arange(dim - 1, -1, -1))[None, None, :], axis=-1)
    external = coupled & jnp.any(offset != 0, axis=-1)
    slot = jnp.where(external, aggregate[:, None] * len(offsets) + stencil, count * len(offsets))
    couplings = jax.ops.segment_sum(pair_weight.ravel(), slot.ravel(), num_segments=count * len(offsets) + 1)[:-1]
    listed = jnp.where(mask, weight, 0.0)
    to_held = jnp.sum(jnp.where(mask & held[indices], weight, 0.0), axis=1)
    excess_particle = jnp.maximum(row_sum - jnp.sum(listed, axis=1), 0.0) + to_held
    excess = jax.ops.segment_sum(jnp.where(free, excess_particle, 0.0), aggregate, num_segments=count + 1)[:-1]
    levels = [_Grid(couplings.reshape(shape + (len(offsets),)), excess.reshape(shape))]
    while math.prod(levels[-1].shape) > coarsest_cells:
        levels.append(levels[-1].coarsened())
    coarsest = levels[-1].dense_inverse()

    fine_diagonal = jnp.where(held | (row_sum <= 0), 1.0, row_sum)
    fine_inverse_diagonal = 1.0 / fine_diagonal

    def fine_matvec(p):
        neighbours = p[indices]
        if jax.default_backend() in BARRIER_BACKENDS:
            neighbours = jax.lax.optimization_barrier(neighbours)
        applied = row_sum * p - jnp.sum(pair_weight * neighbours, axis=1)
        return jnp.where(held, p, applied)

    def solve_level(level, r):
        if level == len(levels) - 1:
            return (coarsest @ r.reshape(-1)).reshape(r.shape)
        here = levels[level]
        return cycle_on(here.matvec, 1.0 / here.diagonal, r, here.restrict, here.prolong, level + 1, cycle)

    def cycle_on(matvec, inverse_diagonal, r, restrict, prolong, coarse_level, corrections):
        coarse_shape = levels[coarse_level].shape

        def correct(_, x):
            return x + prolong(solve_level(coarse_level, restrict(r - matvec(x), coarse_shape)))

        x = _chebyshev(matvec, inverse_diagonal, r, sweeps)
        x = correct(0, x) if corrections == 1 else jax.lax.fori_loop(0, corrections, correct, x)
        return x + _chebyshev(matvec, inverse_diagonal, r - matvec(x), sweeps)

    def restrict_particles(r, coarse_shape):
        summed = jax.ops.segment_sum(jnp.where(held, 0.0, r), aggregate, num_segments=count + 1)
        return summed[:-1].reshape(coarse_shape)

    def prolong_particles(x):
        return jnp.where(held, 0.0, jnp.concatenate([x.reshape(-1), jnp.zeros((1,), x.dtype)])[aggregate])

    def apply(r: Float[Array, " n"]) -> Float[Array, " n"]:
        return cycle_on(fine_matvec, fine_inverse_diagonal, r, restrict_particles, prolong_particles, 0, 1)

    return apply
