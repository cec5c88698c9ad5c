"""The coupling interface driven by an analytic hydrostatic field: a floating rectangle's draft, heave and roll.

Stands in for the fluid: each step samples p = ρ_w g max(H_w − y, 0) at the surface points, sums the force and moment
with `fluid_force_and_moment` and advances the body with `advance_bodies`, exactly as a fluid step would.
The roll period is 2.2 % short of the small-angle value at 10°: about half from the wall-sided box stiffening
(GM + BM tan²θ / 2) and half from sampling partly wetted faces at one point.  Holding the force over a step
makes the roll amplitude grow in proportion to Δt (2.4 % over 2 s at Δt = 2 ms).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from coupling import (
    RigidConfig,
    advance_bodies,
    box_particles,
    fluid_force_and_moment,
    make_bodies,
    particle_stiffness,
    rigid_params,
    surface_points,
)

SPACING = 0.05
WIDTH, HEIGHT = 0.8, 0.4
WATER, BODY, GRAVITY = 1000.0, 500.0, 9.81
LEVEL = 1.0
STEP = 0.002
STEPS = 1000


@pytest.fixture(scope="module")
def floating():
    config = RigidConfig(dimension=2, body_count=1, particle_spacing=SPACING)
    counts = (round(WIDTH / SPACING), round(HEIGHT / SPACING))
    positions = box_particles([0.0, 0.0], counts, SPACING)
    bodies = make_bodies(positions, np.zeros(len(positions), int), config)
    params = rigid_params(config, density=BODY)

    def fluid_step(state, _):
        pressure = WATER * GRAVITY * jnp.maximum(LEVEL - surface_points(state, config)[:, 1], 0.0)
        force, moment = fluid_force_and_moment(state, pressure, config)
        state, diagnostics = advance_bodies(state, force, moment, params, config, STEP)
        return state, (state.position[0], state.orientation[0], diagnostics.success)

    run = jax.jit(lambda state: jax.lax.scan(fluid_step, state, None, length=STEPS)[1])

    def start(centre_height, angle):
        return eqx.tree_at(
            lambda b: (b.position, b.orientation), bodies, (jnp.array([[1.0, centre_height]]), jnp.array([angle]))
        )

    return run, start


def _half_periods(signal):
    crossings = np.flatnonzero(np.diff(np.sign(signal)) != 0)
    times = [STEP * (i + 1 + signal[i] / (signal[i] - signal[i + 1])) for i in crossings]
    return np.diff(times)


def test_half_density_rectangle_floats_at_half_its_height_with_the_hydrostatic_heave_period(floating):
    run, start = floating
    # a draft of H/2 puts the centre at the water level; start 2 cm above it
    position, _, success = run(start(LEVEL + 0.02, 0.0))
    assert bool(np.all(success))
    height = np.asarray(position[:, 1])
    draft_midway = LEVEL - (0.5 * (height.max() + height.min()) - HEIGHT / 2)
    assert abs(draft_midway / (HEIGHT / 2) - 1.0) < 0.01
    period = 2.0 * np.pi * np.sqrt(BODY * HEIGHT / (WATER * GRAVITY))
    half = _half_periods(height - LEVEL)
    assert len(half) >= 3
    np.testing.assert_allclose(half, period / 2, rtol=1e-3)


def test_wide_rectangle_tilted_by_ten_degrees_rights_itself_with_the_metacentric_roll_period(floating):
    run, start = floating
    tilt = np.deg2rad(10.0)
    _, angle, success = run(start(LEVEL, tilt))
    assert bool(np.all(success))
    angle = np.asarray(angle)
    assert np.max(np.abs(angle)) < 1.05 * tilt
    assert angle.min() < -0.8 * tilt
    metacentric_height = HEIGHT / 4 + WIDTH**2 / (12 * HEIGHT / 2) - HEIGHT / 2
    radius_of_gyration2 = (WIDTH**2 + HEIGHT**2) / 12
    period = 2.0 * np.pi * np.sqrt(radius_of_gyration2 / (GRAVITY * metacentric_height))
    half = _half_periods(angle)
    assert len(half) >= 2
    np.testing.assert_allclose(half, period / 2, rtol=0.03)


def test_dense_block_sinks_and_rests_on_the_bed_carrying_its_submerged_weight(x64):
    # float64: the resting indentation (1.4 µm) is only ~200 float32 steps of the block's height above the bed
    config = RigidConfig(dimension=2, body_count=1, particle_spacing=SPACING, plane_count=1)
    counts = (8, 3)
    positions = box_particles([0.0, 0.01], counts, SPACING)
    bodies = make_bodies(positions, np.zeros(len(positions), int), config)
    density = 2450.0
    params = rigid_params(
        config, density=density, contact_damping=100.0, plane_point=[[0.0, 0.0]], plane_normal=[[0.0, 1.0]]
    )
    depth = 2.0

    def fluid_step(state, _):
        pressure = WATER * GRAVITY * jnp.maximum(depth - surface_points(state, config)[:, 1], 0.0)
        force, moment = fluid_force_and_moment(state, pressure, config)
        state, diagnostics = advance_bodies(state, force, moment, params, config, 1e-3)
        return state, diagnostics

    final, diagnostics = jax.jit(lambda state: jax.lax.scan(fluid_step, state, None, length=400))(bodies)
    assert bool(np.all(diagnostics.success))
    submerged_weight = (density - WATER) * GRAVITY * np.prod(counts) * SPACING**2
    np.testing.assert_allclose(diagnostics.contact_force[-1, 0], [0.0, submerged_weight], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(diagnostics.contact_impulse[-1, 0] / 1e-3, [0.0, submerged_weight], rtol=1e-6, atol=1e-6)
    assert float(jnp.max(jnp.abs(final.velocity))) < 1e-9
    stiffness = counts[0] * float(particle_stiffness(params, config)[0][0]) / SPACING
    np.testing.assert_allclose(diagnostics.indentation[-1, 0], (submerged_weight / stiffness) ** (2 / 3), rtol=1e-5)
