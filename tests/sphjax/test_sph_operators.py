import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sphjax import (
    CellGrid,
    Kernel,
    build_neighbor_list,
    correction_matrix,
    divergence,
    gradient,
    laplacian,
    least_squares_laplacian,
    make_pairs,
    perturbed_lattice,
)
from sphjax.kernels import lattice_laplacian_sum, lattice_sum

SPACING = 0.1


def setup(dim, amplitude, kernel_name="cubic"):
    count = 16 if dim == 2 else 9
    position = perturbed_lattice([0.0] * dim, [count * SPACING] * dim, SPACING, amplitude, seed=3)
    h = 1.3 * SPACING
    kernel = Kernel(name=kernel_name, dim=dim)
    grid = CellGrid(lo=(-0.1,) * dim, hi=(count * SPACING + 0.1,) * dim, cutoff=2 * h)
    neighbors = build_neighbor_list(
        jnp.asarray(position), jnp.ones(len(position), dtype=bool), grid, capacity=128, cell_capacity=64
    )
    assert not bool(neighbors.overflow)
    pairs = make_pairs(jnp.asarray(position), neighbors, kernel, h)
    interior = np.all((position > 2.2 * h) & (position < count * SPACING - 2.2 * h), axis=1)
    assert interior.sum() > 10
    return position, pairs, 1.0 / lattice_sum(kernel, SPACING, h), interior


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kernel_name", ["cubic", "wendland"])
def test_corrected_gradient_of_linear_field_on_perturbed_lattice(dim, kernel_name):
    with jax.enable_x64(True):
        position, pairs, volume, interior = setup(dim, 0.1, kernel_name)
        slope = np.arange(1.0, dim + 1.0)
        field = jnp.asarray(position @ slope + 2.0)
        result = np.asarray(gradient(pairs, field, volume, correction_matrix(pairs, volume)))
        error = np.linalg.norm(result[interior] - slope, axis=1) / np.linalg.norm(slope)
        assert error.max() < 0.01
        uncorrected = np.asarray(gradient(pairs, field, volume))
        assert np.abs(uncorrected[interior] - slope).max() / np.linalg.norm(slope) > 0.01


@pytest.mark.parametrize("dim", [2, 3])
def test_laplacian_of_quadratic_on_lattice(dim):
    with jax.enable_x64(True):
        position, pairs, volume, interior = setup(dim, 0.0)
        field = jnp.asarray(np.sum(position**2, axis=1) + position[:, 0])
        result = np.asarray(laplacian(pairs, field, volume))
        assert np.abs(result[interior] - 2.0 * dim).max() / (2.0 * dim) < 0.015


@pytest.mark.parametrize("dim", [2, 3])
def test_least_squares_laplacian_of_quadratic_on_perturbed_lattice(dim):
    """On a lattice perturbed by 10 % of the spacing the least-squares Laplacian of a quadratic field is
    exact to round-off in the interior, where the Shao–Lo Laplacian is off by tens of percent."""
    with jax.enable_x64(True):
        position, pairs, volume, interior = setup(dim, 0.1)
        hessian = np.diag(np.arange(1.0, dim + 1.0)) + 0.3
        field = jnp.asarray(0.5 * np.einsum("ni,ij,nj->n", position, hessian, position) + position[:, 0])
        exact = np.trace(hessian)
        result = np.asarray(least_squares_laplacian(pairs, field, 1.3 * SPACING))
        assert np.abs(result[interior] - exact).max() / exact < 0.01
        shao_lo = np.asarray(laplacian(pairs, field, volume))
        assert np.abs(shao_lo[interior] - exact).max() / exact > 0.05


@pytest.mark.parametrize("dim", [2, 3])
def test_divergence_of_linear_vector_field_on_lattice(dim):
    """The uncorrected divergence carries the lattice's first-moment error (about 1 % in 2D at h = 1.3 dx)."""
    with jax.enable_x64(True):
        position, pairs, volume, interior = setup(dim, 0.0)
        matrix = np.arange(1.0, dim * dim + 1.0).reshape(dim, dim)
        field = jnp.asarray(position @ matrix.T)
        result = np.asarray(divergence(pairs, field, volume))
        assert np.abs(result[interior] - np.trace(matrix)).max() / np.trace(matrix) < 0.015


@pytest.mark.parametrize("dim", [2, 3])
def test_full_support_laplacian_weight_is_the_interior_row_sum(dim):
    """The weight the deficit free surface tops rows up to is what an interior lattice particle has,
    and a particle at the block's edge (half its support empty) falls short of it."""
    position, pairs, volume, interior = setup(dim, 0.0)
    row_sum = volume * np.asarray(jnp.sum(pairs.laplacian_weight, axis=1))
    full = volume * lattice_laplacian_sum(Kernel(name="cubic", dim=dim), SPACING, 1.3 * SPACING)
    np.testing.assert_allclose(row_sum[interior], full, rtol=1e-5)
    corner = np.argmin(np.sum(position, axis=1))
    assert row_sum[corner] < 0.5 * full
