"""The inflow velocity at which the seed's deck is lost: seed runs, their bisection, and the cost of a vmap sweep.

:func:`deck_run` is one run of the seed scene (:func:`coupling.bridge_scenes.seed_scene`, 2D slice) at a
velocity; :func:`bisect` narrows a bracket of velocities between a kept and a lost deck, with "lost" one
of :data:`CRITERIA` (:func:`coupling.deck.washed_away` at the end of the run, or
:func:`coupling.deck.dislodged` at some time in it); :func:`vmap_probe` times one ``jax.vmap`` over
velocities against a single run.
"""

from __future__ import annotations

import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .bridge_scenes import seed_scene
from .deck import dislodged
from .interface import constant_inflow
from .pipeline import deck_observer, stage_runner
from .run import run
from .stage import WaterBody, build_stage

CRITERIA = ("washed_away", "dislodged")


def deck_run(velocity: float, *, spacing: float, duration: float, surface: float, out: Path) -> dict:
    """One seed run at ``velocity`` (m/s), ``surface`` m of water, ``spacing`` m, ``duration`` s, its
    outputs in ``out / "v_<velocity>"``; the figures of the deck that the search needs."""
    scene = seed_scene(spacing, velocity, surface=surface, duration=duration)
    outcome = run(scene, out / f"v_{velocity:.4f}", progress=False, mode="seed")
    result, series = outcome.summary, outcome.series
    displacement = series["displacement"]
    return {
        "velocity_m_s": float(velocity),
        "washed_away": bool(result["washed_away"]),
        "dislodged": dislodged(outcome.chain[-1].stage.span, displacement, series["rotation_deg"]),
        "final_displacement_m": result["final_displacement_m"],
        "max_horizontal_displacement_m": float(np.max(np.abs(displacement[:, 0]))),
        "max_vertical_displacement_m": float(np.max(displacement[:, 1])),
        "max_rotation_deg": result["max_rotation_deg"],
        "final_rotation_deg": result["final_rotation_deg"],
        "max_horizontal_force_N": result["max_horizontal_force_N"],
        "max_horizontal_force_smoothed_N": result["max_horizontal_force_smoothed_N"],
        "max_vertical_force_smoothed_N": result["max_vertical_force_smoothed_N"],
        "water_reached_deck": bool(result["max_horizontal_force_N"] > 0.0 or result["max_vertical_force_N"] > 0.0),
        "steps": result["steps"],
        "particles": result["particles"],
        "wall_time_s": result["wall_time_s"],
    }


def bisect(low: float, high: float, tolerance: float, trial, *, criterion: str = "washed_away", report=print) -> dict:
    """Bisect the velocity between ``low`` (kept) and ``high`` (lost) until ``high - low <= tolerance``.

    ``trial(velocity) -> dict`` with the boolean key ``criterion`` (True: lost). Both ends are tried first; a ValueError
    says which one does not behave as claimed. Returns the runs in order, the bracket after each
    run and the threshold (the final bracket's midpoint)."""
    if not (tolerance > 0 and high > low):
        raise ValueError(f"need low < high and tolerance > 0, got low {low}, high {high}, tolerance {tolerance}")
    runs = []

    def tried(velocity, role):
        outcome = trial(velocity)
        runs.append(outcome)
        report(
            f"[{len(runs):2d}] {role:6s} v = {velocity:7.4f} m/s: "
            f"{'LOST' if outcome[criterion] else 'kept'} "
            f"(final dx {outcome['final_displacement_m'][0]:6.2f} m, max rotation {outcome['max_rotation_deg']:5.1f}°, "
            f"{outcome['wall_time_s']:.0f} s)"
        )
        return outcome

    brackets = []
    if tried(low, "low")[criterion]:
        raise ValueError(f"--low: the deck is already lost at {low} m/s; give a lower velocity")
    if not tried(high, "high")[criterion]:
        raise ValueError(f"--high: the deck is kept at {high} m/s; give a higher velocity or a longer --duration")
    brackets.append([low, high])
    while high - low > tolerance:
        middle = 0.5 * (low + high)
        outcome = tried(middle, "bisect")
        if outcome[criterion]:
            high = middle
        else:
            low = middle
        brackets.append([low, high])
        report(f"      bracket [{low:.4f}, {high:.4f}] m/s")
    return {"runs": runs, "brackets": brackets, "threshold_m_s": 0.5 * (low + high), "bracket_m_s": [low, high]}


def vmap_probe(velocities, *, spacing: float, duration: float, surface: float, steps: int, report=print) -> dict:
    """Cost of a vmap sweep against single runs: ``steps`` steps of the seed stage, built once for
    the fastest of ``velocities`` (its time step and particle pool, as a batch needs), run for one
    velocity and for all of them in one ``jax.vmap`` of :func:`coupling.pipeline.stage_runner`.
    Returns compile-free wall times (s) of both and the cost per member relative to one run."""
    fastest = float(max(velocities))
    scene = seed_scene(spacing, fastest, surface=surface, duration=duration)
    water = (WaterBody(x=(0.0, scene.inflow.front), z=(0.0, surface), speed=fastest),)
    stage = build_stage(
        scene.particles[0], constant_inflow(surface, fastest, duration), duration=duration, water=water, deck=scene.deck
    )
    runner = stage_runner(stage, steps, observe=deck_observer)
    particles = stage.state.fluid.particles
    reservoir = np.asarray(particles.is_fluid & particles.active)

    def member(velocity):
        series = constant_inflow(surface, velocity, duration)
        moving = particles.velocity.at[:, 0].set(jnp.where(reservoir, velocity, particles.velocity[:, 0]))
        state = eqx.tree_at(lambda s: s.fluid.particles.velocity, stage.state, moving)
        records = runner(series, state)[1]
        return records["position"][-1]

    def timed(function, argument):
        jax.block_until_ready(function(argument))  # compile
        began = time.perf_counter()
        jax.block_until_ready(function(argument))
        return time.perf_counter() - began

    batch = jnp.asarray(velocities, dtype=particles.velocity.dtype)
    single = timed(jax.jit(member), batch[0])
    swept = timed(jax.jit(jax.vmap(member)), batch)
    result = {
        "velocities_m_s": [float(v) for v in velocities],
        "steps": steps,
        "dt_s": stage.fluid_config.dt,
        "capacity": int(particles.active.shape[0]),
        "single_s": single,
        "vmap_s": swept,
        "vmap_per_member_over_single": swept / (len(velocities) * single),
    }
    report(
        f"vmap probe: {steps} steps, one run {single:.1f} s, {len(velocities)} in one vmap {swept:.1f} s "
        f"({result['vmap_per_member_over_single']:.2f} of a single run per member)"
    )
    return result
