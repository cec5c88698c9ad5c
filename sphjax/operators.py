"""Matrix-free SPH sums over a neighbour list: density, divergence, gradient, Laplacian.

Pair quantities (separations, kernel values and gradients) are evaluated once per neighbour list
in :class:`Pairs`; each operator is then a gather and a weighted sum. Every particle carries the
same volume ``V`` (``m / rho0``), which keeps the Laplacian symmetric.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from .kernels import Kernel, kernel_gradient, laplacian_pair_weight
from .neighbors import NeighborList


class Pairs(eqx.Module):
    """Per-pair geometry for particle i and its k-th neighbour j; masked slots are zero."""

    indices: Int[Array, "n k"]
    mask: Bool[Array, "n k"]
    offset: Float[Array, "n k d"]
    weight: Float[Array, "n k"]
    gradient: Float[Array, "n k d"]
    laplacian_weight: Float[Array, "n k"]


def make_pairs(
    position: Float[Array, "n d"], neighbors: NeighborList, kernel: Kernel, h: float, cutoff: float | None = None
) -> Pairs:
    """Evaluate kernel values and gradients for every listed pair.

    ``laplacian_weight`` is :func:`~sphjax.kernels.laplacian_pair_weight`, the non-negative pair
    weight of the Shao–Lo / Morris Laplacian. With ``cutoff`` (a list built with a larger radius,
    :class:`~sphjax.neighbors.NeighborCache`) only the pairs closer than it are kept in ``mask``.
    """
    mask = neighbors.mask
    offset = jnp.where(mask[..., None], position[:, None, :] - position[neighbors.indices], 0.0)
    r2 = jnp.sum(offset**2, axis=-1)
    if cutoff is not None:
        mask = mask & (r2 < cutoff**2)
        offset = jnp.where(mask[..., None], offset, 0.0)
        r2 = jnp.where(mask, r2, 0.0)
    r = jnp.sqrt(jnp.where(mask, r2, 1.0))
    weight = jnp.where(mask, kernel.value(r, h), 0.0)
    gradient = jnp.where(mask[..., None], kernel_gradient(kernel, offset, h), 0.0)
    laplacian_weight = jnp.where(mask, laplacian_pair_weight(kernel, r, r2, h), 0.0)
    return Pairs(
        indices=neighbors.indices,
        mask=mask,
        offset=offset,
        weight=weight,
        gradient=gradient,
        laplacian_weight=laplacian_weight,
    )


BARRIER_BACKENDS = ("cpu",)


def gather(pairs: Pairs, field: Array) -> Array:
    """Values of ``field`` at each particle's neighbours, shape (n, k, ...).

    On the backends in ``BARRIER_BACKENDS`` (the CPU) the gather is kept out of the fusion with the
    sum that follows, whose fused form XLA's CPU backend runs about twice as slowly; elsewhere (GPU)
    it is left to fuse, so that the gathered values need not be written to memory.
    """
    values = field[pairs.indices]
    if jax.default_backend() in BARRIER_BACKENDS:
        return jax.lax.optimization_barrier(values)
    return values


def summation_density(pairs: Pairs, mass: float | Array, self_weight: float | Array) -> Float[Array, " n"]:
    """rho_i = m (W(0) + sum_j W_ij), in kg/m^d."""
    return mass * (self_weight + jnp.sum(pairs.weight, axis=1))


def divergence(pairs: Pairs, field: Float[Array, "n d"], volume: float | Array) -> Float[Array, " n"]:
    """div F_i = V sum_j (F_j - F_i) . grad_i W_ij."""
    difference = gather(pairs, field) - field[:, None, :]
    return volume * jnp.sum(difference * pairs.gradient, axis=(1, 2))


def correction_matrix(pairs: Pairs, volume: float | Array) -> Float[Array, "n d d"]:
    """The kernel-gradient renormalisation (V sum_j grad_i W_ij (x) (r_j - r_i))^-1.

    Where the support is too truncated for the inverse to be trusted (determinant below 0.25,
    as near a free surface) the identity is used.
    """
    moment = -volume * jnp.einsum("nka,nkb->nab", pairs.gradient, pairs.offset)
    dim = moment.shape[-1]
    determinant = jnp.linalg.det(moment)
    eye = jnp.broadcast_to(jnp.eye(dim, dtype=moment.dtype), moment.shape)
    trusted = determinant > 0.25
    safe = jnp.where(trusted[:, None, None], moment, eye)
    return jnp.where(trusted[:, None, None], jnp.linalg.inv(safe), eye)


def gradient(
    pairs: Pairs, field: Float[Array, " n"], volume: float | Array, correction: Array | None = None
) -> Float[Array, "n d"]:
    """grad f_i = L_i V sum_j (f_j - f_i) grad_i W_ij, with ``L_i`` from :func:`correction_matrix` or identity."""
    difference = gather(pairs, field) - field[:, None]
    raw = volume * jnp.sum(difference[..., None] * pairs.gradient, axis=1)
    if correction is None:
        return raw
    return jnp.einsum("nab,nb->na", correction, raw)


def symmetric_gradient(pairs: Pairs, field: Float[Array, " n"], volume: float | Array) -> Float[Array, "n d"]:
    """grad f_i = V sum_j (f_i + f_j) grad_i W_ij: not exact for linear fields, but conserves momentum
    and makes positive pressures push every pair apart, which keeps particles off walls."""
    total = gather(pairs, field) + field[:, None]
    return volume * jnp.sum(total[..., None] * pairs.gradient, axis=1)


def laplacian(pairs: Pairs, field: Array, volume: float | Array) -> Array:
    """lap f_i = V sum_j w_ij (f_j - f_i) with the Shao–Lo pair weight; ``field`` is (n,) or (n, d)."""
    neighbour = gather(pairs, field)
    weight = pairs.laplacian_weight if field.ndim == 1 else pairs.laplacian_weight[..., None]
    own = field[:, None] if field.ndim == 1 else field[:, None, :]
    return volume * jnp.sum(weight * (neighbour - own), axis=1)


def least_squares_laplacian(pairs: Pairs, field: Float[Array, " n"], h: float) -> Float[Array, " n"]:
    """lap f_i from the kernel-weighted least-squares fit of a quadratic through the neighbours,
    f_j - f_i = g . d + d^T H d / 2 with d = r_j - r_i: exact for quadratic fields on any particle
    arrangement whose neighbours span the quadratics (a full support does). It is not symmetric in
    i and j, so the pressure solve keeps the Shao–Lo Laplacian (its conjugate gradients need a
    symmetric operator); use this one where accuracy on disordered particles matters."""
    d = -pairs.offset / h
    dim = d.shape[-1]
    upper = [(a, b) for a in range(dim) for b in range(a, dim)]
    basis = jnp.concatenate([d, jnp.stack([d[..., a] * d[..., b] for a, b in upper], axis=-1)], axis=-1)
    weight = jnp.where(pairs.mask, pairs.weight, 0.0)
    moments = jnp.einsum("nk,nkp,nkq->npq", weight, basis, basis)
    difference = jnp.where(pairs.mask, gather(pairs, field) - field[:, None], 0.0)
    coefficients = jnp.linalg.solve(moments, jnp.einsum("nk,nkp,nk->np", weight, basis, difference)[..., None])[..., 0]
    diagonal = [dim + k for k, (a, b) in enumerate(upper) if a == b]
    return 2.0 * jnp.sum(coefficients[:, diagonal], axis=1) / h**2


def position_divergence(pairs: Pairs, volume: float | Array) -> Float[Array, " n"]:
    """div r_i = -V sum_j r_ij . grad_i W_ij: about d in a full support, smaller near a free surface."""
    return -volume * jnp.sum(pairs.offset * pairs.gradient, axis=(1, 2))


def pressure_force(pairs: Pairs, pressure: Float[Array, " n"], fluid: Bool[Array, " n"], volume) -> Float[Array, "n d"]:
    """Force of the fluid's pressure on each particle, N (N per metre of depth in 2D).

    Pair (i, j) contributes -V^2 (p_i + p_j) grad_i W_ij, the pair force of the step's symmetric
    pressure gradient; only pairs with at least one fluid particle count, so on a wall or body
    particle this is the force the water exerts on it, and the pairs' forces cancel in the sum.
    """
    with_fluid = (fluid[:, None] | gather(pairs, fluid)) & pairs.mask
    total = jnp.where(with_fluid, gather(pairs, pressure) + pressure[:, None], 0.0)
    return -(volume**2) * jnp.sum(total[..., None] * pairs.gradient, axis=1)
