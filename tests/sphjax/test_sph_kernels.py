import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sphjax import Kernel, kernel_gradient
from sphjax.kernels import lattice_sum

KERNELS = [Kernel(name=name, dim=dim) for name in ("cubic", "wendland") for dim in (2, 3)]
IDS = [f"{k.name}-{k.dim}d" for k in KERNELS]


@pytest.mark.parametrize("kernel", KERNELS, ids=IDS)
def test_kernel_integrates_to_one(kernel):
    h = 1.0
    spacing = 0.02 if kernel.dim == 2 else 0.05
    with jax.enable_x64(True):
        total = lattice_sum(kernel, spacing, h) * spacing**kernel.dim
    assert total == pytest.approx(1.0, abs=2e-3)


@pytest.mark.parametrize("kernel", KERNELS, ids=IDS)
def test_partition_of_unity_on_particle_lattice(kernel):
    spacing, h = 0.1, 0.13
    volume = 1.0 / lattice_sum(kernel, spacing, h)
    assert volume == pytest.approx(spacing**kernel.dim, rel=0.05)


@pytest.mark.parametrize("kernel", KERNELS, ids=IDS)
def test_derivative_matches_autodiff_and_vanishes_at_support(kernel):
    h = 0.7
    with jax.enable_x64(True):
        r = jnp.linspace(0.01, 1.99, 57) * h
        auto = jax.vmap(jax.grad(lambda s: kernel.value(s, h)))(r)
        np.testing.assert_allclose(kernel.derivative(r, h), auto, rtol=1e-10, atol=1e-12)
        assert float(kernel.value(jnp.asarray(2.0 * h), h)) == 0.0
        assert float(kernel.derivative(jnp.asarray(2.0 * h), h)) == 0.0
        assert float(kernel.value(jnp.asarray(2.5 * h), h)) == 0.0


@pytest.mark.parametrize("kernel", KERNELS, ids=IDS)
def test_gradient_is_antisymmetric_and_finite_at_zero(kernel):
    rng = np.random.default_rng(0)
    offset = jnp.asarray(rng.uniform(-1.5, 1.5, size=(50, kernel.dim)))
    h = 1.0
    np.testing.assert_allclose(kernel_gradient(kernel, offset, h), -kernel_gradient(kernel, -offset, h), atol=1e-7)
    zero = jnp.zeros(kernel.dim)
    assert np.all(np.asarray(kernel_gradient(kernel, zero, h)) == 0.0)
    hessian = jax.jacfwd(lambda x: kernel_gradient(kernel, x, h))(zero)
    assert np.all(np.isfinite(np.asarray(hessian)))
