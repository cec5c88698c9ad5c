"""The rigid bodies' equations of motion, integrated with diffrax across one fluid step, and no-fluid rollouts.

Per body: m dT/dt = F_fluid + m g + F_contact, dr_g/dt = T; 2D: I dω/dt = M, dθ/dt = ω; 3D (body frame b):
I dω_b/dt = M_b − ω_b × I ω_b, dq/dt = ½ (0, ω) ⊗ q.  The fluid force and moment are held over the step, contact
is re-evaluated at every stage, and an adaptive Tsit5 solver with a PID step-size controller sub-steps inside the
fluid Δt, so an impact shorter than Δt is still resolved.
"""

from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int
from tqdm import tqdm

from sphjax import Failure, FailureKind
from sphjax.failure import report

from coupling.contact import contact_force_and_moment, particle_contact
from coupling.rigid import Bodies, RigidConfig, RigidParams, cross, mass_properties, rotation_matrix
from coupling.validation import validate


class RigidDiagnostics(eqx.Module):
    """What one call of `advance_bodies` reports.

    Attributes:
        success: the adaptive solve reached the end of the step within max_substeps and all bodies stayed finite.
        finite: per body, whether its new state, its load (fluid force and moment) and its mass properties are
            finite.
        substeps: accepted adaptive sub-steps inside the step.
        contact_force: Hertz contact force on each body at the end of the step [N] (2D: N/m).
        contact_moment: contact moment about each centre at the end of the step [N·m] (2D: N·m/m).
        contact_impulse: ∫ contact force dt over the step [N·s] (2D: N·s/m); divided by Δt it is the step's mean
            contact force, the series to record when an impact is shorter than the fluid step.
        contact_angular_impulse: ∫ contact moment dt over the step [N·m·s] (2D: per metre).
        indentation: deepest contact indentation δ of each body at the end of the step [m] (negative: clearance).
        quaternion_norm_error: largest | |q| − 1 | before the quaternions are renormalised (0 in 2D).
    """

    success: Bool[Array, ""]
    finite: Bool[Array, " bodies"]
    substeps: Int[Array, ""]
    contact_force: Float[Array, "bodies d"]
    contact_moment: Float[Array, "bodies ..."]
    contact_impulse: Float[Array, "bodies d"]
    contact_angular_impulse: Float[Array, "bodies ..."]
    indentation: Float[Array, " bodies"]
    quaternion_norm_error: Float[Array, ""]

    def failure(self, step) -> Failure:
        """A failed solve at ``step``, on the first body that is not finite (-1: every body finite, so
        max_substeps was reached), else none."""
        index = jnp.where(jnp.all(self.finite), -1, jnp.argmin(self.finite))
        return report(~self.success, FailureKind.BODY_SOLVE_FAILED, step, index)


class Trajectory(eqx.Module):
    """Body kinematics after each step of a rollout (leading axis: step) and the step's diagnostics."""

    position: Float[Array, "steps bodies d"]
    orientation: Float[Array, "steps bodies ..."]
    velocity: Float[Array, "steps bodies d"]
    angular_velocity: Float[Array, "steps bodies ..."]
    diagnostics: RigidDiagnostics


class RigidBodyError(RuntimeError):
    """A rollout hit numerical trouble; `step` and `bodies` (indices) say where, `state` is the last good state."""

    def __init__(self, message: str, *, step: int, bodies: list[int], state: Bodies):
        super().__init__(message)
        self.step = step
        self.bodies = bodies
        self.state = state


def _quaternion_rate(quaternion, angular_velocity):
    """dq/dt = ½ (0, ω) ⊗ q for a world-frame angular velocity ω."""
    w, v = quaternion[..., :1], quaternion[..., 1:]
    scalar = -jnp.sum(angular_velocity * v, axis=-1, keepdims=True)
    vector = w * angular_velocity + jnp.cross(angular_velocity, v)
    return 0.5 * jnp.concatenate([scalar, vector], axis=-1)


def _kinematic_norm(error) -> Float[Array, ""]:
    """RMS of the scaled error of position, orientation and velocities only; the impulse accumulators are left
    out of step-size control (they would only chase float round-off in long contacts)."""
    leaves = jax.tree.leaves(error[:4])
    squares = sum(jnp.sum(leaf**2) for leaf in leaves) / sum(leaf.size for leaf in leaves)
    positive = squares > 0.0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, squares, 1.0)), 0.0)


def _make_vector_field(config: RigidConfig):
    d = config.dimension

    def vector_field(t, state, args):
        position, orientation, velocity, angular_velocity, _, _ = state
        offset, body_index, mass, inertia, inverse_inertia, force, moment, params = args
        rotation = rotation_matrix(orientation, d)
        arm = jnp.einsum("pij,pj->pi", rotation[body_index], offset)
        particle_velocity = velocity[body_index] + cross(angular_velocity[body_index], arm, d)
        contact_force, contact_moment, _ = particle_contact(
            position[body_index] + arm, particle_velocity, arm, body_index, params, config
        )
        acceleration = (force + contact_force) / mass[:, None] + params.gravity[None, :]
        total_moment = moment + contact_moment
        if d == 2:
            angular_acceleration = total_moment * inverse_inertia
            return velocity, angular_velocity, acceleration, angular_acceleration, contact_force, contact_moment
        body_omega = jnp.einsum("bji,bj->bi", rotation, angular_velocity)
        body_momentum = jnp.einsum("bij,bj->bi", inertia, body_omega)
        body_moment = jnp.einsum("bji,bj->bi", rotation, total_moment) - jnp.cross(body_omega, body_momentum)
        body_rate = jnp.einsum("bij,bj->bi", inverse_inertia, body_moment)
        angular_acceleration = jnp.einsum("bij,bj->bi", rotation, body_rate)
        rate = _quaternion_rate(orientation, angular_velocity)
        return velocity, rate, acceleration, angular_acceleration, contact_force, contact_moment

    return vector_field


def advance_bodies(
    bodies: Bodies,
    fluid_force: Float[Array, "bodies d"],
    fluid_moment: Float[Array, "bodies ..."],
    params: RigidParams,
    config: RigidConfig,
    dt: Float[Array, ""],
) -> tuple[Bodies, RigidDiagnostics]:
    """Advance all bodies by one fluid step Δt with the fluid force and moment held constant over it.

    Gravity m g and Hertz contact are added inside; the ODE is solved with Tsit5 and a PID controller
    (config tolerances, at most config.max_substeps sub-steps).  Failures are values: if the solve does not
    finish or a body's state is not finite, the input state is returned and diagnostics.success is False.

    Args:
        bodies: the bodies at the start of the step.
        fluid_force: fluid force on each body [N] (2D: N/m), e.g. from `fluid_force_and_moment`.
        fluid_moment: fluid moment about each centre [N·m] (2D: N·m/m, shape (bodies,)).
        params: rigid parameters.
        config: rigid configuration (static).
        dt: the fluid step [s].

    Returns:
        (bodies after Δt, diagnostics).
    """
    d = config.dimension
    fluid_force, fluid_moment = jnp.asarray(fluid_force), jnp.asarray(fluid_moment)
    properties = mass_properties(bodies, params, config)
    inverse_inertia = 1.0 / properties.inertia if d == 2 else jnp.linalg.inv(properties.inertia)
    args = (
        bodies.offset,
        bodies.body_index,
        properties.mass,
        properties.inertia,
        inverse_inertia,
        fluid_force,
        fluid_moment,
        params,
    )
    initial = (bodies.position, bodies.orientation, bodies.velocity, bodies.angular_velocity)
    impulses = (jnp.zeros_like(bodies.velocity), jnp.zeros_like(bodies.angular_velocity))
    dt = jnp.asarray(dt, dtype=bodies.position.dtype)
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(_make_vector_field(config)),
        diffrax.Tsit5(),
        t0=jnp.zeros_like(dt),
        t1=dt,
        dt0=None,
        y0=initial + impulses,
        args=args,
        saveat=diffrax.SaveAt(t1=True),
        stepsize_controller=diffrax.PIDController(
            rtol=config.relative_tolerance,
            atol=config.absolute_tolerance,
            pcoeff=0.3,
            icoeff=0.4,
            norm=_kinematic_norm,
        ),
        max_steps=config.max_substeps,
        adjoint=diffrax.ForwardMode() if config.differentiation == "forward" else diffrax.RecursiveCheckpointAdjoint(),
        throw=False,
    )
    position, orientation, velocity, angular_velocity, impulse, angular_impulse = (leaf[-1] for leaf in solution.ys)
    if d == 3:
        norm = jnp.linalg.norm(orientation, axis=-1)
        norm_error = jnp.max(jnp.abs(norm - 1.0))
        orientation = orientation / norm[:, None]
    else:
        norm_error = jnp.zeros((), dtype=position.dtype)
    new = (position, orientation, velocity, angular_velocity)
    finite = jnp.ones(config.body_count, dtype=bool)
    for leaf in new + (fluid_force, fluid_moment, properties.mass, properties.inertia):
        finite = finite & jnp.all(jnp.isfinite(leaf.reshape(config.body_count, -1)), axis=-1)
    success = (solution.result == diffrax.RESULTS.successful) & jnp.all(finite)
    kept = tuple(jnp.where(success, fresh, old) for fresh, old in zip(new, initial))
    advanced = Bodies(
        position=kept[0],
        orientation=kept[1],
        velocity=kept[2],
        angular_velocity=kept[3],
        offset=bodies.offset,
        body_index=bodies.body_index,
        surface_normal=bodies.surface_normal,
        surface_area=bodies.surface_area,
    )
    contact_force, contact_moment, indentation = contact_force_and_moment(advanced, params, config)
    return advanced, RigidDiagnostics(
        success=success,
        finite=finite,
        substeps=solution.stats["num_accepted_steps"],
        contact_force=contact_force,
        contact_moment=contact_moment,
        contact_impulse=jnp.where(success, impulse, 0.0),
        contact_angular_impulse=jnp.where(success, angular_impulse, 0.0),
        indentation=indentation,
        quaternion_norm_error=norm_error,
    )


def rollout(
    bodies: Bodies,
    params: RigidParams,
    config: RigidConfig,
    *,
    dt: Float[Array, ""],
    steps: int,
    external_force: Float[Array, "bodies d"] | None = None,
    external_moment: Float[Array, "bodies ..."] | None = None,
    checkpoint: bool = False,
) -> tuple[Bodies, Trajectory]:
    """Advance the bodies `steps` fluid steps of Δt without fluid (lax.scan; pure, differentiable, jittable).

    Args:
        bodies, params, config: as for `advance_bodies`.
        dt: step [s].
        steps: number of steps (static).
        external_force, external_moment: a constant applied force [N] and moment [N·m] in place of the fluid's
            (zero by default).
        checkpoint: wrap each step in jax.checkpoint (bounded memory for reverse-mode gradients).

    Returns:
        (final bodies, trajectory after each step).
    """
    nb, d = config.body_count, config.dimension
    dtype = bodies.position.dtype
    force = jnp.zeros((nb, d), dtype) if external_force is None else jnp.asarray(external_force, dtype)
    moment_shape = (nb,) if d == 2 else (nb, 3)
    moment = jnp.zeros(moment_shape, dtype) if external_moment is None else jnp.asarray(external_moment, dtype)

    def step(current, _):
        advanced, diagnostics = advance_bodies(current, force, moment, params, config, dt)
        record = Trajectory(
            position=advanced.position,
            orientation=advanced.orientation,
            velocity=advanced.velocity,
            angular_velocity=advanced.angular_velocity,
            diagnostics=diagnostics,
        )
        return advanced, record

    if checkpoint:
        step = jax.checkpoint(step)
    return jax.lax.scan(step, bodies, None, length=steps)


_rollout_chunk = jax.jit(rollout, static_argnames=("config", "steps", "checkpoint"))


def simulate_bodies(
    bodies: Bodies,
    params: RigidParams,
    config: RigidConfig,
    *,
    dt: float,
    steps: int,
    chunk_steps: int = 200,
    external_force=None,
    external_moment=None,
    progress: bool = True,
    on_chunk: Callable[[int, Trajectory], None] | None = None,
) -> tuple[Bodies, Trajectory]:
    """Host-driven no-fluid run: validate, then jitted chunks of `chunk_steps` steps with a tqdm bar between them.

    After every chunk the diagnostics are checked; on a failed solve or a non-finite state a RigidBodyError is
    raised naming the step and bodies, carrying the last good state.  on_chunk(first_step, chunk_trajectory) is
    called after each chunk (e.g. to write output).

    Returns:
        (final bodies, the whole trajectory as numpy arrays).
    """
    if not dt > 0.0:
        raise ValueError(f"dt must be > 0 s, got {dt}")
    if steps < 1 or chunk_steps < 1:
        raise ValueError(f"steps and chunk_steps must be ≥ 1, got {steps} and {chunk_steps}")
    validate(bodies, params, config)
    pieces = []
    done = 0
    with tqdm(total=steps, disable=not progress, desc="rigid bodies", unit="step") as bar:
        while done < steps:
            length = min(chunk_steps, steps - done)
            bodies, chunk = _rollout_chunk(
                bodies,
                params,
                config,
                dt=dt,
                steps=length,
                external_force=external_force,
                external_moment=external_moment,
            )
            chunk = jax.tree.map(np.asarray, chunk)
            failed = np.flatnonzero(~chunk.diagnostics.success)
            if failed.size:
                first = failed[0]
                bad = np.flatnonzero(~chunk.diagnostics.finite[first]).tolist() or list(range(config.body_count))
                raise RigidBodyError(
                    f"rigid-body step {done + first} failed for bodies {bad}: "
                    + ("non-finite state" if not chunk.diagnostics.finite[first].all() else "max_substeps reached")
                    + f" (RigidConfig.max_substeps = {config.max_substeps})",
                    step=int(done + first),
                    bodies=bad,
                    state=bodies,
                )
            if on_chunk is not None:
                on_chunk(done, chunk)
            pieces.append(chunk)
            done += length
            bar.update(length)
    return bodies, jax.tree.map(lambda *leaves: np.concatenate(leaves), *pieces)
