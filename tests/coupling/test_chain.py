"""The multi-scale chain: long waves → run-up particles → structure particles (→ the deck).

On each interface the volume the finer side receives must match what the coarser side lets
through: the long-wave series' discharge against the run-up stage's emitted particles, and the
run-up particles that cross the structure stage's face against the structure stage's emitted
particles. And the chain is differentiable end to end: the deck's displacement against the fault
slip, forward mode through Okada, the long-wave run, both particle stages and the body ODE,
matches central differences.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from coupling.interface import face_sampler, series_from_samples
from coupling.pipeline import run_stage, stage_runner
from coupling.scene_config import DeckConfig, ParticleStageConfig
from coupling.stage import build_stage
from coupling.swe_stage import bay_scene, fault_state, inflow_volume, swe_inflow

CELL = 1000.0
INTERFACE_X = 8000.0
START = 780.0
STILL = 16.9


pytestmark = pytest.mark.validate


def long_wave(duration, dtype=None):
    scene = bay_scene(CELL, interface_x=INTERFACE_X, dtype=dtype)
    steps = int(np.ceil((START + duration + 10.0) / scene.config.time_step))
    return scene, steps


def runup_stage(spacing, length):
    return ParticleStageConfig(
        name="runup",
        spacing=spacing,
        length=length,
        height=60.0,
        outflow=length - 2 * spacing,
        initial_water={"x": (0.0, length), "z": (0.0, STILL)},
    )


def structure_stage(spacing, origin, length, start=0.0, height=40.0):
    return ParticleStageConfig(
        name="structure",
        spacing=spacing,
        length=length,
        height=height,
        outflow=length - 2 * spacing,
        origin=(origin, 0.0),
        start=start,
        initial_water={"x": (0.0, length), "z": (0.0, STILL)},
    )


RUNUP = runup_stage(4.0, 160.0)
STRUCTURE = structure_stage(2.0, 60.0, 60.0, start=5.0)
RUNUP_TIME = 45.0
STRUCTURE_TIME = 35.0


@pytest.fixture(scope="module")
def chain():
    scene, steps = long_wave(RUNUP_TIME)
    series = swe_inflow(
        scene.config, scene.params, scene.state, scene.gauges, steps, z_bed=0.0, start=START, duration=RUNUP_TIME
    )
    runup = build_stage(RUNUP, series, duration=RUNUP_TIME)
    x_face = STRUCTURE.origin[0] + STRUCTURE.face
    sampler = face_sampler(x_face, RUNUP.spacing, 0.0)

    def observe(state):
        surface, velocity = sampler(state.particles)
        downstream = jnp.sum(state.particles.is_fluid & (state.particles.position[:, 0] >= x_face))
        return surface, velocity, downstream

    runup_steps = int(round(RUNUP_TIME / runup.fluid_config.dt))
    coarse = run_stage(
        runup.make_step, runup.state, runup.params, runup.fluid_config, steps=runup_steps, observe=observe, progress=False
    )
    surface, velocity, downstream = coarse.records
    times = (np.arange(runup_steps) + 1) * runup.fluid_config.dt
    fine_series = series_from_samples(times, surface, velocity, start=STRUCTURE.start)
    structure = build_stage(STRUCTURE, fine_series, duration=STRUCTURE_TIME)
    structure_steps = int(round(STRUCTURE_TIME / structure.fluid_config.dt))
    fine = run_stage(
        structure.make_step,
        structure.state,
        structure.params,
        structure.fluid_config,
        steps=structure_steps,
        progress=False,
    )
    return dict(
        series=series,
        runup=runup,
        coarse=coarse,
        downstream=np.concatenate([[int(np.sum(np.asarray(runup.state.particles.is_fluid) & (np.asarray(runup.state.particles.position[:, 0]) >= x_face)))], downstream]),
        times=np.concatenate([[0.0], times]),
        structure=structure,
        fine=fine,
    )


def test_long_wave_discharge_reaches_the_runup_stage(chain):
    series, coarse = chain["series"], chain["coarse"]
    sent = float(inflow_volume(series, 0.0)[0])
    received = (coarse.diagnostics["inflow.emitted"].sum() - coarse.diagnostics["inflow.absorbed"].sum()) * RUNUP.spacing**2
    assert sent > 500.0
    assert received == pytest.approx(sent, rel=0.02)


def test_runup_water_crossing_the_face_reaches_the_structure_stage(chain):
    times, downstream = chain["times"], chain["downstream"]
    coarse, fine = chain["coarse"], chain["fine"]
    first = int(np.searchsorted(times, STRUCTURE.start))
    last = int(np.searchsorted(times, STRUCTURE.start + STRUCTURE_TIME))
    outflow = coarse.diagnostics["inflow.outflow"]
    crossed = (downstream[last] - downstream[first] + outflow[first:last].sum()) * RUNUP.spacing**2
    received = (fine.diagnostics["inflow.emitted"].sum() - fine.diagnostics["inflow.absorbed"].sum()) * STRUCTURE.spacing**2
    assert crossed > 300.0
    assert received == pytest.approx(crossed, rel=0.02)


SMALL_DECK = {
    "span_length": 10.0,
    "deck_width": 3.0,
    "slab_thickness": 0.25,
    "girder_count": 2,
    "girder_spacing": 1.5,
    "girder_depth": 0.5,
    "web_thickness": 0.25,
    "flange_width": 0.5,
    "flange_depth": 0.25,
    "curb_width": 0.0,
    "curb_height": 0.0,
    "deck_bottom_height": 3.0,
    "bearing_height": 0.25,
    "pier_column_width": 1.0,
    "pier_cap_width": 2.5,
    "pier_cap_depth": 0.5,
    "pier_thickness": 1.0,
    "shear_key_height": 0.0,
}


def test_deck_displacement_is_differentiable_in_the_fault_slip():
    """d(deck x displacement)/d(slip) through every stage in float64 against central differences.

    The step h = 1e-3 m of slip: at h = 1e-5 the two displacements (0.246 m) differ by 2e-8 m, at the deck solve's
    relative tolerance (1e-8), and the difference quotient scatters by 1-2 % with perturbations of the inputs at
    1e-8; at h = 1e-2 a discrete event (a particle emitted or not) falls between the two runs. Measured tangent
    9.2964e-4 against 9.2979e-4 (h = 1e-3, 1.6e-4 apart) and 9.2920e-4 (h = 1e-4)."""
    runup_time, structure_time = 1.0, 0.3
    with jax.enable_x64(True):
        scene, steps = long_wave(runup_time + 40.0, dtype=jnp.float64)

        def series_of(slip):
            state = fault_state(scene.config, scene.params, eqx.tree_at(lambda f: f.slip, scene.fault, slip))
            return swe_inflow(
                scene.config, scene.params, state, scene.gauges, steps, z_bed=0.0, start=START + 40.0, duration=runup_time
            )

        nominal = series_of(jnp.asarray(40.0))
        runup_config = dataclasses.replace(runup_stage(2.0, 40.0), ppe_rtol=1e-10)
        runup = build_stage(runup_config, nominal, duration=runup_time, dtype=jnp.float64)
        fine_config = dataclasses.replace(structure_stage(0.5, 24.0, 14.0, height=30.0), ppe_rtol=1e-10)
        sampler = face_sampler(fine_config.origin[0], runup_config.spacing, 0.0)
        runup_steps = int(round(runup_time / runup.fluid_config.dt))
        times = (jnp.arange(runup_steps) + 1) * runup.fluid_config.dt
        run_runup = stage_runner(runup, runup_steps, observe=lambda s: sampler(s.particles))
        _, (surface, velocity), _ = jax.jit(run_runup)(nominal)
        deck = DeckConfig(x=7.0, damping=0.05, relative_tolerance=1e-8, absolute_tolerance=1e-10, differentiation="forward", geometry=SMALL_DECK)
        structure = build_stage(
            fine_config, series_from_samples(times, surface, velocity), duration=structure_time, deck=deck, dtype=jnp.float64
        )
        structure_steps = int(round(structure_time / structure.fluid_config.dt))
        run_structure = stage_runner(structure, structure_steps)
        start = structure.state.bodies.position[0, 0]

        def displacement(slip):
            _, (s, u), _ = run_runup(series_of(slip))
            final, _, _ = run_structure(series_from_samples(times, s, u))
            return final.bodies.position[0, 0] - start

        slip = jnp.asarray(40.0)
        value, tangent = jax.jit(lambda s: jax.jvp(displacement, (s,), (jnp.ones_like(s),)))(slip)
        f = jax.jit(displacement)
        h = 1e-3
        central = (float(f(slip + h)) - float(f(slip - h))) / (2 * h)
        assert abs(float(value)) > 1e-6 and abs(central) > 1e-9
        assert float(tangent) == pytest.approx(central, rel=1e-3)
