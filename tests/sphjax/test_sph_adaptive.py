"""The adaptive time step (``ISPHConfig.adaptive_dt``): its size against the CFL condition, outputs
landing on their times, the still tank and the dam-break front run with it."""

import dataclasses
import functools
import math

import jax.numpy as jnp
import numpy as np
import pytest

from sphjax import ISPHConfig, default_params, initial_state, lattice_block, make_particles, simulate
from sphjax.martin_moyce import front_rms, surge_front
from sphjax.scenes import dam_break, dimensionless_time, hydrostatic_tank
from sphjax.timestep import adaptive_step

SPACING = 0.05
SPEED = 2.0
CFL = 0.25
INTERVAL = 0.01


@functools.lru_cache(maxsize=None)
def translating_block():
    """A free block of water moving at SPEED along x without gravity, viscosity or density relaxation:
    every particle keeps its velocity, so each step's size follows from one speed."""
    fluid = lattice_block([0.0, 0.0], [0.5, 0.5], SPACING)
    particles = make_particles(fluid, fluid_velocity=[SPEED, 0.0])
    config = ISPHConfig(
        dim=2,
        spacing=SPACING,
        domain_lo=(-0.5, -0.5),
        domain_hi=(1.5, 1.0),
        dt=1.0,
        velocity_scale=SPEED,
        cfl_limit=CFL,
        adaptive_dt=True,
    )
    params = default_params(2, gravity=0.0, viscosity=0.0, relaxation=0.0)
    times = []
    state, _, diagnostics = simulate(
        initial_state(particles),
        params,
        config,
        until=0.05,
        interval=INTERVAL,
        chunk=4,
        callback=lambda s, _: times.append(float(s.time)),
        progress=False,
    )
    return config, state, diagnostics, np.asarray(times), np.asarray(fluid)


def test_adaptive_step_is_the_cfl_step_divided_evenly_into_each_output_interval():
    config, _, diagnostics, _, _ = translating_block()
    cfl_step = CFL * config.smoothing_length / SPEED
    pieces = math.ceil(INTERVAL / cfl_step)
    np.testing.assert_allclose(diagnostics["dt"], INTERVAL / pieces, rtol=1e-4)
    assert len(diagnostics["dt"]) == 5 * pieces


def test_adaptive_outputs_land_on_their_times_and_the_block_moves_at_its_speed():
    _, state, _, times, start = translating_block()
    np.testing.assert_allclose(times, INTERVAL * np.arange(1, 6), atol=1e-6)
    position = np.asarray(state.particles.position)
    np.testing.assert_allclose(position, start + [SPEED * 0.05, 0.0], atol=1e-5)


def test_a_run_by_steps_after_a_run_to_a_time_is_not_held_at_that_time():
    config, state, _, _, _ = translating_block()
    params = default_params(2, gravity=0.0, viscosity=0.0, relaxation=0.0)
    later, _, diagnostics = simulate(state, params, config, steps=2, progress=False)
    cfl_step = CFL * config.smoothing_length / SPEED
    np.testing.assert_allclose(diagnostics["dt"], cfl_step, rtol=1e-4)
    np.testing.assert_allclose(float(later.time), 0.05 + 2 * cfl_step, rtol=1e-5)


def test_adaptive_step_takes_the_smallest_bound():
    config = translating_block()[0]
    params = default_params(2, gravity=9.81, viscosity=1e-6)
    h = config.smoothing_length
    slow = adaptive_step(config, params, jnp.asarray(0.0), 0.0, jnp.inf)
    np.testing.assert_allclose(float(slow), 0.1 * math.sqrt(h / 9.81), rtol=1e-6)
    fast = adaptive_step(config, params, jnp.asarray(50.0), 0.0, jnp.inf)
    np.testing.assert_allclose(float(fast), CFL * h / (50.0 + 9.81 * float(slow)), rtol=1e-6)
    near = adaptive_step(config, params, jnp.asarray(0.0), 0.0, 0.25 * float(slow))
    np.testing.assert_allclose(float(near), 0.25 * float(slow), rtol=1e-6)


@functools.lru_cache(maxsize=None)
def still_tank():
    scene = hydrostatic_tank(spacing=0.025, depth=0.5, width=0.5)
    config = dataclasses.replace(scene.config, adaptive_dt=True, dt=1.0)
    energy = []

    def record(state, _):
        fluid = np.asarray(state.particles.is_fluid)
        v = np.asarray(state.particles.velocity)[fluid]
        energy.append(0.5 * 1000.0 * scene.config.spacing**2 * float(np.sum(v**2)))

    state, _, diagnostics = simulate(
        scene.state, scene.params, config, until=5.0, interval=0.25, callback=record, progress=False
    )
    return scene, state, diagnostics, np.asarray(energy)


def test_adaptive_still_tank_stays_hydrostatic_at_rest():
    scene, state, diagnostics, energy = still_tank()
    h = scene.config.smoothing_length
    # at rest the step is the gravity bound (about twice the fixed CFL step of the tank's config),
    # divided evenly into each output interval
    bound = 0.1 * math.sqrt(h / 9.81)
    np.testing.assert_allclose(diagnostics["dt"], 0.25 / math.ceil(0.25 / bound), rtol=1e-3)
    assert diagnostics["ppe_converged"].all()
    particles = state.particles
    fluid = np.asarray(particles.is_fluid)
    y = np.asarray(particles.position)[fluid, 1]
    pressure = np.asarray(particles.pressure)[fluid]
    deep = y < 0.4
    error = np.mean(np.abs(pressure[deep] - 1000.0 * 9.81 * (0.5 - y[deep]))) / (1000.0 * 9.81 * 0.5)
    assert error < 0.03
    one_centimetre_drop = 1000.0 * 9.81 * 0.01 * 0.5 * 0.5
    assert energy.max() < 0.1 * one_centimetre_drop
    assert energy[-4:].max() < 2.0 * energy[:4].max()


@pytest.mark.validate
@pytest.mark.parametrize("preconditioner", ["jacobi", "multilevel"])
def test_adaptive_dam_break_front_against_martin_moyce(preconditioner):
    """At CFL 0.4 the 2D dam break takes 294 steps (658 at the fixed CFL 0.2) and its front stays
    within the peer SPlisHSPlasH's (0.118 unshifted, 0.037 shifted; docs/benchmarks.md), with either
    preconditioner of the pressure solve."""
    scene = dam_break(resolution=40)
    config = dataclasses.replace(
        scene.config, adaptive_dt=True, cfl_limit=0.4, dt=0.015, ppe_preconditioner=preconditioner
    )
    a = scene.description["column"]
    history = [(0.0, 1.0)]

    def record(state, _):
        x, y = np.asarray(state.particles.position).T
        front = surge_front(x, y, np.asarray(state.particles.is_fluid), scene.description["spacing"], a=a)
        history.append((float(dimensionless_time(float(state.time), a)), front))

    _, _, diagnostics = simulate(
        scene.state, scene.params, config, until=0.685, interval=0.015, callback=record, progress=False
    )
    assert diagnostics["ppe_converged"].all()
    assert len(diagnostics["dt"]) < 350
    T, Z = np.asarray(history).T
    assert front_rms(T, Z, shift=0.175) < 0.045
    assert front_rms(T, Z) < 0.12
