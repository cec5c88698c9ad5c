"""Surface displacement of rectangular faults in an elastic half-space (Okada 1985), differentiable and vmappable.

Okada's frame: x along strike, y horizontal and perpendicular to it (the fault dips towards -y), z up; the
fault's reference point lies on its deep edge at depth ``d``; it spans ``0 <= xi <= L`` along strike and
``0 <= eta <= W`` up dip. The singular lines (``q = 0``, ``xi = 0``, ``R + eta = 0``, ``R + xi = 0``, vertical dip)
are handled with the double-``where`` so values and gradients stay finite there.
"""

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from swe.grid import Grid


def _asarray(value):
    return jnp.asarray(value, dtype=jnp.result_type(float))


class Fault(eqx.Module):
    """One rectangular fault, or a batch of them along a leading axis (every field then has that axis).

    Fields: ``x``, ``y`` (m) of the centroid's surface projection on the grid; ``depth`` (m) of the centroid
    below the surface; ``strike`` (degrees clockwise from north, +y); ``dip`` (degrees, 0 < dip <= 90, down to
    the right of strike); ``rake`` (degrees, 90 = thrust); ``slip`` (m); ``length`` along strike and ``width``
    down dip (m); ``opening`` (m, tensile dislocation).
    """

    x: Float[Array, "*faults"] = eqx.field(converter=_asarray)
    y: Float[Array, "*faults"] = eqx.field(converter=_asarray)
    depth: Float[Array, "*faults"] = eqx.field(converter=_asarray)
    strike: Float[Array, "*faults"] = eqx.field(converter=_asarray)
    dip: Float[Array, "*faults"] = eqx.field(converter=_asarray)
    rake: Float[Array, "*faults"] = eqx.field(converter=_asarray)
    slip: Float[Array, "*faults"] = eqx.field(converter=_asarray)
    length: Float[Array, "*faults"] = eqx.field(converter=_asarray)
    width: Float[Array, "*faults"] = eqx.field(converter=_asarray)
    opening: Float[Array, "*faults"] = eqx.field(converter=_asarray, default=0.0)


def _safe(condition, value, fallback=1.0):
    """``value`` where ``condition`` holds, else ``fallback``: the inner half of the double-``where``."""
    return jnp.where(condition, value, fallback)


def _safe_sqrt(square):
    positive = square > 0
    return jnp.where(positive, jnp.sqrt(_safe(positive, square)), 0.0)


def _corner(xi, eta, q, sin_dip, cos_dip, vertical, mu_ratio):
    """Chinnery-term of Okada (1985) eqs. (25)-(30) at one corner: the nine unit-dislocation components."""
    eps = jnp.finfo(jnp.result_type(xi)).eps
    y_tilde = eta * cos_dip + q * sin_dip
    d_tilde = eta * sin_dip - q * cos_dip
    radius = _safe_sqrt(xi * xi + eta * eta + q * q)
    radius_xq = _safe_sqrt(xi * xi + q * q)
    scale = radius + 1.0

    r_plus_eta = radius + eta
    eta_regular = r_plus_eta > 8 * eps * scale
    log_r_eta = jnp.where(
        eta_regular,
        jnp.log(_safe(eta_regular, r_plus_eta)),
        -jnp.log(_safe(~eta_regular & (radius - eta > 0), radius - eta)),
    )
    inv_r_r_eta = jnp.where(eta_regular, 1.0 / _safe(eta_regular, radius * r_plus_eta), 0.0)
    r_plus_xi = radius + xi
    xi_regular = r_plus_xi > 8 * eps * scale
    inv_r_r_xi = jnp.where(xi_regular, 1.0 / _safe(xi_regular, radius * r_plus_xi), 0.0)

    q_nonzero = q != 0
    theta = jnp.where(q_nonzero, jnp.arctan(xi * eta / _safe(q_nonzero, q * radius)), 0.0)
    r_plus_d = radius + d_tilde
    d_regular = r_plus_d > 8 * eps * scale
    inv_r_d = jnp.where(d_regular, 1.0 / _safe(d_regular, r_plus_d), 0.0)
    log_r_d = jnp.log(_safe(d_regular, r_plus_d))

    cos_safe = _safe(~vertical, cos_dip)
    xi_nonzero = xi != 0
    i5_denominator = _safe(xi_nonzero, xi * (radius + radius_xq) * cos_safe)
    i5_sloping = (
        mu_ratio
        * 2.0
        / cos_safe
        * jnp.where(
            xi_nonzero,
            jnp.arctan((eta * (radius_xq + q * cos_dip) + radius_xq * (radius + radius_xq) * sin_dip) / i5_denominator),
            0.0,
        )
    )
    i4_sloping = mu_ratio / cos_safe * (log_r_d - sin_dip * log_r_eta)
    i3_sloping = mu_ratio * (y_tilde * inv_r_d / cos_safe - log_r_eta) + sin_dip / cos_safe * i4_sloping
    i1_sloping = -mu_ratio * xi * inv_r_d / cos_safe - sin_dip / cos_safe * i5_sloping

    i1_vertical = -0.5 * mu_ratio * xi * q * inv_r_d * inv_r_d
    i3_vertical = 0.5 * mu_ratio * (eta * inv_r_d + y_tilde * q * inv_r_d * inv_r_d - log_r_eta)
    i4_vertical = -mu_ratio * q * inv_r_d
    i5_vertical = -mu_ratio * xi * sin_dip * inv_r_d

    i1 = jnp.where(vertical, i1_vertical, i1_sloping)
    i3 = jnp.where(vertical, i3_vertical, i3_sloping)
    i4 = jnp.where(vertical, i4_vertical, i4_sloping)
    i5 = jnp.where(vertical, i5_vertical, i5_sloping)
    i2 = -mu_ratio * log_r_eta - i3

    q_over_r = jnp.where(radius > 0, q / _safe(radius > 0, radius), 0.0)
    q_over_r_eta = q * radius * inv_r_r_eta
    strike = (
        xi * q * inv_r_r_eta + theta + i1 * sin_dip,
        y_tilde * q * inv_r_r_eta + cos_dip * q_over_r_eta + i2 * sin_dip,
        d_tilde * q * inv_r_r_eta + sin_dip * q_over_r_eta + i4 * sin_dip,
    )
    dip = (
        q_over_r - i3 * sin_dip * cos_dip,
        y_tilde * q * inv_r_r_xi + cos_dip * theta - i1 * sin_dip * cos_dip,
        d_tilde * q * inv_r_r_xi + sin_dip * theta - i5 * sin_dip * cos_dip,
    )
    across = xi * q * inv_r_r_eta - theta
    tensile = (
        q * q * inv_r_r_eta - i3 * sin_dip * sin_dip,
        -d_tilde * q * inv_r_r_xi - sin_dip * across - i1 * sin_dip * sin_dip,
        y_tilde * q * inv_r_r_xi + cos_dip * across - i5 * sin_dip * sin_dip,
    )
    return strike, dip, tensile


def okada_local(
    x, y, *, depth, dip, length, width, strike_slip, dip_slip, opening, poisson=0.25
) -> tuple[Array, Array, Array]:
    """Surface displacement (m) at ``(x, y)`` in Okada's frame (m), Okada (1985) eqs. (25)-(30).

    Args:
        x, y: observation point(s) on the free surface, in metres, relative to the fault's reference point
            (on the deep edge, at the start of its length).
        depth: depth ``d`` of the deep edge (m); dip in degrees (0 < dip <= 90); length, width in metres.
        strike_slip, dip_slip, opening: dislocation components ``U1, U2, U3`` (m).
        poisson: Poisson's ratio; ``mu / (lambda + mu) = 1 - 2 poisson``.

    Returns:
        ``(ux, uy, uz)``: along strike, across strike, up (m).
    """
    dip_radians = jnp.deg2rad(dip)
    sin_dip, cos_dip = jnp.sin(dip_radians), jnp.cos(dip_radians)
    vertical = jnp.abs(cos_dip) < jnp.sqrt(jnp.finfo(jnp.result_type(cos_dip)).eps)
    cos_dip = jnp.where(vertical, 0.0, cos_dip)
    mu_ratio = 1.0 - 2.0 * poisson
    p = y * cos_dip + depth * sin_dip
    q = y * sin_dip - depth * cos_dip

    shape = jnp.broadcast_shapes(jnp.shape(x), jnp.shape(p), jnp.shape(length), jnp.shape(width))
    x, p, q = (jnp.broadcast_to(value, shape) for value in (x, p, q))
    length, width = jnp.broadcast_to(length, shape), jnp.broadcast_to(width, shape)
    xi = jnp.stack([x, x, x - length, x - length])
    eta = jnp.stack([p, p - width, p, p - width])
    sign = jnp.array([1.0, -1.0, -1.0, 1.0], dtype=xi.dtype).reshape((4,) + (1,) * len(shape))
    strike, dip_part, tensile = _corner(xi, eta, jnp.stack([q] * 4), sin_dip, cos_dip, vertical, mu_ratio)
    return tuple(
        (sign * (-strike_slip * a - dip_slip * b + opening * c)).sum(axis=0) / (2.0 * math.pi)
        for a, b, c in zip(strike, dip_part, tensile)
    )


def fault_displacement(fault: Fault, x, y, *, poisson: float = 0.25) -> tuple[Array, Array, Array]:
    """Surface displacement (m) ``(east, north, up)`` of one fault at grid points ``(x, y)`` (m, east and north)."""
    strike = jnp.deg2rad(fault.strike)
    dip = jnp.deg2rad(fault.dip)
    along_east, along_north = jnp.sin(strike), jnp.cos(strike)
    across_east, across_north = -jnp.cos(strike), jnp.sin(strike)
    dx, dy = x - fault.x, y - fault.y
    local_x = dx * along_east + dy * along_north + 0.5 * fault.length
    local_y = dx * across_east + dy * across_north + 0.5 * fault.width * jnp.cos(dip)
    rake = jnp.deg2rad(fault.rake)
    ux, uy, uz = okada_local(
        local_x,
        local_y,
        depth=fault.depth + 0.5 * fault.width * jnp.sin(dip),
        dip=fault.dip,
        length=fault.length,
        width=fault.width,
        strike_slip=fault.slip * jnp.cos(rake),
        dip_slip=fault.slip * jnp.sin(rake),
        opening=fault.opening,
        poisson=poisson,
    )
    return ux * along_east + uy * across_east, ux * along_north + uy * across_north, uz


def _is_concrete(tree) -> bool:
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(tree))


def validate_faults(faults: Fault, grid: Grid) -> None:
    """Refuse faults with non-finite or out-of-range fields, or whose centroid lies outside ``grid`` (ValueError)."""
    fields = {
        name: np.atleast_1d(np.asarray(getattr(faults, name), dtype=np.float64)) for name in Fault.__annotations__
    }
    for name, values in fields.items():
        if not np.all(np.isfinite(values)):
            raise ValueError(f"Fault.{name} must be finite, got {values.tolist()}")
    ranges = {
        "dip": (0.0, 90.0, "0 < dip <= 90 degrees"),
        "length": (0.0, np.inf, "> 0 m"),
        "width": (0.0, np.inf, "> 0 m"),
    }
    for name, (low, high, text) in ranges.items():
        values = fields[name]
        if np.any(values <= low) or np.any(values > high):
            raise ValueError(f"Fault.{name} must be {text}, got {values.tolist()}")
    top = fields["depth"] - 0.5 * fields["width"] * np.sin(np.deg2rad(fields["dip"]))
    if np.any(top < 0.0):
        raise ValueError(
            f"Fault.depth puts the fault's top edge above the surface (top-edge depths {top.tolist()} m); "
            "the centroid depth must be >= width/2 * sin(dip)"
        )
    x_min, x_max, y_min, y_max = grid.extent
    for index, (x, y) in enumerate(zip(fields["x"], fields["y"])):
        if not grid.contains(float(x), float(y)):
            raise ValueError(
                f"Fault.x, Fault.y of fault {index} = ({x}, {y}) m lie outside the grid "
                f"x in [{x_min}, {x_max}], y in [{y_min}, {y_max}] m"
            )


def initial_elevation(
    faults: Fault,
    grid: Grid,
    depth: Float[Array, "ny nx"] | None = None,
    *,
    horizontal: bool = False,
    poisson: float = 0.25,
) -> Float[Array, "ny nx"]:
    """Initial sea-surface elevation (m) on the grid's cell centres from one or a batch of faults.

    The vertical displacements of all faults are summed (``vmap`` over the leading axis when batched). With
    ``horizontal=True`` the horizontal displacement moving the sloping sea floor adds ``u_e dh/dx + u_n dh/dy``
    (Tanioka & Satake 1996); ``depth`` (m, positive below the datum) is then required. For a transect the
    row's y coordinate is used. Concrete faults are checked with :func:`validate_faults` first.
    """
    if _is_concrete(faults):
        validate_faults(faults, grid)
    if horizontal and depth is None:
        raise ValueError("depth is required when horizontal=True (the sea floor's slope enters)")
    return _elevation(faults, grid, depth if horizontal else None, poisson)


@functools.partial(jax.jit, static_argnames=("grid", "poisson"))
def _elevation(faults: Fault, grid: Grid, depth, poisson: float):
    x, y = (jnp.asarray(c, jnp.result_type(float)) for c in grid.mesh())

    def one(fault):
        return fault_displacement(fault, x, y, poisson=poisson)

    if jnp.ndim(faults.slip) == 0:
        east, north, up = one(faults)
    else:
        shape = jnp.shape(faults.slip)
        batch = jax.tree_util.tree_map(lambda leaf: jnp.broadcast_to(leaf, shape), faults)
        east, north, up = (part.sum(axis=0) for part in jax.vmap(one)(batch))
    if depth is None:
        return up
    slope_x = jnp.gradient(depth, grid.dx, axis=1)
    slope_y = jnp.gradient(depth, grid.dy, axis=0) if grid.ny > 1 else jnp.zeros_like(depth)
    return up + east * slope_x + north * slope_y
