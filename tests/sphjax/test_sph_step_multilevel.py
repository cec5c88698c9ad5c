"""The step with the multilevel preconditioner (``ISPHConfig.ppe_preconditioner = "multilevel"``):
the same flow as with Jacobi, to the solve's tolerance, in a fraction of the iterations."""

import dataclasses
import functools

import jax
import numpy as np

from sphjax import rollout, make_step
from sphjax.scenes import dam_break

STEPS = 30


@functools.lru_cache(maxsize=None)
def run(preconditioner: str):
    scene = dam_break(resolution=16, ppe_rtol=1e-5)
    config = dataclasses.replace(scene.config, ppe_preconditioner=preconditioner)
    final, diagnostics, failure = jax.jit(lambda s, p: rollout(make_step(config), s, p, STEPS))(
        scene.state, scene.params
    )
    return final, jax.tree_util.tree_map(np.asarray, diagnostics), failure


def test_multilevel_step_moves_the_water_as_the_jacobi_step():
    jacobi, _, _ = run("jacobi")
    multilevel, _, failure = run("multilevel")
    assert int(failure.kind) == 0
    fluid = np.asarray(jacobi.particles.is_fluid)
    speed = np.linalg.norm(np.asarray(jacobi.particles.velocity)[fluid], axis=1).max()
    difference = np.abs(np.asarray(multilevel.particles.velocity) - np.asarray(jacobi.particles.velocity))[fluid]
    assert difference.max() < 1e-4 * speed  # measured 1.2e-6
    pressure = np.asarray(jacobi.particles.pressure)[fluid]
    # measured: 1.7e-5 of the largest pressure
    np.testing.assert_allclose(np.asarray(multilevel.particles.pressure)[fluid], pressure, atol=2e-4 * pressure.max())


def test_multilevel_step_needs_a_fraction_of_the_jacobi_iterations():
    _, jacobi, _ = run("jacobi")
    _, multilevel, _ = run("multilevel")
    assert jacobi.ppe_converged.all() and multilevel.ppe_converged.all()
    assert multilevel.ppe_iterations.mean() < 0.3 * jacobi.ppe_iterations.mean()
