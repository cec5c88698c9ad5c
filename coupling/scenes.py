"""Ready-made coupled scenes."""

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
from .rigid import RigidConfig, make_bodies, rigid_params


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
    centre = np.array([width / 2, depth])
    half = np.array([breadth / 2, height / 2])
    fluid = lattice_block([0.0, 0.0], [width, depth], spacing)
    body = lattice_block(centre - half, centre + half, spacing)
    displaced = np.all(np.abs(fluid - centre) < half, axis=1)
    walls = wall_layers([0.0, 0.0], [width, depth + 2 * height], spacing)
    particles = make_particles(fluid[~displaced], walls, body_position=body)
    slots = tuple(int(i) for i in np.flatnonzero(np.asarray(particles.kind) == BODY))
    margin = 4 * spacing
    speed = float(np.sqrt(9.81 * depth))
    fluid_config = ISPHConfig(
        dim=2,
        spacing=spacing,
        domain_lo=(-margin, -margin),
        domain_hi=(width + margin, depth + 2 * height + margin),
        dt=cfl * 1.3 * spacing / speed,
        velocity_scale=speed,
    )
    rigid_config = RigidConfig(dimension=2, body_count=1, particle_spacing=spacing, relative_tolerance=1e-5)
    config = CoupledConfig(fluid=fluid_config, rigid=rigid_config, body_slots=slots)
    state = CoupledState(
        fluid=initial_state(particles), bodies=make_bodies(body, np.zeros(len(body), dtype=int), rigid_config)
    )
    check_coupled(state, config)
    params = CoupledParams(fluid=default_params(2), rigid=rigid_params(rigid_config, density=density))
    return state, params, config
