"""Hertz contact of body particles with fixed half-planes and fixed particles.

Every body particle is a sphere of radius dx/2.  Against a plane the indentation is δ = dx/2 − gap (gap: distance
of the particle centre from the plane) and the Hertz radius r = dx/2; against a fixed particle (also radius dx/2)
δ = dx − |r_i − r_j| and r = (dx/2)(dx/2)/(dx/2 + dx/2) = dx/4.  The normal force per contact is

    F = k δ^(3/2) (1 + c dδ/dt),  k = (4 √r / 3) E_i E_j / ((1 − ν_i²) E_j + (1 − ν_j²) E_i),

clipped at zero (no adhesion), with c the Hunt–Crossley damping [s/m] (c = 0: elastic).  In 2D one sphere stands
for every dx of depth, so the force per metre of depth is F / dx.  A flat face of N contact particles pressed
evenly is a spring N k δ^(3/2) (3D) or (N / dx) k δ^(3/2) per metre (2D): with N ∝ A / dx^(d−1) and k ∝ √dx the
face stiffness scales as A dx^(−3/2) in 3D and L dx^(−1/2) per metre in 2D, so it grows as the particles get finer.
The force acts at the contact point (on the plane, or midway between the two spheres), which gives the moment.
Contacts with fixed particles are summed over all (body particle, fixed particle) pairs, a dense
particles × walls array evaluated at every sub-step: fine for small piers, a neighbour list for large ones.
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from coupling.rigid import Bodies, RigidConfig, RigidParams, cross, particle_velocities, world_offsets


def hertz_stiffness(radius, young_modulus, poisson_ratio, other_young_modulus, other_poisson_ratio):
    """Hertz stiffness k = (4 √r / 3) E_i E_j / ((1 − ν_i²) E_j + (1 − ν_j²) E_i) [N/m^(3/2)] for radius r [m]."""
    effective = (
        young_modulus
        * other_young_modulus
        / ((1.0 - poisson_ratio**2) * other_young_modulus + (1.0 - other_poisson_ratio**2) * young_modulus)
    )
    return 4.0 * jnp.sqrt(radius) / 3.0 * effective


def particle_stiffness(
    params: RigidParams, config: RigidConfig
) -> tuple[Float[Array, " bodies"], Float[Array, " bodies"]]:
    """Per-contact Hertz stiffness of each body's particles against a plane (r = dx/2) and a fixed particle (r = dx/4)."""
    dx = config.particle_spacing
    material = (params.young_modulus, params.poisson_ratio, params.wall_young_modulus, params.wall_poisson_ratio)
    return hertz_stiffness(dx / 2.0, *material), hertz_stiffness(dx / 4.0, *material)


def _normal_force(stiffness, indentation, rate, damping):
    """Hertz–Hunt–Crossley force magnitude k δ^(3/2) (1 + c dδ/dt), zero out of contact and never pulling."""
    positive = jnp.maximum(indentation, 0.0)
    force = stiffness * jnp.power(positive, 1.5) * (1.0 + damping * rate)
    return jnp.maximum(force, 0.0)


def particle_contact(
    position: Float[Array, "particles d"],
    velocity: Float[Array, "particles d"],
    arm: Float[Array, "particles d"],
    body_index: Int[Array, " particles"],
    params: RigidParams,
    config: RigidConfig,
):
    """Contact force [N], moment about the centre [N·m] and deepest indentation [m] per body (2D: per metre).

    Args:
        position, velocity: world position [m] and velocity [m/s] of every body particle.
        arm: r_i − r_g of every body particle [m].
        body_index: body of each particle.
        params, config: rigid parameters and configuration.
    """
    d, nb, dx = config.dimension, config.body_count, config.particle_spacing
    depth = dx if d == 2 else 1.0
    plane_k, particle_k = particle_stiffness(params, config)
    force = jnp.zeros_like(position)
    moment = jnp.zeros(arm.shape[:1] + (() if d == 2 else (3,)), dtype=position.dtype)
    indentation = jnp.full(position.shape[:1], -jnp.inf, dtype=position.dtype)
    if config.plane_count:
        normal = params.plane_normal
        gap = jnp.einsum("pqk,qk->pq", position[:, None, :] - params.plane_point[None], normal)
        overlap = 0.5 * dx - gap
        rate = -velocity @ normal.T
        magnitude = _normal_force(plane_k[body_index][:, None], overlap, rate, params.contact_damping) / depth
        pair_force = magnitude[:, :, None] * normal[None]
        contact_arm = arm[:, None, :] - gap[:, :, None] * normal[None]
        force = force + jnp.sum(pair_force, axis=1)
        moment = moment + jnp.sum(cross(contact_arm, pair_force, d), axis=1)
        indentation = jnp.maximum(indentation, jnp.max(overlap, axis=1))
    if config.wall_particle_count:
        separation = position[:, None, :] - params.wall_particle_position[None]
        squared = jnp.sum(separation * separation, axis=-1)
        safe = jnp.where(squared > 0.0, squared, 1.0)
        distance = jnp.where(squared > 0.0, jnp.sqrt(safe), 0.0)
        direction = separation / jnp.sqrt(safe)[:, :, None]
        overlap = dx - distance
        rate = -jnp.einsum("pk,pwk->pw", velocity, direction)
        magnitude = _normal_force(particle_k[body_index][:, None], overlap, rate, params.contact_damping) / depth
        pair_force = magnitude[:, :, None] * direction
        contact_arm = arm[:, None, :] - 0.5 * distance[:, :, None] * direction
        force = force + jnp.sum(pair_force, axis=1)
        moment = moment + jnp.sum(cross(contact_arm, pair_force, d), axis=1)
        indentation = jnp.maximum(indentation, jnp.max(overlap, axis=1))
    return (
        jax.ops.segment_sum(force, body_index, num_segments=nb),
        jax.ops.segment_sum(moment, body_index, num_segments=nb),
        jax.ops.segment_max(indentation, body_index, num_segments=nb),
    )


def contact_force_and_moment(bodies: Bodies, params: RigidParams, config: RigidConfig):
    """Hertz contact force [N], moment about the centre [N·m] and deepest indentation δ [m] on each body.

    Returns (force (bodies, d), moment (bodies,) or (bodies, 3), indentation (bodies,)); 2D values are per metre
    of depth.  The indentation is negative (minus the clearance) when a body touches nothing; it is −inf for a
    scene with no planes and no fixed particles.
    """
    arm = world_offsets(bodies, config)
    position = bodies.position[bodies.body_index] + arm
    return particle_contact(position, particle_velocities(bodies, config), arm, bodies.body_index, params, config)
