"""Force of the water on a block of boundary particles: buoyancy at rest, drag when the block is moved."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from sphjax import (
    BODY,
    ISPHConfig,
    build_neighbor_list,
    default_params,
    initial_state,
    lattice_block,
    make_pairs,
    make_particles,
    pressure_force,
    simulate,
    wall_layers,
)

pytestmark = pytest.mark.validate

SPACING, DEPTH, SIDE, RHO_G = 0.025, 0.5, 0.1, 1000.0 * 9.81


def block_in_tank(width, centre, speed):
    fluid = lattice_block([0.0, 0.0], [width, DEPTH], SPACING)
    inside = np.all(np.abs(fluid - np.asarray(centre)) < SIDE / 2, axis=1)
    walls = wall_layers([0.0, 0.0], [width, DEPTH + 4 * SPACING], SPACING)
    particles = make_particles(fluid[~inside], walls, body_position=fluid[inside])
    velocity = jnp.where((particles.kind == BODY)[:, None], jnp.asarray([speed, 0.0]), particles.velocity)
    particles = eqx.tree_at(lambda p: p.velocity, particles, velocity)
    margin = 4 * SPACING
    scale = np.sqrt(9.81 * DEPTH) + speed
    config = ISPHConfig(
        dim=2,
        spacing=SPACING,
        domain_lo=(-margin, -margin),
        domain_hi=(width + margin, DEPTH + 4 * SPACING + margin),
        dt=0.2 * 1.3 * SPACING / scale,
        velocity_scale=scale,
    )
    return initial_state(particles), default_params(2), config, int(inside.sum())


def force_history(state, params, config, seconds):
    forces = []

    def record(state, _):
        particles = state.particles
        neighbors = build_neighbor_list(particles.position, particles.active, config.grid, *config.capacities)
        pairs = make_pairs(particles.position, neighbors, config.kernel_function, config.smoothing_length)
        force = pressure_force(pairs, particles.pressure, particles.is_fluid, config.particle_volume)
        forces.append((float(state.time), *np.asarray(force)[np.asarray(particles.kind) == BODY].sum(axis=0)))

    simulate(state, params, config, steps=int(seconds / config.dt), chunk=10, callback=record, progress=False)
    return np.asarray(forces)


@pytest.fixture(scope="module")
def resting():
    state, params, config, count = block_in_tank(0.6, (0.3, 0.25), 0.0)
    assert count == 16
    return force_history(state, params, config, 2.4)


@pytest.fixture(scope="module")
def moving():
    state, params, config, _ = block_in_tank(0.8, (0.2, 0.25), 0.5)
    return force_history(state, params, config, 0.6)


def test_submerged_block_feels_its_buoyancy(resting):
    """Archimedes: the mean vertical force after 0.5 s is ρ g A = 98.1 N/m. Measured −3.4 % (mean 94.8 N/m, steps
    between 88.5 and 101.4; docs/accuracy.md: 95–99 N/m); bound 5 %, margin 1.6 points. The horizontal mean,
    zero by symmetry, measured 0.33 % of the buoyancy; bound 1 %."""
    t, fx, fy = resting.T
    settled = t > 0.5
    buoyancy = RHO_G * SIDE**2
    assert np.mean(fy[settled]) == pytest.approx(buoyancy, rel=0.05)
    assert abs(np.mean(fx[settled])) < 0.01 * buoyancy


def test_moving_block_is_dragged_back_at_its_measured_coefficient(moving):
    """The block towed at 0.5 m/s from an impulsive start, 20 % blockage, its top two side lengths below the
    surface: the drag opposes the motion at every recorded step, and its mean coefficient after 0.1 s is
    C_d = 3.07 (measured; docs/accuracy.md "≈ 3"). No experiment matches this case (impulsive start, blockage,
    near a free surface, no viscous force summed), so the C_d band is a regression check of the measured value,
    ±10 % (2.8–3.4), not a validation: the validation of the drag against SPHERIC test 6 is
    tests/coupling/test_body_prescribed.py. The lift stays the buoyancy: measured +2.8 %, bound 5 %."""
    t, fx, fy = moving.T
    assert np.all(fx < 0)
    drag_coefficient = -np.mean(fx[t > 0.1]) / (0.5 * 1000.0 * 0.5**2 * SIDE)
    assert 2.8 < drag_coefficient < 3.4
    assert np.mean(fy[t > 0.1]) == pytest.approx(RHO_G * SIDE**2, rel=0.05)
