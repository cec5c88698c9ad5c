"""Hertz contact: impact of a flat block on a fixed plate or row of fixed particles against the analytic solution."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from coupling import (
    RigidBodyError,
    RigidConfig,
    box_particles,
    contact_force_and_moment,
    make_bodies,
    mass_properties,
    particle_stiffness,
    rigid_params,
    rollout,
    rotation_matrix,
    simulate_bodies,
)

SPACING = 0.05
SPEED = 1.5
CONTACT_TIME_FACTOR = 2.9433
SAMPLES_PER_CONTACT = 200
STEPS = 250
run_steps = jax.jit(rollout, static_argnames=("config", "steps", "checkpoint"))


def _flat_block(dimension, obstacle, *, damping=0.0, relative_tolerance=1e-6, max_substeps=4096, speed=SPEED):
    """A block whose bottom particles all hit the obstacle together; returns pieces and the analytic impact."""
    counts = (8, 3) if dimension == 2 else (4, 3, 2)
    bottom = counts[0] if dimension == 2 else counts[0] * counts[1]
    config = RigidConfig(
        dimension=dimension,
        body_count=1,
        particle_spacing=SPACING,
        plane_count=1 if obstacle == "plane" else 0,
        wall_particle_count=bottom if obstacle == "particles" else 0,
        relative_tolerance=relative_tolerance,
        max_substeps=max_substeps,
    )
    positions = box_particles(np.zeros(dimension), counts, SPACING)
    velocity = np.zeros((1, dimension))
    velocity[0, -1] = -speed
    bodies = make_bodies(positions, np.zeros(len(positions), int), config, velocity=velocity)
    lowest = positions[positions[:, -1] < SPACING]
    walls = lowest.copy()
    walls[:, -1] -= SPACING
    up = np.zeros(dimension)
    up[-1] = 1.0
    params = rigid_params(
        config,
        gravity=np.zeros(dimension),
        contact_damping=damping,
        plane_point=[np.zeros(dimension)],
        plane_normal=[up],
        wall_particle_position=walls if obstacle == "particles" else None,
    )
    plane_k, particle_k = particle_stiffness(params, config)
    stiffness = bottom * float((plane_k if obstacle == "plane" else particle_k)[0])
    if dimension == 2:
        stiffness /= SPACING
    mass = float(mass_properties(bodies, params, config).mass[0])
    deepest = (5.0 * mass * speed**2 / (4.0 * stiffness)) ** 0.4
    analytic = {
        "indentation": deepest,
        "force": stiffness * deepest**1.5,
        "time": CONTACT_TIME_FACTOR * deepest / speed,
        "stiffness": stiffness,
        "mass": mass,
    }
    lift = np.zeros(dimension)
    lift[-1] = 0.05 * deepest
    bodies = eqx.tree_at(lambda b: b.position, bodies, bodies.position + jnp.asarray(lift)[None])
    return bodies, params, config, analytic


def _measure(trajectory, step):
    """Peak indentation and force, contact duration (zero crossings interpolated) and restitution."""
    indentation = np.asarray(trajectory.diagnostics.indentation[:, 0], dtype=float)
    force = np.linalg.norm(np.asarray(trajectory.diagnostics.contact_force[:, 0], dtype=float), axis=-1)
    inside = np.flatnonzero(indentation > 0.0)
    first, last = inside[0], inside[-1]
    assert 0 < first and last < len(indentation) - 1, "the contact must start and end inside the run"

    def crossing(a, b):
        return (a + indentation[a] / (indentation[a] - indentation[b]) * (b - a)) * step

    duration = crossing(last, last + 1) - crossing(first - 1, first)
    rebound = float(trajectory.velocity[-1, 0, -1])
    return {"indentation": indentation.max(), "force": force.max(), "time": duration, "restitution": rebound / SPEED}


CASES = [(2, "plane"), (3, "plane"), (2, "particles")]


@pytest.fixture(scope="module", params=CASES, ids=[f"{d}d-{o}" for d, o in CASES])
def impact(request):
    dimension, obstacle = request.param
    bodies, params, config, analytic = _flat_block(dimension, obstacle)
    step = analytic["time"] / SAMPLES_PER_CONTACT
    _, trajectory = run_steps(bodies, params, config, dt=step, steps=STEPS)
    return _measure(trajectory, step), analytic, trajectory


def test_hertz_impact_peak_indentation_force_and_contact_time(impact):
    measured, analytic, _ = impact
    for key in ("indentation", "force", "time"):
        assert abs(measured[key] / analytic[key] - 1.0) < 0.01, (key, measured[key], analytic[key])


def test_elastic_impact_has_restitution_one(impact):
    measured, _, trajectory = impact
    assert abs(measured["restitution"] - 1.0) < 1e-3
    assert bool(np.all(trajectory.diagnostics.success))


def test_impact_shorter_than_the_fluid_step_is_resolved_by_substeps():
    bodies, params, config, analytic = _flat_block(2, "plane")
    step = 3.0 * analytic["time"]
    _, trajectory = run_steps(bodies, params, config, dt=step, steps=2)
    assert int(trajectory.diagnostics.substeps[0]) > 20
    np.testing.assert_allclose(trajectory.velocity[:, 0, -1], [SPEED, SPEED], rtol=1e-3)
    impulse = np.asarray(trajectory.diagnostics.contact_impulse[:, 0])
    np.testing.assert_allclose(impulse[0], [0.0, 2.0 * analytic["mass"] * SPEED], rtol=1e-3, atol=1e-6)
    np.testing.assert_allclose(impulse[1], 0.0, atol=1e-6)
    assert np.all(np.asarray(trajectory.diagnostics.indentation[:, 0]) < 0.0)


def test_damped_impact_matches_the_single_degree_of_freedom_model():
    target = 0.8
    damping = 3.0 * (1.0 - target**2) / (4.0 * SPEED)
    bodies, params, config, analytic = _flat_block(2, "plane", damping=damping)
    step = analytic["time"] / SAMPLES_PER_CONTACT
    _, trajectory = run_steps(bodies, params, config, dt=step, steps=STEPS)
    restitution = float(trajectory.velocity[-1, 0, -1]) / SPEED
    stiffness, mass = analytic["stiffness"], analytic["mass"]

    def oscillator(_, state):
        depth, rate = state
        force = stiffness * max(depth, 0.0) ** 1.5 * (1.0 + damping * rate)
        return [rate, -max(force, 0.0) / mass]

    def separation(_, state):
        return state[0] + 1e-12

    separation.terminal, separation.direction = True, -1
    reference = solve_ivp(
        oscillator, (0.0, 10 * analytic["time"]), [1e-12, SPEED], events=separation, rtol=1e-10, atol=1e-14
    )
    exact = -reference.y[1, -1] / SPEED
    assert abs(restitution - exact) < 1e-3
    assert restitution < 0.9


@pytest.mark.parametrize("dimension", [2, 3])
def test_tilted_frictionless_impact_conserves_energy_and_tangential_momentum(dimension):
    bodies, params, config, analytic = _flat_block(dimension, "plane")
    if dimension == 2:
        orientation = jnp.array([0.3])
    else:
        axis = np.array([1.0, 0.5, 0.0]) / np.linalg.norm([1.0, 0.5, 0.0])
        orientation = jnp.asarray(np.concatenate([[np.cos(0.15)], np.sin(0.15) * axis])[None])
    velocity = np.zeros(dimension)
    velocity[0], velocity[-1] = 0.4, -SPEED
    lift = np.zeros(dimension)
    lift[-1] = 0.1
    tilted = eqx.tree_at(
        lambda b: (b.orientation, b.position, b.velocity),
        bodies,
        (orientation, bodies.position + jnp.asarray(lift)[None], jnp.asarray(velocity)[None]),
    )
    mass = analytic["mass"]
    inertia = np.asarray(mass_properties(tilted, params, config).inertia[0], dtype=float)
    _, trajectory = run_steps(tilted, params, config, dt=2e-3, steps=STEPS)
    assert bool(np.all(trajectory.diagnostics.success))
    assert np.all(np.asarray(trajectory.diagnostics.indentation[-1]) < 0.0)
    assert np.sum(np.asarray(trajectory.diagnostics.contact_impulse[:, 0, -1])) > mass * SPEED
    final = np.asarray(trajectory.velocity[-1, 0], dtype=float)
    spin = np.asarray(trajectory.angular_velocity[-1, 0], dtype=float)
    if dimension == 2:
        rotational = 0.5 * inertia * spin**2
    else:
        rotation = np.asarray(rotation_matrix(trajectory.orientation[-1], 3)[0], dtype=float)
        body_spin = rotation.T @ spin
        rotational = 0.5 * body_spin @ inertia @ body_spin
    assert np.linalg.norm(spin) > 1.0
    energy = 0.5 * mass * final @ final + rotational
    np.testing.assert_allclose(energy, 0.5 * mass * velocity @ velocity, rtol=1e-3)
    np.testing.assert_allclose(final[:-1], velocity[:-1], rtol=1e-5, atol=1e-6)


def test_contact_moment_is_taken_at_the_contact_point():
    config = RigidConfig(dimension=2, body_count=1, particle_spacing=SPACING, plane_count=1)
    positions = box_particles([0.0, 0.0], (4, 2), SPACING)
    bodies = make_bodies(positions, np.zeros(len(positions), int), config)
    params = rigid_params(config, plane_point=[[0.0, 0.0]], plane_normal=[[0.0, 1.0]])
    depth = 1e-4
    tilted = eqx.tree_at(lambda b: b.orientation, bodies, jnp.array([0.2]))
    corner = np.asarray(tilted.offset)[0]
    rotation = np.array([[np.cos(0.2), -np.sin(0.2)], [np.sin(0.2), np.cos(0.2)]])
    arm = rotation @ corner
    centre = np.array([1.0, -arm[1] + SPACING / 2 - depth])
    placed = eqx.tree_at(lambda b: b.position, tilted, jnp.asarray(centre)[None])
    force, moment, indentation = contact_force_and_moment(placed, params, config)
    plane_k, _ = particle_stiffness(params, config)
    magnitude = float(plane_k[0]) * depth**1.5 / SPACING
    np.testing.assert_allclose(indentation, [depth], rtol=1e-3)
    np.testing.assert_allclose(force[0], [0.0, magnitude], rtol=2e-3)
    contact_arm_x = arm[0]
    np.testing.assert_allclose(moment[0], contact_arm_x * magnitude, rtol=2e-3)


def test_too_few_substeps_are_reported_with_the_step_and_the_last_good_state():
    bodies, params, config, analytic = _flat_block(2, "plane", max_substeps=4)
    step = 0.2 * analytic["time"]
    bodies = eqx.tree_at(lambda b: b.position, bodies, bodies.position + jnp.array([[0.0, 3.0 * step * SPEED]]))
    with pytest.raises(RigidBodyError, match="max_substeps") as failure:
        simulate_bodies(bodies, params, config, dt=step, steps=100, chunk_steps=100, progress=False)
    assert 0 < failure.value.step < 100
    assert failure.value.bodies == [0]
    state = failure.value.state
    assert float(state.position[0, -1]) < float(bodies.position[0, -1])
    assert np.all(np.isfinite(np.asarray(state.velocity)))


def test_vmap_over_density_equals_separate_runs(x64):
    bodies, params, config, analytic = _flat_block(2, "plane")
    step = analytic["time"] / 10

    def final_state(density):
        varied = eqx.tree_at(lambda p: p.density, params, density[None])
        final, _ = run_steps(bodies, varied, config, dt=step, steps=15)
        return jnp.concatenate([final.position[0], final.velocity[0]])

    densities = jnp.array([1000.0, 2450.0, 7800.0])
    batched = jax.jit(jax.vmap(final_state))(densities)
    separate = np.stack([np.asarray(jax.jit(final_state)(density)) for density in densities])
    np.testing.assert_allclose(batched, separate, rtol=1e-9, atol=1e-12)
    assert separate[0, 3] > separate[1, 3] > separate[2, 3]


def test_impact_at_twenty_metres_per_second_inside_one_millisecond_step_is_elastic():
    speed = 20.0
    bodies, params, config, analytic = _flat_block(2, "plane", speed=speed)
    assert analytic["time"] < 1e-3
    _, trajectory = run_steps(bodies, params, config, dt=1e-3, steps=2)
    assert bool(np.all(trajectory.diagnostics.success))
    np.testing.assert_allclose(trajectory.velocity[-1, 0], [0.0, speed], rtol=1e-3, atol=1e-6)
    impulse = np.sum(np.asarray(trajectory.diagnostics.contact_impulse[:, 0, -1]))
    np.testing.assert_allclose(impulse, 2.0 * analytic["mass"] * speed, rtol=1e-3)


def test_block_released_touching_the_bed_peaks_at_two_and_a_half_times_its_weight(x64):
    # float64: the indentation is a few micrometres, below float32's resolution of the block's position
    bodies, params, config, analytic = _flat_block(2, "plane")
    resting = eqx.tree_at(
        lambda b: (b.position, b.velocity), bodies, (bodies.position.at[0, -1].set(1.5 * SPACING), jnp.zeros((1, 2)))
    )
    params = eqx.tree_at(lambda p: p.gravity, params, jnp.array([0.0, -9.81]))
    weight = analytic["mass"] * 9.81
    deepest = (2.5 * weight / analytic["stiffness"]) ** (2.0 / 3.0)
    step = np.sqrt(deepest / 9.81) / 50.0
    _, trajectory = run_steps(resting, params, config, dt=step, steps=STEPS)
    force = np.asarray(trajectory.diagnostics.contact_force[:, 0, 1])
    indentation = np.asarray(trajectory.diagnostics.indentation[:, 0])
    assert bool(np.all(trajectory.diagnostics.success))
    np.testing.assert_allclose(force.max(), 2.5 * weight, rtol=1e-4)
    np.testing.assert_allclose(indentation.max(), deepest, rtol=1e-4)
    assert indentation.min() > -1e-3 * deepest
