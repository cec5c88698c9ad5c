"""Physics validation of the ISPH step: still water, the 2D dam break against Martin & Moyce, a 3D dam break.

Every run here must have converged every pressure solve (``ppe_converged``); the tanks are closed, so the fluid
count is constant by construction (the step never changes ``active`` or ``kind``) and is not checked: what is
checked instead is that the water stays inside the tank's walls.
"""

import functools

import jax.numpy as jnp
import numpy as np
import pytest

from sphjax.martin_moyce import front_rms, surge_front
from sphjax import build_neighbor_list, make_pairs, simulate, summation_density
from sphjax.scenes import dam_break, dimensionless_time, hydrostatic_tank

RHO_G = 1000.0 * 9.81


@functools.lru_cache(maxsize=None)
def run_still_water(free_surface):
    scene = hydrostatic_tank(spacing=0.025, depth=0.5, width=0.5, free_surface=free_surface)
    energy = []

    def record(state, _):
        fluid = np.asarray(state.particles.is_fluid)
        v = np.asarray(state.particles.velocity)[fluid]
        energy.append(0.5 * 1000.0 * scene.config.spacing**2 * float(np.sum(v**2)))

    state, config, diagnostics = simulate(
        scene.state, scene.params, scene.config, steps=5000, chunk=250, callback=record, progress=False
    )
    return scene, state, config, diagnostics, np.asarray(energy)


@pytest.fixture(scope="module", params=["held", "deficit"])
def still_water(request):
    return run_still_water(request.param)


@pytest.fixture(scope="module")
def still_water_held():
    return run_still_water("held")


@pytest.fixture(scope="module")
def still_water_deficit():
    return run_still_water("deficit")


def test_still_water_pressure_is_hydrostatic(still_water):
    scene, state, config, _, _ = still_water
    fluid = np.asarray(state.particles.is_fluid)
    y = np.asarray(state.particles.position)[fluid, 1]
    p = np.asarray(state.particles.pressure)[fluid]
    depth = scene.description["depth"]
    deep = y < depth - 3 * config.spacing
    error = np.sqrt(np.mean((p[deep] - RHO_G * (depth - y[deep])) ** 2)) / (RHO_G * depth)
    assert error < 0.03


def test_still_water_density_deviation_below_one_percent(still_water):
    scene, state, config, _, _ = still_water
    particles = state.particles
    neighbors = build_neighbor_list(particles.position, particles.active, config.grid, *config.capacities)
    pairs = make_pairs(particles.position, neighbors, config.kernel_function, config.smoothing_length)
    weight0 = float(config.kernel_function.value(jnp.zeros(()), config.smoothing_length))
    density = np.asarray(summation_density(pairs, 1000.0 * config.particle_volume, weight0))
    fluid = np.asarray(particles.is_fluid)
    y = np.asarray(particles.position)[:, 1]
    deep = fluid & (y < scene.description["depth"] - 3 * config.spacing)
    assert np.mean(np.abs(density[deep] - 1000.0)) / 1000.0 < 0.01


def test_still_water_stays_in_tank_and_every_pressure_solve_converged(still_water):
    scene, state, _, diagnostics, _ = still_water
    fluid = np.asarray(state.particles.is_fluid)
    x, y = np.asarray(state.particles.position)[fluid].T
    width = scene.description["width"]
    assert np.all((x > 0) & (x < width) & (y > 0))
    assert not diagnostics["nonfinite"].any()
    assert diagnostics["ppe_converged"].all()


def test_still_water_kinetic_energy_stays_bounded(still_water_held):
    """With the surface row held at p = 0 the spurious motion saturates instead of decaying (the
    known limit, docs/sphjax.md), but does not grow: the energy of the last 1000 steps stays below
    twice that of the first 1000, and below a tenth of the potential energy the water would release
    by sinking 1 cm."""
    scene, _, _, _, energy = still_water_held
    width = scene.description["width"]
    depth = scene.description["depth"]
    assert energy[-4:].max() < 2.0 * energy[:4].max()
    one_centimetre_drop = RHO_G * width * depth * 0.01
    assert energy.max() < 0.1 * one_centimetre_drop


def test_still_water_kinetic_energy_decays(still_water_deficit):
    """With the deficit free surface the water comes to rest: the mean kinetic energy of each
    1000 steps is below that of the 1000 before, and that of the last is below a fifth of the
    first's (the held surface's plateau fails both)."""
    *_, energy = still_water_deficit
    fifths = energy.reshape(5, -1).mean(axis=1)
    assert np.all(np.diff(fifths) < 0)
    assert fifths[-1] < 0.2 * fifths[0]


@pytest.fixture(scope="module", params=["held", "deficit"])
def dam_break_2d(request):
    scene = dam_break(resolution=40, cfl=0.1, free_surface=request.param)
    a = scene.description["column"]
    history = [(0.0, 1.0)]

    def record(state, _):
        particles = state.particles
        x, y = np.asarray(particles.position).T
        front = surge_front(x, y, np.asarray(particles.is_fluid), scene.description["spacing"], a=a)
        history.append((float(dimensionless_time(float(state.time), a)), front))

    steps = int(round(0.685 / scene.config.dt))
    chunk = max(1, int(round(0.015 / scene.config.dt)))
    _, _, diagnostics = simulate(
        scene.state, scene.params, scene.config, steps=steps, chunk=chunk, callback=record, progress=False
    )
    return np.asarray(history), diagnostics


@pytest.mark.validate
def test_dam_break_front_against_martin_moyce(dam_break_2d):
    """a/40 at CFL 0.1, both free-surface conditions: within 10 % RMS over 0.4 <= T <= 3, with and
    without the +0.175 gate shift (at CFL 0.2 the unshifted front leads by 0.101 with the held surface)."""
    history, diagnostics = dam_break_2d
    assert diagnostics["ppe_converged"].all()
    T, Z = history.T
    shifted = front_rms(T, Z, shift=0.175)
    unshifted = front_rms(T, Z, shift=0.0)
    assert shifted < 0.10
    assert unshifted < 0.10
    assert np.all(np.diff(Z[T > 0.4]) >= -0.02)


@pytest.mark.validate
@pytest.mark.filterwarnings("ignore:CFL number:RuntimeWarning")
def test_dam_break_3d_runs_one_second_inside_the_tank():
    """1 s at the default CFL, a/10: everything stays finite, every pressure solve converges, and after
    every chunk of 10 steps no fluid particle lies outside the tank's inner walls (4a x a/2 x 2.5a).
    The run-up jet on the right wall reaches CFL 0.27 against the limit (docs/accuracy.md, "3D dam break, 1 s"),
    so the CFL warning is expected here."""
    breadth = 0.5
    scene = dam_break(dim=3, resolution=10, breadth=breadth)
    a = scene.description["column"]
    inner = np.array([4.0 * a, breadth, 2.5 * a])
    outside = []

    def record(state, _):
        fluid = np.asarray(state.particles.is_fluid)
        position = np.asarray(state.particles.position)[fluid]
        outside.append(int(np.sum(np.any((position <= 0.0) | (position >= inner), axis=1))))

    chunk = 10
    steps = chunk * int(np.ceil(1.0 / scene.config.dt / chunk))
    state, _, diagnostics = simulate(
        scene.state, scene.params, scene.config, steps=steps, chunk=chunk, callback=record, progress=False
    )
    assert float(state.time) >= 1.0
    fluid = np.asarray(state.particles.is_fluid)
    assert not diagnostics["nonfinite"].any()
    assert diagnostics["ppe_converged"].all()
    # the expected CFL excess stays where it was measured: 0.27 at most (docs/accuracy.md), bound 0.3
    assert diagnostics["cfl"].max() < 0.3
    assert outside == [0] * (steps // chunk)
    assert np.max(np.asarray(state.particles.position)[fluid, 0]) > 1.5
