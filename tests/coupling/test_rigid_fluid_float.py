"""Two-way fluid–body coupling: a rectangle B = 2H of half the water's density floats in the ISPH tank.

The analytic reference is hydrostatic equilibrium: the draft of a body of density ρ_b is ρ_b H / ρ_w = H / 2.
Each run starts the body at that draft (upright, or tilted) and records the body's state after every step; the
mean draft over the second half is compared with H / 2 at the accuracy docs/accuracy.md ("Fluid–body coupling")
measured for that spacing, and every pressure solve must have converged.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from coupling.fluid import CoupledConfig, check_coupled, make_coupled_step
from coupling.scenes import floating_rectangle

DEPTH, BREADTH, HEIGHT = 0.4, 0.2, 0.1
DENSITY, WATER, GRAVITY = 500.0, 1000.0, 9.81
EQUILIBRIUM = DENSITY / WATER * HEIGHT  # the analytic draft, H / 2


def _float(spacing, seconds, tilt_deg=0.0):
    """The rectangle at ``spacing`` released at its equilibrium draft tilted by ``tilt_deg``, for ``seconds``.

    Returns the initial and final coupled states and per-step series (numpy arrays)."""
    state, params, config = floating_rectangle(DENSITY, spacing=spacing, depth=DEPTH, height=HEIGHT)
    bodies = eqx.tree_at(lambda b: b.orientation, state.bodies, jnp.full_like(state.bodies.orientation, math.radians(tilt_deg)))
    state = eqx.tree_at(lambda s: s.bodies, state, bodies)
    step = make_coupled_step(config)

    def one(carry, _):
        carry, d = step(carry, params)
        return carry, {
            "position": carry.bodies.position[0],
            "angle": carry.bodies.orientation[0],
            "lift": d.fluid_force[0, 1],
            "ppe_converged": d.fluid.ppe_converged,
            "rigid_success": d.rigid.success,
            "nonfinite": d.fluid.nonfinite,
            "out_of_domain": d.fluid.out_of_domain,
        }

    steps = int(round(seconds / config.fluid.dt))
    final, series = jax.jit(lambda s: jax.lax.scan(one, s, None, length=steps))(state)
    series = {name: np.asarray(value) for name, value in series.items()}
    series["time"] = (np.arange(steps) + 1) * config.fluid.dt
    series["draft"] = DEPTH - (series["position"][:, 1] - HEIGHT / 2)
    return state, final, series, config


def _assert_clean(series):
    assert not series["nonfinite"].any() and np.max(series["out_of_domain"]) == 0
    assert series["rigid_success"].all()
    assert series["ppe_converged"].all(), f"{int(np.sum(~series['ppe_converged']))} pressure solves missed ppe_rtol"


@pytest.fixture(scope="module")
def quarter():
    """dx = H/4 (the scene's default 0.025 m), upright, 2 s."""
    return _float(0.025, 2.0)


def test_rectangle_at_quarter_height_spacing_floats_upright_at_the_measured_draft(quarter):
    """dx = H/4: the mean draft over the second second is 45.5 mm against H/2 = 50 mm, −9.0 % (docs/accuracy.md,
    `python -m experiments.floating_box --spacing 0.025`, sampled every 20 ms; −9.17 % sampled every step here;
    the error falls to −1.3 % at H/8, checked below). The bound is that figure ± 2 points: a draft off by a
    factor ρ_w/ρ_b or 2 (a lost volume factor, a wrong density) cannot pass, nor can a change of the method's
    error at this spacing by a quarter of itself. Released upright, it rocks by up to 1.59° (measured): bound
    2°."""
    _, _, series, _ = quarter
    _assert_clean(series)
    late = series["time"] > series["time"][-1] / 2
    error = np.mean(series["draft"][late]) / EQUILIBRIUM - 1.0
    assert -0.11 < error < -0.07, f"mean draft error {error:+.2%} (measured −9.0 %)"
    assert np.degrees(np.abs(series["angle"]).max()) < 2.0


def test_lift_balances_the_weight_once_the_body_has_settled(quarter):
    """Over the second second the body is at rest on average, so the water's mean vertical force equals its weight
    ρ_b g B H = 98.1 N/m; the difference is m Δv / T, the momentum the body gains over the window, so this
    checks that the body has settled (the water's force is what the body integrator is driven by). Measured
    −0.32 % (−0.04 % at H/8); bound 1 %."""
    _, _, series, _ = quarter
    late = series["time"] > series["time"][-1] / 2
    weight = DENSITY * GRAVITY * BREADTH * HEIGHT
    assert np.mean(series["lift"][late]) == pytest.approx(weight, rel=0.01)


def test_body_particles_move_as_a_rigid_body(quarter):
    """Read from the fluid's particle array alone (not the rigid state): after 2 s of heave and rocking the body's
    particles keep every pairwise distance (measured to 9e-8 m; bound 1e-6 m, float32 positions of order 0.5 m),
    and their velocities are a rigid motion, u_i = T + ω × r_i: the relative velocity of any two is normal
    to their separation, (u_i − u_j)·(r_i − r_j) = 0 (measured 1.6e-7 of max|u_i − u_j| · max|r_i − r_j|; bound
    1e-5). A step that placed the particles or set their velocities other than as one rigid motion fails."""
    initial, final, series, config = quarter
    slots = np.asarray(config.body_slots)
    before = np.asarray(initial.fluid.particles.position)[slots]
    after = np.asarray(final.fluid.particles.position)[slots]
    distances = lambda x: np.linalg.norm(x[:, None] - x[None], axis=-1)
    np.testing.assert_allclose(distances(after), distances(before), atol=1e-6)
    assert not np.allclose(after, before, atol=1e-3)  # the body has moved
    velocity = np.asarray(final.fluid.particles.velocity)[slots]
    relative = velocity[:, None] - velocity[None]
    separation = after[:, None] - after[None]
    stretching = np.abs(np.sum(relative * separation, axis=-1))
    scale = np.linalg.norm(relative, axis=-1).max() * np.linalg.norm(separation, axis=-1).max()
    assert scale > 0
    assert stretching.max() < 1e-5 * scale  # measured 1.6e-7 of the scale (float32)


def test_mismatched_body_slots_are_refused():
    state, _, config = floating_rectangle(DENSITY)
    with pytest.raises(ValueError, match="body_slots"):
        check_coupled(state, CoupledConfig(fluid=config.fluid, rigid=config.rigid, body_slots=(0, 1)))


@pytest.fixture(scope="module")
def tilted_fine():
    """dx = H/8, released tilted by 10°, 2 s (what `python -m experiments.floating_box --spacing 0.0125
    --tilt-deg 10` runs)."""
    return _float(0.0125, 2.0, tilt_deg=10.0)


@pytest.mark.validate
def test_fine_rectangle_floats_at_half_draft_and_rights_itself(tilted_fine):
    """dx = H/8, tilted by 10°: the mean draft over the second second is H/2 within 3 % (measured −1.6 %,
    docs/accuracy.md; the draft error falls from −27 % at H/2 and −9.0 % at H/4, so this is the converging
    figure, margin 1.4 points). The rectangle turns back and rocks about upright: the largest angle after
    release is 8.0° (bound: below the 10° it started from), and the mean over the second second within 2°."""
    _, _, series, _ = tilted_fine
    _assert_clean(series)
    late = series["time"] > 1.0
    error = np.mean(series["draft"][late]) / EQUILIBRIUM - 1.0
    assert abs(error) < 0.03, f"mean draft error {error:+.2%} (measured −1.6 %)"
    angles = np.degrees(series["angle"])
    assert np.max(np.abs(angles)) < 10.0
    assert abs(np.mean(angles[late])) < 2.0
