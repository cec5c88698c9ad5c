"""Running the chain: the long-wave stage, then one or two particle stages, each checked on the host.

- :func:`long_wave_series`: a scene's long-wave stage, recorded on the first particle stage's face;
- :func:`run_stage`: any particle stage (the ISPH step, the coupled fluid–body step, either wrapped
  by the inflow buffer, :func:`coupling.interface.make_inflow_step`) in chunks of ``lax.scan``,
  recording what ``observe(state)`` returns after every step (the deck's pose, the water on a finer
  stage's face). Between chunks it updates the progress bar, calls ``callback`` (output) and checks
  the chunk's failure record (:class:`sphjax.Failure`): a neighbour-list overflow redoes the chunk
  with doubled capacities; a non-finite value, a particle out of the domain, an exhausted particle
  pool or a failed body solve stops the run with a :class:`~sphjax.simulate.SimulationError` naming
  the step (and the particle or body), carrying the last good state;
- :func:`run_particle_chain`: coarse → fine particle stages, the fine one started from the coarse
  water over its box and fed from its face;
- :func:`stage_runner`: a built stage as one pure scan of its series, with no host checks, so that
  ``jax.jvp``, ``jax.grad`` and ``jax.vmap`` reach across stages.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from sphjax import ISPHConfig, StepDiagnostics
from sphjax.failure import FailureKind, checked, no_failure
from sphjax.simulate import SimulationError, check_chunk
from swe.scenes import bay_scene

from .fluid import CoupledDiagnostics
from .interface import InflowDiagnostics, face_sampler, series_from_samples
from .stage import WaterProfile, build_stage
from .swe_stage import swe_inflow


def _parts(diagnostics):
    """(fluid StepDiagnostics, CoupledDiagnostics or None, InflowDiagnostics or None) of a step's diagnostics."""
    inflow = None
    if isinstance(diagnostics, tuple):
        diagnostics, inflow = diagnostics
        assert isinstance(inflow, InflowDiagnostics)
    if isinstance(diagnostics, CoupledDiagnostics):
        return diagnostics.fluid, diagnostics, inflow
    assert isinstance(diagnostics, StepDiagnostics)
    return diagnostics, None, inflow


def _fluid_state(state):
    return state.fluid if hasattr(state, "fluid") else state


def _flatten(diagnostics) -> dict[str, np.ndarray]:
    fluid, coupled, inflow = _parts(diagnostics)
    out = {f"fluid.{f.name}": np.asarray(getattr(fluid, f.name)) for f in dataclasses.fields(fluid)}
    if coupled is not None:
        out["fluid_force"] = np.asarray(coupled.fluid_force)
        out["fluid_moment"] = np.asarray(coupled.fluid_moment)
        rigid = coupled.rigid
        out.update({f"rigid.{f.name}": np.asarray(getattr(rigid, f.name)) for f in dataclasses.fields(rigid)})
    if inflow is not None:
        out.update({f"inflow.{f.name}": np.asarray(getattr(inflow, f.name)) for f in dataclasses.fields(inflow)})
    return out


@dataclasses.dataclass
class StageResult:
    """The stage's final state, the fluid config it ended with (capacities may have grown), every
    step's diagnostics flattened to NumPy arrays (keys ``fluid.*``, ``rigid.*``, ``inflow.*``,
    ``fluid_force``, ``fluid_moment``) and the stacked ``observe`` records (or None).
    ``ended`` says why the run stopped before its last step (a body left the domain), else None."""

    state: object
    fluid_config: ISPHConfig
    diagnostics: dict[str, np.ndarray]
    records: object
    ended: str | None = None

    @property
    def steps(self) -> int:
        return len(next(iter(self.diagnostics.values())))


def run_stage(
    make_step: Callable[[ISPHConfig], Callable],
    state,
    params,
    fluid_config: ISPHConfig,
    *,
    steps: int,
    chunk: int = 50,
    observe: Callable | None = None,
    callback: Callable | None = None,
    progress: bool = True,
    label: str = "particles",
    max_capacity_doublings: int = 3,
    ends_when_leaving: tuple[int, ...] = (),
    compiled: dict | None = None,
) -> StageResult:
    """Run ``steps`` steps of ``make_step(fluid_config)`` from ``state`` with ``params``.

    ``callback(state, records_of_chunk, diagnostics_of_chunk)`` is called after every chunk. A
    particle of ``ends_when_leaving`` (a body's slots) leaving the domain ends the run at the last
    step it was inside, with ``ended`` saying so, instead of stopping it with an error. Runs of
    the same stage that pass the same ``compiled`` dict share its compiled chunks.
    """
    if steps < 1:
        raise ValueError(f"steps: must be >= 1, got {steps}")
    if chunk < 1:
        raise ValueError(f"chunk: must be >= 1, got {chunk}")
    runners: dict = {} if compiled is None else compiled

    def runner(config, length):
        key = (config, length)
        if key not in runners:
            advance = checked(make_step(config))

            def run(s, p):
                def one(carry, number):
                    (new, failure), diagnostics = advance(carry, p, number)
                    return (new, failure), (diagnostics, None if observe is None else observe(new))

                (final, failure), stacked = jax.lax.scan(one, (s, no_failure()), jnp.arange(1, length + 1))
                return final, stacked, failure

            runners[key] = jax.jit(run)
        return runners[key]

    history: list[dict[str, np.ndarray]] = []
    records = []
    done = 0
    doublings = 0
    ended = None
    bar = tqdm(total=steps, unit="step", desc=label, disable=not progress, leave=False)
    while done < steps:
        length = min(chunk, steps - done)
        candidate, (diagnostics, record), failure = runner(fluid_config, length)(state, params)
        diagnostics = jax.tree_util.tree_map(np.asarray, diagnostics)
        fluid, coupled, inflow = _parts(diagnostics)
        start = int(_fluid_state(state).step)
        kind, first, index = (int(leaf) for leaf in (failure.kind, failure.step, failure.index))
        at = start + first
        if kind == FailureKind.NEIGHBOR_OVERFLOW:
            if doublings >= max_capacity_doublings:
                raise SimulationError(
                    f"{label}: neighbour list overflowed at step {at} after {doublings} capacity doublings "
                    f"(capacities {fluid_config.capacities})",
                    state=state,
                    step=at,
                )
            neighbors, cells = fluid_config.capacities
            fluid_config = dataclasses.replace(fluid_config, neighbor_capacity=2 * neighbors, cell_capacity=2 * cells)
            doublings += 1
            continue
        leaving = kind == FailureKind.OUT_OF_DOMAIN and index in ends_when_leaving
        if leaving and (first > 1 or history):
            ended = f"particle {index} of the body left the domain at step {at}"
            if first == 1:
                break
            length = first - 1
            diagnostics, record = jax.tree_util.tree_map(lambda x: x[:length], (diagnostics, record))
            fluid, coupled, inflow = _parts(diagnostics)
        elif kind == FailureKind.POOL_EXHAUSTED:
            raise SimulationError(
                f"{label}: the inflow found no free particle slot at step {at}; give the stage a larger capacity",
                state=state,
                step=at,
            )
        elif kind == FailureKind.BODY_SOLVE_FAILED:
            why = f"body {index} not finite" if index >= 0 else "max_substeps reached, every body finite"
            raise SimulationError(
                f"{label}: the body solve failed at step {at} ({why})",
                state=state,
                step=at,
                body=index if index >= 0 else None,
            )
        else:
            check_chunk(failure, fluid, _fluid_state(state), fluid_config, last_good=state)
        state = candidate
        history.append(_flatten(diagnostics))
        if observe is not None:
            records.append(jax.tree_util.tree_map(np.asarray, record))
        done += length
        bar.update(length)
        bar.set_postfix(t=f"{float(_fluid_state(state).time):.3f}s", ppe=int(fluid.ppe_iterations.max()))
        if callback is not None:
            callback(state, records[-1] if records else None, history[-1])
        if ended is not None:
            break
    bar.close()
    merged = {key: np.concatenate([h[key] for h in history]) for key in history[0]}
    stacked = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *records) if records else None
    return StageResult(state=state, fluid_config=fluid_config, diagnostics=merged, records=stacked, ended=ended)


def deck_observer(state):
    """What a bridge run records of the deck after every step: centre (m), angle (rad), velocity
    (m/s) and angular velocity (rad/s)."""
    bodies = state.bodies
    return {
        "position": bodies.position[0],
        "angle": bodies.orientation[0],
        "velocity": bodies.velocity[0],
        "angular_velocity": bodies.angular_velocity[0],
    }


@dataclasses.dataclass
class ChainStage:
    """One particle stage of a chain run: what was built, how it ran, and the series that fed it."""

    name: str
    stage: object
    result: StageResult
    series: object
    steps: int
    wall_time_s: float


def water_profile(particles, following, origin: float, spacing: float) -> WaterProfile:
    """The water of a coarser stage over the finer stage ``following`` (frame shifted by ``origin``
    along x): depth and velocity from the same hat window as the face samples, at half-spacing
    intervals from its face to its outflow, in the finer frame."""
    active = np.asarray(particles.is_fluid)
    x = np.asarray(particles.position)[active, 0]
    u = np.asarray(particles.velocity)[active, 0]
    half = 2.0 * spacing
    points = np.arange(following.face, following.end + 0.5 * spacing, 0.5 * spacing)
    weight = np.maximum(0.0, 1.0 - np.abs(x[None, :] - (origin + points[:, None])) / half) / half
    depth = spacing**2 * weight.sum(axis=1)
    discharge = spacing**2 * (weight * u[None, :]).sum(axis=1)
    velocity = np.where(depth > 0.25 * spacing, discharge / np.maximum(depth, 0.25 * spacing), 0.0)
    beds = np.array([following.bed_height(float(p)) for p in points])
    return WaterProfile(x=points, surface=beds + depth, velocity=velocity)


def _merge(first: StageResult, second: StageResult) -> StageResult:
    diagnostics = {key: np.concatenate([first.diagnostics[key], second.diagnostics[key]]) for key in first.diagnostics}
    records = jax.tree_util.tree_map(lambda a, b: np.concatenate([a, b]), first.records, second.records)
    return StageResult(
        state=second.state, fluid_config=second.fluid_config, diagnostics=diagnostics, records=records, ended=second.ended
    )


def run_particle_chain(
    stages,
    first_series,
    *,
    durations,
    water=(),
    deck=None,
    progress: bool = True,
    callbacks=None,
    on_build=None,
    dtype=None,
) -> list[ChainStage]:
    """Run one or two particle stages (coarse first), the first fed by ``first_series``. A finer
    stage starts (at the coarse clock's ``following.start``) from the coarse stage's water over its
    domain (:func:`water_profile`), and is fed by the water the coarse stage carries across its
    face, sampled every coarse step (:func:`~coupling.interface.face_sampler`), mapped into its
    frame (shift by its ``origin``, clock shifted by its ``start``). ``water`` (moving blocks)
    goes to the first stage, ``deck`` to the last. ``callbacks[i]`` is stage i's chunk callback;
    ``on_build(i, stage)`` is called when stage i is built, before it runs."""
    series = first_series
    profile = None
    done: list[ChainStage] = []
    for index, stage_config in enumerate(stages):
        last = index == len(stages) - 1
        stage = build_stage(
            stage_config,
            series,
            duration=durations[index],
            water=water if index == 0 else (),
            profile=profile,
            deck=deck if last else None,
            dtype=dtype,
        )
        if on_build is not None:
            on_build(index, stage)
        steps = max(1, int(round(durations[index] / stage.fluid_config.dt)))
        callback = None if callbacks is None else callbacks[index]
        began = time.perf_counter()
        if last:
            result = run_stage(
                stage.make_step,
                stage.state,
                stage.params,
                stage.fluid_config,
                steps=steps,
                observe=deck_observer if deck is not None else None,
                callback=callback,
                progress=progress,
                label=stage_config.name,
                ends_when_leaving=stage.coupled.body_slots if deck is not None else (),
            )
        else:
            following = stages[index + 1]
            origin = (following.origin or (0.0, 0.0))[0]
            sampler = face_sampler(origin + following.face, stage_config.spacing, following.bed_height(following.face))
            observe = lambda s, sampler=sampler: sampler(_fluid_state(s).particles)
            split = min(steps - 1, max(1, int(round(following.start / stage.fluid_config.dt))))
            options = dict(observe=observe, callback=callback, progress=progress, label=stage_config.name, compiled={})
            before = run_stage(stage.make_step, stage.state, stage.params, stage.fluid_config, steps=split, **options)
            profile = water_profile(_fluid_state(before.state).particles, following, origin, stage_config.spacing)
            after = run_stage(
                stage.make_step, before.state, stage.params, before.fluid_config, steps=steps - split, **options
            )
            result = _merge(before, after)
        done.append(ChainStage(stage_config.name, stage, result, series, steps, time.perf_counter() - began))
        if not last:
            surface, velocity = result.records
            times = (np.arange(steps) + 1) * stage.fluid_config.dt
            series = series_from_samples(times, surface, velocity, start=split * stage.fluid_config.dt)
    return done


def stage_runner(stage, steps: int, observe: Callable | None = None):
    """``run(series, state=None) -> (final state, stacked observe records, Failure)``: ``steps`` steps
    of a built stage fed by ``series``, as one pure ``lax.scan`` (no host checks), so that ``jax.jvp``,
    ``jax.grad`` and ``jax.vmap`` apply across stages. The :class:`sphjax.Failure` says whether and
    where the run failed (a non-finite value, a particle out of the domain, a neighbour-list overflow,
    an exhausted pool, a failed body solve); from the failing step on, the state is held at the last
    good one. Build the stage with a series of the same shape; its pool must hold the water the new
    series brings in."""
    advance = checked(stage.make_step(stage.fluid_config))

    def run(series, state=None):
        params = eqx.tree_at(lambda p: p.series, stage.params, series)

        def one(carry, number):
            (new, failure), _ = advance(carry, params, number)
            return (new, failure), None if observe is None else observe(new)

        start = (stage.state if state is None else state, no_failure())
        (final, failure), records = jax.lax.scan(one, start, jnp.arange(1, steps + 1))
        return final, records, failure

    return run


def long_wave_scene(swe_config, *, dtype=None):
    """The bay scene (``swe.scenes.bay_scene``) a scene's ``[swe]`` section describes; the
    interface line at ``interface.x`` when the section has one."""
    fault = dataclasses.asdict(swe_config.fault)
    slip = fault.pop("slip")
    fault.pop("opening", None)
    options = {} if swe_config.interface is None else {"interface_x": swe_config.interface.x}
    return bay_scene(
        swe_config.cell_size,
        slip,
        manning=swe_config.manning,
        fault=fault,
        coast=swe_config.coast,
        courant=swe_config.courant,
        dtype=dtype,
        **options,
    )


def long_wave_series(swe_config, first_stage, duration: float, *, dtype=None):
    """Run the long-wave stage of a scene (``[swe]``: the synthetic coast and its fault) and return
    (the series on the first particle stage's face over ``duration`` s from ``interface.start``,
    the long-wave scene, the wall time in s)."""
    interface = swe_config.interface
    if interface.normal != "-x" or abs(interface.y) > 1e-9:
        raise ValueError("swe.interface: the synthetic bay's interface lies across the bay axis (y = 0, normal '-x')")
    began = time.perf_counter()
    scene = long_wave_scene(swe_config, dtype=dtype)
    cadence = scene.gauges.cadence
    steps = int(math.ceil((interface.start + duration) / scene.config.time_step / cadence) + 1) * cadence
    z_bed = interface.z_bed if interface.z_bed is not None else first_stage.bed_height(first_stage.face)
    series = swe_inflow(
        scene.config, scene.params, scene.state, scene.gauges, steps, z_bed=z_bed, start=interface.start, duration=duration
    )
    return series, scene, time.perf_counter() - began
