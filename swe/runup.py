"""Solitary-wave run-up on a plane beach (Synolakis 1987): the case, the run-up law and the measured run-up.

Frame: x (m) seaward from the still-water shoreline at x = 0, the beach's toe at x = d cot β, the datum at the
still-water level; the wave travels towards −x, onto the beach. :func:`synolakis` and :func:`breaking_limit` are the run-up law and its range,
:func:`solitary_case` builds the run and :func:`measure` runs it and scores it.
"""

import dataclasses
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from swe.boundary import Boundaries
from swe.grid import Grid
from swe.leapfrog import SWEConfig, SWEParams, initial_state, stable_time_step
from swe.rollout import run, simulate

GRAVITY = 9.81
DEPTH = 1.0


def synolakis(height: float, cotangent: float) -> float:
    """Synolakis (1987) run-up (m) of a non-breaking solitary wave: R/d = 2.831 sqrt(cot beta) (H/d)^(5/4)."""
    return DEPTH * 2.831 * math.sqrt(cotangent) * (height / DEPTH) ** 1.25


def breaking_limit(cotangent: float) -> float:
    """Synolakis' (1987) largest non-breaking H/d on a beach of ``cotangent``: 0.818 (cot beta)^(-10/9)."""
    return 0.8183 * cotangent ** (-10.0 / 9.0)


def solitary_case(height: float, cotangent: float, dx: float, courant: float, minimum_depth: float = 1e-4):
    """A solitary wave of ``height`` (m) in water :data:`DEPTH` deep, approaching a 1:``cotangent`` plane beach.

    The grid of spacing ``dx`` (m) reaches 3 Synolakis run-ups inland (plus 1 m) and 2.5 wave half-lengths
    beyond the crest, which starts one half-length (where the wave falls to 5 % of H) off the beach's toe; the
    east boundary is open, friction off, ``minimum_depth`` the dry-cell threshold, and the time step
    ``courant`` times the stable bound. Returns (config, params, state, steps, toe): ``steps`` covers the wave's
    travel to the shore and back with a margin; ``toe`` is the x (m) where the beach meets the flat bed."""
    decay = math.sqrt(3.0 * height / (4.0 * DEPTH**3))
    toe = DEPTH * cotangent
    half_length = math.acosh(math.sqrt(20.0)) / decay
    centre = toe + half_length
    run_up_reach = 3.0 * synolakis(height, cotangent) * cotangent + 1.0
    x0 = -run_up_reach
    length = centre + 2.5 * half_length - x0
    grid = Grid(nx=int(round(length / dx)), dx=dx, x0=x0)
    x = grid.x_centres()
    faces = grid.x0 + np.arange(grid.nx + 1) * dx
    depth = np.minimum(x / cotangent, DEPTH)
    elevation = height / np.cosh(decay * (x - centre)) ** 2
    velocity = -math.sqrt(GRAVITY / DEPTH) * height / np.cosh(decay * (faces - centre)) ** 2
    params = SWEParams(depth=jnp.asarray(depth[None, :], jnp.float32), manning=jnp.asarray(0.0))
    fields = (jnp.asarray(elevation[None, :], jnp.float32), jnp.asarray(velocity[None, :], jnp.float32))
    probe = SWEConfig(
        grid=grid, time_step=1e-6, friction=False, minimum_depth=minimum_depth, boundaries=Boundaries(east="open")
    )
    bound = stable_time_step(probe, params, initial_state(probe, params, *fields))
    config = dataclasses.replace(probe, time_step=courant * bound)
    state = initial_state(config, params, *fields)
    duration = (centre / math.sqrt(GRAVITY * DEPTH) + 2.0 * cotangent * math.sqrt(DEPTH / GRAVITY)) * 1.6
    return config, params, state, int(duration / config.time_step), toe


def measure(height, cotangent, dx, courant, minimum_depth=1e-4) -> dict:
    """Run :func:`solitary_case` and measure its run-up: the highest elevation reached by a flooded cell
    shoreward of the toe (m), its error against :func:`synolakis`, the wall time (s, best of 3, compile
    excluded) and the largest Courant number the host driver saw at the ends of 40 chunks, with the case's
    settings, cells and steps."""
    config, params, state, steps, toe = solitary_case(height, cotangent, dx, courant, minimum_depth)
    jax.block_until_ready(simulate(config, params, state, steps))
    wall = math.inf
    for _ in range(3):
        started = time.perf_counter()
        final, _ = simulate(config, params, state, steps)
        jax.block_until_ready(final)
        wall = min(wall, time.perf_counter() - started)
    chunk = max(1, steps // 40)
    result = run(config, params, state, steps=chunk * 40, chunk_steps=chunk, progress=False)
    x = config.grid.x_centres()
    depth = np.asarray(params.depth[0])
    highest = np.asarray(final.maximum_elevation[0])
    flooded = highest > -depth + minimum_depth
    run_up = float(highest[flooded & (x < toe)].max())
    expected = synolakis(height, cotangent)
    return {
        "height_over_depth": height / DEPTH,
        "cotangent": cotangent,
        "dx_over_depth": dx / DEPTH,
        "courant": courant,
        "minimum_depth": minimum_depth,
        "cells": config.grid.nx,
        "steps": steps,
        "wall_s": wall,
        "run_up": run_up,
        "synolakis": expected,
        "relative_error": run_up / expected - 1.0,
        "max_courant_seen": result.courant,
        "finite": result.failure is None,
        "breaking_limit": breaking_limit(cotangent),
    }
