"""The size of a particle step: the stability bounds and the adaptive step.

Three bounds limit the step of the ISPH scheme (h the smoothing length): the advective CFL
condition dt <= C h / u_max, viscous diffusion dt <= h^2 / (8 nu) and gravity
dt <= 0.15 sqrt(h / g) (the still tank of ``sphjax.scenes.hydrostatic_tank`` at dx = 2.5 cm runs
steadily at 0.15 sqrt(h / g) and loses particles through its walls at 0.25). At rest an adaptive
step sits at its gravity bound, taken as 0.1 sqrt(h / g): there the still tank's kinetic energy
stays within 1.5 times that of its fixed CFL step (at 0.15, 2.5 times).
A fixed step (``ISPHConfig.adaptive_dt = False``) is checked against them before the run with
``velocity_scale`` standing for u_max. An adaptive step is chosen inside the compiled loop at every
step from the largest speed of the particles at its start, so a run takes large steps while the
water is slow and no config field changes (nothing recompiles).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

VISCOUS_FACTOR = 0.125
GRAVITY_FACTOR = 0.15
ADAPTIVE_GRAVITY_FACTOR = 0.1
HORIZON_SLACK = 1e-4


def time_step_bounds(config, params) -> dict[str, float]:
    """Largest stable dt (s) by each criterion: advective CFL (at ``velocity_scale``), viscous
    diffusion, gravity."""
    h = config.smoothing_length
    nu = float(params.viscosity)
    g = float(np.linalg.norm(np.asarray(params.gravity)))
    return {
        "cfl": config.cfl_limit * h / config.velocity_scale,
        "viscous": VISCOUS_FACTOR * h**2 / nu if nu > 0 else math.inf,
        "gravity": GRAVITY_FACTOR * math.sqrt(h / g) if g > 0 else math.inf,
    }


def adaptive_step(config, params, speed_max: Float[Array, ""], time, horizon) -> Float[Array, ""]:
    """The step an adaptive run takes from ``time``: the smallest of ``config.dt`` (the largest step
    allowed), the viscous bound and the adaptive gravity bound for ``params``, and ``cfl_limit h / u`` with u the
    largest particle speed ``speed_max`` plus the speed gravity adds over the step those allow; where
    ``horizon`` is finite, that step is shortened to divide the time left to it into equal steps,
    so that no sliver of a step is left before it (a short step would apply the whole density
    relaxation, which scales as 1 / dt^2, at once). At the horizon the step is 0.

    It is held constant under differentiation (``stop_gradient``): a derivative through an adaptive
    run is that of the run with its step sizes fixed at the ones taken.
    """
    h = config.smoothing_length
    g = jnp.linalg.norm(params.gravity)
    nu = params.viscosity
    dt = jnp.minimum(config.dt, jnp.where(nu > 0, VISCOUS_FACTOR * h**2 / jnp.where(nu > 0, nu, 1.0), jnp.inf))
    dt = jnp.minimum(dt, jnp.where(g > 0, ADAPTIVE_GRAVITY_FACTOR * jnp.sqrt(h / jnp.where(g > 0, g, 1.0)), jnp.inf))
    speed = speed_max + g * dt
    dt = jnp.minimum(dt, config.cfl_limit * h / jnp.maximum(speed, 1e-30))
    remaining = jnp.maximum(horizon - time, 0.0)
    pieces = jnp.maximum(jnp.ceil(remaining / dt - HORIZON_SLACK), 1.0)
    dt = jnp.where(jnp.isfinite(remaining), jnp.minimum(dt, remaining / pieces), dt)
    return jax.lax.stop_gradient(dt)


def reached(time, horizon) -> Array:
    """Whether an adaptive run at ``time`` has reached ``horizon``, to within a few units of rounding
    of the time's precision (so that rounding never leaves a sliver of a step)."""
    time = jnp.asarray(time)
    eps = jnp.finfo(time.dtype).eps
    return time >= horizon - 16 * eps * jnp.maximum(1.0, jnp.abs(horizon))
