"""One stabilized incompressible SPH step (Asai, Aly, Sonoda & Sakai 2012) as a pure function.

Per step, with one neighbour list built at the current positions:

1. predictor: u* = u + dt (nu lap u + g) for fluid particles (walls keep their velocity);
2. pressure Poisson equation, lap p = (rho0 / dt) div u* + alpha (rho0 - rho) / dt^2, with rho the
   summation density, the Shao–Lo Laplacian, p = 0 on dry-wall particles, p held at the pressure
   they carry on inflow particles (kind INFLOW: prescribed velocity and pressure, see
   ``coupling.interface``) and the free-surface condition p = 0 in one of two forms (config
   ``free_surface``), solved matrix-free by Jacobi-preconditioned CG warm-started from the last
   pressure;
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

import math
from dataclasses import dataclass, fields
from functools import cached_property

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from .boundary import free_surface, held_at_zero, wall_contact
from .failure import Failure, FailureKind, earliest, report
from .kernels import SUPPORT_RADIUS, Kernel, lattice_laplacian_sum, lattice_sum
from .neighbors import CellGrid, build_neighbor_list, suggested_capacities
from .operators import divergence, gather, laplacian, make_pairs, summation_density, symmetric_gradient
from .particles import Particles
from .solver import solve_spd
from .timestep import adaptive_step, time_step_bounds


FREE_SURFACE_CONDITIONS = ("held", "deficit")


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")


@dataclass(frozen=True, kw_only=True)
class ISPHConfig:
    """Static structure of a particle run (hashable; changing it recompiles).

    Lengths in metres, times in seconds. ``velocity_scale`` is the largest speed the run is
    expected to reach (m/s); it sets the CFL bound on ``dt``. Capacities of 0 are sized
    automatically from the spacing. ``wall_contact`` adds the wall contact after the projection
    (``boundary.wall_contact``), for scenes whose thin fronts hit walls fast (the 3D dam break).
    With ``adaptive_dt`` every step chooses its own size inside the compiled loop
    (``sphjax.timestep.adaptive_step``: CFL number ``cfl_limit`` at the largest particle speed,
    the viscous and gravity bounds) and ``dt`` is the largest step allowed; ``velocity_scale``
    then sets no step.
    """

    dim: int
    spacing: float
    domain_lo: tuple[float, ...]
    domain_hi: tuple[float, ...]
    dt: float
    velocity_scale: float
    kernel: str = "cubic"
    smoothing_ratio: float = 1.3
    neighbor_capacity: int = 0
    cell_capacity: int = 0
    ppe_rtol: float = 1e-3
    ppe_max_iterations: int = 2000
    free_surface_threshold: float = 0.75
    cfl_limit: float = 0.25
    wall_contact: bool = False
    free_surface: str = "held"
    adaptive_dt: bool = False

    def __post_init__(self):
        if self.dim not in (2, 3):
            raise ValueError(f"dim: must be 2 or 3, got {self.dim!r}")
        for name in ("spacing", "dt", "velocity_scale", "ppe_rtol", "cfl_limit"):
            _positive(name, getattr(self, name))
        if not 1.0 <= self.smoothing_ratio <= 2.0:
            raise ValueError(f"smoothing_ratio: h / spacing must lie in [1, 2], got {self.smoothing_ratio}")
        if not 0.0 < self.free_surface_threshold < 1.0:
            raise ValueError(f"free_surface_threshold: must lie in (0, 1), got {self.free_surface_threshold}")
        if self.ppe_rtol >= 1.0:
            raise ValueError(f"ppe_rtol: must lie in (0, 1), got {self.ppe_rtol}")
        if self.ppe_max_iterations < 1:
            raise ValueError(f"ppe_max_iterations: must be >= 1, got {self.ppe_max_iterations}")
        if self.free_surface not in FREE_SURFACE_CONDITIONS:
            raise ValueError(
                f"free_surface: must be one of {', '.join(FREE_SURFACE_CONDITIONS)}, got {self.free_surface!r}"
            )
        for name in ("wall_contact", "adaptive_dt"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: must be True or False, got {getattr(self, name)!r}")
        if self.cfl_limit > 1.0:
            raise ValueError(f"cfl_limit: must lie in (0, 1], got {self.cfl_limit}")
        for name in ("neighbor_capacity", "cell_capacity"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0 (0 sizes it automatically), got {getattr(self, name)}")
        for name in ("domain_lo", "domain_hi"):
            if len(getattr(self, name)) != self.dim:
                raise ValueError(f"{name}: must have dim = {self.dim} coordinates, got {getattr(self, name)}")
        Kernel(name=self.kernel, dim=self.dim)
        CellGrid(lo=self.domain_lo, hi=self.domain_hi, cutoff=self.cutoff)

    @classmethod
    def from_dict(cls, values: dict) -> "ISPHConfig":
        """Build a config from a mapping, refusing keys that are not fields."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"{unknown[0]}: unknown ISPHConfig key; allowed: {', '.join(sorted(known))}")
        converted = dict(values)
        for name in ("domain_lo", "domain_hi"):
            if name in converted:
                converted[name] = tuple(float(v) for v in converted[name])
        return cls(**converted)

    @property
    def smoothing_length(self) -> float:
        return self.smoothing_ratio * self.spacing

    @property
    def cutoff(self) -> float:
        return SUPPORT_RADIUS * self.smoothing_length

    @property
    def kernel_function(self) -> Kernel:
        return Kernel(name=self.kernel, dim=self.dim)

    @property
    def grid(self) -> CellGrid:
        return CellGrid(lo=self.domain_lo, hi=self.domain_hi, cutoff=self.cutoff)

    @cached_property
    def particle_volume(self) -> float:
        """Volume per particle (m^d) that makes summation density equal rho0 on the initial lattice."""
        return 1.0 / lattice_sum(self.kernel_function, self.spacing, self.smoothing_length)

    @cached_property
    def full_laplacian_weight(self) -> float:
        """V sum_j w_ij of the Shao–Lo Laplacian over a full support on the initial lattice (1/m^2)."""
        return self.particle_volume * lattice_laplacian_sum(self.kernel_function, self.spacing, self.smoothing_length)

    @property
    def capacities(self) -> tuple[int, int]:
        """(neighbour capacity, cell capacity) in use."""
        grid = self.grid
        auto = suggested_capacities(self.dim, self.cutoff / self.spacing, max(grid.cell_size) / self.spacing)
        return (self.neighbor_capacity or auto[0], self.cell_capacity or auto[1])


class ISPHParams(eqx.Module):
    """What a study varies (SI units): rest density rho0 (kg/m^3), gravity vector (m/s^2),
    kinematic viscosity (m^2/s) and the relaxation coefficient alpha (dimensionless, 0..1)."""

    density: Float[Array, ""]
    gravity: Float[Array, " d"]
    viscosity: Float[Array, ""]
    relaxation: Float[Array, ""]


DEFAULT_RELAXATION = 0.1


def default_params(dim: int, *, density=1000.0, gravity=9.81, viscosity=1.0e-6, relaxation=DEFAULT_RELAXATION):
    """Water at 20 °C under gravity ``gravity`` (m/s^2, pointing down the last axis)."""
    g = np.zeros(dim)
    g[-1] = -gravity
    return ISPHParams(
        density=jnp.asarray(density, dtype=float),
        gravity=jnp.asarray(g, dtype=float),
        viscosity=jnp.asarray(viscosity, dtype=float),
        relaxation=jnp.asarray(relaxation, dtype=float),
    )


class ISPHState(eqx.Module):
    """What evolves: the particles, the time (s) and the step count; ``dt`` is the size of the
    last step taken (s, 0 before the first) and ``horizon`` the time (s) adaptive steps do not
    pass (``inf``: none), which ``sphjax.simulate`` sets so that outputs land on their times."""

    particles: Particles
    time: Float[Array, ""]
    step: Int[Array, ""]
    dt: Float[Array, ""]
    horizon: Float[Array, ""]


def initial_state(particles: Particles) -> ISPHState:
    dtype = particles.position.dtype
    return ISPHState(
        particles=particles,
        time=jnp.zeros((), dtype=dtype),
        step=jnp.zeros((), dtype=jnp.int32),
        dt=jnp.zeros((), dtype=dtype),
        horizon=jnp.asarray(jnp.inf, dtype=dtype),
    )


class StepDiagnostics(eqx.Module):
    """What one step reports; all scalars. ``first_neighbor_overflow`` is the first particle with more
    neighbours than the capacity (-1 if none: no overflow, or a cell over its capacity); ``dt`` the
    step's size (s)."""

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
        neighbors = build_neighbor_list(position, particles.active, grid, neighbor_capacity, cell_capacity)
        pairs = make_pairs(position, neighbors, kernel, h)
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
        pressure, info = solve_spd(
            operator,
            rhs,
            diagonal=diagonal,
            x0=warm,
            rtol=config.ppe_rtol,
            max_iterations=config.ppe_max_iterations,
        )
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
            out_of_domain=jnp.sum(neighbors.out_of_domain),
            first_out_of_domain=jnp.argmax(neighbors.out_of_domain),
            max_speed=max_speed,
            cfl=max_speed * dt / h,
            density_error=jnp.max(jnp.where(interior, jnp.abs(density - rho0), 0.0)) / rho0,
            free_surface_count=jnp.sum(surface),
            nonfinite=~jnp.all(finite),
            first_nonfinite=jnp.argmin(finite),
            dt=jnp.asarray(dt, dtype=dtype),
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
        )
        return new_state, diagnostics, pairs

    return step
