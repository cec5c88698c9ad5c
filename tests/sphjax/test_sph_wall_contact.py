"""The wall contact after the projection: no fluid particle closes in on a wall particle to less
than contact_distance within a step, and motion that keeps its distance is left alone."""

import numpy as np
import pytest

from sphjax import ISPHConfig, build_neighbor_list, make_pairs, make_particles, wall_contact, wall_layers
from sphjax.boundary import contact_distance

DX, DT = 0.1, 0.004


def contact(dim, fluid, velocity):
    walls = wall_layers([0.0] * dim, [1.0] * dim, DX, layers=3, open_top=False)
    particles = make_particles(np.asarray(fluid), walls, fluid_velocity=np.asarray(velocity))
    margin = 4 * DX
    config = ISPHConfig(
        dim=dim,
        spacing=DX,
        domain_lo=(-margin,) * dim,
        domain_hi=(1.0 + margin,) * dim,
        dt=DT,
        velocity_scale=8.0,
    )
    neighbors = build_neighbor_list(particles.position, particles.active, config.grid, *config.capacities)
    pairs = make_pairs(particles.position, neighbors, config.kernel_function, config.smoothing_length)
    velocity = np.asarray(wall_contact(pairs, particles, particles.velocity, DT, DX))
    position = np.asarray(particles.position)
    n = len(fluid)
    moved = position[:n] + DT * velocity[:n]
    nearest = np.min(np.linalg.norm(moved[:, None, :] - position[None, n:, :], axis=-1), axis=1)
    return velocity[:n], nearest


@pytest.mark.parametrize("dim", [2, 3])
def test_fast_particles_stop_short_of_the_walls_and_others_are_left_alone(dim):
    approaching = [[0.05] * dim, [0.5] * (dim - 1) + [0.06], [0.55] * (dim - 1) + [0.05]]
    approaching_velocity = [[-6.0] * dim, [0.0] * (dim - 1) + [-8.0], [3.0] * (dim - 1) + [-8.0]]
    keeping = [[0.15] + [0.05] * (dim - 1), [0.5] * dim, [0.35] * (dim - 1) + [0.05], [0.05] + [0.5] * (dim - 1)]
    keeping_velocity = [[0.0] * dim, [-5.0] * dim, [6.0] * (dim - 1) + [0.0], [4.0] + [0.0] * (dim - 1)]
    after, nearest = contact(dim, approaching + keeping, approaching_velocity + keeping_velocity)
    assert np.all(nearest[:3] >= contact_distance(dim, DX) - 1e-6)
    assert np.array_equal(after[3:], np.asarray(keeping_velocity, dtype=after.dtype))
