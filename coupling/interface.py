"""Hand-over between scales: the water a coarser stage records on a face drives the finer stage's inflow.

Frames. The particle stage's frame has its inflow face at ``x = face`` (m), water entering towards
+x, the vertical the last axis with z = 0 at the particle stage's datum. An :class:`InflowSeries`
is written in that frame: ``surface`` is the free-surface height z (m) over the face, ``velocity``
the depth-averaged velocity normal to the face (m/s, positive into the particle domain), and in 3D
``transverse`` the y (m) of the face points. A long-wave record (still depth h, elevation η over
the still level) maps to it by ``surface = z_bed + h + η`` where ``z_bed`` is the bed height of the
particle frame at the face; a coarse particle stage maps by a shift of its coordinates.

The buffer. Upstream of the face sit a few lattice columns of inflow particles (kind INFLOW). Each
step they take the series' water at mid-step: those below the surface are active, move at the
normal velocity (uniform over depth, scaled so that the lattice rows carry the series'
discharge) and carry hydrostatic pressure, which the pressure solve holds as prescribed values.
A buffer particle that crosses the face hands a fluid particle to a free slot of the inactive
pool and steps back one buffer length, so the columns stay a lattice; fluid that leaves through
the outflow, or is pushed back into the buffer, returns to the pool.
Each step reports what was emitted, absorbed and lost to the outflow, so the volume that crossed
the face is counted on the particle side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from sphjax import FLUID, Failure, FailureKind, Particles, lattice_block
from sphjax.failure import report


class InflowSeries(eqx.Module):
    """Water on an inflow face as a time series, in the finer stage's frame (see the module doc).

    ``time`` (s, increasing, the finer stage's clock), ``surface`` (m) and ``velocity`` (m/s) of
    shape (times, points), ``transverse`` (m) of shape (points,): one point in a 2D slice.
    """

    time: Float[Array, " t"]
    surface: Float[Array, "t m"]
    velocity: Float[Array, "t m"]
    transverse: Float[Array, " m"]

    def at(self, t) -> tuple[Float[Array, " m"], Float[Array, " m"]]:
        """Surface height and normal velocity at time ``t``, linear in time, held at the ends."""
        index = jnp.clip(jnp.searchsorted(self.time, t, side="right") - 1, 0, self.time.shape[0] - 2)
        t0, t1 = self.time[index], self.time[index + 1]
        weight = jnp.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        surface = self.surface[index] * (1 - weight) + self.surface[index + 1] * weight
        velocity = self.velocity[index] * (1 - weight) + self.velocity[index + 1] * weight
        return surface, velocity


def constant_inflow(surface: float, velocity: float, duration: float, transverse=(0.0,)) -> InflowSeries:
    """A steady inflow: ``surface`` (m) and ``velocity`` (m/s) held from t = 0 to ``duration`` (s)."""
    points = len(transverse)
    return InflowSeries(
        time=jnp.asarray([0.0, duration]),
        surface=jnp.full((2, points), surface, dtype=float),
        velocity=jnp.full((2, points), velocity, dtype=float),
        transverse=jnp.asarray(transverse, dtype=float),
    )


@dataclass(frozen=True, kw_only=True)
class InflowConfig:
    """Where the inflow buffer sits and which particle slots it owns (static).

    The buffer is ``layers`` lattice columns of inflow particles upstream of the face,
    ``face - layers * spacing <= x < face``, from the bed at z = ``bed`` up to z = ``top`` (the
    highest surface it can carry) and, in 3D, across ``transverse`` = (y_lo, y_hi). Its particles
    are slots ``first_slot`` .. ``first_slot + count - 1`` (kind INFLOW, made by
    :func:`inflow_lattice` and ``make_particles(inflow_position=...)``). Fluid that reaches
    x >= ``outflow`` leaves the run; fluid pushed back upstream of the face by more than half a
    spacing is taken into the buffer.
    """

    spacing: float
    face: float
    outflow: float
    bed: float
    top: float
    first_slot: int
    count: int
    layers: int = 4
    transverse: tuple[float, float] | None = None

    def __post_init__(self):
        if not (math.isfinite(self.spacing) and self.spacing > 0):
            raise ValueError(f"inflow.spacing: must be > 0 m, got {self.spacing}")
        if self.layers < 3:
            raise ValueError(f"inflow.layers: must be >= 3 (the kernel reaches 2.6 spacings), got {self.layers}")
        if not self.outflow > self.face + self.layers * self.spacing:
            raise ValueError(
                f"inflow.outflow: must lie downstream of face + layers * spacing = "
                f"{self.face + self.layers * self.spacing} m, got {self.outflow}"
            )
        if not self.top >= self.bed + self.spacing:
            raise ValueError(f"inflow.top: must be >= bed + spacing = {self.bed + self.spacing} m, got {self.top}")
        if self.first_slot < 0 or self.count < 1:
            raise ValueError(f"inflow.count: must be >= 1 with first_slot >= 0, got {self.count}, {self.first_slot}")
        if self.transverse is not None and not self.transverse[1] > self.transverse[0]:
            raise ValueError(f"inflow.transverse: must be (y_lo, y_hi) with y_hi > y_lo, got {self.transverse}")

    @property
    def length(self) -> float:
        return self.layers * self.spacing


def inflow_lattice(
    spacing: float, face: float, bed: float, top: float, layers: int = 4, transverse=None
) -> np.ndarray:
    """Positions (m) of the buffer's particles: cell-centred lattice columns upstream of ``face``."""
    lo = [face - layers * spacing]
    hi = [face]
    if transverse is not None:
        lo.append(transverse[0])
        hi.append(transverse[1])
    return lattice_block(lo + [bed], hi + [top], spacing)


class InflowParams(eqx.Module):
    """The wrapped stage's own params and the inflow series that drives it (both differentiable)."""

    inner: eqx.Module
    series: InflowSeries


class InflowDiagnostics(eqx.Module):
    """Per step: particles emitted into the fluid, taken back into the buffer, left through the
    outflow; ``pool_exhausted`` when an emitted particle found no free slot (it is then lost)."""

    emitted: Int[Array, ""]
    absorbed: Int[Array, ""]
    outflow: Int[Array, ""]
    free_slots: Int[Array, ""]
    pool_exhausted: Bool[Array, ""]

    def failure(self, step) -> Failure:
        """An exhausted pool at ``step`` (no particle index), else none."""
        return report(self.pool_exhausted, FailureKind.POOL_EXHAUSTED, step, -1)


def _water_at(series: InflowSeries, t, position):
    surface, velocity = series.at(t)
    if series.transverse.shape[0] == 1:
        return surface[0] * jnp.ones(position.shape[0]), velocity[0] * jnp.ones(position.shape[0])
    y = position[:, 1]
    return jnp.interp(y, series.transverse, surface), jnp.interp(y, series.transverse, velocity)


def _columns(position, config: InflowConfig):
    """Lattice column of each buffer particle (x index, and y index in 3D) and the column count."""
    dx = config.spacing
    along = jnp.clip(jnp.floor((position[:, 0] - (config.face - config.length)) / dx), 0, config.layers - 1)
    if config.transverse is None:
        return along.astype(jnp.int32), config.layers
    rows = max(1, round((config.transverse[1] - config.transverse[0]) / dx))
    across = jnp.clip(jnp.floor((position[:, 1] - config.transverse[0]) / dx), 0, rows - 1)
    return (along * rows + across).astype(jnp.int32), config.layers * rows


def drive_buffer(particles: Particles, t, series: InflowSeries, density, gravity, config: InflowConfig) -> Particles:
    """Give the buffer the water of ``series`` at time ``t``: particles below the surface active,
    with hydrostatic pressure, moving along x at the speed that carries the series' discharge
    (surface − bed) · u through the lattice rows the column holds, so that the volume that enters
    is the series' volume whatever the spacing (the speed differs from u by the fraction of a
    row the lattice rounds the depth to)."""
    slots = slice(config.first_slot, config.first_slot + config.count)
    position = particles.position[slots]
    surface, speed = _water_at(series, t, position)
    depth = surface - position[:, -1]
    wet = depth > 0
    column, columns = _columns(position, config)
    rows = jax.ops.segment_sum(wet.astype(position.dtype), column, num_segments=columns)[column]
    held = jnp.maximum(rows * config.spacing, 0.5 * config.spacing)
    speed = jnp.where(rows > 0, speed * jnp.maximum(surface - config.bed, 0.0) / held, speed)
    velocity = jnp.zeros_like(position).at[:, 0].set(speed.astype(position.dtype))
    g = jnp.linalg.norm(gravity)
    pressure = (density * g * jnp.maximum(depth, 0.0)).astype(position.dtype)
    return eqx.tree_at(
        lambda p: (p.velocity, p.pressure, p.active),
        particles,
        (
            particles.velocity.at[slots].set(velocity),
            particles.pressure.at[slots].set(pressure),
            particles.active.at[slots].set(wet),
        ),
    )


def exchange(particles: Particles, config: InflowConfig) -> tuple[Particles, InflowDiagnostics]:
    """After a step: buffer particles that crossed the face emit a fluid particle into a free slot
    and step back one buffer length; fluid past the outflow or back in the buffer leaves."""
    first, count = config.first_slot, config.count
    slots = jnp.arange(first, first + count)
    position = particles.position
    buffer_x = position[slots, 0]
    crossed = buffer_x >= config.face
    emit = crossed & particles.active[slots]
    free = ~particles.active & (particles.kind == FLUID)
    available = jnp.sum(free)
    free_index = jnp.nonzero(free, size=count, fill_value=particles.capacity)[0]
    rank = jnp.cumsum(emit) - 1
    target = jnp.where(emit, free_index[jnp.clip(rank, 0, count - 1)], particles.capacity)

    fluid = particles.is_fluid
    x = position[:, 0]
    leaving = fluid & (x >= config.outflow)
    absorbed = fluid & (x < config.face - 0.5 * config.spacing)
    active = particles.active & ~leaving & ~absorbed

    new_position = position.at[target].set(position[slots], mode="drop")
    new_velocity = particles.velocity.at[target].set(particles.velocity[slots], mode="drop")
    new_pressure = particles.pressure.at[target].set(particles.pressure[slots], mode="drop")
    active = active.at[target].set(True, mode="drop")

    shift = jnp.where(crossed, -config.length, 0.0) + jnp.where(buffer_x < config.face - config.length, config.length, 0.0)
    new_position = new_position.at[slots, 0].add(shift.astype(position.dtype))
    emitted = jnp.sum(emit)
    diagnostics = InflowDiagnostics(
        emitted=emitted,
        absorbed=jnp.sum(absorbed),
        outflow=jnp.sum(leaving),
        free_slots=available,
        pool_exhausted=emitted > available,
    )
    updated = eqx.tree_at(
        lambda p: (p.position, p.velocity, p.pressure, p.active),
        particles,
        (new_position, new_velocity, new_pressure, active),
    )
    return updated, diagnostics


def _fluid_parts(state, params):
    if hasattr(state, "fluid"):
        return state.fluid, params.fluid
    return state, params


def _with_fluid(state, fluid_state):
    if hasattr(state, "fluid"):
        return eqx.tree_at(lambda s: s.fluid, state, fluid_state)
    return fluid_state


def make_inflow_step(step, config: InflowConfig, dt: float):
    """Wrap a particle step (ISPH or coupled) with the inflow buffer.

    Returns ``inflow_step(state, InflowParams(inner=params, series=series)) -> (state,
    (diagnostics, InflowDiagnostics))``; the buffer moves with the series' water at mid-step, so the
    step's size must be known beforehand: a fixed ``dt``.
    """

    def inflow_step(state, params: InflowParams):
        fluid_state, fluid_params = _fluid_parts(state, params.inner)
        driven = drive_buffer(
            fluid_state.particles,
            fluid_state.time + 0.5 * dt,
            params.series,
            fluid_params.density,
            fluid_params.gravity,
            config,
        )
        state = _with_fluid(state, eqx.tree_at(lambda s: s.particles, fluid_state, driven))
        new_state, diagnostics = step(state, params.inner)
        new_fluid, _ = _fluid_parts(new_state, params.inner)
        particles, inflow_diagnostics = exchange(new_fluid.particles, config)
        new_state = _with_fluid(new_state, eqx.tree_at(lambda s: s.particles, new_fluid, particles))
        return new_state, (diagnostics, inflow_diagnostics)

    return inflow_step


def face_sampler(x: float, spacing: float, bed: float, transverse=None):
    """``sample(particles) -> (surface, velocity)`` of a coarser particle stage's water on the face
    at ``x`` (m, its frame): depth and discharge from a hat window two spacings wide,
    depth = Σ w_i V_i and q = Σ w_i u_i V_i per unit width (V_i = spacing^d), velocity = q / depth,
    surface = ``bed`` + depth, at each ``transverse`` y in 3D (one point in 2D). Smooth in the
    particles' positions and velocities, so the hand-over is differentiable."""
    half = 2.0 * spacing
    ys = None if transverse is None else jnp.asarray(transverse)

    def hat(distance):
        return jnp.maximum(0.0, 1.0 - jnp.abs(distance) / half) / half

    def sample(particles: Particles):
        fluid = particles.is_fluid
        position, velocity = particles.position, particles.velocity
        volume = spacing ** position.shape[1]
        weight = jnp.where(fluid, hat(position[:, 0] - x), 0.0)
        if ys is None:
            weight = weight[None, :]
        else:
            weight = weight[None, :] * hat(position[None, :, 1] - ys[:, None])
        depth = volume * jnp.sum(weight, axis=1)
        discharge = volume * jnp.sum(weight * velocity[None, :, 0], axis=1)
        speed = jnp.where(depth > 0.25 * spacing, discharge / jnp.maximum(depth, 0.25 * spacing), 0.0)
        return bed + depth, speed

    return sample


def series_from_samples(times, surface, velocity, *, start: float = 0.0, transverse=(0.0,)) -> InflowSeries:
    """An :class:`InflowSeries` from face samples at ``times`` (s, the coarser stage's clock),
    shifted so that the finer stage's t = 0 is ``start``."""
    return InflowSeries(
        time=jnp.asarray(times) - start,
        surface=jnp.asarray(surface),
        velocity=jnp.asarray(velocity),
        transverse=jnp.asarray(transverse, dtype=float),
    )
