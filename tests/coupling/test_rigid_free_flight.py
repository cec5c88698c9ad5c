"""Free flight in vacuum: conservation laws and the analytic torque-free rotation of an asymmetric body."""

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.special import ellipj

from coupling import RigidConfig, box_particles, make_bodies, mass_properties, rigid_params, rollout, rotation_matrix

SPACING = 0.1
STEP = 0.02
STEPS = 150
BODY_OMEGA = np.array([0.6, 0.0, 2.5])
VELOCITY = np.array([0.3, -0.2, 0.5])


@pytest.fixture(scope="module")
def flight():
    config = RigidConfig(
        dimension=3, body_count=1, particle_spacing=SPACING, relative_tolerance=1e-7, absolute_tolerance=1e-9
    )
    positions = box_particles([0.0, 0.0, 0.0], (7, 5, 3), SPACING)
    bodies = make_bodies(
        positions, np.zeros(len(positions), int), config, velocity=VELOCITY[None], angular_velocity=BODY_OMEGA[None]
    )
    params = rigid_params(config, gravity=[0.0, 0.0, 0.0])
    final, trajectory = rollout(bodies, params, config, dt=STEP, steps=STEPS)
    inertia = np.asarray(mass_properties(bodies, params, config).inertia[0])
    mass = float(mass_properties(bodies, params, config).mass[0])
    return bodies, final, trajectory, inertia, mass


def _body_frame_omega(trajectory):
    rotation = np.asarray(rotation_matrix(trajectory.orientation[:, 0], 3))
    return np.einsum("tji,tj->ti", rotation, np.asarray(trajectory.angular_velocity[:, 0])), rotation


def test_free_flight_conserves_momenta_and_kinetic_energy(flight):
    bodies, _, trajectory, inertia, mass = flight
    times = STEP * np.arange(1, STEPS + 1)
    np.testing.assert_allclose(trajectory.velocity[:, 0], np.tile(VELOCITY, (STEPS, 1)), atol=1e-6)
    expected_path = np.asarray(bodies.position[0])[None] + times[:, None] * VELOCITY[None]
    np.testing.assert_allclose(trajectory.position[:, 0], expected_path, atol=1e-5)
    omega, rotation = _body_frame_omega(trajectory)
    world_momentum = np.einsum("tij,jk,tk->ti", rotation, inertia, omega)
    initial_momentum = inertia @ BODY_OMEGA
    np.testing.assert_allclose(
        world_momentum, np.tile(initial_momentum, (STEPS, 1)), atol=1e-5 * np.linalg.norm(initial_momentum)
    )
    energy = 0.5 * np.einsum("ti,ij,tj->t", omega, inertia, omega) + 0.5 * mass * VELOCITY @ VELOCITY
    initial_energy = 0.5 * BODY_OMEGA @ inertia @ BODY_OMEGA + 0.5 * mass * VELOCITY @ VELOCITY
    np.testing.assert_allclose(energy, initial_energy, rtol=1e-5)


def test_asymmetric_body_follows_the_jacobi_elliptic_solution(flight):
    _, _, trajectory, inertia, _ = flight
    i1, i2, i3 = np.diag(inertia)
    assert i1 < i2 < i3
    np.testing.assert_allclose(inertia - np.diag(np.diag(inertia)), 0.0, atol=1e-6 * i3)
    energy2 = BODY_OMEGA @ (np.diag(inertia) * BODY_OMEGA)
    momentum2 = np.sum((np.diag(inertia) * BODY_OMEGA) ** 2)
    assert momentum2 > energy2 * i2
    rate = np.sqrt((i3 - i2) * (momentum2 - energy2 * i1) / (i1 * i2 * i3))
    modulus = (i2 - i1) * (energy2 * i3 - momentum2) / ((i3 - i2) * (momentum2 - energy2 * i1))
    sn, cn, dn, _ = ellipj(rate * STEP * np.arange(1, STEPS + 1), modulus)
    expected = np.stack(
        [
            np.sqrt((energy2 * i3 - momentum2) / (i1 * (i3 - i1))) * cn,
            np.sqrt((energy2 * i3 - momentum2) / (i2 * (i3 - i2))) * sn,
            np.sqrt((momentum2 - energy2 * i1) / (i3 * (i3 - i1))) * dn,
        ],
        axis=-1,
    )
    omega, _ = _body_frame_omega(trajectory)
    assert np.ptp(omega[:, 1]) > 0.5
    np.testing.assert_allclose(omega, expected, atol=1e-5 * np.linalg.norm(BODY_OMEGA))


def test_quaternion_stays_unit(flight):
    _, _, trajectory, _, _ = flight
    norms = np.linalg.norm(np.asarray(trajectory.orientation[:, 0]), axis=-1)
    np.testing.assert_allclose(norms, 1.0, atol=1e-6)
    assert float(jnp.max(trajectory.diagnostics.quaternion_norm_error)) < 1e-6
    assert bool(jnp.all(trajectory.diagnostics.success))


def test_two_dimensional_body_spins_uniformly_and_falls_on_a_parabola():
    config = RigidConfig(dimension=2, body_count=2, particle_spacing=SPACING)
    positions = np.concatenate([box_particles([0.0, 0.0], (4, 2), SPACING), box_particles([1.0, 0.0], (3, 3), SPACING)])
    index = np.repeat([0, 1], [8, 9])
    velocity = np.array([[1.0, 2.0], [-0.5, 0.0]])
    spin = np.array([3.0, -1.0])
    bodies = make_bodies(positions, index, config, velocity=velocity, angular_velocity=spin)
    params = rigid_params(config)
    _, trajectory = rollout(bodies, params, config, dt=0.05, steps=20)
    time = 0.05 * 20
    np.testing.assert_allclose(trajectory.orientation[-1], spin * time, rtol=1e-5)
    gravity = np.array([0.0, -9.81])
    expected = np.asarray(bodies.position) + velocity * time + 0.5 * gravity[None] * time**2
    np.testing.assert_allclose(trajectory.position[-1], expected, rtol=1e-5)
