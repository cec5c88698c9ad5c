"""Long-wave side of the SWE → particle hand-over: the interface record of a shallow-water run as an InflowSeries.

Frames. The long-wave grid has x east, y north and the datum at the still-water level; the interface is the
straight gauge line ``gauges.line_start → gauges.line_end`` and the particle domain lies to its left (for the
bay scene's line, drawn from the south shore to the north shore, that is west: inland, up the bay). The particle
frame (``coupling.interface``) has water entering towards +x and z up. The map between them is a rotation about
the vertical that takes the line's left normal ``n`` to +x and ``(-n_y, n_x)`` to +y, and a vertical shift:

- ``velocity = u · n``: the depth-averaged velocity component normal to the line, positive landward. The bay
  scene's tsunami travels west (``u < 0``), so there ``velocity = -u`` and the incoming wave has velocity > 0;
- ``transverse``: the point's coordinate along the particle y axis, ``(p - c) · (-n_y, n_x)`` with ``c`` the
  line's centre (for the bay scene ``-(y - y_c)``), in increasing order;
- ``surface = z_bed + max(h + η, 0)``: the water depth over the particle stage's bed at the face, ``h`` the
  still-water depth and ``η`` the elevation at the point, so the water column keeps its depth, not its level;
- ``time = t - start``: the particle clock's 0 is ``start`` seconds after the long-wave state passed in (the
  earthquake for a scene's initial state); the series covers ``[0, duration]`` exactly, its ends linearly
  interpolated between the long-wave samples.

What is recorded at the face, by ``point``: ``"centre"`` the line's middle point (on the bay axis: a 2D slice
through the deepest water); ``"mean"`` the transverse average over the line (trapezoid; the mean total depth
and the mean discharge per metre, so that the slice carries the cross-section's discharge per metre of width);
an integer ``k`` the line's ``k``-th point; ``"line"`` every point (a 3D face).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from coupling.interface import InflowSeries
from swe import Gauges, Grid, SWEConfig, SWEParams, SWEState, interpolate, loop_params, make_step, sample, simulate
from swe.scenes import UTATSU_FAULT, BayScene, bay_scene, fault_state

__all__ = [
    "UTATSU_FAULT",
    "BayScene",
    "Face",
    "bay_scene",
    "face_geometry",
    "fault_state",
    "inflow_volume",
    "swe_inflow",
    "swe_inflow_volume",
]

POINT_MODES = ("centre", "mean", "line")


class Face(NamedTuple):
    """Where a series is recorded (numpy, static): ``line`` (m, ``(L, 2)``) the gauge line's points;
    ``normal`` the unit landward normal ``n`` (east, north); ``selected`` the indices of the line points
    recorded (None for ``"mean"``); ``weights`` (``(L,)``) the trapezoid weights of the transverse mean;
    ``transverse`` (m, ``(m,)``) the recorded points' particle-frame y."""

    line: np.ndarray
    normal: np.ndarray
    selected: np.ndarray | None
    weights: np.ndarray
    transverse: np.ndarray


def face_geometry(gauges: Gauges, point: str | int = "centre") -> Face:
    """The recorded points and the frame of the interface line of ``gauges`` (see the module doc).

    Raises:
        ValueError: no line, a degenerate line, an even ``line_points`` for ``"centre"``, an unknown ``point``.
    """
    if not gauges.line_points:
        raise ValueError("Gauges.line_points must be >= 2: the hand-over is recorded on the interface line")
    line = gauges.line_positions()
    tangent = np.asarray(gauges.line_end) - np.asarray(gauges.line_start)
    length = float(np.hypot(*tangent))
    if length == 0.0:
        raise ValueError("Gauges.line_start and line_end coincide: the interface line needs a direction")
    tangent = tangent / length
    normal = np.array([-tangent[1], tangent[0]])
    axis = np.array([-normal[1], normal[0]])
    transverse = (line - line.mean(axis=0)) @ axis
    weights = np.ones(len(line))
    weights[[0, -1]] = 0.5
    weights = weights / weights.sum()
    if point == "centre":
        if len(line) % 2 == 0:
            raise ValueError(f"point='centre' needs an odd Gauges.line_points, got {len(line)}")
        selected = np.array([len(line) // 2])
    elif point == "mean":
        return Face(line, normal, None, weights, np.zeros(1))
    elif point == "line":
        selected = np.argsort(transverse, kind="stable")
    elif isinstance(point, (int, np.integer)) and not isinstance(point, bool) and 0 <= point < len(line):
        selected = np.array([int(point)])
    else:
        raise ValueError(f"point must be one of {POINT_MODES} or a line index in [0, {len(line)}), got {point!r}")
    return Face(line, normal, selected, weights, transverse[selected])


def _window(config: SWEConfig, gauges: Gauges, steps: int, start: float, duration: float):
    """Static time window: sample indices ``lo..hi`` of the record (sample k at k τ, k = 0 the initial state),
    the end weights and the series' times (s, from ``start``)."""
    interval = gauges.cadence * config.time_step
    samples = steps // gauges.cadence
    end = start + duration
    if not (math.isfinite(start) and start >= 0.0):
        raise ValueError(f"start must be a finite time >= 0 s, got {start!r}")
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f"duration must be a finite time > 0 s, got {duration!r}")
    if end > samples * interval * (1.0 + 1e-9):
        raise ValueError(
            f"start + duration = {end:.6g} s lies beyond the run's {samples * interval:.6g} s "
            f"({steps} steps of {config.time_step:.6g} s); run more steps"
        )
    low = min(int(math.floor(start / interval + 1e-9)), samples - 1)
    high = max(min(int(math.ceil(end / interval - 1e-9)), samples), low + 1)
    weight_low = min(max((start - low * interval) / interval, 0.0), 1.0)
    weight_high = min(max((end - (high - 1) * interval) / interval, 0.0), 1.0)
    times = np.concatenate([[0.0], np.arange(low + 1, high) * interval - start, [duration]])
    return low, high, weight_low, weight_high, times


def _cut(values, low: int, high: int, weight_low: float, weight_high: float):
    """Rows ``low..high`` of ``values`` (time first), the first and last interpolated to the window's ends."""
    first = values[low] * (1.0 - weight_low) + values[low + 1] * weight_low
    last = values[high - 1] * (1.0 - weight_high) + values[high] * weight_high
    return jnp.concatenate([first[None], values[low + 1 : high], last[None]], axis=0)


def _reduce(face: Face, depth, discharge, velocity):
    """Total depth (m) and normal velocity (m/s) at the recorded points from the line's values (last axis)."""
    if face.selected is not None:
        return depth[..., face.selected], velocity[..., face.selected]
    weights = jnp.asarray(face.weights, depth.dtype)[None, :]
    mean_depth = (depth * weights).sum(axis=-1, keepdims=True)
    mean_discharge = (discharge * weights).sum(axis=-1, keepdims=True)
    wet = mean_depth > 0
    return mean_depth, jnp.where(wet, mean_discharge / jnp.where(wet, mean_depth, 1.0), 0.0)


def swe_inflow(
    config: SWEConfig,
    params: SWEParams,
    state: SWEState,
    gauges: Gauges,
    steps: int,
    *,
    z_bed: Float[Array, "*m"] | float,
    start: float,
    duration: float,
    point: str | int = "centre",
) -> InflowSeries:
    """Run the long-wave stage ``steps`` steps from ``state`` and return its interface record, in the particle
    frame, as an :class:`~coupling.interface.InflowSeries` (frame, sign and window in the module doc).

    Pure: ``jax.jvp``, ``jax.grad`` and ``jax.vmap`` apply through ``params``, ``state`` (e.g. :func:`fault_state`
    of a fault) and ``z_bed``, and it can be jitted with ``config``, ``gauges``, ``steps``, ``start``,
    ``duration`` and ``point`` static. Called as it is, the run is the jitted :func:`swe.simulate` (compiled once
    per config, gauges and steps, whatever the window) and the window is cut outside it. The record is that
    gauge line (one sample every ``gauges.cadence`` steps) with the initial state's sample prepended; a sample
    at ``t`` holds ``η(t)`` and the velocity of the half step before.

    Args:
        config, params, state: the long-wave run (e.g. a :func:`bay_scene`'s).
        gauges: their interface line defines the face; cadence sets the series' spacing in time.
        steps: steps to run (a multiple of ``gauges.cadence``), covering ``start + duration``.
        z_bed: bed height (m) of the particle frame at the face: a scalar or one per recorded point.
        start: long-wave time (s, after ``state``) that becomes the particle clock's 0.
        duration: length (s) of the series.
        point: ``"centre"``, ``"mean"``, a line index (2D slice: one point) or ``"line"`` (3D: every point).

    Returns:
        ``time`` (s, ``[0, duration]``), ``surface`` (m) and ``velocity`` (m/s, landward positive) of shape
        ``(times, m)``, ``transverse`` (m, ``(m,)``).
    """
    face = face_geometry(gauges, point)
    low, high, weight_low, weight_high, times = _window(config, gauges, steps, start, duration)
    _, records = simulate(config, params, state, steps, gauges)
    initial = sample(config, gauges, state, params)

    def series(name):
        return jnp.concatenate([getattr(initial, name)[None], getattr(records, name)], axis=0)

    still = interpolate(config.grid, params.depth, face.line)
    depth = jnp.maximum(still[None, :] + series("line_elevation"), 0.0)
    normal_x, normal_y = (float(c) for c in face.normal)
    velocity = normal_x * series("line_velocity_x") + normal_y * series("line_velocity_y")
    depth, discharge, velocity = (
        _cut(values, low, high, weight_low, weight_high) for values in (depth, depth * velocity, velocity)
    )
    depth, velocity = _reduce(face, depth, discharge, velocity)
    z_bed = jnp.asarray(z_bed, depth.dtype)
    z_bed = z_bed.reshape((1, -1)) if z_bed.ndim else z_bed
    return InflowSeries(
        time=jnp.asarray(times, depth.dtype),
        surface=z_bed + depth,
        velocity=velocity,
        transverse=jnp.asarray(face.transverse, depth.dtype),
    )


def inflow_volume(series: InflowSeries, z_bed: Float[Array, "*m"] | float) -> Float[Array, " m"]:
    """Volume per metre of face width (m²) that enters through the face over the series at each point:
    ``∫ (surface - z_bed) · velocity dt`` by the trapezoid rule (negative where water leaves)."""
    z_bed = jnp.asarray(z_bed, series.surface.dtype)
    z_bed = z_bed.reshape((1, -1)) if z_bed.ndim else z_bed
    discharge = (series.surface - z_bed) * series.velocity
    spacing = jnp.diff(series.time)[:, None]
    return (0.5 * (discharge[1:] + discharge[:-1]) * spacing).sum(axis=0)


def _face_grids(grid: Grid) -> tuple[Grid, Grid | None]:
    """Grids whose cell centres are the x-faces and the y-faces of ``grid`` (None for a transect's y-faces)."""
    x_faces = Grid(nx=grid.nx + 1, ny=grid.ny, dx=grid.dx, dy=grid.dy, x0=grid.x0 - 0.5 * grid.dx, y0=grid.y0)
    if grid.is_transect:
        return x_faces, None
    y_faces = Grid(nx=grid.nx, ny=grid.ny + 1, dx=grid.dx, dy=grid.dy, x0=grid.x0, y0=grid.y0 - 0.5 * grid.dy)
    return x_faces, y_faces


@functools.partial(jax.jit, static_argnames=("config", "gauges", "steps"))
def _line_volume(config: SWEConfig, params: SWEParams, state: SWEState, gauges: Gauges, steps: int, overlap):
    """Σ over the steps of ``overlap[n]`` (s) times the landward discharge (m²/s) of step ``n`` at the line points."""
    line = gauges.line_positions()
    normal_x, normal_y = (float(c) for c in face_geometry(gauges, "line").normal)
    x_faces, y_faces = _face_grids(config.grid)
    step = make_step(config)
    params = loop_params(config, params)

    def advance(carry, weight):
        current, volume = carry
        current = step(current, params)
        discharge = normal_x * interpolate(x_faces, current.flux_x, line)
        if y_faces is not None:
            discharge = discharge + normal_y * interpolate(y_faces, current.flux_y, line)
        return (current, volume + weight * discharge), None

    volume = jnp.zeros(len(line), state.elevation.dtype)
    (_, volume), _ = jax.lax.scan(advance, (state, volume), overlap.astype(volume.dtype))
    return volume


def swe_inflow_volume(
    config: SWEConfig,
    params: SWEParams,
    state: SWEState,
    gauges: Gauges,
    steps: int,
    *,
    start: float,
    duration: float,
    point: str | int = "centre",
) -> Float[Array, " m"]:
    """Volume per metre of face width (m²) through the interface in ``[start, start + duration]`` (s after
    ``state``), counted on the long-wave side from the staggered-grid fluxes: at every step the fluxes
    ``M, N`` (m²/s) that carried the elevation update are interpolated (bilinear on the face grids) to the line
    points, projected on the landward normal and summed over the part of the step inside the window.

    The arguments are :func:`swe_inflow`'s (without ``z_bed``), and so is the point order: compare with
    ``inflow_volume(swe_inflow(...), z_bed)``. The run is repeated (a jitted scan over the steps, compiled once
    per config, gauges and steps; pure and differentiable like :func:`swe_inflow`).
    """
    face = face_geometry(gauges, point)
    _window(config, gauges, steps, start, duration)
    dt, end = config.time_step, start + duration
    begins = np.arange(steps) * dt
    overlap = np.clip(np.minimum(begins + dt, end) - np.maximum(begins, start), 0.0, None)
    volume = _line_volume(config, params, state, gauges, steps, jnp.asarray(overlap, state.elevation.dtype))
    if face.selected is not None:
        return volume[face.selected]
    return (volume * jnp.asarray(face.weights, volume.dtype)).sum(keepdims=True)
