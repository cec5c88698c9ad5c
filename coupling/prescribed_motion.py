"""A square moved through still water on SPHERIC test 6's velocity law: the coupled force sum on a prescribed motion.

The square (:func:`coupling.scenes.moving_square`: side D = `SIDE` m, tank 10 D long, the square's centre 1.5 D
from the left wall and 2.5 D above the bed, ν = U D / Re) is accelerated from rest to U by SPHERIC test 6's law
(:func:`spheric_acceleration`, a fit to the benchmark's Motion.dat that reaches U at t* = t U / D ≈ 1) and then held
at U. The body has `coupling.scenes.PRESCRIBED_DENSITY` and its rigid "gravity" is set to a(t) at every step, so
the force the coupled step sums (pressure only; no viscous force on the body) changes nothing.
"""

import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .fluid import make_coupled_step
from .scenes import moving_square

WATER_DENSITY = 1000.0
GRAVITY = 9.81
SPEED = 1.0  # U [m/s] unless given
SIDE = 0.2
STARTED = 1.5  # t* after which C_d is averaged (the velocity law reaches U at t* ≈ 1)


def spheric_acceleration(t_star):
    """SPHERIC test 6's prescribed acceleration in units of U²/D at dimensionless time t* = t U / D."""
    return 2.8209512 * np.exp(-((t_star - 0.525652151) ** 2) / (2.0 * 0.14142151**2))


def run_moving_square(
    *, duration: float = 5.0, spacing: float = 0.025, reynolds: float = 100.0, speed: float = SPEED, depth: float = 5.0
) -> tuple[dict, dict]:
    """Run the prescribed motion for ``duration`` D/U in water ``depth`` D deep at top speed ``speed`` m/s, particle
    spacing ``spacing`` m, ν = U D / ``reynolds``; returns (metrics, per-step series as numpy arrays). The metrics:
    C_d = −F_x / (½ ρ U² D) after start-up (t* ≥ `STARTED`, mean and range), the steps after t* = 0.25 where the
    force does not oppose the motion, the largest and RMS step-to-step change of F_x over its mean, the mean lift
    over the buoyancy ρ g D², missed pressure solves, a failure (or None) and the wall time."""
    started = time.perf_counter()
    state, params, config = moving_square(reynolds, spacing=spacing, side=SIDE, speed=speed, depth=depth * SIDE)
    step = make_coupled_step(config)
    dt = config.fluid.dt
    steps = round(duration * SIDE / speed / dt)
    midpoint = (np.arange(steps) + 0.5) * dt * speed / SIDE
    acceleration = speed**2 / SIDE * spheric_acceleration(midpoint)

    def one(carry, a):
        prescribed = eqx.tree_at(lambda p: p.rigid.gravity, params, jnp.stack([a, jnp.zeros_like(a)]))
        carry, d = step(carry, prescribed)
        return carry, {
            "velocity": carry.bodies.velocity[0],
            "position": carry.bodies.position[0],
            "force": d.fluid_force[0],
            "nonfinite": d.fluid.nonfinite,
            "out_of_domain": d.fluid.out_of_domain,
            "ppe_converged": d.fluid.ppe_converged,
            "success": d.rigid.success,
        }

    dtype = state.bodies.position.dtype
    _, series = jax.jit(lambda s, a: jax.lax.scan(one, s, a))(state, jnp.asarray(acceleration, dtype=dtype))
    series = {name: np.asarray(value) for name, value in series.items()}
    wall = time.perf_counter() - started
    t_star = (np.arange(steps) + 1) * dt * speed / SIDE
    series["t_star"] = t_star
    body_speed = series["velocity"][:, 0]
    drag = -series["force"][:, 0]
    coefficient = drag / (0.5 * WATER_DENSITY * np.maximum(body_speed, 1e-12) ** 2 * SIDE)
    series["drag_coefficient"] = coefficient
    late = t_star >= STARTED
    moving = t_star >= 0.25
    change = np.abs(np.diff(series["force"][late, 0]))
    mean_drag = float(np.mean(drag[late]))
    failure = None
    if series["nonfinite"].any() or series["out_of_domain"].max() > 0:
        failure = "a particle left the domain or became non-finite"
    elif not series["success"].all():
        failure = "the body's ODE solve failed"
    metrics = {
        "reynolds": reynolds,
        "speed_m_s": speed,
        "froude": speed / float(np.sqrt(GRAVITY * SIDE)),
        "depth_over_side": depth,
        "spacing_m": spacing,
        "side_over_spacing": SIDE / spacing,
        "duration_D_over_U": float(t_star[-1]),
        "steps": steps,
        "dt_s": dt,
        "particles": int(state.fluid.particles.position.shape[0]),
        "final_speed_m_s": float(body_speed[-1]),
        "mean_drag_coefficient": float(np.mean(coefficient[late])),
        "min_drag_coefficient": float(np.min(coefficient[late])),
        "max_drag_coefficient": float(np.max(coefficient[late])),
        "steps_not_opposing_motion": int(np.sum(drag[moving] <= 0.0)),
        "max_step_change_over_mean_drag": float(change.max() / mean_drag),
        "rms_step_change_over_mean_drag": float(np.sqrt(np.mean(change**2)) / mean_drag),
        "mean_lift_over_buoyancy": float(np.mean(series["force"][late, 1]) / (WATER_DENSITY * GRAVITY * SIDE**2)),
        "pressure_solves_missed": int(np.sum(~series["ppe_converged"])),
        "failure": failure,
        "wall_time_s": wall,
    }
    return metrics, series
