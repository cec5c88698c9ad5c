"""Rigid bodies made of particles: configuration, parameters, state, kinematics and surface force sums.

Conventions
-----------
* 2D is a vertical slice (x horizontal, y up); every extensive quantity is per metre of depth
  (mass in kg/m, force in N/m, moment in N·m/m).  3D quantities are plain SI.
* A body's orientation is an angle θ [rad] (2D, counter-clockwise) or a unit quaternion
  (w, x, y, z) rotating body-frame vectors into the world frame (3D).
* Angular velocity is stored in the world frame: a scalar ω [rad/s] in 2D, a 3-vector in 3D.
* Surface normals point OUT of the body, into the fluid.  The fluid force is therefore
  F = −Σ P_i ΔS_i n_i and the moment M = Σ (r_i − r_g) × (−P_i ΔS_i n_i), so that a positive
  pressure pushes on the body.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from coupling.lattice import lattice_surface

CONCRETE_DENSITY = 2450.0
CONCRETE_YOUNG_MODULUS = 30.0e9
CONCRETE_POISSON_RATIO = 0.2
STANDARD_GRAVITY = 9.81


@dataclasses.dataclass(frozen=True, kw_only=True)
class RigidConfig:
    """Static structure of the rigid-body part of a scene (hashable, a static argument to `jax.jit`).

    Attributes:
        dimension: 2 (vertical slice) or 3.
        body_count: number of bodies (≥ 1).
        particle_spacing: lattice spacing dx of the body particles [m]; each particle has volume dx^d
            and, for contact, is a sphere of radius dx/2.
        plane_count: number of fixed half-planes (bed, pier faces) bodies can hit.
        wall_particle_count: number of fixed particles (e.g. a pier made of particles) bodies can hit.
        relative_tolerance, absolute_tolerance: diffrax PID-controller tolerances of the body ODE
            (absolute tolerance in SI units of the state: m, rad, m/s, rad/s).
        max_substeps: most adaptive sub-steps allowed inside one fluid step.
        differentiation: "reverse" (jax.grad / jax.vjp through the solver, recursive checkpointing) or "forward"
            (jax.jvp / jax.jacfwd); diffrax supports one or the other per solve.
    """

    dimension: int
    body_count: int
    particle_spacing: float
    plane_count: int = 0
    wall_particle_count: int = 0
    relative_tolerance: float = 1e-6
    absolute_tolerance: float = 1e-9
    max_substeps: int = 4096
    differentiation: str = "reverse"

    def __post_init__(self):
        if self.dimension not in (2, 3):
            raise ValueError(f"RigidConfig.dimension must be 2 or 3, got {self.dimension}")
        if self.body_count < 1:
            raise ValueError(f"RigidConfig.body_count must be ≥ 1, got {self.body_count}")
        if not self.particle_spacing > 0.0:
            raise ValueError(f"RigidConfig.particle_spacing must be > 0 m, got {self.particle_spacing}")
        if self.plane_count < 0:
            raise ValueError(f"RigidConfig.plane_count must be ≥ 0, got {self.plane_count}")
        if self.wall_particle_count < 0:
            raise ValueError(f"RigidConfig.wall_particle_count must be ≥ 0, got {self.wall_particle_count}")
        if not 0.0 < self.relative_tolerance < 1.0:
            raise ValueError(f"RigidConfig.relative_tolerance must be in (0, 1), got {self.relative_tolerance}")
        if not self.absolute_tolerance > 0.0:
            raise ValueError(f"RigidConfig.absolute_tolerance must be > 0, got {self.absolute_tolerance}")
        if self.max_substeps < 1:
            raise ValueError(f"RigidConfig.max_substeps must be ≥ 1, got {self.max_substeps}")
        if self.differentiation not in ("reverse", "forward"):
            raise ValueError(
                f"RigidConfig.differentiation must be 'reverse' or 'forward', got {self.differentiation!r}"
            )

    @property
    def angular_size(self) -> int:
        """Number of angular-velocity components: 1 in 2D (stored as a scalar), 3 in 3D."""
        return 1 if self.dimension == 2 else 3


class RigidParams(eqx.Module):
    """Numbers a study varies for the rigid bodies (a pytree of arrays; differentiable and vmappable).

    Attributes:
        density: body density [kg/m³], shape (bodies,).
        young_modulus: body Young's modulus E_i [Pa], shape (bodies,).
        poisson_ratio: body Poisson's ratio ν_i, shape (bodies,).
        wall_young_modulus: Young's modulus E_j of planes and fixed particles [Pa].
        wall_poisson_ratio: Poisson's ratio ν_j of planes and fixed particles.
        contact_damping: Hunt–Crossley damping c [s/m]; the contact force is k δ^(3/2) (1 + c dδ/dt).
        gravity: gravitational acceleration vector [m/s²], shape (d,).
        plane_point: a point on each fixed plane [m], shape (planes, d).
        plane_normal: unit normal of each plane pointing into the free side [-], shape (planes, d).
        wall_particle_position: centres of fixed particles [m], shape (walls, d).
    """

    density: Float[Array, " bodies"]
    young_modulus: Float[Array, " bodies"]
    poisson_ratio: Float[Array, " bodies"]
    wall_young_modulus: Float[Array, ""]
    wall_poisson_ratio: Float[Array, ""]
    contact_damping: Float[Array, ""]
    gravity: Float[Array, " d"]
    plane_point: Float[Array, "planes d"]
    plane_normal: Float[Array, "planes d"]
    wall_particle_position: Float[Array, "walls d"]


def rigid_params(
    config: RigidConfig,
    *,
    density=CONCRETE_DENSITY,
    young_modulus=CONCRETE_YOUNG_MODULUS,
    poisson_ratio=CONCRETE_POISSON_RATIO,
    wall_young_modulus=CONCRETE_YOUNG_MODULUS,
    wall_poisson_ratio=CONCRETE_POISSON_RATIO,
    contact_damping=0.0,
    gravity=None,
    plane_point=None,
    plane_normal=None,
    wall_particle_position=None,
) -> RigidParams:
    """Build RigidParams with concrete defaults (ρ = 2450 kg/m³, E = 30 GPa, ν = 0.2, g = 9.81 m/s² down).

    Scalars given for per-body fields are broadcast to all bodies; plane normals are normalised.
    """
    d = config.dimension
    nb = config.body_count
    if gravity is None:
        gravity = np.zeros(d).tolist()
        gravity[-1] = -STANDARD_GRAVITY
    plane_point = np.zeros((0, d)) if plane_point is None else plane_point
    plane_normal = np.zeros((0, d)) if plane_normal is None else plane_normal
    wall_particle_position = np.zeros((0, d)) if wall_particle_position is None else wall_particle_position
    plane_normal = jnp.asarray(plane_normal, dtype=float).reshape(-1, d)
    normal_length = jnp.linalg.norm(plane_normal, axis=-1, keepdims=True)
    return RigidParams(
        density=jnp.broadcast_to(jnp.asarray(density, dtype=float), (nb,)),
        young_modulus=jnp.broadcast_to(jnp.asarray(young_modulus, dtype=float), (nb,)),
        poisson_ratio=jnp.broadcast_to(jnp.asarray(poisson_ratio, dtype=float), (nb,)),
        wall_young_modulus=jnp.asarray(wall_young_modulus, dtype=float),
        wall_poisson_ratio=jnp.asarray(wall_poisson_ratio, dtype=float),
        contact_damping=jnp.asarray(contact_damping, dtype=float),
        gravity=jnp.asarray(gravity, dtype=float).reshape(d),
        plane_point=jnp.asarray(plane_point, dtype=float).reshape(-1, d),
        plane_normal=plane_normal / jnp.where(normal_length > 0.0, normal_length, 1.0),
        wall_particle_position=jnp.asarray(wall_particle_position, dtype=float).reshape(-1, d),
    )


class Bodies(eqx.Module):
    """State of all rigid bodies: kinematics per body and the fixed body-frame geometry of their particles.

    Attributes:
        position: centre of mass r_g [m], shape (bodies, d).
        orientation: angle θ [rad], shape (bodies,) in 2D; unit quaternion (w, x, y, z), shape (bodies, 4) in 3D.
        velocity: centre-of-mass velocity T [m/s], shape (bodies, d).
        angular_velocity: world-frame ω [rad/s], shape (bodies,) in 2D, (bodies, 3) in 3D.
        offset: body-frame offset of each particle from its body's centre [m], shape (particles, d).
        body_index: body each particle belongs to, shape (particles,).
        surface_normal: body-frame outward unit normal of surface particles (zero inside) [-], shape (particles, d).
        surface_area: area ΔS of surface particles (zero inside) [m^(d−1)], shape (particles,).
    """

    position: Float[Array, "bodies d"]
    orientation: Float[Array, "bodies ..."]
    velocity: Float[Array, "bodies d"]
    angular_velocity: Float[Array, "bodies ..."]
    offset: Float[Array, "particles d"]
    body_index: Int[Array, " particles"]
    surface_normal: Float[Array, "particles d"]
    surface_area: Float[Array, " particles"]


class MassProperties(eqx.Module):
    """Mass [kg] (2D: kg/m) and body-frame inertia about the centre of mass [kg·m²] (2D: scalar, kg·m)."""

    mass: Float[Array, " bodies"]
    inertia: Float[Array, "bodies ..."]


def make_bodies(
    positions,
    body_index,
    config: RigidConfig,
    *,
    velocity=None,
    angular_velocity=None,
    surface_normal=None,
    surface_area=None,
) -> Bodies:
    """Build the Bodies state from particle positions at rest orientation (θ = 0 or the identity quaternion).

    The centre of each body is the mean of its particles (uniform density); offsets are taken from it, so the
    body frame is the world frame at the start.  Without surface_normal/surface_area the surface is found with
    `lattice_surface`.  Refuses (ValueError) a body index out of range or a body without particles.

    Args:
        positions: world positions of all body particles [m], shape (particles, d).
        body_index: body of each particle (0 … body_count − 1), shape (particles,).
        config: the rigid configuration.
        velocity: initial centre velocities [m/s], shape (bodies, d); zero by default.
        angular_velocity: initial world-frame angular velocities [rad/s]; zero by default.
        surface_normal, surface_area: optional body-frame outward normals and areas ΔS of the particles.
    """
    d, nb = config.dimension, config.body_count
    positions = np.asarray(positions, dtype=float)
    body_index = np.asarray(body_index)
    if positions.ndim != 2 or positions.shape[1] != d:
        raise ValueError(f"positions must have shape (particles, {d}), got {positions.shape}")
    if body_index.shape != positions.shape[:1]:
        raise ValueError(f"body_index must have shape ({positions.shape[0]},), got {body_index.shape}")
    if body_index.size and (body_index.min() < 0 or body_index.max() >= nb):
        raise ValueError(f"body_index must lie in [0, {nb - 1}] (RigidConfig.body_count = {nb})")
    counts = np.bincount(body_index.astype(np.int64), minlength=nb)
    if np.any(counts == 0):
        raise ValueError(f"body_index: bodies {np.flatnonzero(counts == 0).tolist()} have no particles (empty body)")
    centre = np.stack([np.bincount(body_index, positions[:, a], minlength=nb) for a in range(d)], -1) / counts[:, None]
    if surface_normal is None or surface_area is None:
        surface_normal, surface_area = lattice_surface(positions, body_index, config.particle_spacing)
    angular_shape = (nb,) if d == 2 else (nb, 3)
    orientation = np.zeros(nb) if d == 2 else np.tile([1.0, 0.0, 0.0, 0.0], (nb, 1))
    return Bodies(
        position=jnp.asarray(centre, dtype=float),
        orientation=jnp.asarray(orientation, dtype=float),
        velocity=jnp.zeros((nb, d)) if velocity is None else jnp.asarray(velocity, dtype=float).reshape(nb, d),
        angular_velocity=(
            jnp.zeros(angular_shape)
            if angular_velocity is None
            else jnp.asarray(angular_velocity, dtype=float).reshape(angular_shape)
        ),
        offset=jnp.asarray(positions - centre[body_index], dtype=float),
        body_index=jnp.asarray(body_index, dtype=jnp.int32),
        surface_normal=jnp.asarray(surface_normal, dtype=float),
        surface_area=jnp.asarray(surface_area, dtype=float),
    )


def mass_properties(bodies: Bodies, params: RigidParams, config: RigidConfig) -> MassProperties:
    """Mass and body-frame inertia about the centre from the particles and the density.

    Each particle is a cell of volume dx^d and mass ρ dx^d; its own inertia about its centre (ρ dx^d · dx²/6 per
    axis, that of a square or cube) is added, so a lattice box has exactly the inertia of the continuous box.
    """
    d, nb, dx = config.dimension, config.body_count, config.particle_spacing
    cell_mass = params.density[bodies.body_index] * dx**d
    mass = jax.ops.segment_sum(cell_mass, bodies.body_index, num_segments=nb)
    o = bodies.offset
    squared = jnp.sum(o * o, axis=-1) + dx**2 / 6.0
    if d == 2:
        inertia = jax.ops.segment_sum(cell_mass * squared, bodies.body_index, num_segments=nb)
    else:
        tensor = squared[:, None, None] * jnp.eye(3)[None] - o[:, :, None] * o[:, None, :]
        inertia = jax.ops.segment_sum(cell_mass[:, None, None] * tensor, bodies.body_index, num_segments=nb)
    return MassProperties(mass=mass, inertia=inertia)


def rotation_matrix(orientation: Float[Array, "bodies ..."], dimension: int) -> Float[Array, "bodies d d"]:
    """Rotation matrices (body → world) from angles (2D) or quaternions (3D; normalised here)."""
    if dimension == 2:
        c, s = jnp.cos(orientation), jnp.sin(orientation)
        return jnp.stack([jnp.stack([c, -s], -1), jnp.stack([s, c], -1)], -2)
    q = orientation / jnp.linalg.norm(orientation, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def cross(a, b, dimension: int):
    """a × b; in 2D the scalar a_x b_y − a_y b_x, or ω × r = ω (−r_y, r_x) when a is a scalar ω."""
    if dimension == 3:
        return jnp.cross(a, b)
    if jnp.ndim(a) == jnp.ndim(b) - 1:
        return a[..., None] * jnp.stack([-b[..., 1], b[..., 0]], -1)
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def world_offsets(bodies: Bodies, config: RigidConfig) -> Float[Array, "particles d"]:
    """World-frame vectors r_i − r_g from each body's centre to its particles [m]."""
    rotation = rotation_matrix(bodies.orientation, config.dimension)[bodies.body_index]
    return jnp.einsum("pij,pj->pi", rotation, bodies.offset)


def particle_positions(bodies: Bodies, config: RigidConfig) -> Float[Array, "particles d"]:
    """World positions r_i = r_g + R o_i of all body particles [m], rebuilt from the rigid offsets."""
    return bodies.position[bodies.body_index] + world_offsets(bodies, config)


def particle_velocities(bodies: Bodies, config: RigidConfig) -> Float[Array, "particles d"]:
    """Rigid velocities u_i = T + ω × (r_i − r_g) of all body particles [m/s] (the fluid's moving boundary)."""
    arm = world_offsets(bodies, config)
    return bodies.velocity[bodies.body_index] + cross(bodies.angular_velocity[bodies.body_index], arm, config.dimension)


def surface_normals(bodies: Bodies, config: RigidConfig) -> Float[Array, "particles d"]:
    """World-frame outward unit normals n_i of the surface particles (zero for interior particles)."""
    rotation = rotation_matrix(bodies.orientation, config.dimension)[bodies.body_index]
    return jnp.einsum("pij,pj->pi", rotation, bodies.surface_normal)


def surface_points(bodies: Bodies, config: RigidConfig) -> Float[Array, "particles d"]:
    """Points on the body's outer surface next to each surface particle, r_i + (dx/2) ΔS_i n_i / dx^(d−1) [m].

    For a lattice body this is the centre of the particle's face (or the edge/corner for edge particles).
    Sampling the pressure here rather than at r_i makes the force sum exact for a linear (hydrostatic) field.
    """
    dx, d = config.particle_spacing, config.dimension
    scale = 0.5 * dx * bodies.surface_area / dx ** (d - 1)
    return particle_positions(bodies, config) + scale[:, None] * surface_normals(bodies, config)


def fluid_force_and_moment(
    bodies: Bodies, surface_pressure: Float[Array, " particles"], config: RigidConfig
) -> tuple[Float[Array, "bodies d"], Float[Array, "bodies ..."]]:
    """Pressure force and moment about the centre on each body from the pressures of its particles.

    F_b = −Σ_{i∈b} P_i ΔS_i n_i and M_b = Σ_{i∈b} (r_i − r_g) × (−P_i ΔS_i n_i), with outward normals n_i, so that
    positive pressure pushes the body inward (a submerged body in p = ρ g (H − y) gets ρ g V upward).
    Interior particles have ΔS = 0 and drop out, so surface_pressure may hold any value there.

    Args:
        bodies: the bodies.
        surface_pressure: pressure P_i at every body particle [Pa], shape (particles,).
        config: the rigid configuration.

    Returns:
        force [N] (2D: N/m), shape (bodies, d); moment [N·m] (2D: N·m/m), shape (bodies,) in 2D, (bodies, 3) in 3D.
    """
    d, nb = config.dimension, config.body_count
    traction = -(surface_pressure * bodies.surface_area)[:, None] * surface_normals(bodies, config)
    moment = cross(world_offsets(bodies, config), traction, d)
    return (
        jax.ops.segment_sum(traction, bodies.body_index, num_segments=nb),
        jax.ops.segment_sum(moment, bodies.body_index, num_segments=nb),
    )
