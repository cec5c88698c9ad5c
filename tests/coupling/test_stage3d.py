"""The 3D bridge stage: a short span between its piers in a closed channel, at 1 m spacing.

One stage and one compiled step serve every check: with its water taken away and a dry inflow the
deck must rest on its bearing pads; with them, the water must enter, reach the deck and stay finite.
"""


import equinox as eqx
import jax
import numpy as np
import pytest

from coupling.bridge import BridgeSpan, deck_3d
from coupling.interface import constant_inflow
from coupling.rigid import rotation_matrix
from coupling.scene_config import DeckConfig, ParticleStageConfig
from coupling.stage import WaterBody, WaterProfile, build_stage
from coupling.stage3d import bearing_pads, build_stage_3d
from sphjax import BODY, FLUID, INFLOW, WALL, rollout

SPACING = 1.0
WIDTH = 12.0
SURFACE = 4.0
SPEED = 4.0
STEPS = 24
GEOMETRY = {"span_length": 6.0, "deck_bottom_height": 3.0, "pier_cap_depth": 1.0, "still_water_depth": 0.5}


def channel(width=WIDTH):
    return ParticleStageConfig(
        name="span", spacing=SPACING, length=24.0, height=12.0, width=width, face=0.0, outflow=22.0, cfl=0.2
    )


def deck_config(y=None):
    return DeckConfig(
        x=14.0, y=y, damping=0.05, relative_tolerance=1e-4, absolute_tolerance=1e-7, geometry=dict(GEOMETRY)
    )


def inflow(surface=SURFACE, speed=SPEED):
    return constant_inflow(surface, speed, 1.0, transverse=(0.0, WIDTH))


@pytest.fixture(scope="module")
def built():
    stage = build_stage_3d(
        channel(), inflow(), duration=1.0, water=(WaterBody(x=(0.0, 10.0), z=(0.0, SURFACE), speed=SPEED),), deck=deck_config()
    )
    step = stage.make_step(stage.fluid_config)
    run = jax.jit(lambda state, params: rollout(step, state, params, STEPS))
    return stage, run


def test_stage_builds_channel_piers_deck_and_buffer(built):
    stage, _ = built
    particles = stage.state.fluid.particles
    kind, position = np.asarray(particles.kind), np.asarray(particles.position)
    fluid = position[np.asarray(particles.is_fluid)]
    assert fluid[:, 1].min() > 0 and fluid[:, 1].max() < WIDTH
    walls = position[kind == WALL]
    assert np.sum(walls[:, 1] < 0) > 0 and np.sum(walls[:, 1] > WIDTH) > 0  # side walls
    assert np.isclose(walls[:, 1].min(), -2.5) and np.isclose(walls[:, 1].max(), WIDTH + 2.5)  # three layers
    buffer = position[kind == INFLOW]
    assert np.isclose(buffer[:, 1].min(), 0.5) and np.isclose(buffer[:, 1].max(), WIDTH - 0.5)
    assert stage.inflow.transverse == (0.0, WIDTH)
    body = position[kind == BODY]
    span = stage.span
    assert np.isclose(body[:, 1].min(), 3.5) and np.isclose(body[:, 1].max(), 8.5)  # 6 m span centred at y = 6
    assert stage.deck_mass == pytest.approx(span.mass, rel=1e-6)  # nominal mass, not the lattice's
    # the piers are walls of the water: their columns stand on the bed under the span's ends
    column = stage.structure[(stage.structure[:, 2] < 1.0) & (np.abs(stage.structure[:, 0] - 14.0) < 2.0)]
    assert set(np.unique(column[:, 1])) == {2.5, 3.5, 8.5, 9.5}
    assert stage.coupled.rigid.wall_particle_count > 0 and stage.coupled.rigid.plane_count == 1


def test_each_girder_bottom_over_a_pier_rests_in_a_dimple_of_four_pads():
    span = BridgeSpan.from_dict(GEOMETRY)
    pads = bearing_pads(span, SPACING)
    deck = deck_3d(span, SPACING)
    bottom = deck[deck[:, 2] < span.deck_bottom_height + SPACING]
    held = bottom[(bottom[:, 1] < 1.0) | (bottom[:, 1] > span.span_length - 1.0)]  # over the piers' deck-side halves
    assert len(held) == 2 * 5 and len(pads) == 4 * len(held)  # five girders at each end, one 1 m row each
    distance = np.linalg.norm(held[:, None, :] - pads[None, :, :], axis=-1)
    assert np.allclose(np.sort(distance, axis=1)[:, :4], SPACING)  # touching four pads ...
    assert np.all(np.sort(distance, axis=1)[:, 4:] > 1.2 * SPACING)  # ... and no other
    assert np.all(pads[:, 2] < span.deck_bottom_height) and np.all(pads[:, 2] > span.pier_top_height - SPACING)


def test_deck_rests_on_its_bearings_without_water(built):
    stage, run = built
    particles = stage.state.fluid.particles
    still = eqx.tree_at(lambda s: s.fluid.particles.active, stage.state, particles.active & (particles.kind != FLUID))
    dry = eqx.tree_at(lambda p: p.series, stage.params, inflow(surface=-1.0, speed=0.0))
    final, (_, inflow_diagnostics), _ = run(still, dry)
    bodies = final.bodies
    displacement = np.asarray(bodies.position[0] - stage.state.bodies.position[0])
    assert np.all(np.isfinite(displacement))
    assert np.max(np.abs(displacement)) < 0.01 * SPACING
    rotation = np.asarray(rotation_matrix(bodies.orientation, 3)[0])
    assert np.degrees(np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1, 1))) < 0.1
    assert int(np.sum(inflow_diagnostics.emitted)) == 0


def test_inflow_reaches_the_deck_and_stays_finite(built):
    stage, run = built
    final, (diagnostics, inflow_diagnostics), _ = run(stage.state, stage.params)
    fluid = diagnostics.fluid
    assert not np.any(np.asarray(fluid.nonfinite)) and not np.any(np.asarray(fluid.out_of_domain))
    assert not np.any(np.asarray(fluid.neighbor_overflow))
    assert bool(np.all(np.asarray(diagnostics.rigid.success)))
    assert int(np.sum(inflow_diagnostics.emitted)) > 0 and not np.any(np.asarray(inflow_diagnostics.pool_exhausted))
    particles = final.fluid.particles
    position = np.asarray(particles.position)
    water = position[np.asarray(particles.is_fluid)]
    deck = position[np.asarray(particles.kind) == BODY]
    near = np.min(np.linalg.norm(water[:, None, :] - deck[None, :, :], axis=-1), axis=0)
    assert np.sum(near < 2.0 * SPACING) > 10  # wetted deck particles
    force = np.asarray(diagnostics.fluid_force)[:, 0]
    assert np.max(force[:, 0]) > 0.05 * stage.deck_mass * 9.81  # the water pushes landward
    assert np.all(np.isfinite(np.asarray(final.bodies.position)))


def test_refuses_a_2d_stage_and_piers_outside_the_channel():
    with pytest.raises(ValueError, match="particles.width"):
        build_stage_3d(channel(width=None), inflow(), duration=1.0)
    with pytest.raises(ValueError, match="deck.y"):
        build_stage_3d(channel(), inflow(), duration=1.0, deck=deck_config(y=3.0))


def test_build_stage_builds_a_3d_stage_as_build_stage_3d_does(built):
    stage, _ = built
    water = (WaterBody(x=(0.0, 10.0), z=(0.0, SURFACE), speed=SPEED),)
    same = build_stage(channel(), inflow(), duration=1.0, water=water, deck=deck_config())
    assert same.fluid_config == stage.fluid_config and same.inflow == stage.inflow
    for a, b in zip(jax.tree_util.tree_leaves(same.state), jax.tree_util.tree_leaves(stage.state)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert np.array_equal(same.structure, stage.structure) and same.deck_mass == stage.deck_mass


def test_build_stage_refuses_what_its_dimension_lacks():
    profile = WaterProfile(x=np.array([0.0, 22.0]), surface=np.array([2.0, 2.0]), velocity=np.zeros(2))
    with pytest.raises(ValueError, match="series"):
        build_stage(channel(), None, duration=1.0)
    with pytest.raises(ValueError, match="profile: only in 2D"):
        build_stage(channel(), inflow(), duration=1.0, profile=profile)
    with pytest.raises(ValueError, match="pier: only in 2D"):
        build_stage(channel(), inflow(), duration=1.0, pier="full")
    with pytest.raises(ValueError, match="wall_top: only in 3D"):
        build_stage(channel(width=None), constant_inflow(SURFACE, SPEED, 1.0), duration=1.0, wall_top=8.0)
