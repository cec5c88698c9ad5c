"""Failure records of the coupled runs: an exhausted inflow pool from ``stage_runner`` (and ``run_stage``'s error),
a failed body solve from a rollout of the coupled step, each at the step and on the body where it happened, in a
single run and in one ``jax.vmap`` whose other member does not fail."""

import types

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from coupling import RigidConfig, make_bodies, rigid_params
from coupling.fluid import CoupledConfig, CoupledParams, CoupledState, check_coupled, make_coupled_step
from coupling.interface import InflowConfig, InflowParams, constant_inflow, inflow_lattice, make_inflow_step
from coupling.pipeline import run_stage, stage_runner
from sphjax import BODY, FailureKind, ISPHConfig, SimulationError, default_params, initial_state, rollout
from sphjax import lattice_block, make_particles, make_step, wall_layers
from sphjax.scenes import hydrostatic_tank

SPACING = 0.02
DEPTH, SPEED, SLOW, TOP = 0.06, 1.5, 0.3, 0.12
POOL = 7
INFLOW_STEPS = 60


def _channel(pool: int):
    bed = lattice_block([-0.1, -3 * SPACING], [0.55, 0.0], SPACING)
    buffer = inflow_lattice(SPACING, 0.0, 0.0, TOP)
    particles = make_particles(
        np.zeros((0, 2)), bed, inflow_position=buffer, capacity=len(bed) + len(buffer) + pool
    )
    inflow = InflowConfig(
        spacing=SPACING, face=0.0, outflow=0.45, bed=0.0, top=TOP, first_slot=len(bed), count=len(buffer)
    )
    scale = 2.2 * SPEED + 2 * np.sqrt(9.81 * TOP)
    config = ISPHConfig(
        dim=2, spacing=SPACING, domain_lo=(-0.2, -0.1), domain_hi=(0.65, 0.4), dt=0.2 * 1.3 * SPACING / scale,
        velocity_scale=scale,
    )
    params = InflowParams(inner=default_params(2), series=constant_inflow(DEPTH, SPEED, 1.0))
    make = lambda fluid: make_inflow_step(make_step(fluid), inflow, fluid.dt)
    return types.SimpleNamespace(state=initial_state(particles), params=params, fluid_config=config, make_step=make)


def _series(speed):
    return constant_inflow(DEPTH, speed, 1.0)


@pytest.fixture(scope="module")
def pool():
    """The first step whose emissions outnumber the free slots of a pool of POOL, from a run with room to spare."""
    roomy = _channel(200)
    _, (_, inflow), _ = jax.jit(lambda s: rollout(roomy.make_step(roomy.fluid_config), s, roomy.params, INFLOW_STEPS))(
        roomy.state
    )
    emitted, returned = np.asarray(inflow.emitted), np.asarray(inflow.absorbed + inflow.outflow)
    free = POOL - np.concatenate([[0], np.cumsum(emitted - returned)[:-1]])
    expected = int(np.flatnonzero(emitted > free)[0]) + 1
    stage = _channel(POOL)
    run = stage_runner(stage, INFLOW_STEPS)
    single = jax.jit(run)(_series(SPEED))
    batch = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), _series(SLOW), _series(SPEED))
    return stage, expected, single, jax.jit(jax.vmap(run))(batch)


def test_exhausted_pool_is_reported_by_stage_runner_at_its_step(pool):
    _, expected, (final, _, failure), (batched_final, _, batched) = pool
    assert expected > 20
    assert (int(failure.kind), int(failure.step), int(failure.index)) == (FailureKind.POOL_EXHAUSTED, expected, -1)
    assert int(final.step) == expected - 1
    assert batched.kind.tolist() == [FailureKind.NONE, FailureKind.POOL_EXHAUSTED]
    assert batched.step.tolist() == [-1, expected]
    assert batched_final.step.tolist() == [INFLOW_STEPS, expected - 1]


def test_run_stage_raises_on_the_exhausted_pool_with_its_step(pool):
    stage, expected, _, _ = pool
    with pytest.raises(SimulationError, match=f"no free particle slot at step {expected};") as caught:
        run_stage(
            stage.make_step, stage.state, stage.params, stage.fluid_config, steps=INFLOW_STEPS, chunk=20, progress=False
        )
    assert caught.value.step == expected
    assert int(caught.value.state.step) == (expected - 1) // 20 * 20


BODY_SPACING = 0.05
HEALTHY, NAN_MASS, IMPACT = range(3)
IMPACT_STEP = 6
BODY_STEPS = 10
FALL_SPEED = 1.0


def _bodies_scene(clearance: float, max_substeps: int):
    """Two 2 x 2 particle blocks over the bed of a dry-bottomed tank with a little water in its left corner;
    body 1 falls at FALL_SPEED from ``clearance`` above the bed plane, body 0 from 0.3 m."""
    dx = BODY_SPACING
    water = lattice_block([0.0, 0.0], [0.2, 0.1], dx)
    blocks = [
        lattice_block([x - dx, bottom], [x + dx, bottom + 2 * dx], dx) for x, bottom in ((0.5, 0.3), (0.8, clearance))
    ]
    walls = wall_layers([0.0, 0.0], [1.0, 0.6], dx)
    particles = make_particles(water, walls, body_position=np.concatenate(blocks))
    rigid = RigidConfig(dimension=2, body_count=2, particle_spacing=dx, plane_count=1, max_substeps=max_substeps)
    fluid = ISPHConfig(
        dim=2, spacing=dx, domain_lo=(-0.2, -0.2), domain_hi=(1.2, 0.8), dt=0.2 * 1.3 * dx / 2.0, velocity_scale=2.0
    )
    slots = tuple(int(i) for i in np.flatnonzero(np.asarray(particles.kind) == BODY))
    config = CoupledConfig(fluid=fluid, rigid=rigid, body_slots=slots)
    bodies = make_bodies(np.concatenate(blocks), np.repeat([0, 1], 4), rigid, velocity=[[0.0, 0.0], [0.0, -FALL_SPEED]])
    params = CoupledParams(
        fluid=default_params(2), rigid=rigid_params(rigid, plane_point=[[0.0, 0.0]], plane_normal=[[0.0, 1.0]])
    )
    state = CoupledState(fluid=initial_state(particles), bodies=bodies)
    check_coupled(state, config, params)
    return state, params, config


@pytest.fixture(scope="module")
def bodies():
    """Members: nothing wrong (body 1 starts high); body 1 of NaN density; body 1 reaching the bed plane during step
    IMPACT_STEP of a free fall, with too few sub-steps allowed to resolve the impact."""
    dt = 0.2 * 1.3 * BODY_SPACING / 2.0
    t = (IMPACT_STEP - 0.5) * dt
    low = FALL_SPEED * t + 0.5 * 9.81 * t**2
    healthy, params, config = _bodies_scene(0.2, max_substeps=4)
    falling, _, _ = _bodies_scene(low, max_substeps=4)
    poisoned = eqx.tree_at(lambda p: p.rigid.density, params, params.rigid.density.at[1].set(jnp.nan))
    states = jax.tree_util.tree_map(lambda *x: jnp.stack(x), healthy, healthy, falling)
    batch = jax.tree_util.tree_map(lambda *x: jnp.stack(x), params, poisoned, params)
    run = lambda s, p: rollout(make_coupled_step(config), s, p, BODY_STEPS)
    batched = jax.jit(jax.vmap(run))(states, batch)
    single = jax.jit(run)
    return batched, {NAN_MASS: single(healthy, poisoned), IMPACT: single(falling, params)}


def _record(failure, member=None):
    pick = (lambda leaf: int(leaf)) if member is None else (lambda leaf: int(leaf[member]))
    return tuple(pick(leaf) for leaf in (failure.kind, failure.step, failure.index))


def test_body_of_nan_density_fails_its_solve_and_is_named(bodies):
    (_, _, batched), single = bodies
    expected = (FailureKind.BODY_SOLVE_FAILED, 1, 1)
    assert _record(single[NAN_MASS][2]) == expected
    assert _record(batched, NAN_MASS) == expected
    assert _record(batched, HEALTHY) == (FailureKind.NONE, -1, -1)


def test_impact_beyond_max_substeps_fails_at_its_step_and_keeps_the_last_good_state(bodies):
    (final, diagnostics, batched), single = bodies
    expected = (FailureKind.BODY_SOLVE_FAILED, IMPACT_STEP, -1)
    assert _record(single[IMPACT][2]) == expected
    assert _record(batched, IMPACT) == expected
    assert np.asarray(diagnostics.rigid.success)[IMPACT, : IMPACT_STEP - 1].all()
    assert int(final.fluid.step[IMPACT]) == IMPACT_STEP - 1
    assert int(final.fluid.step[HEALTHY]) == BODY_STEPS


def test_run_stage_ends_at_the_last_step_before_a_listed_particle_leaves():
    scene = hydrostatic_tank(spacing=0.04, depth=0.16, width=0.16)
    leaving, at = 5, 6

    def make(fluid):
        step = make_step(fluid)

        def jumping(state, params):
            lifted = state.particles.position.at[leaving, 1].add(jnp.where(state.step + 1 == at, 10.0, 0.0))
            return step(eqx.tree_at(lambda s: s.particles.position, state, lifted), params)

        return jumping

    result = run_stage(
        make, scene.state, scene.params, scene.config, steps=8, chunk=4, progress=False, ends_when_leaving=(leaving,)
    )
    assert result.ended == f"particle {leaving} of the body left the domain at step {at}"
    assert int(result.state.step) == at - 1 == result.steps
    with pytest.raises(SimulationError, match=f"outside the domain at step {at} .* particle {leaving};"):
        run_stage(make, scene.state, scene.params, scene.config, steps=8, chunk=4, progress=False)
