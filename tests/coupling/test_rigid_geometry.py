"""Rigid-body geometry: mass properties, rigid kinematics, surface force sums on a hydrostatic field, bad input."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from coupling import (
    RigidConfig,
    box_particles,
    fluid_force_and_moment,
    lattice_surface,
    make_bodies,
    mass_properties,
    particle_positions,
    particle_velocities,
    rigid_params,
    surface_points,
    validate,
)

SPACING = 0.1
WATER = 1000.0
GRAVITY = 9.81
DEPTH = 5.0


def _box(dimension, counts, lower=None, **kwargs):
    config = RigidConfig(dimension=dimension, body_count=1, particle_spacing=SPACING, **kwargs)
    lower = np.ones(dimension) if lower is None else lower
    positions = box_particles(lower, counts, SPACING)
    return config, make_bodies(positions, np.zeros(len(positions), int), config)


@pytest.mark.parametrize("dimension, counts", [(2, (6, 3)), (3, (5, 4, 3))])
def test_lattice_box_has_the_mass_and_inertia_of_the_continuous_box(dimension, counts):
    config, bodies = _box(dimension, counts)
    params = rigid_params(config, density=2450.0)
    properties = mass_properties(bodies, params, config)
    sides = np.array(counts) * SPACING
    mass = 2450.0 * np.prod(sides)
    np.testing.assert_allclose(properties.mass, [mass], rtol=1e-6)
    if dimension == 2:
        np.testing.assert_allclose(properties.inertia, [mass * np.sum(sides**2) / 12.0], rtol=1e-5)
    else:
        a, b, c = sides
        expected = mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        np.testing.assert_allclose(properties.inertia[0], expected, rtol=1e-5, atol=1e-6 * mass)
    np.testing.assert_allclose(bodies.position[0], 1.0 + sides / 2.0, rtol=1e-6)


def test_particles_follow_the_rigid_motion_and_their_velocity_is_its_rate():
    config, bodies = _box(3, (4, 3, 2))
    quaternion = jnp.array([[0.9, 0.1, -0.3, 0.2]])
    bodies = eqx.tree_at(
        lambda b: (b.orientation, b.velocity, b.angular_velocity),
        bodies,
        (quaternion / jnp.linalg.norm(quaternion), jnp.array([[0.3, -0.2, 0.1]]), jnp.array([[0.5, -1.0, 2.0]])),
    )
    positions = np.asarray(particle_positions(bodies, config))
    pairwise = np.linalg.norm(positions[:, None] - positions[None], axis=-1)
    reference = np.asarray(bodies.offset)
    np.testing.assert_allclose(pairwise, np.linalg.norm(reference[:, None] - reference[None], axis=-1), atol=1e-6)

    def moved(time):
        angle = jnp.linalg.norm(bodies.angular_velocity[0]) * time
        axis = bodies.angular_velocity[0] / jnp.linalg.norm(bodies.angular_velocity[0])
        turn = jnp.concatenate([jnp.cos(angle / 2)[None], jnp.sin(angle / 2) * axis])
        w1, v1 = turn[0], turn[1:]
        w2, v2 = bodies.orientation[0, 0], bodies.orientation[0, 1:]
        product = jnp.concatenate([(w1 * w2 - v1 @ v2)[None], w1 * v2 + w2 * v1 + jnp.cross(v1, v2)])
        state = eqx.tree_at(
            lambda b: (b.position, b.orientation), bodies, (bodies.position + time * bodies.velocity, product[None])
        )
        return particle_positions(state, config)

    rate = jax.jacfwd(moved)(0.0)
    np.testing.assert_allclose(particle_velocities(bodies, config), rate, atol=1e-5)


def test_lattice_surface_finds_faces_edges_and_corners_with_outward_normals():
    positions = box_particles([0.0, 0.0], (4, 3), SPACING)
    normal, area = lattice_surface(positions, np.zeros(len(positions), int), SPACING)
    centre = positions.mean(axis=0)
    outer = area > 0
    assert outer.sum() == 10
    assert np.all(np.sum((positions[outer] - centre) * normal[outer], axis=-1) > 0)
    corners = np.isclose(area, np.sqrt(2) * SPACING)
    assert corners.sum() == 4
    np.testing.assert_allclose(np.sum(area[:, None] * normal, axis=0), 0.0, atol=1e-12)


def _hydrostatic(points):
    return WATER * GRAVITY * (DEPTH - points[:, -1])


@pytest.mark.parametrize("dimension, counts, rotation", [(2, (6, 3), 0.4), (3, (4, 3, 2), 0.0), (3, (4, 3, 2), 0.7)])
def test_submerged_box_gets_buoyancy_up_and_no_moment(dimension, counts, rotation):
    config, bodies = _box(dimension, counts)
    if dimension == 2:
        orientation = jnp.array([rotation])
    else:
        axis = np.array([1.0, 2.0, 2.0]) / 3.0
        orientation = jnp.asarray(np.concatenate([[np.cos(rotation / 2)], np.sin(rotation / 2) * axis])[None])
    bodies = eqx.tree_at(lambda b: b.orientation, bodies, orientation)
    force, moment = fluid_force_and_moment(bodies, _hydrostatic(surface_points(bodies, config)), config)
    volume = np.prod(counts) * SPACING**dimension
    expected = np.zeros(dimension)
    expected[-1] = WATER * GRAVITY * volume
    np.testing.assert_allclose(force[0], expected, rtol=1e-5, atol=1e-5 * expected[-1])
    np.testing.assert_allclose(moment[0], 0.0, atol=1e-5 * expected[-1] * SPACING)


def test_pressure_sampled_at_particle_centres_misses_one_layer_of_buoyancy():
    config, bodies = _box(2, (6, 3))
    force, _ = fluid_force_and_moment(bodies, _hydrostatic(particle_positions(bodies, config)), config)
    width, height = 6 * SPACING, 3 * SPACING
    np.testing.assert_allclose(force[0, 1], WATER * GRAVITY * width * (height - SPACING), rtol=1e-5)


def test_uniform_pressure_gives_no_force_and_the_sign_pushes_inward():
    config, bodies = _box(2, (6, 3))
    pressure = jnp.full(bodies.body_index.shape, 1.0e5)
    force, moment = fluid_force_and_moment(bodies, pressure, config)
    np.testing.assert_allclose(force, 0.0, atol=1e-2)
    np.testing.assert_allclose(moment, 0.0, atol=1e-2)
    left = (bodies.surface_normal[:, 0] < 0).astype(float)
    force, _ = fluid_force_and_moment(bodies, 1.0e5 * left, config)
    assert force[0, 0] > 0.0


def _touching_config_and_bodies():
    config = RigidConfig(dimension=2, body_count=2, particle_spacing=SPACING, plane_count=1, wall_particle_count=1)
    first = box_particles([0.0, 0.0], (3, 2), SPACING)
    second = box_particles([1.0, 0.0], (3, 2), SPACING)
    positions = np.concatenate([first, second])
    index = np.repeat([0, 1], len(first))
    return config, positions, index


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("density", [0.0, 2450.0], "density"),
        ("density", [-1.0, 2450.0], "density"),
        ("young_modulus", 0.0, "young_modulus"),
        ("wall_young_modulus", -3.0e10, "wall_young_modulus"),
        ("poisson_ratio", 0.5, "poisson_ratio"),
        ("poisson_ratio", -1.0, "poisson_ratio"),
        ("wall_poisson_ratio", 0.7, "wall_poisson_ratio"),
        ("contact_damping", -0.1, "contact_damping"),
    ],
)
def test_bad_material_parameters_are_refused(field, value, message):
    config, positions, index = _touching_config_and_bodies()
    bodies = make_bodies(positions, index, config)
    params = rigid_params(
        config,
        plane_point=[[0.0, -1.0]],
        plane_normal=[[0.0, 1.0]],
        wall_particle_position=[[5.0, 5.0]],
        **{field: value},
    )
    with pytest.raises(ValueError, match=message):
        validate(bodies, params, config)


def test_good_input_passes_and_touching_is_allowed():
    config, positions, index = _touching_config_and_bodies()
    bodies = make_bodies(positions, index, config)
    validate(
        bodies,
        rigid_params(
            config, plane_point=[[0.0, 0.0]], plane_normal=[[0.0, 1.0]], wall_particle_position=[[1.35, 0.05]]
        ),
        config,
    )


@pytest.mark.parametrize(
    "plane_y, wall, shift, message",
    [
        (0.01, [5.0, 5.0], 0.0, "overlaps plane 0"),
        (-1.0, [1.3, 0.1], 0.0, "overlaps fixed particle 0"),
        (-1.0, [5.0, 5.0], 0.75, "body 0 overlaps body 1"),
    ],
)
def test_bodies_overlapping_at_the_start_are_refused(plane_y, wall, shift, message):
    config, positions, index = _touching_config_and_bodies()
    positions = positions.copy()
    positions[index == 1, 0] -= shift
    bodies = make_bodies(positions, index, config)
    params = rigid_params(
        config, plane_point=[[0.0, plane_y]], plane_normal=[[0.0, 1.0]], wall_particle_position=[wall]
    )
    with pytest.raises(ValueError, match=message):
        validate(bodies, params, config)


def test_empty_body_and_bad_config_are_refused():
    config = RigidConfig(dimension=2, body_count=2, particle_spacing=SPACING)
    positions = box_particles([0.0, 0.0], (3, 2), SPACING)
    with pytest.raises(ValueError, match="empty body"):
        make_bodies(positions, np.zeros(len(positions), int), config)
    with pytest.raises(ValueError, match="dimension"):
        RigidConfig(dimension=4, body_count=1, particle_spacing=SPACING)
    with pytest.raises(ValueError, match="particle_spacing"):
        RigidConfig(dimension=2, body_count=1, particle_spacing=0.0)
    with pytest.raises(ValueError, match="body_count"):
        RigidConfig(dimension=2, body_count=0, particle_spacing=SPACING)
