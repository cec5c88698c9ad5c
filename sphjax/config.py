"""The static configuration of a particle run (:class:`ISPHConfig`) and the parameters a study
varies (:class:`ISPHParams`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .kernels import SUPPORT_RADIUS, Kernel, lattice_laplacian_sum, lattice_sum
from .neighbors import CellGrid, suggested_capacities


FREE_SURFACE_CONDITIONS = ("held", "deficit")
PRECONDITIONERS = ("jacobi", "multilevel")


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
    then sets no step. ``neighbor_skin`` (m) > 0 keeps the neighbour list, built with the cut-off
    plus the skin, in the state and rebuilds it only when some particle has moved more than half
    the skin (``sphjax.neighbors.refresh``); 0 builds it afresh at every step.
    ``ppe_preconditioner`` is the pressure solve's: ``"jacobi"`` or ``"multilevel"``
    (``sphjax.multilevel``; a step whose multilevel solve misses ``ppe_rtol`` is solved again with
    Jacobi).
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
    neighbor_skin: float = 0.0
    ppe_preconditioner: str = "jacobi"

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
        if self.ppe_preconditioner not in PRECONDITIONERS:
            raise ValueError(
                f"ppe_preconditioner: must be one of {', '.join(PRECONDITIONERS)}, got {self.ppe_preconditioner!r}"
            )
        if self.free_surface not in FREE_SURFACE_CONDITIONS:
            raise ValueError(
                f"free_surface: must be one of {', '.join(FREE_SURFACE_CONDITIONS)}, got {self.free_surface!r}"
            )
        for name in ("wall_contact", "adaptive_dt"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: must be True or False, got {getattr(self, name)!r}")
        if self.cfl_limit > 1.0:
            raise ValueError(f"cfl_limit: must lie in (0, 1], got {self.cfl_limit}")
        if not (math.isfinite(self.neighbor_skin) and 0.0 <= self.neighbor_skin <= self.cutoff):
            raise ValueError(f"neighbor_skin: must lie in [0, cutoff = {self.cutoff:g}] m, got {self.neighbor_skin}")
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

    @property
    def list_grid(self) -> CellGrid:
        """The cells of the step's neighbour list: side >= cut-off + ``neighbor_skin``."""
        return CellGrid(lo=self.domain_lo, hi=self.domain_hi, cutoff=self.cutoff + self.neighbor_skin)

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
        grid = self.list_grid
        auto = suggested_capacities(self.dim, grid.cutoff / self.spacing, max(grid.cell_size) / self.spacing)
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
