"""Ready-made scenes: a still-water tank and the collapse of a water column (dam break), and the tank's metrics.

Each returns a :class:`Scene`: the initial state, default params and a config whose time step
follows from the CFL bound at the scene's expected top speed; :func:`hydrostatic_metrics` measures a tank's
state against still water. Coordinates: x along the tank,
(y across it in 3D,) the last axis up; the tank floor is at height 0 and its left wall at x = 0.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .boundary import free_surface
from .isph import DEFAULT_RELAXATION, ISPHConfig, ISPHParams, ISPHState, default_params, initial_state
from .neighbors import build_neighbor_list
from .operators import make_pairs, summation_density
from .particles import lattice_block, make_particles, wall_layers

GRAVITY = 9.81


class Scene(NamedTuple):
    state: ISPHState
    params: ISPHParams
    config: ISPHConfig
    description: dict


def _config(dim, spacing, box_hi, speed, layers, cfl, overrides) -> ISPHConfig:
    margin = (layers + 1) * spacing
    lo = tuple([-margin] * dim)
    hi = tuple(float(b + margin) for b in box_hi)
    h = overrides.get("smoothing_ratio", 1.3) * spacing
    values = dict(
        dim=dim,
        spacing=spacing,
        domain_lo=lo,
        domain_hi=hi,
        dt=cfl * h / speed,
        velocity_scale=speed,
    )
    values.update(overrides)
    return ISPHConfig(**values)


def hydrostatic_tank(
    *,
    dim: int = 2,
    spacing: float = 0.025,
    depth: float = 0.5,
    width: float = 0.5,
    layers: int = 3,
    relaxation: float = DEFAULT_RELAXATION,
    cfl: float = 0.2,
    **overrides,
) -> Scene:
    """Water of ``depth`` at rest in an open tank ``width`` wide (and deep, in 3D), walls ``layers`` thick."""
    tank = [width] * (dim - 1) + [depth]
    wall_top = [width] * (dim - 1) + [depth + 4 * spacing]
    fluid = lattice_block([0.0] * dim, tank, spacing)
    walls = wall_layers([0.0] * dim, wall_top, spacing, layers=layers)
    speed = math.sqrt(GRAVITY * depth)
    config = _config(dim, spacing, wall_top, speed, layers, cfl, overrides)
    params = default_params(dim, relaxation=relaxation)
    state = initial_state(make_particles(fluid, walls))
    return Scene(state, params, config, {"depth": depth, "width": width, "fluid_particles": len(fluid)})


def dam_break(
    *,
    dim: int = 2,
    column: float = 1.0,
    resolution: int = 40,
    layers: int = 3,
    breadth: float | None = None,
    relaxation: float = DEFAULT_RELAXATION,
    cfl: float = 0.2,
    **overrides,
) -> Scene:
    """A column ``column`` wide and twice as high at the left of a closed tank 4a long, 2.5a high.

    ``resolution`` is a / spacing. In 3D the tank is ``breadth`` across (default a / 2) and the
    column spans it. The expected top speed is sqrt(2 g 2a). In 3D the wall contact is on: at a/10
    the thin surge front hits the far wall at 6.5 m/s and, without it, goes through; override with
    ``wall_contact=``.
    """
    a = column
    spacing = a / resolution
    if dim == 3:
        b = a / 2 if breadth is None else breadth
        column_hi, tank_hi = [a, b, 2 * a], [4 * a, b, 2.5 * a]
    else:
        column_hi, tank_hi = [a, 2 * a], [4 * a, 2.5 * a]
    fluid = lattice_block([0.0] * dim, column_hi, spacing)
    walls = wall_layers([0.0] * dim, tank_hi, spacing, layers=layers, open_top=False)
    speed = math.sqrt(2 * GRAVITY * 2 * a)
    overrides = {"wall_contact": dim == 3, **overrides}
    config = _config(dim, spacing, tank_hi, speed, layers, cfl, overrides)
    params = default_params(dim, relaxation=relaxation)
    state = initial_state(make_particles(fluid, walls))
    return Scene(state, params, config, {"column": a, "spacing": spacing, "fluid_particles": len(fluid)})


def dimensionless_time(t, column: float = 1.0, gravity: float = GRAVITY):
    """T = t sqrt(2 g / a)."""
    return np.asarray(t) * math.sqrt(2 * gravity / column)


def kinetic_energy(state, params, config) -> float:
    """Fluid kinetic energy 1/2 rho0 V sum |u|^2 (J; per metre of depth in 2D), V = dx^d."""
    fluid = np.asarray(state.particles.is_fluid)
    velocity = np.asarray(state.particles.velocity, dtype=np.float64)[fluid]
    return float(0.5 * float(params.density) * config.spacing**config.dim * np.sum(velocity**2))


def interior_density(state, params, config):
    """Summation density of the final state and the interior-fluid mask (fluid not on the free surface)."""
    particles = state.particles
    neighbors_capacity, cell_capacity = config.capacities
    neighbors = build_neighbor_list(
        particles.position, particles.active, config.grid, neighbors_capacity, cell_capacity
    )
    if bool(neighbors.overflow):
        raise RuntimeError("neighbour list overflowed while measuring the final density; enlarge the capacities")
    kernel, h = config.kernel_function, config.smoothing_length
    pairs = make_pairs(particles.position, neighbors, kernel, h)
    volume = config.particle_volume
    self_weight = kernel.value(jnp.zeros(()), h)
    density = summation_density(pairs, params.density * volume, self_weight)
    surface = free_surface(pairs, particles, volume, config.free_surface_threshold)
    interior = np.asarray(particles.is_fluid & ~surface)
    return np.asarray(density, dtype=np.float64), interior


def hydrostatic_metrics(state, params, config, depth: float, width: float, energy: list[tuple[float, float]]) -> dict:
    """How far a hydrostatic tank's ``state`` is from still water ``depth`` m deep in a tank ``width`` m wide: the
    RMS, largest and mean of (p - rho g (H - y)) / (rho g H) over fluid particles deeper than 3 spacings, the
    summation density's deviation |rho - rho0| / rho0 over interior fluid (off the free surface) and over those
    deep particles, the fluid particles outside the tank, and the kinetic energy (J) of ``energy``, its (time, value)
    samples: first, last, largest and when."""
    particles = state.particles
    position = np.asarray(particles.position, dtype=np.float64)
    pressure = np.asarray(particles.pressure, dtype=np.float64)
    fluid = np.asarray(particles.is_fluid)
    rho0 = float(params.density)
    g = float(-np.asarray(params.gravity)[-1])
    dx = config.spacing
    height = position[:, -1]
    expected = rho0 * g * (depth - height)
    deep = fluid & (depth - height > 3 * dx)
    error = (pressure - expected)[deep] / (rho0 * g * depth)
    density, interior = interior_density(state, params, config)
    deviation = np.abs(density[interior] - rho0) / rho0
    deep_deviation = np.abs(density[deep] - rho0) / rho0
    horizontal = position[:, :-1]
    outside = np.any((horizontal < 0.0) | (horizontal > width), axis=1) | (height < 0.0)
    energies = np.array([e for _, e in energy])
    return {
        "pressure_rms_error": float(np.sqrt(np.mean(error**2))),
        "pressure_max_error": float(np.max(np.abs(error))),
        "pressure_mean_error": float(np.mean(error)),
        "pressure_error_particles": int(deep.sum()),
        "density_deviation": {
            "mean": float(np.mean(deviation)),
            "max": float(np.max(deviation)),
            "particles": int(interior.sum()),
        },
        "density_deviation_deep": {
            "mean": float(np.mean(deep_deviation)),
            "max": float(np.max(deep_deviation)),
            "particles": int(deep.sum()),
        },
        "particles_left_tank": int((outside & fluid).sum()),
        "kinetic_energy": {
            "first": float(energies[0]),
            "last": float(energies[-1]),
            "max": float(energies.max()),
            "time_of_max": float(energy[int(np.argmax(energies))][0]),
            "history": [[t, e] for t, e in energy],
        },
    }
