"""A rectangle B = 2H lighter than water floating in the ISPH tank, two-way coupled, followed from its analytic draft.

:func:`float_rectangle` releases the rectangle of :func:`coupling.scenes.floating_rectangle` at its equilibrium
draft ρ_b H / ρ_w, optionally tilted, and records the body after every chunk of 0.02 s; :func:`floating_metrics`
compares the mean draft over the second half of the run with that draft.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from .fluid import CoupledConfig, CoupledState, make_coupled_step
from .scenes import floating_rectangle

WATER_DENSITY = 1000.0
CHUNK_SECONDS = 0.02


@dataclasses.dataclass(frozen=True)
class FloatingRun:
    """What :func:`float_rectangle` returns.

    ``series``: after every chunk, ``time`` (s), the body's ``position`` (m, its centre), ``angle`` (rad), ``draft``
    (m, from the centre's height) and ``fluid_force`` (N/m, the chunk's mean); ``state``: the last state reached
    (after the failing chunk, if any); ``failure``: why the run stopped early, or None."""

    series: dict[str, np.ndarray]
    state: CoupledState
    config: CoupledConfig
    density: float
    depth: float
    height: float
    equilibrium_draft: float
    steps: int
    failure: str | None


def float_rectangle(
    density: float = 500.0,
    *,
    spacing: float = 0.025,
    seconds: float = 2.0,
    tilt_deg: float = 0.0,
    depth: float = 0.4,
    height: float = 0.1,
    progress: bool = True,
) -> FloatingRun:
    """Release the rectangle of ``density`` (kg/m^3, below water's) and ``height`` (m) at its equilibrium draft in
    water ``depth`` (m) deep, tilted by ``tilt_deg``, at particle ``spacing`` (m), and run it for ``seconds`` in
    chunks of about 0.02 s. A non-finite value, a particle out of the domain or a failed body solve stops the run
    (``FloatingRun.failure``) with the series up to the last good chunk."""
    state, params, config = floating_rectangle(density, spacing=spacing, depth=depth, height=height)
    equilibrium = density / WATER_DENSITY * height
    bodies = state.bodies
    lift = equilibrium - height / 2
    bodies = eqx.tree_at(
        lambda b: (b.position, b.orientation),
        bodies,
        (bodies.position.at[0, 1].add(-lift), jnp.full_like(bodies.orientation, math.radians(tilt_deg))),
    )
    state = eqx.tree_at(lambda s: s.bodies, state, bodies)
    step = make_coupled_step(config)
    chunk = max(1, int(round(CHUNK_SECONDS / config.fluid.dt)))
    chunks = max(1, int(round(seconds / (chunk * config.fluid.dt))))
    run = jax.jit(lambda s: jax.lax.scan(lambda c, _: step(c, params), s, None, length=chunk))

    times, positions, angles, forces = [], [], [], []
    failure = None
    for _ in tqdm(range(chunks), unit="chunk", desc="floating box", disable=not progress):
        last_time = float(state.fluid.time)
        state, diagnostics = run(state)
        fluid = diagnostics.fluid
        if bool(np.any(np.asarray(fluid.nonfinite))) or bool(np.any(np.asarray(fluid.out_of_domain) > 0)):
            failure = f"a particle left the domain or became non-finite after t = {last_time:.3f} s"
        elif not bool(np.all(diagnostics.rigid.success)):
            failure = f"the body's ODE solve failed after t = {last_time:.3f} s"
        if failure:
            break
        times.append(float(state.fluid.time))
        positions.append(np.asarray(state.bodies.position[0]))
        angles.append(float(state.bodies.orientation[0]))
        forces.append(np.asarray(diagnostics.fluid_force[:, 0]).mean(axis=0))
    times, positions, angles, forces = map(np.asarray, (times, positions, angles, forces))
    series = {
        "time": times,
        "position": positions,
        "angle": angles,
        "draft": depth - (positions[:, 1] - height / 2),
        "fluid_force": forces,
    }
    return FloatingRun(series, state, config, density, depth, height, equilibrium, chunks * chunk, failure)


def floating_metrics(run: FloatingRun) -> dict:
    """The mean draft (m) over the second half of the run against the equilibrium draft ρ_b H / ρ_w, its relative
    error, the largest |angle| (°), the mean vertical force of the water over the second half against the weight
    (N/m), the steps and the active particles."""
    series = run.series
    late = series["time"] > series["time"][-1] / 2
    mean_draft = float(np.mean(series["draft"][late]))
    return {
        "mean_draft_m": mean_draft,
        "equilibrium_draft_m": run.equilibrium_draft,
        "draft_error": mean_draft / run.equilibrium_draft - 1.0,
        "max_angle_deg": float(np.degrees(np.max(np.abs(series["angle"])))),
        "mean_vertical_force_N_per_m": float(np.mean(series["fluid_force"][late, 1])),
        "weight_N_per_m": run.density * 9.81 * 0.2 * run.height,
        "steps": run.steps,
        "particles": int(np.sum(np.asarray(run.state.fluid.particles.active))),
    }
