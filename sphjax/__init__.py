"""sphjax: stabilized incompressible SPH (Asai et al. 2012) in JAX, for 2D vertical slices and 3D.

A run is ``config`` (static structure), ``params`` (what a study varies) and ``state`` (what
evolves); ``make_step(config)`` gives the pure step ``step(state, params) -> (state, diagnostics)``;
``rollout`` runs it as one scan that also returns the run's :class:`Failure` record.
"""

from .boundary import free_surface, held_at_zero, wall_contact, wetted_walls
from .failure import Failure, FailureKind, checked, describe, step_failure
from .io import RunWriter, read_diagnostics, read_metadata, read_snapshots
from .isph import (
    DEFAULT_RELAXATION,
    FREE_SURFACE_CONDITIONS,
    PRECONDITIONERS,
    ISPHConfig,
    ISPHParams,
    ISPHState,
    StepDiagnostics,
    check_inputs,
    default_params,
    initial_state,
    make_step,
    make_step_with_pairs,
    time_step_bounds,
    with_neighbor_list,
)
from .kernels import Kernel, kernel_gradient
from .neighbors import CellGrid, NeighborCache, NeighborList, build_cache, build_neighbor_list, refresh
from .operators import (
    Pairs,
    correction_matrix,
    divergence,
    gradient,
    laplacian,
    least_squares_laplacian,
    make_pairs,
    position_divergence,
    pressure_force,
    summation_density,
    symmetric_gradient,
)
from .particles import BODY, FLUID, INFLOW, WALL, Particles, lattice_block, make_particles, perturbed_lattice, wall_layers
from .simulate import ConvergenceWarning, SimulationError, rollout, simulate
from .solver import SolveInfo, solve_spd

__all__ = [
    "BODY",
    "INFLOW",
    "DEFAULT_RELAXATION",
    "FLUID",
    "WALL",
    "CellGrid",
    "ConvergenceWarning",
    "Failure",
    "FailureKind",
    "FREE_SURFACE_CONDITIONS",
    "PRECONDITIONERS",
    "ISPHConfig",
    "ISPHParams",
    "ISPHState",
    "Kernel",
    "NeighborCache",
    "NeighborList",
    "Pairs",
    "Particles",
    "RunWriter",
    "SimulationError",
    "SolveInfo",
    "StepDiagnostics",
    "build_cache",
    "build_neighbor_list",
    "checked",
    "check_inputs",
    "correction_matrix",
    "default_params",
    "describe",
    "divergence",
    "free_surface",
    "gradient",
    "held_at_zero",
    "initial_state",
    "kernel_gradient",
    "lattice_block",
    "laplacian",
    "least_squares_laplacian",
    "make_pairs",
    "make_particles",
    "make_step",
    "make_step_with_pairs",
    "perturbed_lattice",
    "refresh",
    "read_diagnostics",
    "read_metadata",
    "read_snapshots",
    "position_divergence",
    "pressure_force",
    "rollout",
    "simulate",
    "solve_spd",
    "step_failure",
    "summation_density",
    "symmetric_gradient",
    "time_step_bounds",
    "wall_contact",
    "wall_layers",
    "wetted_walls",
    "with_neighbor_list",
]
