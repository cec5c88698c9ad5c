"""Ready-made coupled scenes: 2D tanks of still water with one rectangular body."""

from __future__ import annotations

import numpy as np

from sphjax import (
    BODY,
    ISPHConfig,
    default_params,
    initial_state,
    lattice_block,
    make_particles,
    wall_layers,
)

from .fluid import CoupledConfig, CoupledParams, CoupledState, check_coupled
from .rigid import CONCRETE_YOUNG_MODULUS, STANDARD_GRAVITY, RigidConfig, make_bodies, rigid_params


def _tank_with_body(
    *,
    spacing: float,
    depth: float,
    width: float,
    wall_height: float,
    centre,
    half,
    speed: float,
    cfl: float,
    rigid_config: RigidConfig,
    body_velocity=None,
    fluid_params=None,
    **rigid,
):
    """Still water ``depth`` deep in an open tank ``width`` wide (walls ``wall_height`` high) with a lattice
    rectangle of half-sides ``half`` centred at ``centre``; fluid particles closer than dx/2 to the rectangle are
    removed. Returns (state, params, config), checked by `check_coupled`; ``rigid`` goes to `rigid_params`, and
    ``fluid_params`` (default: water under gravity, `sphjax.default_params`) are the fluid's."""
    centre, half = np.asarray(centre, dtype=float), np.asarray(half, dtype=float)
    fluid = lattice_block([0.0, 0.0], [width, depth], spacing)
    body = lattice_block(centre - half, centre + half, spacing)
    displaced = np.all(np.abs(fluid - centre) < half + 0.5 * spacing - 1e-9 * spacing, axis=1)
    walls = wall_layers([0.0, 0.0], [width, wall_height], spacing)
    particles = make_particles(fluid[~displaced], walls, body_position=body)
    slots = tuple(int(i) for i in np.flatnonzero(np.asarray(particles.kind) == BODY))
    margin = 4 * spacing
    fluid_config = ISPHConfig(
        dim=2,
        spacing=spacing,
        domain_lo=(-margin, -margin),
        domain_hi=(width + margin, wall_height + margin),
        dt=cfl * 1.3 * spacing / speed,
        velocity_scale=speed,
    )
    config = CoupledConfig(fluid=fluid_config, rigid=rigid_config, body_slots=slots)
    velocity = None if body_velocity is None else np.reshape(np.asarray(body_velocity, dtype=float), (1, 2))
    bodies = make_bodies(body, np.zeros(len(body), dtype=int), rigid_config, velocity=velocity)
    state = CoupledState(fluid=initial_state(particles), bodies=bodies)
    fluid_params = default_params(2) if fluid_params is None else fluid_params
    params = CoupledParams(fluid=fluid_params, rigid=rigid_params(rigid_config, **rigid))
    check_coupled(state, config, params)
    return state, params, config


def floating_rectangle(
    density: float = 500.0,
    *,
    spacing: float = 0.025,
    depth: float = 0.4,
    width: float = 1.0,
    breadth: float = 0.2,
    height: float = 0.1,
    cfl: float = 0.2,
):
    """A 2D rectangle ``breadth`` × ``height`` (m) of ``density`` (kg/m^3) centred on the surface of still
    water ``depth`` deep in an open tank ``width`` wide, so that it starts at a draft of height / 2.

    Returns (state, params, config) of the coupled step.
    """
    rigid_config = RigidConfig(dimension=2, body_count=1, particle_spacing=spacing, relative_tolerance=1e-5)
    return _tank_with_body(
        spacing=spacing,
        depth=depth,
        width=width,
        wall_height=depth + 2 * height,
        centre=[width / 2, depth],
        half=[breadth / 2, height / 2],
        speed=float(np.sqrt(STANDARD_GRAVITY * depth)),
        cfl=cfl,
        rigid_config=rigid_config,
        density=density,
    )


def sinking_block(
    density: float = 2000.0,
    *,
    spacing: float = 0.025,
    depth: float = 0.3,
    width: float = 0.6,
    breadth: float = 0.1,
    height: float = 0.1,
    clearance: float | None = None,
    bed_level: float | None = None,
    offset: float = 0.0,
    velocity=(0.0, 0.0),
    contact_damping: float = 100.0,
    young_modulus: float = CONCRETE_YOUNG_MODULUS,
    velocity_scale: float | None = None,
    freeboard: float | None = None,
    cfl: float = 0.2,
):
    """A 2D block ``breadth`` × ``height`` (m) of ``density`` (kg/m^3) released in still water ``depth`` deep,
    its bottom ``clearance`` above the bed plane, centred ``offset`` right of the tank's middle, moving at
    ``velocity`` (m/s) at the start.

    The body meets the tank through three Hertz contact planes (concrete on concrete unless ``young_modulus``
    is given; Hunt–Crossley damping ``contact_damping`` s/m): the bed ``y = bed_level`` (0 is the face of the
    tank's bottom wall; a positive level stands for supports or roughness that keep water under the body) and
    the side walls ``x = 0`` and ``x = width``, which rise ``freeboard`` (default 2 ``height``) above the water;
    the domain ends 4 dx beyond them. ``bed_level`` and ``clearance`` default to 2 dx. The time step is CFL
    ``cfl`` at ``velocity_scale`` (default: √(g depth) plus the initial speed). Resting contact needs float64
    (``jax.enable_x64``): in float32 the adaptive body solve chases round-off (docs/accuracy.md).

    Returns (state, params, config) of the coupled step.
    """
    bed_level = 2 * spacing if bed_level is None else bed_level
    clearance = 2 * spacing if clearance is None else clearance
    velocity = np.asarray(velocity, dtype=float)
    if velocity_scale is None:
        velocity_scale = float(np.sqrt(STANDARD_GRAVITY * depth) + np.linalg.norm(velocity))
    rigid_config = RigidConfig(
        dimension=2, body_count=1, particle_spacing=spacing, plane_count=3, relative_tolerance=1e-5
    )
    bottom = bed_level + clearance
    return _tank_with_body(
        spacing=spacing,
        depth=depth,
        width=width,
        wall_height=depth + (2 * height if freeboard is None else freeboard),
        centre=[width / 2 + offset, bottom + height / 2],
        half=[breadth / 2, height / 2],
        speed=velocity_scale,
        cfl=cfl,
        rigid_config=rigid_config,
        body_velocity=velocity,
        density=density,
        young_modulus=young_modulus,
        contact_damping=contact_damping,
        plane_point=[[0.0, bed_level], [0.0, 0.0], [width, 0.0]],
        plane_normal=[[0.0, 1.0], [1.0, 0.0], [-1.0, 0.0]],
    )


PRESCRIBED_DENSITY = 1.0e12
"""Density [kg/m^3] that makes a body's motion prescribed: the water's force F changes its velocity by F Δt / (ρ A),
~10⁻¹¹ m/s per step for the scenes here, and its rigid "gravity" (``RigidParams.gravity``) is then the prescribed
acceleration."""


def moving_square(
    reynolds: float = 100.0,
    *,
    spacing: float = 0.025,
    side: float = 0.2,
    length: float = 2.0,
    depth: float = 1.0,
    centre=(0.3, 0.5),
    speed: float = 1.0,
    velocity_scale: float | None = None,
    gravity: float = STANDARD_GRAVITY,
    cfl: float = 0.2,
):
    """The SPHERIC test 6 set-up scaled to a square of ``side`` m (a tank 10 × 5 sides, the square's centre 1.5 sides
    from the left wall and 2.5 above the bed), whose motion is then prescribed, for its drag at Reynolds number
    ``reynolds`` = ``speed`` · ``side`` / ν. Differs from the benchmark in that the top is a free surface (p = 0)
    instead of a lid, under gravity: the hydrostatic pressure is the ambient pressure that keeps the wake from
    opening a cavity (weightless water with a free surface does cavitate behind the square).

    The body has density `PRESCRIBED_DENSITY` and no rigid gravity: it keeps the velocity it has (zero at the
    start) and takes ``RigidParams.gravity`` as its prescribed acceleration
    (:func:`coupling.prescribed_motion.run_moving_square` sets it per step). The time step is CFL ``cfl`` at
    ``velocity_scale`` m/s (default the larger of 2 ``speed`` and √(g depth)). Returns (state, params, config) of
    the coupled step.
    """
    if velocity_scale is None:
        velocity_scale = max(2.0 * speed, float(np.sqrt(gravity * depth)))
    rigid_config = RigidConfig(dimension=2, body_count=1, particle_spacing=spacing, relative_tolerance=1e-5)
    return _tank_with_body(
        spacing=spacing,
        depth=depth,
        width=length,
        wall_height=depth + side,
        centre=centre,
        half=[side / 2, side / 2],
        speed=velocity_scale,
        cfl=cfl,
        rigid_config=rigid_config,
        fluid_params=default_params(2, gravity=gravity, viscosity=speed * side / reynolds),
        density=PRESCRIBED_DENSITY,
        gravity=[0.0, 0.0],
    )
