"""Gradients of a body's displacement and rotation through 60 contact-resolving steps against central finite differences.

The block is soft (E = 10 MPa) so that its impact on the bed lasts several steps; the finite-difference step is
1e-3 of the input's scale, large enough that the adaptive solver's step-size jitter (~1e-10) does not swamp it.
Reverse mode (jax.jacrev, recursive checkpointing, jax.checkpoint per step) and forward mode (jax.jacfwd,
RigidConfig.differentiation = "forward") are both checked.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from coupling import RigidConfig, box_particles, make_bodies, rigid_params, rollout

SPACING = 0.1
STEP = 2e-3
STEPS = 60
INPUTS = {"density": 600.0, "force": [30.0, 50.0], "velocity": [1.0, -0.6]}


def _displacement_function(config):
    positions = box_particles([0.0, 0.01], (4, 2), SPACING)
    bodies = make_bodies(positions, np.zeros(len(positions), int), config, angular_velocity=[0.6])
    params = rigid_params(
        config, young_modulus=1e7, contact_damping=0.2, plane_point=[[0.0, 0.0]], plane_normal=[[0.0, 1.0]]
    )

    def displacement(inputs):
        state = eqx.tree_at(lambda b: b.velocity, bodies, inputs["velocity"][None])
        varied = eqx.tree_at(lambda p: p.density, params, inputs["density"][None])
        final, trajectory = rollout(
            state,
            varied,
            config,
            dt=STEP,
            steps=STEPS,
            external_force=inputs["force"][None],
            checkpoint=config.differentiation == "reverse",
        )
        moved = jnp.concatenate([final.position[0] - bodies.position[0], final.orientation - bodies.orientation])
        return moved, trajectory.diagnostics

    return displacement


@pytest.fixture(scope="module")
def derivatives():
    with jax.enable_x64(True):
        config = RigidConfig(
            dimension=2,
            body_count=1,
            particle_spacing=SPACING,
            plane_count=1,
            relative_tolerance=1e-10,
            absolute_tolerance=1e-13,
            max_substeps=8192,
        )
        inputs = {name: jnp.asarray(value) for name, value in INPUTS.items()}
        displacement = jax.jit(_displacement_function(config))
        value, diagnostics = displacement(inputs)
        reverse = jax.jacrev(lambda x: displacement(x)[0])(inputs)
        forward_displacement = _displacement_function(dataclasses.replace(config, differentiation="forward"))
        forward = jax.jit(jax.jacfwd(lambda x: forward_displacement(x)[0]))(inputs)
        differences = {}
        for name, centre in inputs.items():
            columns = []
            for component in np.ndindex(centre.shape):
                h = 1e-3 * max(abs(float(centre[component])), 1.0)
                plus = {**inputs, name: centre.at[component].add(h)}
                minus = {**inputs, name: centre.at[component].add(-h)}
                columns.append((displacement(plus)[0] - displacement(minus)[0]) / (2 * h))
            differences[name] = np.stack(columns, axis=-1).reshape(value.shape + centre.shape)
        jacobians = {
            "reverse": {k: np.asarray(v) for k, v in reverse.items()},
            "forward": {k: np.asarray(v) for k, v in forward.items()},
        }
        return np.asarray(value), diagnostics, jacobians, differences


def test_the_run_hits_the_bed_and_rotates(derivatives):
    value, diagnostics, _, _ = derivatives
    assert bool(np.all(diagnostics.success))
    assert np.max(np.asarray(diagnostics.indentation)) > 0.0
    assert np.linalg.norm(value[:2]) > 0.05
    assert abs(value[2]) > 0.03


@pytest.mark.parametrize("mode", ["reverse", "forward"])
@pytest.mark.parametrize("name", ["density", "force", "velocity"])
def test_displacement_gradient_matches_central_differences(derivatives, mode, name):
    _, _, jacobians, differences = derivatives
    automatic = jacobians[mode][name].reshape(3, -1)
    numeric = differences[name].reshape(3, -1)
    assert np.all(np.linalg.norm(numeric, axis=0) > 0.0)
    error = np.linalg.norm(automatic - numeric, axis=0) / np.linalg.norm(numeric, axis=0)
    assert np.all(error <= 1e-3), (name, automatic, numeric)
