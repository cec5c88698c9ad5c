"""The failure record a pure run returns: which failure, its first step, the particle or body.

A step reports its trouble in its diagnostics; every diagnostics module that can report a failure
has a ``failure(step)`` method returning a :class:`Failure` (``StepDiagnostics``, and in
``coupling`` the bodies' and the inflow's diagnostics). :func:`step_failure` collects them from
whatever a step returns and :func:`checked` folds them into the record of a run, which the pure
runners (``sphjax.rollout``, ``coupling.pipeline.stage_runner``) return; after the first failure
they hold the last good state. The record's leaves are int32 arrays, so it passes through
``jax.grad`` untouched and ``jax.vmap`` gives one record per batch member.
"""

from __future__ import annotations

import enum

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Int


class FailureKind(enum.IntEnum):
    """Codes of :attr:`Failure.kind`. Within one step the lowest code is reported."""

    NONE = 0
    NEIGHBOR_OVERFLOW = 1
    NONFINITE = 2
    OUT_OF_DOMAIN = 3
    BODY_SOLVE_FAILED = 4
    POOL_EXHAUSTED = 5


_WHAT = {
    FailureKind.NEIGHBOR_OVERFLOW: ("neighbour list overflowed", "particle"),
    FailureKind.NONFINITE: ("non-finite position, velocity or pressure", "particle"),
    FailureKind.OUT_OF_DOMAIN: ("particle outside the domain", "particle"),
    FailureKind.BODY_SOLVE_FAILED: ("body solve failed", "body"),
    FailureKind.POOL_EXHAUSTED: ("inflow found no free particle slot", None),
}


class Failure(eqx.Module):
    """The first failure of a run (int32 arrays; with a leading batch axis under ``jax.vmap``).

    ``kind``: a :class:`FailureKind` code, 0 if the run did not fail. ``step``: the failing step,
    counted from 1 at the first step of the run (-1 if none). ``index``: the particle slot
    (neighbour overflow, non-finite value, out of the domain) or the body (body solve) where it
    failed, -1 if none or not known (a cell over its capacity, a body solve that reached
    ``max_substeps`` with every body finite, an exhausted pool).
    """

    kind: Int[Array, "*batch"]
    step: Int[Array, "*batch"]
    index: Int[Array, "*batch"]

    @property
    def failed(self) -> Bool[Array, "*batch"]:
        return self.kind != FailureKind.NONE


def no_failure() -> Failure:
    """The record of a run that has not failed: kind ``NONE``, step and index -1."""
    none = jnp.asarray(-1, dtype=jnp.int32)
    return Failure(kind=jnp.asarray(FailureKind.NONE, dtype=jnp.int32), step=none, index=none)


def report(flag, kind: FailureKind, step, index) -> Failure:
    """A :class:`Failure` of ``kind`` at ``step`` and ``index`` where ``flag`` holds, else none."""
    flag = jnp.asarray(flag, dtype=bool)
    return Failure(
        kind=jnp.where(flag, jnp.int32(kind), jnp.int32(FailureKind.NONE)),
        step=jnp.where(flag, jnp.asarray(step, dtype=jnp.int32), -1),
        index=jnp.where(flag, jnp.asarray(index, dtype=jnp.int32), -1),
    )


def earliest(*failures: Failure) -> Failure:
    """The first of ``failures`` that failed (element-wise on batched records), else none."""
    chosen = no_failure()
    for failure in reversed(failures):
        chosen = jax.tree_util.tree_map(lambda a, b: jnp.where(failure.failed, a, b), failure, chosen)
    return chosen


def step_failure(diagnostics, step) -> Failure:
    """The failure one step's ``diagnostics`` (any pytree holding diagnostics modules with a
    ``failure(step)`` method) report at ``step``: the lowest code among them."""
    reporters = jax.tree_util.tree_leaves(diagnostics, is_leaf=lambda x: hasattr(x, "failure"))
    reports = [leaf.failure(step) for leaf in reporters if hasattr(leaf, "failure")]
    if not reports:
        return no_failure()
    stacked = jax.tree_util.tree_map(lambda *leaves: jnp.stack(leaves), *reports)
    k = jnp.argmin(jnp.where(stacked.failed, stacked.kind, len(FailureKind)))
    return jax.tree_util.tree_map(lambda leaf: leaf[k], stacked)


def checked(step):
    """``checked_step((state, failure), params, number) -> ((state, failure), diagnostics)``: ``step``
    numbered ``number`` in a run, its report folded into the run's ``failure``; once the run has
    failed the state stays the last good one, the state before the failing step."""

    def checked_step(carry, params, number):
        state, failure = carry
        new, diagnostics = step(state, params)
        failure = earliest(failure, step_failure(diagnostics, number))
        kept = jax.tree_util.tree_map(lambda old, fresh: jnp.where(failure.failed, old, fresh), state, new)
        return (kept, failure), diagnostics

    return checked_step


def describe(failure: Failure):
    """A sentence for a record, or a (nested) list of sentences for a batch of records."""
    kind, step, index = (np.asarray(leaf) for leaf in (failure.kind, failure.step, failure.index))
    if kind.ndim:
        return [describe(Failure(kind=k, step=s, index=i)) for k, s, i in zip(kind, step, index)]
    if kind == FailureKind.NONE:
        return "no failure"
    what, of = _WHAT[FailureKind(int(kind))]
    where = f", {of} {int(index)}" if of is not None and index >= 0 else ""
    return f"{what} at step {int(step)}{where}"
