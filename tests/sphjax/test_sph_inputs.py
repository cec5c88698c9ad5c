"""Bad input is refused before compilation, with the field and the bound named."""

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import pytest

from sphjax import ISPHConfig, check_inputs, simulate
from sphjax.scenes import hydrostatic_tank

SCENE = hydrostatic_tank(spacing=0.1, depth=0.3, width=0.3)


def config_with(**changes):
    values = {f.name: getattr(SCENE.config, f.name) for f in dataclasses.fields(ISPHConfig)}
    values.update(changes)
    return ISPHConfig(**values)


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"spacing": 0.0}, "spacing"),
        ({"spacing": -0.1}, "spacing"),
        ({"dt": float("nan")}, "dt"),
        ({"dim": 4}, "dim"),
        ({"smoothing_ratio": 3.0}, "smoothing_ratio"),
        ({"kernel": "gauss"}, "kernel"),
        ({"neighbor_capacity": -1}, "neighbor_capacity"),
        ({"ppe_rtol": 2.0}, "ppe_rtol"),
        ({"domain_lo": (0.0,)}, "domain_lo"),
        ({"wall_contact": 1}, "wall_contact"),
        ({"free_surface": "flagged"}, "free_surface"),
    ],
)
def test_invalid_config_is_refused(changes, field):
    with pytest.raises(ValueError, match=field):
        config_with(**changes)


def test_unknown_key_is_refused():
    with pytest.raises(ValueError, match="unknown ISPHConfig key"):
        ISPHConfig.from_dict({"dim": 2, "spacing": 0.1, "speling": 1})


def test_time_step_above_bound_is_refused_with_bound():
    config = dataclasses.replace(SCENE.config, dt=1.0)
    with pytest.raises(ValueError, match=r"dt: .* exceeds the stable bound"):
        check_inputs(SCENE.state, SCENE.params, config)


def test_nan_param_is_refused():
    params = eqx.tree_at(lambda p: p.relaxation, SCENE.params, jnp.asarray(float("nan")))
    with pytest.raises(ValueError, match="params.relaxation"):
        simulate(SCENE.state, params, SCENE.config, steps=1, progress=False)


def test_relaxation_outside_unit_interval_is_refused():
    params = eqx.tree_at(lambda p: p.relaxation, SCENE.params, jnp.asarray(1.5))
    with pytest.raises(ValueError, match=r"relaxation: alpha must lie in \[0, 1\]"):
        check_inputs(SCENE.state, params, SCENE.config)


def test_particles_outside_domain_are_refused():
    position = SCENE.state.particles.position.at[0].set(jnp.asarray([5.0, 5.0]))
    state = eqx.tree_at(lambda s: s.particles.position, SCENE.state, position)
    with pytest.raises(ValueError, match="outside the domain"):
        check_inputs(state, SCENE.params, SCENE.config)


def test_too_small_capacity_is_refused():
    from sphjax import make_particles

    with pytest.raises(ValueError, match="capacity"):
        make_particles([[0.1, 0.1], [0.2, 0.2]], capacity=1)
