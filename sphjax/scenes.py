"""Ready-made scenes: a still-water tank and the collapse of a water column (dam break).

Each returns a :class:`Scene`: the initial state, default params and a config whose time step
follows from the CFL bound at the scene's expected top speed. Coordinates: x along the tank,
(y across it in 3D,) the last axis up; the tank floor is at height 0 and its left wall at x = 0.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .isph import DEFAULT_RELAXATION, ISPHConfig, ISPHParams, ISPHState, default_params, initial_state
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
