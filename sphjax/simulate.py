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

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from .failure import Failure, FailureKind, checked, no_failure
from .isph import ISPHConfig, ISPHParams, ISPHState, check_inputs, make_step, with_neighbor_list
from .timestep import reached


class SimulationError(RuntimeError):
    """A run stopped on numerical trouble; ``state`` is the last good state, ``step`` the failing step,
    ``particle`` or ``body`` where it failed (None if not known)."""

    def __init__(self, message: str, *, state, step: int, particle: int | None = None, body: int | None = None):
        super().__init__(message)
        self.state = state
        self.step = step
        self.particle = particle
        self.body = body


ADAPTIVE_CFL_SLACK = 1.25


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


@lru_cache(maxsize=32)
def _horizon_runner(config: ISPHConfig, length: int):
    """Up to ``length`` adaptive steps, each taken only while the state has not reached its horizon
    (the steps after it leave the state as it is and report zeros)."""
    step = make_step(config)

    def bounded(state, params):
        def idle(state):
            shapes = jax.eval_shape(step, state, params)[1]
            return state, jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)

        return jax.lax.cond(reached(state.time, state.horizon), idle, lambda s: step(s, params), state)

    return jax.jit(lambda state, params: rollout(bounded, state, params, length))


def _first(flags: np.ndarray) -> int:
    return int(np.flatnonzero(flags)[0])


def check_chunk(failure: Failure, diagnostics, state, config: ISPHConfig, *, last_good=None) -> None:
    """Check a chunk that started from the ISPH ``state``, given its failure record and its stacked
    :class:`~sphjax.isph.StepDiagnostics` (NumPy arrays): raise :class:`SimulationError` (carrying
    ``last_good``, by default ``state``) if the chunk's first failure is a non-finite value or a
    particle out of the domain; warn on an unconverged pressure solve or a CFL number above the limit.
    An adaptive step is chosen from the speeds at its start and the CFL number is measured at its
    end, after the step's accelerations; there the warning allows ``ADAPTIVE_CFL_SLACK`` times the
    limit (the 2D dam break at CFL 0.4 reaches 1.17 times it in the step its surge hits the far
    wall)."""
    kind = int(failure.kind)
    if kind in (FailureKind.NONFINITE, FailureKind.OUT_OF_DOMAIN):
        nonfinite = kind == FailureKind.NONFINITE
        what = "a non-finite position, velocity or pressure" if nonfinite else "a particle outside the domain"
        step = int(state.step) + int(failure.step)
        particle = int(failure.index)
        raise SimulationError(
            f"{what} at step {step} (the chunk began at t = {float(state.time):.6g} s), particle {particle}; "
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
    limit = config.cfl_limit * (ADAPTIVE_CFL_SLACK if config.adaptive_dt else 1.0)
    if (diagnostics.cfl > limit).any():
        k = _first(diagnostics.cfl > limit)
        warnings.warn(
            f"CFL number {diagnostics.cfl[k]:.3g} above {limit:.3g} (cfl_limit = {config.cfl_limit}) at step "
            f"{int(state.step) + k + 1} (max speed {diagnostics.max_speed[k]:.3g} m/s"
            + (")" if config.adaptive_dt else " exceeds velocity_scale)"),
            RuntimeWarning,
            stacklevel=3,
        )


def simulate(
    state: ISPHState,
    params: ISPHParams,
    config: ISPHConfig,
    *,
    steps: int | None = None,
    until: float | None = None,
    interval: float | None = None,
    chunk: int = 50,
    callback=None,
    progress: bool = True,
    max_capacity_doublings: int = 3,
):
    """Advance ``state`` by ``steps`` steps, or to the time ``until`` (s); returns (state, config,
    diagnostics).

    ``config`` is returned because an overflow may have enlarged its capacities. With
    ``config.neighbor_skin`` > 0 the state is given a neighbour list if it has none (and a fresh one
    after capacities grow). ``diagnostics``
    maps each :class:`~sphjax.isph.StepDiagnostics` field to a NumPy array over all steps.
    ``callback(state, diagnostics_of_chunk)`` is called after every chunk: ``chunk`` steps, or with
    ``interval`` (s) at every multiple of it after the start, the last chunk ending at ``until``.
    With a fixed step ``until`` and ``interval`` are rounded to whole steps; with
    ``config.adaptive_dt`` the steps are shortened so that the chunks end on those times exactly
    (to rounding), ``chunk`` then being the most steps one compiled call takes.
    """
    if (steps is None) == (until is None):
        raise ValueError("steps, until: give exactly one of them")
    if steps is not None and steps < 1:
        raise ValueError(f"steps: must be >= 1, got {steps}")
    if until is not None and not until > float(state.time):
        raise ValueError(f"until: must lie after the state's time {float(state.time):g} s, got {until}")
    if interval is not None and not interval > 0:
        raise ValueError(f"interval: must be > 0 s, got {interval}")
    if chunk < 1:
        raise ValueError(f"chunk: must be >= 1, got {chunk}")
    check_inputs(state, params, config)
    if (config.neighbor_skin > 0) != (state.neighbors is not None):
        state = with_neighbor_list(state, config)
    if config.adaptive_dt and until is not None:
        run = (until, interval, chunk, callback, progress, max_capacity_doublings)
        return _simulate_until(state, params, config, *run)
    state = eqx.tree_at(lambda s: s.horizon, state, jnp.asarray(jnp.inf, dtype=state.time.dtype))
    if until is not None:
        steps = max(1, round((until - float(state.time)) / config.dt))
    if interval is not None:
        chunk = max(1, round(interval / config.dt))
    history: dict[str, list[np.ndarray]] = {}
    done = 0
    doublings = 0
    bar = tqdm(total=steps, unit="step", disable=not progress, leave=False)
    while done < steps:
        length = min(chunk, steps - done)
        candidate, diagnostics, failure = _chunk_runner(config, length)(state, params)
        diagnostics = jax.tree_util.tree_map(np.asarray, diagnostics)
        if failure.kind == FailureKind.NEIGHBOR_OVERFLOW:
            config, state, doublings = _enlarged(config, state, failure, doublings, max_capacity_doublings)
            continue
        check_chunk(failure, diagnostics, state, config)
        state = candidate
        _append(history, diagnostics)
        done += length
        bar.update(length)
        bar.set_postfix(t=f"{float(state.time):.3f}s", ppe=int(diagnostics.ppe_iterations.max()))
        if callback is not None:
            callback(state, diagnostics)
    bar.close()
    return state, config, {name: np.concatenate(values) for name, values in history.items()}


def _enlarged(config, state, failure, doublings, max_capacity_doublings):
    """The config with doubled capacities, the state with a list built for it (if it carries one),
    and the doublings so far; raises once ``max_capacity_doublings`` are spent."""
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
    state = with_neighbor_list(state, config) if state.neighbors is not None else state
    return config, state, doublings + 1


def _append(history, diagnostics):
    for field in dataclasses.fields(diagnostics):
        history.setdefault(field.name, []).append(getattr(diagnostics, field.name))


def _simulate_until(state, params, config, until, interval, chunk, callback, progress, max_capacity_doublings):
    start = float(state.time)
    span = until - start
    count = 1 if interval is None else max(1, int(np.ceil(span / interval - 1e-9)))
    horizons = [min(until, start + (k + 1) * interval) for k in range(count)] if interval else [until]
    history: dict[str, list[np.ndarray]] = {}
    doublings = 0
    shown = "{l_bar}{bar}| {n:.3f}/{total:.3f} s"
    bar = tqdm(total=span, unit="s", disable=not progress, leave=False, bar_format=shown)
    for horizon in horizons:
        state = eqx.tree_at(lambda s: s.horizon, state, jnp.asarray(horizon, dtype=state.time.dtype))
        taken = {}
        while not bool(reached(state.time, state.horizon)):
            candidate, diagnostics, failure = _horizon_runner(config, chunk)(state, params)
            diagnostics = jax.tree_util.tree_map(np.asarray, diagnostics)
            if failure.kind == FailureKind.NEIGHBOR_OVERFLOW:
                config, state, doublings = _enlarged(config, state, failure, doublings, max_capacity_doublings)
                continue
            length = int(candidate.step) - int(state.step)
            diagnostics = jax.tree_util.tree_map(lambda a: a[:length], diagnostics)
            check_chunk(failure, diagnostics, state, config)
            bar.update(float(candidate.time) - float(state.time))
            state = candidate
            _append(history, diagnostics)
            _append(taken, diagnostics)
        if callback is not None:
            callback(state, type(diagnostics)(**{k: np.concatenate(v) for k, v in taken.items()}))
        bar.set_postfix(t=f"{float(state.time):.3f}s", dt=f"{float(state.dt):.2e}s")
    bar.close()
    return state, config, {name: np.concatenate(values) for name, values in history.items()}
