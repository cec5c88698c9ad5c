"""Preconditioned conjugate gradients, matrix-free and differentiable.

The preconditioner is Jacobi (the inverse diagonal) unless another symmetric positive definite one
is given, such as :func:`sphjax.multilevel.multilevel_preconditioner`.

The iteration runs in a ``lax.while_loop`` and stops when the recursively updated residual satisfies
``||r||_2 <= rtol ||b||_2``; the true residual is evaluated once at the end and reported, and the
solve counts as converged when it is within twice ``rtol`` (in float32 the recursive residual can
fall below ``rtol`` while the true one stalls above it).
It is wrapped in ``lax.custom_linear_solve`` so that derivatives of the solution with respect to
the right-hand side and to the arrays the operator closes over are obtained implicitly, by a
second solve with the same (symmetric) operator, not by differentiating the iterations.
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int


CONVERGENCE_SLACK = 2.0


class SolveInfo(eqx.Module):
    """How a linear solve ended: iterations used, relative residual reached, and whether it met ``rtol``."""

    iterations: Int[Array, ""]
    residual: Float[Array, ""]
    converged: Bool[Array, ""]


def _pcg(matvec, b, x0, precondition, rtol, max_iterations):
    b_norm = jnp.linalg.norm(b)
    threshold = (rtol * jnp.where(b_norm > 0, b_norm, 1.0)) ** 2
    r = b - matvec(x0)
    z = precondition(r)
    initial = (x0, r, z, jnp.vdot(r, z), jnp.vdot(r, r), jnp.int32(0))

    def unfinished(carry):
        *_, rr, k = carry
        return (rr > threshold) & (k < max_iterations)

    def iterate(carry):
        x, r, p, rz, _, k = carry
        ap = matvec(p)
        pap = jnp.vdot(p, ap)
        step = jnp.where(pap > 0, rz / jnp.where(pap > 0, pap, 1.0), 0.0)
        x = x + step * p
        r = r - step * ap
        z = precondition(r)
        rz_new = jnp.vdot(r, z)
        beta = jnp.where(rz > 0, rz_new / jnp.where(rz > 0, rz, 1.0), 0.0)
        return x, r, z + beta * p, rz_new, jnp.vdot(r, r), k + 1

    x, *_, k = jax.lax.while_loop(unfinished, iterate, initial)
    residual = jnp.linalg.norm(b - matvec(x)) / jnp.where(b_norm > 0, b_norm, 1.0)
    return x, SolveInfo(iterations=k, residual=residual, converged=residual <= CONVERGENCE_SLACK * rtol)


def solve_spd(
    matvec: Callable[[Array], Array],
    b: Float[Array, " n"],
    *,
    diagonal: Float[Array, " n"],
    x0: Float[Array, " n"],
    rtol: float,
    max_iterations: int,
    preconditioner: Callable[[Array], Array] | None = None,
) -> tuple[Float[Array, " n"], SolveInfo]:
    """Solve A x = b for a symmetric positive definite A given as ``matvec``.

    ``diagonal`` (positive) gives the Jacobi preconditioner, ``x0`` the warm start.
    ``preconditioner``, if given, replaces Jacobi: a fixed linear, symmetric positive definite map
    ``r -> z`` approximating A^-1 r, whose arrays are constants for differentiation (wrap them in
    ``jax.lax.stop_gradient``); it changes the iterations, not the solution or its derivatives.
    """
    x0 = jax.lax.stop_gradient(x0)
    if preconditioner is None:
        inverse_diagonal = jax.lax.stop_gradient(1.0 / diagonal)

        def precondition(r):
            return inverse_diagonal * r

    else:
        precondition = preconditioner

    def solve(operator, rhs):
        return _pcg(operator, rhs, x0, precondition, rtol, max_iterations)

    def transpose_solve(operator, rhs):
        return _pcg(operator, rhs, jnp.zeros_like(rhs), precondition, rtol, max_iterations)

    return jax.lax.custom_linear_solve(matvec, b, solve, transpose_solve, has_aux=True)
