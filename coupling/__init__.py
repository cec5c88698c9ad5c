"""Fluid–rigid-body coupling.

Rigid bodies made of particles (`rigid`), their Hertz contact with fixed planes and particles (`contact`) and
their equations of motion integrated with diffrax inside each fluid step (`motion`).

How a fluid step uses this (once per fluid step Δt, all inside its own jitted step)::

    positions  = particle_positions(bodies, rigid_config)    # body particles as moving walls
    velocities = particle_velocities(bodies, rigid_config)   # u_i = T + ω × (r_i − r_g)
    ...  pressure solve gives the pressure P_i at every body particle ...
    force, moment = fluid_force_and_moment(bodies, pressure, rigid_config)   # F = −Σ P ΔS n (n outward)
    bodies, diagnostics = advance_bodies(bodies, force, moment, rigid_params, rigid_config, dt)

Gravity and contact are added inside `advance_bodies`; the fluid supplies pressure forces only.  Build the state
with `make_bodies` (surface normals and areas of lattice bodies come from `lattice_surface`), the parameters with
`rigid_params`, and call `validate` on the host before compiling.  A scene without bodies never imports or
compiles any of this.  `rollout` and `simulate_bodies` run bodies without fluid; `make_coupled_step` (module
`fluid`) is the two-way coupled ISPH step, which takes the force on each body from the pair forces of the fluid's
pressure gradient.
"""

from coupling.contact import contact_force_and_moment, hertz_stiffness, particle_stiffness
from coupling.fluid import (
    CoupledConfig,
    CoupledDiagnostics,
    CoupledParams,
    CoupledState,
    check_coupled,
    make_coupled_step,
)
from coupling.lattice import box_particles, lattice_surface
from coupling.motion import RigidBodyError, RigidDiagnostics, Trajectory, advance_bodies, rollout, simulate_bodies
from coupling.rigid import (
    Bodies,
    MassProperties,
    RigidConfig,
    RigidParams,
    fluid_force_and_moment,
    make_bodies,
    mass_properties,
    particle_positions,
    particle_velocities,
    rigid_params,
    rotation_matrix,
    surface_normals,
    surface_points,
)
from coupling.validation import validate

__all__ = [
    "Bodies",
    "CoupledConfig",
    "CoupledDiagnostics",
    "CoupledParams",
    "CoupledState",
    "MassProperties",
    "RigidBodyError",
    "RigidConfig",
    "RigidDiagnostics",
    "RigidParams",
    "Trajectory",
    "advance_bodies",
    "box_particles",
    "check_coupled",
    "contact_force_and_moment",
    "fluid_force_and_moment",
    "hertz_stiffness",
    "lattice_surface",
    "make_coupled_step",
    "make_bodies",
    "mass_properties",
    "particle_positions",
    "particle_stiffness",
    "particle_velocities",
    "rigid_params",
    "rollout",
    "rotation_matrix",
    "simulate_bodies",
    "surface_normals",
    "surface_points",
    "validate",
]
