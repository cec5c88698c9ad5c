"""Ready-made long-wave scenes: an offshore thrust fault off the synthetic coast, propagated into its V-shaped bay.

Frame: x east, y north (m), the datum at the still-water level. The coast (``swe.SyntheticCoast``) runs north at
``x = coast_x``, the ocean lies east of it and the bay cuts west into the land along ``y = 0``; the tsunami
therefore reaches the bay travelling west (``u < 0``). Use as ``from swe.scenes import bay_scene``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from swe.bathymetry import SyntheticCoast, synthetic_coast
from swe.boundary import Boundaries
from swe.gauges import Gauges
from swe.grid import Grid
from swe.leapfrog import SWEConfig, SWEParams, SWEState, initial_state, stable_time_step, water_volume
from swe.okada import Fault, initial_elevation

COAST = SyntheticCoast()
"""The bay scene's coast: the defaults of :class:`swe.SyntheticCoast` (coast at x = 10 km, bay 8 km long)."""

UTATSU_FAULT = dict(x=42_000.0, y=0.0, depth=6_000.0, strike=0.0, dip=15.0, rake=90.0, length=60_000.0, width=24_000.0)
"""Default fault geometry (m, degrees) of :func:`bay_scene`, without its slip: a shallow thrust 60 km along strike
(north, running past both open edges of the grid) and 24 km down dip, centroid 6 km deep (top edge 2.9 km) and
32 km off the coast. With the default 40 m slip (the scale of the 2011 Tohoku near-trench slip) it brings a
tsunami of about 10 m and 6 m/s into the inner bay, the order of what reached Utatsu (Minamisanriku) in 2011."""

OKADA_BAY_FAULT = dict(x=45_000.0, y=0.0, depth=10_000.0, strike=0.0, dip=15.0, rake=90.0, length=30_000.0, width=15_000.0)
"""The fault of :func:`okada_bay_scene` without its slip: a moderate thrust 30 km x 15 km, centroid 10 km deep, where
:func:`bay_scene` defaults to the larger Utatsu source :data:`UTATSU_FAULT`."""

ARRIVAL_THRESHOLD = 0.05
"""Elevation (m) whose first crossing at a gauge is the tsunami's arrival (:func:`arrival_time`)."""

GAUGE_NAMES = ("offshore", "shelf", "bay mouth", "inner bay")
GAUGE_POINTS = ((40_000.0, 0.0), (25_000.0, 0.0), (10_000.0, 0.0), (5_000.0, 0.0))
"""The scene's point gauges (m) on the bay axis, named by :data:`GAUGE_NAMES`."""


class BayScene(NamedTuple):
    """What :func:`bay_scene` returns: the long-wave ``config``, ``params`` and initial ``state``, the
    ``gauges`` (:data:`GAUGE_POINTS` and the interface line across the bay) and the ``fault`` (a pytree)."""

    config: SWEConfig
    params: SWEParams
    state: SWEState
    gauges: Gauges
    fault: Fault


def fault_state(config: SWEConfig, params: SWEParams, fault: Fault, *, horizontal: bool = True) -> SWEState:
    """Still water at rest lifted by the fault's sea-floor displacement (Okada 1985): the state at t = 0 (s).

    With ``horizontal`` the horizontal displacement of the sloping sea floor is added (Tanioka & Satake 1996).
    Differentiable in ``fault`` (a pytree: slip, depth, dip, ...) and ``params``; use it with the ``config`` of a
    scene built at a nominal slip, so that the time step stays fixed while the slip varies.
    """
    return initial_state(config, params, initial_elevation(fault, config.grid, params.depth, horizontal=horizontal))


def bay_scene(
    cell_size: float = 200.0,
    slip: float = 40.0,
    *,
    manning: float = 0.025,
    fault: Mapping[str, float] = UTATSU_FAULT,
    coast: SyntheticCoast = COAST,
    interface_x: float = 5_000.0,
    line_points: int = 21,
    sample_interval: float | None = None,
    courant: float = 0.8,
    dtype=None,
) -> BayScene:
    """The synthetic coast with a thrust fault offshore, on a 60 km × 30 km grid of ``cell_size`` (m) cells.

    The west edge is a wall (dry land), north and south are open, east is an open edge behind a 3 km sponge.
    The interface line crosses the bay at ``x = interface_x`` (m) from shore to shore (the bay's still-water
    width there), from south to north, so the land (the particle stage) lies to its left; ``line_points``
    equally spaced points. The time step is ``courant`` times the CFL bound of the initial state.

    Args:
        cell_size: grid spacing (m); 200 m resolves the bay by 5–8 cells across, 1–2 km runs in a few seconds
            (a test size; at 1 km and more put the interface nearer the mouth, the inner bay is then dry land).
        slip: fault slip (m).
        manning: Manning's n (s m^-1/3).
        fault: the fault geometry without its slip (the fields of :class:`swe.Fault` but ``slip``), by default
            :data:`UTATSU_FAULT`.
        coast: the synthetic coast.
        interface_x: x (m) of the interface line, inside the bay (``coast_x - bay_length < x < coast_x``).
        line_points: points on the interface line (>= 2).
        sample_interval: seconds between gauge samples (rounded to whole steps); None samples every step.
        courant: fraction of the CFL bound used as the time step.
        dtype: float type of the fields (None: the default float, float32 unless x64 is enabled).

    Raises:
        ValueError: an interface outside the bay, or the checks of the grid, fault and config.
    """
    head = coast.coast_x - coast.bay_length
    if not head < interface_x < coast.coast_x:
        raise ValueError(f"interface_x = {interface_x} m must lie inside the bay, between {head} and {coast.coast_x} m")
    dtype = jnp.result_type(float) if dtype is None else dtype
    grid = Grid(nx=int(round(60_000.0 / cell_size)), ny=int(round(30_000.0 / cell_size)), dx=cell_size, y0=-15_000.0)
    params = SWEParams(depth=jnp.asarray(synthetic_coast(grid, coast), dtype), manning=jnp.asarray(manning, dtype))
    boundaries = Boundaries(
        west="wall", east="sponge", south="open", north="open", sponge_cells=max(4, int(3_000.0 / cell_size))
    )
    source = Fault(**fault, slip=slip)
    uplift = initial_elevation(source, grid, params.depth, horizontal=True)
    probe = SWEConfig(grid=grid, time_step=1e-3, boundaries=boundaries)
    time_step = courant * stable_time_step(probe, params, initial_state(probe, params, uplift))
    config = SWEConfig(grid=grid, time_step=time_step, boundaries=boundaries)
    state = initial_state(config, params, uplift)
    axis = 0.5 * (grid.y0 + grid.extent[3]) if coast.bay_axis_y is None else coast.bay_axis_y
    half_width = 0.5 * coast.bay_mouth_width * (interface_x - head) / coast.bay_length
    cadence = 1 if sample_interval is None else max(1, int(round(sample_interval / time_step)))
    gauges = Gauges(
        points=GAUGE_POINTS,
        line_start=(interface_x, axis - half_width),
        line_end=(interface_x, axis + half_width),
        line_points=line_points,
        cadence=cadence,
    )
    return BayScene(config=config, params=params, state=state, gauges=gauges, fault=source)


def okada_bay_scene(cell_size: float, slip: float, manning: float) -> BayScene:
    """The bay scene at ``cell_size`` (m) with :data:`OKADA_BAY_FAULT` slipping ``slip`` (m), Manning n ``manning``,
    in float32, the interface line across the bay halfway in, sampled every 5 s."""
    return bay_scene(
        cell_size,
        slip,
        manning=manning,
        fault=OKADA_BAY_FAULT,
        interface_x=COAST.coast_x - 0.5 * COAST.bay_length,
        sample_interval=5.0,
        dtype=jnp.float32,
    )


def arrival_time(times, series, threshold: float = ARRIVAL_THRESHOLD) -> float | None:
    """The first sample time (s) at which ``series`` (m) exceeds ``threshold``; None if it never does."""
    above = np.nonzero(series > threshold)[0]
    return float(times[above[0]]) if above.size else None


def bay_metrics(scene: BayScene, result, steps: int, wall: float) -> dict:
    """The figures of a bay run ``result`` (:class:`swe.RunResult`) of ``steps`` steps from ``scene`` in ``wall`` s:
    size and speed, the largest Courant number, the fault, the initial uplift (m), the highest run-up on the bay's
    land (m), the flooded land cells, the relative change of the water volume, and per gauge the highest elevation
    (m) and the arrival (s, :func:`arrival_time`); the interface line's highest elevation (m) and speed (m/s)."""
    config, params, state, fault = scene.config, scene.params, scene.state, scene.fault
    depth = np.asarray(params.depth)
    highest = np.asarray(result.state.maximum_elevation)
    x, y = config.grid.mesh()
    flooded_land = (depth < 0.0) & (depth + highest > config.minimum_depth)
    in_bay = np.abs(y) < 0.5 * COAST.bay_mouth_width
    bay_land = flooded_land & in_bay & (x < COAST.coast_x)
    return {
        "cells": config.grid.nx * config.grid.ny,
        "cell_size_m": config.grid.dx,
        "time_step_s": config.time_step,
        "steps": steps,
        "simulated_s": float(result.state.time),
        "wall_s": wall,
        "cell_updates_per_s": config.grid.nx * config.grid.ny * steps / wall,
        "max_courant": result.courant,
        "fault": {
            name: float(getattr(fault, name))
            for name in ("x", "y", "depth", "strike", "dip", "rake", "slip", "length", "width")
        },
        "initial_uplift_max_m": float(np.asarray(state.elevation)[depth > 0].max()),
        "max_run_up_in_bay_m": float(highest[bay_land].max()) if bay_land.any() else 0.0,
        "flooded_land_cells": int(flooded_land.sum()),
        "volume_change_relative": float(water_volume(config, result.state, params))
        / float(water_volume(config, state, params))
        - 1.0,
        "gauges": {
            name: {
                "max_elevation_m": float(result.records.point_elevation[:, index].max()),
                "arrival_s": arrival_time(result.times, result.records.point_elevation[:, index]),
            }
            for index, name in enumerate(GAUGE_NAMES)
        },
        "interface_max_elevation_m": float(result.records.line_elevation.max()),
        "interface_max_speed_m_s": float(np.hypot(result.records.line_velocity_x, result.records.line_velocity_y).max()),
    }
