"""The sinking block and the coupled step's stability extremes, run and measured.

:func:`run` releases a block denser than water in the ISPH tank of :func:`coupling.scenes.sinking_block` and
measures how it comes to rest on the bed: the contact force averaged over the second half of the run against
the submerged weight (ρ_b − ρ_w) g V ("submerged_weight_N_per_m"), or, with no water under the body (the bed
plane flush with the wall), against W + ρ_w g (H − y_top) B ("flush_bed_reference_N_per_m"), the water's
vertical force, the final speed and height above the bed, and the wall time. :func:`extreme` runs one case of
:data:`EXTREMES` (those of tests/coupling/test_body_extremes.py) and reports failed body solves, particles out
of the domain or past a wall's first layer, the deepest indentation and the largest body speed.
"""

import time

import jax
import numpy as np

from .fluid import make_coupled_step
from .scenes import floating_rectangle, sinking_block

WATER_DENSITY = 1000.0
GRAVITY = 9.81
BREADTH, HEIGHT, DEPTH = 0.1, 0.1, 0.3
SCENES = {"floating_rectangle": floating_rectangle, "sinking_block": sinking_block}


def run(*, spacing: float, density: float, gap_layers: int, seconds: float) -> tuple[dict, dict]:
    """Run the sinking block (0.1 m × 0.1 m of ``density`` kg/m³, released 2 ``spacing`` above a bed plane
    ``gap_layers`` layers above the tank's floor, in water 0.3 m deep) for ``seconds`` s.

    Returns (metrics, series): the metrics (the figures of the module docstring, forces in N per metre of depth,
    with the run's spacing, steps and dtype) and the time series ``time``, ``contact`` (the bed's contact force, step mean) and ``fluid``
    (the water's vertical force), NumPy arrays. ``failure`` is None, or says that a particle left the domain or
    the body's solve failed."""
    started = time.perf_counter()
    state, params, config = sinking_block(
        density,
        spacing=spacing,
        depth=DEPTH,
        breadth=BREADTH,
        height=HEIGHT,
        bed_level=gap_layers * spacing,
        clearance=2 * spacing,
    )
    step = make_coupled_step(config)
    dt = config.fluid.dt
    steps = round(seconds / dt)
    final, diagnostics = jax.jit(lambda s: jax.lax.scan(lambda c, _: step(c, params), s, None, length=steps))(state)
    diagnostics = jax.tree.map(np.asarray, diagnostics)
    wall = time.perf_counter() - started
    t = (np.arange(steps) + 1) * dt
    contact = diagnostics.rigid.contact_impulse[:, 0, 1] / dt
    fluid = diagnostics.fluid_force[:, 0, 1]
    late = t > t[-1] / 2
    submerged = (density - WATER_DENSITY) * GRAVITY * BREADTH * HEIGHT
    bed = gap_layers * spacing
    failure = None
    if diagnostics.fluid.nonfinite.any() or diagnostics.fluid.out_of_domain.max() > 0:
        failure = "a particle left the domain or became non-finite"
    elif not diagnostics.rigid.success.all():
        failure = f"the body's ODE solve failed at {int((~diagnostics.rigid.success).sum())} steps"
    metrics = {
        "spacing_m": spacing,
        "density_kg_m3": density,
        "gap_layers": gap_layers,
        "time_s": float(t[-1]),
        "steps": steps,
        "dtype": str(np.asarray(state.bodies.position).dtype),
        "submerged_weight_N_per_m": submerged,
        "flush_bed_reference_N_per_m": density * GRAVITY * BREADTH * HEIGHT
        + WATER_DENSITY * GRAVITY * (DEPTH - bed - HEIGHT) * BREADTH,
        "mean_contact_force_N_per_m": float(np.mean(contact[late])),
        "contact_force_error": float(np.mean(contact[late]) / submerged - 1.0),
        "contact_force_std_N_per_m": float(np.std(contact[late])),
        "mean_fluid_force_N_per_m": float(np.mean(fluid[late])),
        "buoyancy_N_per_m": WATER_DENSITY * GRAVITY * BREADTH * HEIGHT,
        "final_speed_m_s": float(np.linalg.norm(np.asarray(final.bodies.velocity[0]))),
        "final_height_above_bed_m": float(final.bodies.position[0, 1]) - bed - HEIGHT / 2,
        "max_substeps": int(diagnostics.rigid.substeps.max()),
        "failure": failure,
        "wall_time_s": wall,
    }
    series = {"time": t, "contact": contact, "fluid": fluid}
    return metrics, series


EXTREMES = {
    "density ratio 0.1 (floating)": ("floating_rectangle", {"density": 100.0}),
    "density ratio 10": ("sinking_block", {"density": 10000.0}),
    "impact at 20 m/s on the bed": (
        "sinking_block",
        {"density": 2450.0, "velocity": (0.0, -20.0), "clearance": 0.0, "freeboard": 1.5},
    ),
    "touching a side wall and the bed at t = 0": (
        "sinking_block",
        {"density": 2000.0, "offset": -0.25, "clearance": 0.0},
    ),
}


def extreme(name: str, steps: int = 200) -> dict:
    """Run one case of EXTREMES for ``steps`` coupled steps; returns its outcome."""
    started = time.perf_counter()
    scene, kwargs = EXTREMES[name]
    state, params, config = SCENES[scene](**kwargs)
    step = make_coupled_step(config)

    def one(carry, _):
        carry, d = step(carry, params)
        return carry, (carry.bodies.velocity[0], d.rigid.indentation[0], d.rigid.success, d.rigid.substeps, d.fluid)

    final, (velocity, indentation, success, substeps, fluid) = jax.jit(
        lambda s: jax.lax.scan(one, s, None, length=steps)
    )(state)
    particles = final.fluid.particles
    position = np.asarray(particles.position)[np.asarray(particles.kind) == 0]
    dx = config.fluid.spacing
    width = float(np.asarray(params.rigid.plane_point)[-1, 0]) if config.rigid.plane_count else 1.0
    past = (position[:, 0] < -dx / 2) | (position[:, 0] > width + dx / 2) | (position[:, 1] < -dx / 2)
    return {
        "case": name,
        "dtype": str(np.asarray(state.bodies.position).dtype),
        "steps": steps,
        "dt_s": config.fluid.dt,
        "failed_body_solves": int(np.sum(~np.asarray(success))),
        "max_substeps": int(np.max(substeps)),
        "nonfinite_steps": int(np.sum(np.asarray(fluid.nonfinite))),
        "max_out_of_domain": int(np.max(fluid.out_of_domain)),
        "fluid_past_walls": int(np.sum(past)),
        "max_indentation_over_dx": float(np.max(indentation) / dx),
        "max_speed_after_first_step_m_s": float(np.max(np.linalg.norm(np.asarray(velocity), axis=-1))),
        "final_speed_m_s": float(np.linalg.norm(np.asarray(velocity)[-1])),
        "wall_time_s": time.perf_counter() - started,
    }
