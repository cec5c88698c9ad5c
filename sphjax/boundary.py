"""Which particles take part in the pressure solve (free-surface detection and wetted walls), and
the contact of fluid with wall particles.

Fluid particles whose position divergence falls below ``threshold * d`` (a full support gives
about d) lie on the free surface and are held at p = 0 where the config's ``free_surface`` is
``"held"``. Wall and body particles carry pressure only where
they are wetted: linked to a fluid or inflow particle by a chain of up to three neighbour pairs;
drier walls, and inactive slots, are held at p = 0 too (inflow particles are held at the pressure
they carry, in the step). The held set enters the pressure equation as
identity rows, which keeps the operator symmetric.

After the projection, :func:`wall_contact` keeps fluid particles from closing in on wall particles
within a step: the projection cannot stop a free-surface particle (p = 0) that hits a wall fast, as
the thin front of a coarse 3D dam break does, because the pair Laplacian of the pressure equation
answers the approach of one particle to one wall particle with a pressure 18 times (2D: 10 times)
smaller than the one that would stop it in a step (cubic kernel, h = 1.3 dx).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Bool

from .operators import Pairs, gather, position_divergence
from .particles import Particles


def free_surface(pairs: Pairs, particles: Particles, volume, threshold: float) -> Bool[Array, " n"]:
    """Fluid particles on the free surface (position divergence below ``threshold * d``)."""
    return particles.is_fluid & (position_divergence(pairs, volume) < threshold * particles.dim)


WETTING_HOPS = 3


def wetted_walls(pairs: Pairs, particles: Particles) -> Bool[Array, " n"]:
    """Wall and body particles linked to fluid (or inflow) particles by a chain of at most
    ``WETTING_HOPS`` neighbour pairs."""
    boundary = particles.active & ~particles.is_fluid & ~particles.is_inflow
    wet = particles.is_fluid | particles.is_inflow
    for _ in range(WETTING_HOPS):
        wet = wet | (boundary & jnp.any(gather(pairs, wet) & pairs.mask, axis=1))
    return wet & boundary


def held_at_zero(pairs: Pairs, particles: Particles, surface: Bool[Array, " n"] | None) -> Bool[Array, " n"]:
    """Particles whose pressure is fixed at zero in the pressure Poisson equation: inactive slots,
    dry walls and, unless ``surface`` is None, the free-surface particles it marks."""
    wet = wetted_walls(pairs, particles)
    held = ~particles.active | (~particles.is_fluid & ~wet)
    return held if surface is None else held | surface


CONTACT_DISTANCE = {2: 0.8, 3: 0.9}
CONTACTS = 4
CONTACT_SWEEPS = 3


def contact_distance(dim: int, spacing: float) -> float:
    """The closest a fluid particle may come to a wall particle: ``CONTACT_DISTANCE[dim]`` spacings,
    above sqrt(d) / 2 spacings (0.71 in 2D, 0.87 in 3D), the distance from a wall particle of the
    first layer to the middle of a gap between its neighbours on the wall's surface, so that no
    fluid particle reaches the surface there either, and below the spacing at which particles rest
    beside a wall."""
    return CONTACT_DISTANCE[dim] * spacing


def wall_contact(pairs: Pairs, particles: Particles, velocity, dt: float, spacing: float):
    """Fluid velocities limited so that, moving at them for ``dt``, no fluid particle comes closer
    to a wall particle than :func:`contact_distance` (0.8 spacings in 2D, 0.9 in 3D).

    For fluid particle i and wall neighbour j (unit normal n from j to i, separation r) the normal
    relative velocity must satisfy (u_i - u_j) . n >= -max(r - distance, 0) / dt. The ``CONTACTS``
    most violated constraints of each particle are met by inelastic normal impulses lambda_j >= 0
    (u_i + sum_j lambda_j n_j), found by ``CONTACT_SWEEPS`` projected Gauss–Seidel sweeps; walls are
    fixed or move as prescribed and take no reaction. Particles at rest, a spacing from the wall,
    are left alone. Body particles are not included: their reaction would have to enter the body's
    force.
    """
    wall = gather(pairs, particles.is_wall) & pairs.mask & particles.is_fluid[:, None]
    r = jnp.sqrt(jnp.sum(pairs.offset**2, axis=-1))
    normal = jnp.where(wall[..., None], pairs.offset / jnp.where(wall, r, 1.0)[..., None], 0.0)
    relative = velocity[:, None, :] - gather(pairs, velocity)
    gap = jnp.sum(relative * normal, axis=-1) + jnp.maximum(r - contact_distance(particles.dim, spacing), 0.0) / dt
    candidates = jnp.where(wall, -gap, 0.0)
    rows = jnp.arange(candidates.shape[0])
    normals, violations = [], []
    for _ in range(CONTACTS):
        slot = jnp.argmax(candidates, axis=1)
        normals.append(normal[rows, slot])
        violations.append(candidates[rows, slot])
        candidates = candidates.at[rows, slot].set(0.0)
    impulses = [jnp.zeros_like(r[:, 0]) for _ in range(CONTACTS)]
    change = jnp.zeros_like(velocity)
    for _ in range(CONTACT_SWEEPS):
        for k in range(CONTACTS):
            wanted = jnp.maximum(impulses[k] + violations[k] - jnp.sum(change * normals[k], axis=-1), 0.0)
            updated = jnp.where(violations[k] > 0, wanted, 0.0)
            change = change + (updated - impulses[k])[:, None] * normals[k]
            impulses[k] = updated
    return velocity + change
