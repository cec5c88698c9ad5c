"""Smoothing kernels W(r, h) and their radial derivatives, normalised in 2D and 3D.

Both kernels have compact support of radius ``2 h``. The gradient of a kernel with respect to
the first particle's position is ``dW/dr * r_ij / |r_ij|``; :func:`kernel_gradient` evaluates it
with a guarded division so that it, and its derivatives, stay finite at zero separation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax.numpy as jnp
from jaxtyping import Array, Float

SUPPORT_RADIUS = 2.0
KERNELS = ("cubic", "wendland")


@dataclass(frozen=True, kw_only=True)
class Kernel:
    """A radial smoothing kernel of support ``2 h`` in ``dim`` dimensions.

    ``name`` is ``"cubic"`` (Monaghan's M4 cubic spline) or ``"wendland"`` (Wendland C2).
    """

    name: str
    dim: int

    def __post_init__(self):
        if self.name not in KERNELS:
            raise ValueError(f"kernel: unknown kernel {self.name!r}; allowed: {', '.join(KERNELS)}")
        if self.dim not in (2, 3):
            raise ValueError(f"dim: must be 2 or 3, got {self.dim}")

    def normalisation(self, h: float | Array) -> Float[Array, ""]:
        """The factor sigma_d / h^d that makes the kernel integrate to one."""
        if self.name == "cubic":
            sigma = 10.0 / (7.0 * math.pi) if self.dim == 2 else 1.0 / math.pi
        else:
            sigma = 7.0 / (4.0 * math.pi) if self.dim == 2 else 21.0 / (16.0 * math.pi)
        return sigma / h**self.dim

    def value(self, r: Array, h: float | Array) -> Array:
        """W(r, h) in 1/m^d."""
        q = r / h
        if self.name == "cubic":
            inner = 1.0 - 1.5 * q**2 + 0.75 * q**3
            outer = 0.25 * jnp.clip(2.0 - q, 0.0) ** 3
            shape = jnp.where(q < 1.0, inner, outer)
        else:
            t = jnp.clip(1.0 - 0.5 * q, 0.0)
            shape = t**4 * (2.0 * q + 1.0)
        return self.normalisation(h) * shape

    def derivative(self, r: Array, h: float | Array) -> Array:
        """dW/dr in 1/m^(d+1); zero at r = 0 and beyond the support."""
        q = r / h
        if self.name == "cubic":
            inner = -3.0 * q + 2.25 * q**2
            outer = -0.75 * jnp.clip(2.0 - q, 0.0) ** 2
            shape = jnp.where(q < 1.0, inner, outer)
        else:
            t = jnp.clip(1.0 - 0.5 * q, 0.0)
            shape = -5.0 * q * t**3
        return self.normalisation(h) * shape / h


def kernel_gradient(kernel: Kernel, offset: Float[Array, "... d"], h: float | Array) -> Float[Array, "... d"]:
    """grad_i W(|r_i - r_j|, h) for ``offset = r_i - r_j``; exactly zero, with finite derivatives, at r = 0."""
    r2 = jnp.sum(offset**2, axis=-1)
    nonzero = r2 > 0.0
    r = jnp.sqrt(jnp.where(nonzero, r2, 1.0))
    factor = jnp.where(nonzero, kernel.derivative(r, h) / r, 0.0)
    return factor[..., None] * offset


def laplacian_pair_weight(
    kernel: Kernel, r: Float[Array, "..."], r_squared: Float[Array, "..."], h: float | Array
) -> Float[Array, "..."]:
    """-2 r dW/dr / (r^2 + 0.01 h^2), the non-negative pair weight of the Shao–Lo / Morris Laplacian,
    for pair distances ``r`` and their squares ``r_squared``."""
    return -2.0 * r * kernel.derivative(r, h) / (r_squared + 0.01 * h**2)


def _lattice_distances(dim: int, spacing: float, h: float):
    import numpy as np

    reach = int(math.ceil(SUPPORT_RADIUS * h / spacing)) + 1
    axis = np.arange(-reach, reach + 1) * spacing
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    return np.sqrt(sum(g**2 for g in grids)).ravel()


def lattice_sum(kernel: Kernel, spacing: float, h: float) -> float:
    """Sum of W over a perfect square (cubic) lattice of the given spacing, self included, in 1/m^d.

    Its inverse is the particle volume that makes summation density exact on the lattice.
    """
    import jax
    import numpy as np

    r = _lattice_distances(kernel.dim, spacing, h)
    with jax.ensure_compile_time_eval():
        return float(np.sum(np.asarray(kernel.value(jnp.asarray(r), h))))


def lattice_laplacian_sum(kernel: Kernel, spacing: float, h: float) -> float:
    """Sum of :func:`laplacian_pair_weight` over the neighbours of one particle of a perfect square
    (cubic) lattice, in 1/m^2: the row sum of a full support."""
    import jax
    import numpy as np

    r = _lattice_distances(kernel.dim, spacing, h)
    r = r[r > 0]
    with jax.ensure_compile_time_eval():
        return float(np.sum(np.asarray(laplacian_pair_weight(kernel, jnp.asarray(r), jnp.asarray(r**2), h))))
