"""One stabilized incompressible SPH step (Asai, Aly, Sonoda & Sakai 2012) as a pure function.

Per step, with one neighbour list built at the current positions:

1. predictor: u* = u + dt (nu lap u + g) for fluid particles (walls keep their velocity);
2. pressure Poisson equation, lap p = (rho0 / dt) div u* + alpha (rho0 - rho) / dt^2, with rho the
   summation density, the Shao–Lo Laplacian, p = 0 on dry-wall particles, p held at the pressure
   they carry on inflow particles (kind INFLOW: prescribed velocity and pressure, see
   ``coupling.interface``) and the free-surface condition p = 0 in one of two forms (config
   ``free_surface``), solved matrix-free by CG warm-started from the last pressure, preconditioned
   by Jacobi or by aggregation multigrid on the cells (config ``ppe_preconditioner``);
3. projection: u = u* - (dt / rho0) grad p, with the pairwise-symmetric pressure gradient
   V sum_j (p_i + p_j) grad W_ij, which conserves momentum and lets positive wall pressure push
   fluid off the walls; then, where the config asks for it, the wall contact
   (``boundary.wall_contact``: no fluid particle closes in on a wall particle to less than
   0.9 dx in 3D, 0.8 dx in 2D, within the step) and r = r + dt u.

Non-fluid particles move with the velocity they carry (zero for fixed walls), so prescribed
boundary motion needs nothing more than setting their velocity. Wall particles (several layers) are unknowns of the same equation: their velocity enters the
divergence, wall–wall pairs the Laplacian, so the pressure continues into the wall with zero
normal gradient at its outer edge; the fluid's jump in velocity at the wall is the source that
builds the wall pressure which keeps the fluid out.

The free-surface condition: with ``"held"`` (the default) fluid particles flagged as on the
surface (``boundary.free_surface``) are held at p = 0; with ``"deficit"`` no particle is flagged and
every fluid particle solves for its pressure, the part of its kernel support that holds no
particle counting as fluid at p = 0 (its row's diagonal gets the Laplacian weight missing from a
full support, ``ISPHConfig.full_laplacian_weight``), so p falls to zero at the edge of the water
without a threshold. Both keep the operator symmetric. In the still tank the held surface row
pumps energy into the layer below it and the water never comes to rest; with ``"deficit"`` its
kinetic energy decays (docs/sphjax.md).

alpha = 0 gives a purely divergence-free projection, alpha = 1 the strict density-invariant one;
a small alpha lets the density error relax back over a few steps, which is Asai et al.'s
stabilization.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from .boundary import free_surface, held_at_zero, wall_contact
from .config import DEFAULT_RELAXATION, FREE_SURFACE_CONDITIONS, PRECONDITIONERS, ISPHConfig, ISPHParams, default_params
from .failure import Failure, FailureKind, earliest, report
from .neighbors import NeighborCache, build_cache, build_neighbor_list, refresh
from .operators import divergence, gather, laplacian, make_pairs, summation_density, symmetric_gradient
from .particles import Particles
from .multilevel import multilevel_preconditioner
from .solver import solve_spd
from .timestep import adaptive_step, time_step_bounds


class ISPHState(eqx.Module):
    """What evolves: the particles, the time (s) and the step count; ``dt`` is the size of the
    last step taken (s, 0 before the first) and ``horizon`` the time (s) adaptive steps do not
    pass (``inf``: none), which ``sphjax.simulate`` sets so that outputs land on their times.
    ``neighbors`` is the reused neighbour list of a config with ``neighbor_skin`` > 0 (None: the
    step builds one afresh)."""

    particles: Particles
    time: Float[Array, ""]
    step: Int[Array, ""]
    dt: Float[Array, ""]
    horizon: Float[Array, ""]
    neighbors: NeighborCache | None = None


def initial_state(particles: Particles, config: ISPHConfig | None = None) -> ISPHState:
    """The state at t = 0; with a ``config`` whose ``neighbor_skin`` is > 0 it carries a neighbour
    list built for that config."""
    dtype = particles.position.dtype
    state = ISPHState(
        particles=particles,
        time=jnp.zeros((), dtype=dtype),
        step=jnp.zeros((), dtype=jnp.int32),
        dt=jnp.zeros((), dtype=dtype),
        horizon=jnp.asarray(jnp.inf, dtype=dtype),
    )
    return state if config is None else with_neighbor_list(state, config)


def with_neighbor_list(state: ISPHState, config: ISPHConfig) -> ISPHState:
    """``state`` carrying a neighbour list freshly built for ``config`` if its ``neighbor_skin`` is
    > 0 (e.g. after its capacities changed), else carrying none."""
    if config.neighbor_skin == 0:
        return eqx.tree_at(lambda s: s.neighbors, state, None, is_leaf=lambda x: x is None)
    particles = state.particles
    cache = build_cache(particles.position, particles.active, config.list_grid, *config.capacities)
    return eqx.tree_at(lambda s: s.neighbors, state, cache, is_leaf=lambda x: x is None)


class StepDiagnostics(eqx.Module):
    """What one step reports; all scalars. ``first_neighbor_overflow`` is the first particle with more
    neighbours than the capacity (-1 if none: no overflow, or a cell over its capacity); ``dt`` the
    step's size (s); ``neighbor_build`` whether the step built its neighbour list (always, without a
    skin). With a skin, ``max_neighbors`` counts the list's pairs, out to the cut-off plus the skin."""

    ppe_iterations: Int[Array, ""]
    ppe_residual: Float[Array, ""]
    ppe_converged: Bool[Array, ""]
    neighbor_overflow: Bool[Array, ""]
    first_neighbor_overflow: Int[Array, ""]
    max_neighbors: Int[Array, ""]
    max_cell_occupancy: Int[Array, ""]
    out_of_domain: Int[Array, ""]
    first_out_of_domain: Int[Array, ""]
    max_speed: Float[Array, ""]
    cfl: Float[Array, ""]
    density_error: Float[Array, ""]
    free_surface_count: Int[Array, ""]
    nonfinite: Bool[Array, ""]
    first_nonfinite: Int[Array, ""]
    dt: Float[Array, ""]
    neighbor_build: Bool[Array, ""]

    def failure(self, step) -> Failure:
        """The step's failure: a neighbour-list overflow, else a non-finite value, else a particle out of the domain."""
        return earliest(
            report(self.neighbor_overflow, FailureKind.NEIGHBOR_OVERFLOW, step, self.first_neighbor_overflow),
            report(self.nonfinite, FailureKind.NONFINITE, step, self.first_nonfinite),
            report(self.out_of_domain > 0, FailureKind.OUT_OF_DOMAIN, step, self.first_out_of_domain),
        )


def check_inputs(state: ISPHState, params: ISPHParams, config: ISPHConfig) -> None:
    """Refuse, before anything is compiled, input the step cannot run on (ValueError naming the field)."""
    for name in ("density", "gravity", "viscosity", "relaxation"):
        value = np.asarray(getattr(params, name))
        if not np.all(np.isfinite(value)):
            raise ValueError(f"params.{name}: must be finite, got {value}")
    if np.shape(params.gravity) != (config.dim,):
        raise ValueError(f"params.gravity: must have shape ({config.dim},), got {np.shape(params.gravity)}")
    if float(params.density) <= 0:
        raise ValueError(f"params.density: must be > 0, got {float(params.density)}")
    if float(params.viscosity) < 0:
        raise ValueError(f"params.viscosity: must be >= 0, got {float(params.viscosity)}")
    if not 0.0 <= float(params.relaxation) <= 1.0:
        raise ValueError(f"params.relaxation: alpha must lie in [0, 1], got {float(params.relaxation)}")
    bounds = time_step_bounds(config, params)
    limit = min(bounds.values())
    if not config.adaptive_dt and config.dt > limit:
        which = min(bounds, key=bounds.get)
        raise ValueError(
            f"dt: {config.dt:g} s exceeds the stable bound {limit:g} s (set by the {which} criterion; "
            + ", ".join(f"{k} {v:.3g} s" for k, v in bounds.items())
            + ")"
        )
    particles = state.particles
    if particles.dim != config.dim:
        raise ValueError(f"particles.position: has {particles.dim} columns, config.dim is {config.dim}")
    position = np.asarray(particles.position)[np.asarray(particles.active)]
    if position.size == 0:
        raise ValueError("particles.active: no active particle")
    for name in ("position", "velocity", "pressure"):
        values = np.asarray(getattr(particles, name))[np.asarray(particles.active)]
        if not np.all(np.isfinite(values)):
            raise ValueError(f"particles.{name}: contains non-finite values")
    lo, hi = np.asarray(config.domain_lo), np.asarray(config.domain_hi)
    outside = np.any((position < lo) | (position >= hi), axis=1)
    if np.any(outside):
        first = int(np.flatnonzero(outside)[0])
        raise ValueError(
            f"particles.position: {int(outside.sum())} active particles lie outside the domain "
            f"[{config.domain_lo}, {config.domain_hi}), first at {position[first]}"
        )


def make_step(config: ISPHConfig):
    """Build ``step(state, params) -> (state, StepDiagnostics)`` for ``config``."""
    step = make_step_with_pairs(config)

    def without_pairs(state: ISPHState, params: ISPHParams) -> tuple[ISPHState, StepDiagnostics]:
        new_state, diagnostics, _ = step(state, params)
        return new_state, diagnostics

    return without_pairs


def make_step_with_pairs(config: ISPHConfig):
    """Like :func:`make_step`, but the step also returns the :class:`~sphjax.operators.Pairs` it was
    built on (at the positions the step started from), for sums such as the force on a body."""
    kernel = config.kernel_function
    h = config.smoothing_length
    volume = config.particle_volume
    grid = config.grid
    neighbor_capacity, cell_capacity = config.capacities
    list_grid = config.list_grid
    skin = config.neighbor_skin
    lo = jnp.asarray(config.domain_lo)
    hi = jnp.asarray(config.domain_hi)
    with jax.ensure_compile_time_eval():
        self_weight = float(kernel.value(jnp.zeros(()), h))

    def step(state: ISPHState, params: ISPHParams) -> tuple[ISPHState, StepDiagnostics]:
        particles = state.particles
        position, velocity = particles.position, particles.velocity
        dtype = position.dtype
        if config.adaptive_dt:
            speed = jnp.sqrt(jnp.max(jnp.where(particles.active, jnp.sum(velocity**2, axis=1), 0.0)))
            dt = adaptive_step(config, params, speed, state.time, state.horizon).astype(dtype)
        else:
            dt = config.dt
        if state.neighbors is None:
            cache = None
            neighbors = build_neighbor_list(position, particles.active, grid, neighbor_capacity, cell_capacity)
            built = jnp.asarray(True)
            out_of_domain = neighbors.out_of_domain
            pairs = make_pairs(position, neighbors, kernel, h)
        else:
            if skin == 0:
                raise ValueError("state.neighbors: the state carries a neighbour list but config.neighbor_skin is 0")
            listed = (state.neighbors, position, particles.active, list_grid, neighbor_capacity, cell_capacity)
            cache, built = refresh(*listed, skin)
            neighbors = cache.neighbors
            outside = jnp.any((position < lo[None, :].astype(dtype)) | (position >= hi[None, :].astype(dtype)), axis=1)
            out_of_domain = particles.active & outside
            pairs = make_pairs(position, neighbors, kernel, h, cutoff=config.cutoff)
        fluid = particles.is_fluid
        rho0 = params.density
        density = summation_density(pairs, rho0 * volume, self_weight)

        acceleration = params.viscosity * laplacian(pairs, velocity, volume) + params.gravity[None, :]
        predicted = jnp.where(fluid[:, None], velocity + dt * acceleration, velocity)

        inflow = particles.is_inflow
        surface = free_surface(pairs, particles, volume, config.free_surface_threshold)
        held = held_at_zero(pairs, particles, surface if config.free_surface == "held" else None) | inflow
        prescribed = jnp.where(inflow, particles.pressure, 0.0)
        compression = jnp.where(fluid, rho0 - density, 0.0)
        source = rho0 / dt * divergence(pairs, predicted, volume) + params.relaxation * compression / dt**2
        weight = volume * pairs.laplacian_weight
        from_prescribed = jnp.sum(weight * gather(pairs, prescribed), axis=1)
        rhs = jnp.where(held, prescribed, from_prescribed - source)
        row_sum = jnp.sum(weight, axis=1)
        if config.free_surface == "deficit":
            row_sum = row_sum + jnp.where(fluid & ~held, jnp.maximum(config.full_laplacian_weight - row_sum, 0.0), 0.0)
        diagonal = jnp.where(held | (row_sum <= 0), 1.0, row_sum)

        def operator(p):
            free = jnp.where(held, 0.0, p)
            applied = row_sum * p - jnp.sum(weight * gather(pairs, free), axis=1)
            return jnp.where(held, p, applied)

        warm = jnp.where(held, prescribed, particles.pressure)
        solve = functools.partial(
            solve_spd,
            operator,
            rhs,
            diagonal=diagonal,
            x0=warm,
            rtol=config.ppe_rtol,
            max_iterations=config.ppe_max_iterations,
        )
        if config.ppe_preconditioner == "multilevel":
            multilevel = multilevel_preconditioner(position, pairs.indices, pairs.mask, weight, row_sum, held, grid)
            pressure, info = solve(preconditioner=multilevel)
            pressure, info = jax.lax.cond(info.converged, lambda: (pressure, info), solve)
        else:
            pressure, info = solve()
        pressure = jnp.where(held, prescribed, pressure)

        pressure_gradient = symmetric_gradient(pairs, jnp.maximum(pressure, 0.0), volume)
        projected = jnp.where(fluid[:, None], predicted - dt / rho0 * pressure_gradient, predicted)
        if config.wall_contact:
            new_velocity = wall_contact(pairs, particles, projected, dt, config.spacing)
        else:
            new_velocity = projected
        new_position = position + dt * new_velocity

        active = particles.active
        finite = (
            jnp.all(jnp.isfinite(new_position), axis=1)
            & jnp.all(jnp.isfinite(new_velocity), axis=1)
            & jnp.isfinite(pressure)
        ) | ~active
        speed = jnp.where(fluid, jnp.linalg.norm(jnp.where(fluid[:, None], new_velocity, 0.0), axis=1), 0.0)
        interior = fluid & ~held & ~surface
        max_speed = jnp.max(speed)
        crowded = neighbors.count > neighbor_capacity
        diagnostics = StepDiagnostics(
            ppe_iterations=info.iterations,
            ppe_residual=info.residual,
            ppe_converged=info.converged,
            neighbor_overflow=neighbors.overflow,
            first_neighbor_overflow=jnp.where(jnp.any(crowded), jnp.argmax(crowded), -1),
            max_neighbors=jnp.max(neighbors.count),
            max_cell_occupancy=neighbors.cell_occupancy_max,
            out_of_domain=jnp.sum(out_of_domain),
            first_out_of_domain=jnp.argmax(out_of_domain),
            max_speed=max_speed,
            cfl=max_speed * dt / h,
            density_error=jnp.max(jnp.where(interior, jnp.abs(density - rho0), 0.0)) / rho0,
            free_surface_count=jnp.sum(surface),
            nonfinite=~jnp.all(finite),
            first_nonfinite=jnp.argmin(finite),
            dt=jnp.asarray(dt, dtype=dtype),
            neighbor_build=built,
        )
        new_particles = eqx.tree_at(
            lambda q: (q.position, q.velocity, q.pressure),
            particles,
            (new_position, new_velocity, pressure.astype(dtype)),
        )
        new_state = ISPHState(
            particles=new_particles,
            time=state.time + dt,
            step=state.step + 1,
            dt=jnp.asarray(dt, dtype=dtype),
            horizon=state.horizon,
            neighbors=cache,
        )
        return new_state, diagnostics, pairs

    return step
