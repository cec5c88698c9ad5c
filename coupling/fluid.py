"""Two-way coupling of rigid bodies with the ISPH fluid.

Body particles sit in the particle arrays as kind ``BODY`` at fixed slots, in the order of the
:class:`~coupling.rigid.Bodies` particles. Each coupled step

1. places the body particles where the rigid state says, moving at u_i = T + ω × (r_i − r_g);
2. takes one ISPH step, in which they act as moving boundary particles of the pressure solve;
3. sums the water's pressure force on them (the pair forces of the step's pressure gradient, with
   tension clipped to zero as there, so fluid and bodies exchange equal and opposite momentum) into a force and a moment per body;
4. advances the bodies over the step with that load held constant (``advance_bodies``: gravity
   and Hertz contact are added there), and places the body particles again.
"""

from __future__ import annotations

from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial import cKDTree

from sphjax import (
    BODY,
    WALL,
    ISPHConfig,
    ISPHParams,
    ISPHState,
    StepDiagnostics,
    check_inputs,
    make_step_with_pairs,
    pressure_force,
)

from .motion import RigidDiagnostics, advance_bodies
from .rigid import Bodies, RigidConfig, RigidParams, cross, particle_positions, particle_velocities, world_offsets
from .validation import touching_slack, validate


@dataclass(frozen=True, kw_only=True)
class CoupledConfig:
    """The fluid and rigid configurations and the particle slots (in ``Bodies`` order) of the body particles."""

    fluid: ISPHConfig
    rigid: RigidConfig
    body_slots: tuple[int, ...]

    def __post_init__(self):
        if self.fluid.dim != self.rigid.dimension:
            raise ValueError(f"rigid.dimension: {self.rigid.dimension} differs from fluid.dim = {self.fluid.dim}")
        if abs(self.fluid.spacing - self.rigid.particle_spacing) > 1e-12 * self.fluid.spacing:
            raise ValueError(
                f"rigid.particle_spacing: {self.rigid.particle_spacing} differs from fluid.spacing = {self.fluid.spacing}"
            )
        if len(set(self.body_slots)) != len(self.body_slots) or not self.body_slots:
            raise ValueError("body_slots: must be distinct particle slots, at least one")


class CoupledParams(eqx.Module):
    fluid: ISPHParams
    rigid: RigidParams


class CoupledState(eqx.Module):
    fluid: ISPHState
    bodies: Bodies


class CoupledDiagnostics(eqx.Module):
    """The fluid step's and the bodies' diagnostics, and the water's force [N] (2D: N/m) and moment on each body."""

    fluid: StepDiagnostics
    rigid: RigidDiagnostics
    fluid_force: jax.Array
    fluid_moment: jax.Array


def check_coupled(state: CoupledState, config: CoupledConfig, params: CoupledParams | None = None) -> None:
    """Refuse, on the host before anything is compiled, a coupled scene the step cannot run (ValueError naming the
    field): body slots that are not body particles or do not match the bodies' particle count; a body particle
    closer than dx to a fixed wall particle of the tank (overlap; touching at dx is allowed); a body faster than
    ``fluid.velocity_scale``, the speed the time step was chosen for. With ``params`` also the rigid input
    (`coupling.validation.validate`: densities, Young's moduli, Poisson's ratios, empty bodies, overlaps with
    contact planes, fixed particles and other bodies) and the fluid's (`sphjax.check_inputs`)."""
    kind = np.asarray(state.fluid.particles.kind)
    slots = np.asarray(config.body_slots)
    if slots.max() >= kind.size or slots.min() < 0:
        raise ValueError(f"body_slots: must lie in [0, {kind.size - 1}]")
    if np.any(kind[slots] != BODY):
        raise ValueError("body_slots: every slot must hold a particle of kind BODY")
    if slots.size != state.bodies.offset.shape[0]:
        raise ValueError(f"body_slots: {slots.size} slots for {state.bodies.offset.shape[0]} body particles")
    if params is not None:
        validate(state.bodies, params.rigid, config.rigid)
        check_inputs(state.fluid, params.fluid, config.fluid)
    dx = config.rigid.particle_spacing
    walls = np.asarray(state.fluid.particles.position)[(kind == WALL) & np.asarray(state.fluid.particles.active)]
    bodies = np.asarray(particle_positions(state.bodies, config.rigid))
    index = np.asarray(state.bodies.body_index)
    if walls.size:
        distance, nearest = cKDTree(walls).query(bodies)
        overlap = np.flatnonzero(distance < dx - touching_slack(bodies, dx))
        if overlap.size:
            first = overlap[0]
            wall = ", ".join(f"{v:.4g}" for v in walls[nearest[first]])
            raise ValueError(
                f"Bodies.position: body {index[first]} overlaps the tank's wall at the start (a body particle "
                f"{distance[first]:.3g} m from the wall particle at ({wall}) m, closer than dx = {dx:g} m; touching "
                "at dx is allowed)"
            )
    speed = np.linalg.norm(np.asarray(state.bodies.velocity), axis=-1)
    if np.any(speed > config.fluid.velocity_scale):
        body = int(np.argmax(speed))
        raise ValueError(
            f"Bodies.velocity: body {body} starts at {speed[body]:.3g} m/s, above fluid.velocity_scale = "
            f"{config.fluid.velocity_scale:.3g} m/s that the time step was chosen for (raise velocity_scale and "
            "lower dt)"
        )


def _place(particles, slots, bodies, config):
    position = particles.position.at[slots].set(particle_positions(bodies, config).astype(particles.position.dtype))
    velocity = particles.velocity.at[slots].set(particle_velocities(bodies, config).astype(particles.velocity.dtype))
    return eqx.tree_at(lambda p: (p.position, p.velocity), particles, (position, velocity))


def make_coupled_step(config: CoupledConfig):
    """Build ``step(state, params) -> (state, CoupledDiagnostics)``."""
    fluid_step = make_step_with_pairs(config.fluid)
    slots = jnp.asarray(config.body_slots, dtype=jnp.int32)
    rigid = config.rigid
    volume = config.fluid.particle_volume

    def step(state: CoupledState, params: CoupledParams):
        bodies = state.bodies
        placed = _place(state.fluid.particles, slots, bodies, rigid)
        fluid_state, fluid_diagnostics, pairs = fluid_step(
            eqx.tree_at(lambda s: s.particles, state.fluid, placed), params.fluid
        )
        pressure = jnp.maximum(fluid_state.particles.pressure, 0.0)
        force = pressure_force(pairs, pressure, placed.is_fluid, volume)[slots]
        total = jax.ops.segment_sum(force, bodies.body_index, num_segments=rigid.body_count)
        moment = jax.ops.segment_sum(
            cross(world_offsets(bodies, rigid), force, rigid.dimension),
            bodies.body_index,
            num_segments=rigid.body_count,
        )
        new_bodies, rigid_diagnostics = advance_bodies(bodies, total, moment, params.rigid, rigid, fluid_state.dt)
        particles = _place(fluid_state.particles, slots, new_bodies, rigid)
        new_state = CoupledState(fluid=eqx.tree_at(lambda s: s.particles, fluid_state, particles), bodies=new_bodies)
        return new_state, CoupledDiagnostics(
            fluid=fluid_diagnostics, rigid=rigid_diagnostics, fluid_force=total, fluid_moment=moment
        )

    return step
