"""Two-way fluid–body coupling: a rectangle of half the water's density floats in the ISPH tank."""

import jax
import numpy as np
import pytest

from coupling import RigidConfig, make_bodies, rigid_params
from coupling.fluid import CoupledConfig, CoupledParams, CoupledState, check_coupled, make_coupled_step
from sphjax import BODY, ISPHConfig, default_params, initial_state, lattice_block, make_particles, wall_layers

SPACING, DEPTH, WIDTH, BREADTH, HEIGHT = 0.025, 0.4, 1.0, 0.2, 0.1


def floating_scene(density):
    centre = np.array([WIDTH / 2, DEPTH])
    half = np.array([BREADTH / 2, HEIGHT / 2])
    fluid = lattice_block([0.0, 0.0], [WIDTH, DEPTH], SPACING)
    body = lattice_block(centre - half, centre + half, SPACING)
    displaced = np.all(np.abs(fluid - centre) < half, axis=1)
    walls = wall_layers([0.0, 0.0], [WIDTH, DEPTH + 0.2], SPACING)
    particles = make_particles(fluid[~displaced], walls, body_position=body)
    slots = tuple(int(i) for i in np.flatnonzero(np.asarray(particles.kind) == BODY))
    margin = 4 * SPACING
    speed = np.sqrt(9.81 * DEPTH)
    fluid_config = ISPHConfig(
        dim=2,
        spacing=SPACING,
        domain_lo=(-margin, -margin),
        domain_hi=(WIDTH + margin, DEPTH + 0.2 + margin),
        dt=0.2 * 1.3 * SPACING / speed,
        velocity_scale=speed,
    )
    rigid_config = RigidConfig(dimension=2, body_count=1, particle_spacing=SPACING, relative_tolerance=1e-5)
    config = CoupledConfig(fluid=fluid_config, rigid=rigid_config, body_slots=slots)
    state = CoupledState(
        fluid=initial_state(particles), bodies=make_bodies(body, np.zeros(len(body), dtype=int), rigid_config)
    )
    check_coupled(state, config)
    params = CoupledParams(fluid=default_params(2), rigid=rigid_params(rigid_config, density=density))
    return state, params, config


@pytest.fixture(scope="module")
def half_density_history():
    state, params, config = floating_scene(500.0)
    step = make_coupled_step(config)
    steps = int(2.0 / config.fluid.dt)
    run = jax.jit(lambda s: jax.lax.scan(lambda c, _: step(c, params), s, None, length=steps))
    final, diagnostics = run(state)
    return final, diagnostics


def test_half_density_rectangle_floats_upright_near_half_draft(half_density_history):
    final, diagnostics = half_density_history
    assert not np.any(np.asarray(diagnostics.fluid.nonfinite))
    assert np.all(np.asarray(diagnostics.rigid.success))
    weight = 500.0 * 9.81 * BREADTH * HEIGHT
    lift = np.asarray(diagnostics.fluid_force)[:, 0, 1]
    assert np.mean(lift) == pytest.approx(weight, rel=0.1)
    assert abs(float(final.bodies.orientation[0])) < 0.1
    draft = DEPTH - (float(final.bodies.position[0, 1]) - HEIGHT / 2)
    assert 0.25 * HEIGHT < draft < 0.75 * HEIGHT


def test_body_particles_follow_the_rigid_state(half_density_history):
    final, _ = half_density_history
    from coupling import particle_positions

    state, _, config = floating_scene(500.0)
    slots = np.asarray(config.body_slots)
    expected = np.asarray(particle_positions(final.bodies, config.rigid))
    np.testing.assert_allclose(np.asarray(final.fluid.particles.position)[slots], expected, atol=1e-6)


def test_mismatched_body_slots_are_refused():
    state, _, config = floating_scene(500.0)
    with pytest.raises(ValueError, match="body_slots"):
        check_coupled(state, CoupledConfig(fluid=config.fluid, rigid=config.rigid, body_slots=(0, 1)))
