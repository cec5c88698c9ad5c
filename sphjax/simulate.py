"""Running a step: the pure :func:`rollout` and the host-side driver :func:`simulate`.

:func:`rollout` is one ``lax.scan`` that returns the run's :class:`~sphjax.failure.Failure` record
and holds the last good state after a failure, for ``jax.grad`` and ``jax.vmap``. :func:`simulate`
runs jitted rollouts in chunks; between chunks it updates the progress bar, hands the state to a
callback (output), and checks the record and the diagnostics. A neighbour-list overflow redoes
the chunk from its starting state with doubled capacities; a non-finite value or a particle
leaving the domain stops the run with a :class:`SimulationError` that names the step and particle
and carries the last good state; a pressure solve that missed its tolerance is reported as a
warning naming the step.
"""

from __future__ import annotations

import dataclasses
import warnings
from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from .failure import Failure, FailureKind, checked, no_failure
from .isph import ISPHConfig, ISPHParams, ISPHState, check_inputs, make_step


class SimulationError(RuntimeError):
    """A run stopped on numerical trouble; ``state`` is the last good state, ``step`` the failing step,
    ``particle`` or ``body`` where it failed (None if not known)."""

    def __init__(self, message: str, *, state, step: int, particle: int | None = None, body: int | None = None):
        super().__init__(message)
        self.state = state
        self.step = step
        self.particle = particle
        self.body = body


class ConvergenceWarning(UserWarning):
    """The pressure solve stopped at its iteration limit before reaching ``ppe_rtol``."""


def rollout(step, state, params, steps: int, checkpoint_every: int | None = None):
    """Apply ``step`` ``steps`` times with ``lax.scan``; returns (final state, stacked diagnostics,
    :class:`~sphjax.failure.Failure` of the run).

    ``step`` is any ``step(state, params) -> (state, diagnostics)`` (ISPH, coupled, inflow-driven).
    After the first failure the state is held at the last good one, so the final state is the state
    before the failing step and the later diagnostics repeat that step's. With ``checkpoint_every``
    the scan is split into chunks wrapped in ``jax.checkpoint`` so that reverse-mode memory grows
    with the number of chunks, not of steps.
    """
    advance = checked(step)

    def one(carry, number):
        return advance(carry, params, number)

    numbers = jnp.arange(1, steps + 1, dtype=jnp.int32)
    if checkpoint_every is None or checkpoint_every >= steps:
        (final, failure), diagnostics = jax.lax.scan(one, (state, no_failure()), numbers)
        return final, diagnostics, failure
    if steps % checkpoint_every:
        raise ValueError(f"steps: {steps} must be a multiple of checkpoint_every = {checkpoint_every}")

    @jax.checkpoint
    def chunk(carry, numbers):
        return jax.lax.scan(one, carry, numbers)

    (final, failure), diagnostics = jax.lax.scan(chunk, (state, no_failure()), numbers.reshape(-1, checkpoint_every))
    return final, jax.tree_util.tree_map(lambda x: x.reshape((steps,) + x.shape[2:]), diagnostics), failure


@lru_cache(maxsize=32)
def _chunk_runner(config: ISPHConfig, length: int):
    step = make_step(config)
    return jax.jit(lambda state, params: rollout(step, state, params, length))


def _first(flags: np.ndarray) -> int:
    return int(np.flatnonzero(flags)[0])


def check_chunk(failure: Failure, diagnostics, state, config: ISPHConfig, *, last_good=None) -> None:
    """Check a chunk that started from the ISPH ``state``, given its failure record and its stacked
    :class:`~sphjax.isph.StepDiagnostics` (NumPy arrays): raise :class:`SimulationError` (carrying
    ``last_good``, by default ``state``) if the chunk's first failure is a non-finite value or a
    particle out of the domain; warn on an unconverged pressure solve or a CFL number above the limit."""
    kind = int(failure.kind)
    if kind in (FailureKind.NONFINITE, FailureKind.OUT_OF_DOMAIN):
        nonfinite = kind == FailureKind.NONFINITE
        what = "a non-finite position, velocity or pressure" if nonfinite else "a particle outside the domain"
        step = int(state.step) + int(failure.step)
        particle = int(failure.index)
        raise SimulationError(
            f"{what} at step {step} (t = {(step) * config.dt:.6g} s), particle {particle}; "
            "the error's .state is the last good state, from the start of this chunk",
            state=state if last_good is None else last_good,
            step=step,
            particle=particle,
        )
    missed = ~diagnostics.ppe_converged
    if missed.any():
        k = _first(missed)
        warnings.warn(
            f"pressure solve did not reach ppe_rtol = {config.ppe_rtol:g} at step {int(state.step) + k + 1} "
            f"(relative residual {diagnostics.ppe_residual[k]:.3g} after {diagnostics.ppe_iterations[k]} "
            f"iterations; {int(missed.sum())} such steps in this chunk)",
            ConvergenceWarning,
            stacklevel=3,
        )
    if (diagnostics.cfl > config.cfl_limit).any():
        k = _first(diagnostics.cfl > config.cfl_limit)
        warnings.warn(
            f"CFL number {diagnostics.cfl[k]:.3g} above cfl_limit = {config.cfl_limit} at step "
            f"{int(state.step) + k + 1} (max speed {diagnostics.max_speed[k]:.3g} m/s exceeds velocity_scale)",
            RuntimeWarning,
            stacklevel=3,
        )


def simulate(
    state: ISPHState,
    params: ISPHParams,
    config: ISPHConfig,
    *,
    steps: int,
    chunk: int = 50,
    callback=None,
    progress: bool = True,
    max_capacity_doublings: int = 3,
):
    """Advance ``state`` by ``steps`` steps; returns (state, config, diagnostics).

    ``config`` is returned because an overflow may have enlarged its capacities. ``diagnostics``
    maps each :class:`~sphjax.isph.StepDiagnostics` field to a NumPy array over all steps.
    ``callback(state, diagnostics_of_chunk)`` is called after every chunk.
    """
    if steps < 1:
        raise ValueError(f"steps: must be >= 1, got {steps}")
    if chunk < 1:
        raise ValueError(f"chunk: must be >= 1, got {chunk}")
    check_inputs(state, params, config)
    history: dict[str, list[np.ndarray]] = {}
    done = 0
    doublings = 0
    bar = tqdm(total=steps, unit="step", disable=not progress, leave=False)
    while done < steps:
        length = min(chunk, steps - done)
        candidate, diagnostics, failure = _chunk_runner(config, length)(state, params)
        diagnostics = jax.tree_util.tree_map(np.asarray, diagnostics)
        if failure.kind == FailureKind.NEIGHBOR_OVERFLOW:
            at = int(state.step) + int(failure.step)
            if doublings >= max_capacity_doublings:
                raise SimulationError(
                    f"neighbour list overflowed at step {at} after {doublings} capacity doublings "
                    f"(capacities {config.capacities})",
                    state=state,
                    step=at,
                )
            neighbors, cells = config.capacities
            config = dataclasses.replace(config, neighbor_capacity=2 * neighbors, cell_capacity=2 * cells)
            doublings += 1
            continue
        check_chunk(failure, diagnostics, state, config)
        state = candidate
        for field in dataclasses.fields(diagnostics):
            history.setdefault(field.name, []).append(getattr(diagnostics, field.name))
        done += length
        bar.update(length)
        bar.set_postfix(t=f"{float(state.time):.3f}s", ppe=int(diagnostics.ppe_iterations.max()))
        if callback is not None:
            callback(state, diagnostics)
    bar.close()
    return state, config, {name: np.concatenate(values) for name, values in history.items()}
