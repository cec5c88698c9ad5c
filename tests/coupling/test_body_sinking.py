"""A block denser than water sinks in the ISPH tank, lands on the bed and comes to rest, two-way coupled (float64).

`coupling.scenes.sinking_block`: a 0.1 m concrete square (2450 kg/m³) released 2 dx above the bed plane in still
water 0.3 m deep, Hertz contact with Hunt–Crossley damping c = 100 s/m. The bed plane lies 2 dx above the tank's
bottom wall, so two layers of water stay under the resting body and carry the pressure on its bottom face; the
contact force is then the submerged weight (ρ_b − ρ_w) g V. On a flush bed (no water beneath) it is instead the
weight plus the water resting on the body, W + ρ_w g (H − y_top) B, which is checked too.
"""

import jax
import numpy as np
import pytest

from coupling.fluid import make_coupled_step
from coupling.scenes import sinking_block

WATER, GRAVITY, DEPTH = 1000.0, 9.81, 0.3
SPACING = 0.025


def _run(seconds, **scene):
    """Run the scene for ``seconds``; per step: body position, velocity, angle, mean contact force, water force,
    indentation, and the failure flags."""
    with jax.enable_x64(True):
        state, params, config = sinking_block(spacing=SPACING, **scene)
        step = make_coupled_step(config)
        dt = config.fluid.dt

        def one(carry, _):
            carry, d = step(carry, params)
            bodies = carry.bodies
            return carry, {
                "position": bodies.position[0],
                "velocity": bodies.velocity[0],
                "angle": bodies.orientation[0],
                "contact": d.rigid.contact_impulse[0] / dt,
                "fluid": d.fluid_force[0],
                "indentation": d.rigid.indentation[0],
                "success": d.rigid.success,
                "ppe_converged": d.fluid.ppe_converged,
                "nonfinite": d.fluid.nonfinite,
                "out_of_domain": d.fluid.out_of_domain,
            }

        steps = int(seconds / dt)
        _, series = jax.jit(lambda s: jax.lax.scan(one, s, None, length=steps))(state)
        series = {name: np.asarray(value) for name, value in series.items()}
        series["time"] = (np.arange(steps) + 1) * dt
        series["start"] = np.asarray(state.bodies.position[0])
        series["bed"] = float(params.rigid.plane_point[0, 1])
        return series


@pytest.fixture(scope="module")
def concrete_block():
    return _run(2.0, density=2450.0)


def test_block_sinks_lands_and_comes_to_rest(concrete_block):
    s = concrete_block
    assert not s["nonfinite"].any() and s["out_of_domain"].max() == 0
    assert s["success"].all()
    assert s["ppe_converged"].all()
    late = s["time"] > s["time"][-1] / 2
    assert s["indentation"][0] < 0 < s["indentation"][late].min()
    assert s["indentation"][late].max() < 1e-3 * SPACING
    resting_height = s["bed"] + 0.05
    np.testing.assert_allclose(s["position"][late, 1], resting_height, atol=1e-5)
    last = s["time"] > 0.75 * s["time"][-1]
    assert np.abs(s["velocity"][last, 1]).max() < 1e-4
    # frictionless planes: nothing holds the block against the tank's residual currents but their weakness
    assert np.abs(s["velocity"][last, 0]).max() < 2e-3
    assert abs(s["position"][-1, 0] - s["start"][0]) < 1e-3
    assert np.abs(s["angle"]).max() < 1e-3


def test_resting_contact_force_is_the_submerged_weight(concrete_block):
    """Measured −0.9 % (141.02 against 142.25 N/m, docs/accuracy.md "A block sinking onto the bed"; −1.5 % with
    three layers of water beneath instead of two): bound 2 %."""
    s = concrete_block
    late = s["time"] > s["time"][-1] / 2
    submerged = (2450.0 - WATER) * GRAVITY * 0.1 * 0.1
    assert np.mean(s["contact"][late, 1]) == pytest.approx(submerged, rel=0.02)
    assert np.abs(np.mean(s["contact"][late, 0])) < 1e-6 * submerged


def test_on_a_flush_bed_the_water_above_presses_the_block_down():
    """Measured −0.9 % over this 1 s run (−1.2 % over 2 s, docs/accuracy.md): bound 2 %."""
    s = _run(1.0, density=2000.0, bed_level=0.0)
    assert s["success"].all() and not s["nonfinite"].any()
    assert s["ppe_converged"].all()
    late = s["time"] > s["time"][-1] / 2
    weight = 2000.0 * GRAVITY * 0.1 * 0.1
    above = WATER * GRAVITY * (DEPTH - 0.1) * 0.1
    assert np.mean(s["contact"][late, 1]) == pytest.approx(weight + above, rel=0.02)
    assert np.mean(s["fluid"][late, 1]) < 0.0
