"""The inflow buffer: a supercritical stream of prescribed depth and velocity entering a dry channel.

Downstream of the face the water must take the depth and velocity it is fed with; the volume the
particle side receives must equal the discharge of the series, ∫ (surface − bed) u dt; the outflow
must return particles to the pool; and the stage must be differentiable in the inflow velocity.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from coupling.interface import (
    InflowConfig,
    InflowParams,
    InflowSeries,
    constant_inflow,
    inflow_lattice,
    make_inflow_step,
)
from sphjax import ISPHConfig, default_params, initial_state, lattice_block, make_particles, make_step, rollout

SPACING = 0.01
DEPTH = 0.06
SPEED = 1.5
LENGTH = 0.45
TOP = 0.12
CHUNK = 100


def channel(pool: int, dtype=None):
    bed = lattice_block([-0.1, -3 * SPACING], [LENGTH + 0.1, 0.0], SPACING)
    buffer = inflow_lattice(SPACING, 0.0, 0.0, TOP)
    particles = make_particles(
        np.zeros((0, 2)), bed, inflow_position=buffer, capacity=len(bed) + len(buffer) + pool, dtype=dtype
    )
    inflow = InflowConfig(
        spacing=SPACING, face=0.0, outflow=LENGTH, bed=0.0, top=TOP, first_slot=len(bed), count=len(buffer)
    )
    scale = 2.2 * SPEED + 2 * np.sqrt(9.81 * TOP)
    config = ISPHConfig(
        dim=2,
        spacing=SPACING,
        domain_lo=(-0.2, -0.1),
        domain_hi=(LENGTH + 0.2, 0.4),
        dt=0.2 * 1.3 * SPACING / scale,
        velocity_scale=scale,
    )
    return initial_state(particles), inflow, config


@pytest.fixture(scope="module")
def stream():
    """A steady stream for 4 chunks, then the surface and speed ramp up over 2 more chunks."""
    state, inflow, config = channel(pool=1200)
    steady = 4 * CHUNK * config.dt
    ramp_end = 6 * CHUNK * config.dt
    series = InflowSeries(
        time=jnp.asarray([0.0, steady, ramp_end]),
        surface=jnp.asarray([[DEPTH], [DEPTH], [1.25 * DEPTH]]),
        velocity=jnp.asarray([[SPEED], [SPEED], [1.2 * SPEED]]),
        transverse=jnp.zeros(1),
    )
    params = InflowParams(inner=default_params(2), series=series)
    run = jax.jit(lambda s, p: rollout(make_inflow_step(make_step(config), inflow, config.dt), s, p, CHUNK))
    snapshots, diagnostics = [], []
    for _ in range(6):
        state, (fluid_diagnostics, inflow_diagnostics), _ = run(state, params)
        snapshots.append(state)
        diagnostics.append((fluid_diagnostics, inflow_diagnostics))
    return snapshots, diagnostics, series, config


def test_stream_takes_the_depth_and_velocity_it_is_fed(stream):
    snapshots, diagnostics, _, _ = stream
    particles = snapshots[3].particles
    fluid = np.asarray(particles.is_fluid)
    position = np.asarray(particles.position)[fluid]
    velocity = np.asarray(particles.velocity)[fluid]
    near = (position[:, 0] > 0.1) & (position[:, 0] < 0.2)
    depth = position[near, 1].max() + SPACING / 2
    assert depth == pytest.approx(DEPTH, rel=0.02)
    assert velocity[near, 0].mean() == pytest.approx(SPEED, rel=0.02)
    assert all(bool(d.ppe_converged.all()) for d, _ in diagnostics)


def test_particle_side_receives_the_series_discharge(stream):
    snapshots, diagnostics, series, config = stream
    emitted = sum(int(i.emitted.sum()) - int(i.absorbed.sum()) for _, i in diagnostics)
    times = np.arange(0.5, 6 * CHUNK) * config.dt
    surface, velocity = jax.vmap(series.at)(jnp.asarray(times))
    discharge = float(np.sum(np.asarray(surface[:, 0]) * np.asarray(velocity[:, 0])) * config.dt)
    assert emitted * SPACING**2 == pytest.approx(discharge, rel=0.02)


def test_outflow_returns_particles_to_the_pool(stream):
    snapshots, diagnostics, _, _ = stream
    left = sum(int(i.outflow.sum()) for _, i in diagnostics)
    emitted = sum(int(i.emitted.sum()) for _, i in diagnostics)
    fluid = int(np.asarray(snapshots[-1].particles.is_fluid).sum())
    assert left > 0
    assert fluid == emitted - left - sum(int(i.absorbed.sum()) for _, i in diagnostics)
    assert not any(bool(i.pool_exhausted.any()) for _, i in diagnostics)
    assert np.asarray(snapshots[-1].particles.position)[np.asarray(snapshots[-1].particles.is_fluid), 0].max() < LENGTH


def test_stream_is_differentiable_in_the_inflow_velocity():
    with jax.enable_x64(True):
        state, inflow, config = channel(pool=200, dtype=jnp.float64)
        config = dataclasses.replace(config, ppe_rtol=1e-12)
        step = make_inflow_step(make_step(config), inflow, config.dt)

        unit = constant_inflow(DEPTH, 1.0, 1.0)

        def first_moment(speed):
            series = InflowSeries(
                time=unit.time, surface=unit.surface, velocity=unit.velocity * speed, transverse=unit.transverse
            )
            final, _, _ = rollout(step, state, InflowParams(inner=default_params(2), series=series), 60)
            p = final.particles
            return jnp.sum(jnp.where(p.is_fluid, p.position[:, 0], 0.0))

        tangent = jax.jit(lambda s: jax.jvp(first_moment, (s,), (1.0,))[1])(SPEED)
        f = jax.jit(first_moment)
        h = 1e-6
        numeric = (float(f(SPEED + h)) - float(f(SPEED - h))) / (2 * h)
        assert abs(numeric) > 1e-3
        assert float(tangent) == pytest.approx(numeric, rel=1e-3)
