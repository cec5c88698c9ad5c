"""The multilevel preconditioner of the pressure solve: symmetric and positive, the same solution as
Jacobi, iteration counts that stay nearly flat under refinement, exact implicit derivatives."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sphjax.boundary import free_surface, held_at_zero
from sphjax.multilevel import multilevel_preconditioner
from sphjax.neighbors import build_neighbor_list
from sphjax.operators import divergence, make_pairs, summation_density
from sphjax.particles import make_particles, perturbed_lattice
from sphjax.scenes import hydrostatic_tank
from sphjax.solver import solve_spd


def pressure_system(spacing, *, dim=2, width=1.0, depth=0.5, form="held", perturbation=0.0, dtype=jnp.float32):
    """The pressure matrix and right-hand side of a still tank's first step, formed as ``sphjax.isph`` forms them,
    and the neighbour grid."""
    scene = hydrostatic_tank(dim=dim, spacing=spacing, depth=depth, width=width, free_surface=form)
    particles = scene.state.particles
    if perturbation:
        fluid = perturbed_lattice([0.0] * dim, [width] * (dim - 1) + [depth], spacing, perturbation, seed=1)
        particles = make_particles(fluid, np.asarray(particles.position)[np.asarray(particles.kind) != 0])
    particles = jax.tree_util.tree_map(
        lambda x: x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x, particles
    )
    system = _system(particles, scene.params, scene.config)
    assert not bool(system.pop("overflow"))
    return system, scene.config.grid


@partial(jax.jit, static_argnums=2)
def _system(particles, params, config):
    volume, dt, rho0 = config.particle_volume, config.dt, params.density
    kernel, h = config.kernel_function, config.smoothing_length
    neighbors = build_neighbor_list(particles.position, particles.active, config.grid, *config.capacities)
    pairs = make_pairs(particles.position, neighbors, kernel, h)
    fluid = particles.is_fluid
    surface = free_surface(pairs, particles, volume, config.free_surface_threshold)
    held = held_at_zero(pairs, particles, surface if config.free_surface == "held" else None)
    density = summation_density(pairs, rho0 * volume, kernel.value(jnp.zeros(()), h))
    predicted = jnp.where(fluid[:, None], dt * params.gravity[None, :], 0.0)
    compression = jnp.where(fluid, rho0 - density, 0.0)
    source = rho0 / dt * divergence(pairs, predicted, volume) + params.relaxation * compression / dt**2
    weight = volume * pairs.laplacian_weight
    row_sum = jnp.sum(weight, axis=1)
    if config.free_surface == "deficit":
        row_sum = row_sum + jnp.where(fluid & ~held, jnp.maximum(config.full_laplacian_weight - row_sum, 0.0), 0.0)
    dtype = particles.position.dtype
    return {
        "position": particles.position,
        "indices": pairs.indices,
        "mask": pairs.mask,
        "weight": weight.astype(dtype),
        "row_sum": row_sum.astype(dtype),
        "held": held,
        "rhs": jnp.where(held, 0.0, -source).astype(dtype),
        "overflow": neighbors.overflow,
    }


def operator_of(system):
    def operator(p):
        free = jnp.where(system["held"], 0.0, p)
        applied = system["row_sum"] * p - jnp.sum(system["weight"] * free[system["indices"]], axis=1)
        return jnp.where(system["held"], p, applied)

    return operator


def preconditioner_of(system, grid):
    keys = ("position", "indices", "mask", "weight", "row_sum", "held")
    return multilevel_preconditioner(*(system[k] for k in keys), grid)


def solve(system, grid, multilevel, rtol):
    diagonal = jnp.where(system["held"] | (system["row_sum"] <= 0), 1.0, system["row_sum"])
    return solve_spd(
        operator_of(system),
        system["rhs"],
        diagonal=diagonal,
        x0=jnp.zeros_like(system["rhs"]),
        rtol=rtol,
        max_iterations=5000,
        preconditioner=preconditioner_of(system, grid) if multilevel else None,
    )


RTOL = 1e-4


@partial(jax.jit, static_argnums=1)
def report(system, grid):
    """The preconditioner's Gram matrix u_a . M u_b on random vectors, and the Jacobi and multilevel solutions."""
    vectors = jax.random.normal(jax.random.PRNGKey(0), (6, system["rhs"].shape[0]), dtype=system["rhs"].dtype)
    gram = vectors @ jax.vmap(preconditioner_of(system, grid))(vectors).T
    scale = jnp.linalg.norm(vectors, axis=1)[:, None] * jnp.linalg.norm(vectors, axis=1)[None, :]
    return gram, scale, solve(system, grid, False, RTOL), solve(system, grid, True, RTOL)


@pytest.fixture(scope="module")
def reports():
    """Still tanks 1 m x 0.5 m at three resolutions (held free surface), and at the middle one the
    deficit form and a perturbed lattice, and a small 3D tank."""
    cases = {
        "held_coarse": pressure_system(0.02),
        "held": pressure_system(0.01),
        "held_fine": pressure_system(0.005),
        "deficit": pressure_system(0.01, form="deficit"),
        "perturbed": pressure_system(0.01, perturbation=0.2),
        "3d": pressure_system(0.05, dim=3, width=0.6, depth=0.4),
    }
    return {name: (system["rhs"].shape[0], report(system, grid)) for name, (system, grid) in cases.items()}


CASES = ["held", "deficit", "perturbed", "3d"]


@pytest.mark.parametrize("case", CASES)
def test_preconditioner_is_symmetric_and_positive(reports, case):
    _, (gram, scale, _, _) = reports[case]
    gram, scale = np.asarray(gram, dtype=np.float64), np.asarray(scale, dtype=np.float64)
    assert np.max(np.abs(gram - gram.T) / scale) < 1e-6
    assert np.all(np.diag(gram) > 0)


@pytest.mark.parametrize("case", CASES)
def test_multilevel_solution_equals_jacobi_solution(reports, case):
    _, (_, _, (jacobi, jacobi_info), (multilevel, info)) = reports[case]
    assert bool(jacobi_info.converged) and bool(info.converged) and float(info.residual) <= 2 * RTOL
    assert int(info.iterations) < int(jacobi_info.iterations) / 3
    assert np.linalg.norm(multilevel - jacobi) / np.linalg.norm(jacobi) < 1e-3


def test_iterations_grow_far_slower_than_jacobi(reports):
    rows = [reports[name] for name in ("held_coarse", "held", "held_fine")]
    particles = np.asarray([n for n, _ in rows])
    jacobi = np.asarray([int(r[2][1].iterations) for _, r in rows])
    multilevel = np.asarray([int(r[3][1].iterations) for _, r in rows])
    assert particles[-1] > 10 * particles[0]
    jacobi_slope = np.polyfit(np.log(particles), np.log(jacobi), 1)[0]
    multilevel_slope = np.polyfit(np.log(particles), np.log(multilevel), 1)[0]
    assert jacobi_slope > 0.35
    assert multilevel_slope < min(0.15, jacobi_slope / 2)
    assert multilevel[-1] < jacobi[-1] / 10


def test_gradient_through_multilevel_solve_matches_central_differences():
    with jax.enable_x64(True):
        system, grid = pressure_system(0.05, width=0.6, depth=0.4, dtype=jnp.float64)
        indices, mask, held = system["indices"], system["mask"], system["held"]
        x = system["position"][:, 0]
        pattern = jnp.where(mask, x[:, None] + x[indices], 0.0)
        weights = jax.random.uniform(jax.random.PRNGKey(1), system["rhs"].shape, dtype=jnp.float64)

        def objective(stiffness, scale):
            weight = system["weight"] * jnp.exp(stiffness * pattern)
            changed = dict(system, weight=weight, row_sum=jnp.sum(weight, axis=1), rhs=scale * system["rhs"])
            diagonal = jnp.where(held | (changed["row_sum"] <= 0), 1.0, changed["row_sum"])
            pressure, _ = solve_spd(
                operator_of(changed),
                changed["rhs"],
                diagonal=diagonal,
                x0=jnp.zeros_like(changed["rhs"]),
                rtol=1e-12,
                max_iterations=1000,
                preconditioner=preconditioner_of(changed, grid),
            )
            return jnp.sum(weights * pressure)

        f = jax.jit(objective)
        point = (0.3, 1.2)
        analytic = jax.grad(f, argnums=(0, 1))(*map(jnp.asarray, point))
        step = 1e-5
        for argument in (0, 1):
            plus, minus = list(point), list(point)
            plus[argument] += step
            minus[argument] -= step
            numeric = (float(f(*plus)) - float(f(*minus))) / (2 * step)
            assert abs(numeric) > 1e-6
            assert float(analytic[argument]) == pytest.approx(numeric, rel=1e-6)


def test_bad_arguments_are_refused():
    system, grid = pressure_system(0.05, width=0.6, depth=0.4)
    keys = ("position", "indices", "mask", "weight", "row_sum", "held")
    with pytest.raises(ValueError, match="cycle"):
        multilevel_preconditioner(*(system[k] for k in keys), grid, cycle=3)
