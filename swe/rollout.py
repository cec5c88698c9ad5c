"""Runs of the long-wave stage: a pure ``lax.scan`` rollout and a host driver that works in chunks."""

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from swe.gauges import GaugeFile, GaugeRecord, Gauges, sample
from swe.leapfrog import SWEConfig, SWEParams, SWEState, check_inputs, loop_params, make_step

NO_GAUGES = Gauges()


@functools.partial(jax.jit, static_argnames=("config", "steps", "gauges", "checkpoint"))
def simulate(
    config: SWEConfig,
    params: SWEParams,
    state: SWEState,
    steps: int,
    gauges: Gauges = NO_GAUGES,
    *,
    checkpoint: bool = False,
) -> tuple[SWEState, GaugeRecord]:
    """Advance ``state`` by ``steps`` steps, sampling the gauges every ``gauges.cadence`` steps.

    Pure, jitted (config, steps and gauges static) and differentiable (``jax.grad``, ``jax.jvp``,
    ``jax.vmap`` apply); ``steps`` must be a multiple of the cadence. ``checkpoint=True`` recomputes each cadence block in the backward pass so reverse-mode
    memory grows with the number of samples, not of steps.

    Returns:
        The final state and the records, each with a leading axis of ``steps // cadence`` samples taken after
        steps ``cadence, 2 cadence, ...``.
    """
    if steps % gauges.cadence:
        raise ValueError(f"steps = {steps} must be a multiple of Gauges.cadence = {gauges.cadence}")
    step = make_step(config)
    params = loop_params(config, params)

    def block(current, _):
        current = jax.lax.fori_loop(0, gauges.cadence, lambda _, s: step(s, params), current)
        return current, sample(config, gauges, current, params)

    if checkpoint:
        block = jax.checkpoint(block)
    return jax.lax.scan(block, state, None, length=steps // gauges.cadence)


@dataclasses.dataclass(frozen=True)
class NumericalFailure:
    """Where a run went non-finite: the first bad ``step``, its ``time`` (s), the ``field`` and ``cell`` (row, column)."""

    step: int
    time: float
    field: str
    cell: tuple[int, int]

    def __str__(self):
        return f"non-finite {self.field} at step {self.step} (t = {self.time:.6g} s), cell (row, column) = {self.cell}"


class NumericalInstabilityError(RuntimeError):
    """Raised by :meth:`RunResult.raise_for_failure`; carries the failure and the last good state."""

    def __init__(self, failure: NumericalFailure, last_good_state: SWEState):
        super().__init__(str(failure))
        self.failure = failure
        self.last_good_state = last_good_state


@dataclasses.dataclass
class RunResult:
    """What :func:`run` returns: the final ``state`` (the last good one after a failure), sample ``times`` (s),
    the gauge ``records`` (numpy), the largest Courant number seen at chunk ends, and ``failure`` (or None)."""

    state: SWEState
    times: np.ndarray
    records: GaugeRecord
    courant: float
    failure: NumericalFailure | None

    def raise_for_failure(self) -> None:
        """Raise :class:`NumericalInstabilityError` if the run failed."""
        if self.failure is not None:
            raise NumericalInstabilityError(self.failure, self.state)


CHECKED_FIELDS = ("velocity_x", "velocity_y", "flux_x", "flux_y", "elevation")


def _finite(state: SWEState):
    finite = jnp.asarray(True)
    for field in CHECKED_FIELDS:
        finite = finite & jnp.isfinite(getattr(state, field)).all()
    return finite


def _courant(config: SWEConfig, state: SWEState, params: SWEParams):
    grid = config.grid
    total = jnp.maximum(params.depth + state.elevation, 0.0)
    wet = total > config.minimum_depth
    safe = jnp.where(wet, total, 1.0)
    speed_x = jnp.abs(0.5 * (state.flux_x[:, 1:] + state.flux_x[:, :-1])) / safe
    speed_y = jnp.abs(0.5 * (state.flux_y[1:, :] + state.flux_y[:-1, :])) / safe
    signal = jnp.where(wet, jnp.maximum(speed_x, speed_y) + jnp.sqrt(config.gravity * total), 0.0)
    inverse = 1.0 / grid.dx if grid.is_transect else math.hypot(1.0 / grid.dx, 1.0 / grid.dy)
    return config.time_step * signal.max() * inverse


def _locate_failure(config, params, state, steps) -> tuple[NumericalFailure, SWEState]:
    """Replay ``steps`` steps one at a time from ``state`` to find the first non-finite one."""
    step = jax.jit(make_step(config))
    for _ in range(steps):
        new = step(state, params)
        for field in CHECKED_FIELDS:
            bad = ~np.isfinite(np.asarray(getattr(new, field)))
            if bad.any():
                row, column = (int(k) for k in np.argwhere(bad)[0])
                failure = NumericalFailure(int(new.step), float(new.time), field, (row, column))
                return failure, state
        state = new
    raise RuntimeError("the chunk went non-finite but its step-by-step replay did not")


def run(
    config: SWEConfig,
    params: SWEParams,
    state: SWEState,
    *,
    steps: int,
    gauges: Gauges = NO_GAUGES,
    chunk_steps: int | None = None,
    output: GaugeFile | None = None,
    progress: bool = True,
    description: str = "swe",
) -> RunResult:
    """Advance ``state`` by ``steps`` steps in jitted chunks of ``chunk_steps``, host work in between.

    Inputs are checked first (:func:`check_inputs`, gauges inside the grid). Between chunks the samples are
    appended to ``output``, the progress bar moves and the state is checked: on the first non-finite value
    the chunk is replayed to report step, field and cell, the run stops and the last good state is returned
    in :class:`RunResult` (``failure`` set; nothing raised unless :meth:`RunResult.raise_for_failure`).
    """
    if not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    if chunk_steps is not None and (not isinstance(chunk_steps, int) or chunk_steps < 1):
        raise ValueError(f"chunk_steps must be an integer >= 1, got {chunk_steps!r}")
    check_inputs(config, params, state)
    gauges.check_inside(config.grid)
    chunk_steps = min(steps, chunk_steps or 100 * gauges.cadence)
    if chunk_steps % gauges.cadence or steps % gauges.cadence:
        raise ValueError(f"steps and chunk_steps must be multiples of Gauges.cadence = {gauges.cadence}")

    step = make_step(config)

    @jax.jit(static_argnums=2)
    def advance(current, params, count):
        params = loop_params(config, params)

        def block(carry, _):
            current, healthy = carry
            current = jax.lax.fori_loop(0, gauges.cadence, lambda _, s: step(s, params), current)
            return (current, healthy & _finite(current)), sample(config, gauges, current, params)

        (current, healthy), records = jax.lax.scan(
            block, (current, jnp.asarray(True)), None, length=count // gauges.cadence
        )
        return current, records, healthy, _courant(config, current, params)

    times, chunks, courant, failure = [], [], 0.0, None
    done = 0
    with tqdm(total=steps, desc=description, unit="step", disable=not progress, leave=False) as bar:
        while done < steps:
            count = min(chunk_steps, steps - done)
            new_state, records, healthy, chunk_courant = advance(state, params, count)
            if not bool(healthy):
                failure, state = _locate_failure(config, params, state, count)
                tqdm.write(f"{description}: stopped, {failure}; keeping the state of step {int(state.step)}")
                break
            records = jax.tree_util.tree_map(np.asarray, records)
            start_time = float(state.time)
            sample_times = start_time + config.time_step * gauges.cadence * np.arange(1, count // gauges.cadence + 1)
            times.append(sample_times)
            chunks.append(records)
            if output is not None:
                output.append(sample_times, records)
            courant = max(courant, float(chunk_courant))
            state = new_state
            done += count
            bar.update(count)
            bar.set_postfix(t=f"{float(state.time):.1f}s", courant=f"{chunk_courant:.2f}")
    if chunks:
        records = jax.tree_util.tree_map(lambda *parts: np.concatenate(parts, axis=0), *chunks)
        times = np.concatenate(times)
    else:
        records = jax.tree_util.tree_map(np.asarray, jax.eval_shape(lambda: sample(config, gauges, state, params)))
        records = jax.tree_util.tree_map(lambda leaf: np.zeros((0,) + leaf.shape), records)
        times = np.zeros(0)
    if courant > 1.0 + 1e-3:
        tqdm.write(f"{description}: Courant number reached {courant:.2f} (> 1): the time step is too long for the flow")
    return RunResult(state=state, times=times, records=records, courant=courant, failure=failure)
