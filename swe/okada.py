"""Surface displacement of rectangular faults in an elastic half-space (Okada 1985), differentiable and vmappable.

Okada's frame: x along strike, y horizontal and perpendicular to it (the fault dips towards -y), z up; the
fault's reference point lies on its deep edge at depth ``d``; it spans ``0 <= xi <= L`` along strike and
``0 <= eta <= W`` up dip. The singular lines (``q = 0``, ``xi = 0``, ``R + eta = 0``, ``R + xi = 0``, vertical dip)
are handled with the double-``where`` so values and gradients stay finite there, and the terms are written so that
autodiff gives the derivatives of the field itself on them, where that is smooth (all but a fault's surface trace):
arctangents by :func:`_atan_ratio`, and the parts with no derivative where two singular lines cross split off and
summed per line (:func:`_corner`).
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


def _atan_ratio(numerator, denominator):
    """``atan(numerator / denominator)``, 0 where ``denominator`` vanishes (the mean of its two sides), with
    derivatives there that are the limits of those beside it."""
    steep = jnp.abs(denominator) < jnp.abs(numerator)
    top, bottom = jnp.where(steep, denominator, numerator), jnp.where(steep, numerator, denominator)
    angle = jnp.arctan(top / _safe(bottom != 0, bottom))
    flipped = jnp.sign(numerator) * jnp.sign(denominator) * (0.5 * math.pi) - angle
    return jnp.where(steep, flipped, jnp.where(bottom != 0, angle, 0.0))


def _theta(xi, eta, q, radius):
    """``atan(xi eta / (q R))`` less its winding part ``sign(a) atan(b / q)`` (see :func:`_corner`), with ``a``, ``b``
    the larger and the smaller of ``xi``, ``eta`` in size; also returns ``swap``: ``a`` is ``xi``."""
    swap = jnp.abs(xi) > jnp.abs(eta)
    major, minor = jnp.where(swap, xi, eta), jnp.where(swap, eta, xi)
    sign = jnp.sign(major)
    denominator = major * major + jnp.abs(major) * radius + q * q
    return -jnp.arctan(sign * minor * q / _safe(denominator > 0, denominator)), swap


def _i5_winding(xi, q, sin_dip, cos_dip):
    """The winding part of the arctangent in Okada's ``I5`` (see :func:`_corner`), a function of ``xi`` and ``q``."""
    radius_xq = _safe_sqrt(xi * xi + q * q)
    return _atan_ratio(radius_xq * (1.0 + sin_dip) + q * cos_dip, xi * cos_dip)


def _i5_angle(xi, eta, q, radius, radius_xq, sin_dip, cos_dip):
    """The arctangent in Okada's ``I5``, less :func:`_i5_winding` where ``eta > 0``."""
    above = eta > 0
    numerator = eta * (radius_xq + q * cos_dip) + radius_xq * (radius + radius_xq) * sin_dip
    edge = radius_xq * (1.0 + sin_dip) + q * cos_dip
    spread = radius_xq + radius + eta
    remainder_denominator = 2.0 * (1.0 + sin_dip) * (radius + radius_xq) * (radius + eta) - edge * spread
    return _atan_ratio(
        jnp.where(above, -xi * cos_dip * spread, numerator),
        jnp.where(above, remainder_denominator, xi * (radius + radius_xq) * cos_dip),
    )


def _corner(xi, eta, q, sin_dip, cos_dip, cos_safe, vertical, mu_ratio):
    """The terms of Okada (1985) eqs. (25)-(30) at the stacked corners ``(xi, eta)``, less their winding parts, and
    the weights of those parts at each corner.

    The winding parts, of ``theta``, ``I5`` and ``1 / (R (R + xi))``, have no derivative on the lines ``xi = q = 0``
    or ``eta = q = 0``, where the field of a buried fault is smooth. Near those lines they are functions of
    ``(xi, q)`` or ``(eta, q)`` alone times a weight constant there (a sign), so they are added by
    :func:`_chinnery_lines` once per line, and cancel exactly between the two corners sharing it.
    """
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
    # behind the corner (xi < 0), 1 / (R (R + xi)) = 2 / (eta^2 + q^2) - 1 / (R (R - xi)), without cancellation;
    # the first part is the winding one
    behind = xi < 0
    r_r_xi = radius * (radius + jnp.where(behind, -xi, xi))
    inv_r_r_xi = jnp.where(behind, -1.0, 1.0) / _safe(r_r_xi > 0, r_r_xi)

    theta, swap = _theta(xi, eta, q, radius)
    r_plus_d = radius + d_tilde
    d_regular = r_plus_d > 8 * eps * scale
    inv_r_d = jnp.where(d_regular, 1.0 / _safe(d_regular, r_plus_d), 0.0)
    log_r_d = jnp.log(_safe(d_regular, r_plus_d))

    i5_sloping = mu_ratio * 2.0 / cos_safe * _i5_angle(xi, eta, q, radius, radius_xq, sin_dip, cos_safe)
    i4_sloping = mu_ratio / cos_safe * (log_r_d - sin_dip * log_r_eta)
    i3_sloping = mu_ratio * (y_tilde * inv_r_d / cos_safe - log_r_eta) + sin_dip / cos_safe * i4_sloping
    i1_sloping = -mu_ratio * xi * inv_r_d / cos_safe - sin_dip / cos_safe * i5_sloping

    i1_vertical = -0.5 * mu_ratio * xi * q * inv_r_d * inv_r_d
    i3_vertical = 0.5 * mu_ratio * (eta * inv_r_d + y_tilde * q * inv_r_d * inv_r_d - log_r_eta)
    i4_vertical = -mu_ratio * q * inv_r_d
    i5_vertical = -mu_ratio * xi * sin_dip * inv_r_d

    i3 = jnp.where(vertical, i3_vertical, i3_sloping)
    q_r_r_eta = q * inv_r_r_eta
    q_r_r_xi = q * inv_r_r_xi
    terms = dict(
        theta=theta,
        i1=jnp.where(vertical, i1_vertical, i1_sloping),
        i2=-mu_ratio * log_r_eta - i3,
        i3=i3,
        i4=jnp.where(vertical, i4_vertical, i4_sloping),
        i5=jnp.where(vertical, i5_vertical, i5_sloping),
        xi_q_r_r_eta=xi * q_r_r_eta,
        y_q_r_r_eta=y_tilde * q_r_r_eta,
        d_q_r_r_eta=d_tilde * q_r_r_eta,
        q_q_r_r_eta=q * q_r_r_eta,
        q_r_eta=q * radius * inv_r_r_eta,
        q_r=jnp.where(radius > 0, q / _safe(radius > 0, radius), 0.0),
        y_q_r_r_xi=y_tilde * q_r_r_xi,
        d_q_r_r_xi=d_tilde * q_r_r_xi,
    )
    weights = dict(
        theta_xi=jnp.where(swap, 0.0, jnp.sign(eta)),
        theta_eta=jnp.where(swap, jnp.sign(xi), 0.0),
        i5_xi=jnp.where(vertical | (eta <= 0), 0.0, 1.0),
        behind_eta=jnp.where(behind, 1.0, 0.0),
    )
    return terms, weights


def _chinnery(term):
    """``f(x, p) - f(x, p - W) - f(x - L, p) + f(x - L, p - W)`` over the stacked corners."""
    return (term[0] - term[1]) - (term[2] - term[3])


def _chinnery_lines(f, q, *groups):
    """:func:`_chinnery` of ``weight * f(line, q)`` summed over ``groups`` of ``(lines, weight, pair)``, with ``f``
    the same at the two corners on each line: ``xi`` for ``pair = 1`` (``lines = (x, x - L)``) or ``eta`` for
    ``pair = 2`` (``(p, p - W)``). ``f`` is evaluated only on the lines whose two weights differ, the others adding
    nothing (there ``f`` may have no derivative)."""
    lines, differences = [], []
    for group_lines, weight, pair in groups:
        lines += group_lines
        differences += [weight[0] - weight[pair], weight[3] - weight[3 - pair]]
    differences = jnp.stack(differences)
    used = differences != 0
    values = f(jnp.where(used, jnp.stack(lines), 1.0), jnp.where(used, jnp.stack([q] * len(lines)), 1.0))
    return jax.tree_util.tree_map(lambda value: (differences * value).sum(axis=0), values)


def _unit_displacements(t, sin_dip, cos_dip):
    """Okada (1985) eqs. (25)-(30) from the terms ``t`` (at the corners, or summed over them): the (strike, dip,
    tensile) triples of unit-dislocation components."""
    strike = (
        t["xi_q_r_r_eta"] + t["theta"] + t["i1"] * sin_dip,
        t["y_q_r_r_eta"] + cos_dip * t["q_r_eta"] + t["i2"] * sin_dip,
        t["d_q_r_r_eta"] + sin_dip * t["q_r_eta"] + t["i4"] * sin_dip,
    )
    dip = (
        t["q_r"] - t["i3"] * sin_dip * cos_dip,
        t["y_q_r_r_xi"] + cos_dip * t["theta"] - t["i1"] * sin_dip * cos_dip,
        t["d_q_r_r_xi"] + sin_dip * t["theta"] - t["i5"] * sin_dip * cos_dip,
    )
    across = t["xi_q_r_r_eta"] - t["theta"]
    tensile = (
        t["q_q_r_r_eta"] - t["i3"] * sin_dip * sin_dip,
        -t["d_q_r_r_xi"] - sin_dip * across - t["i1"] * sin_dip * sin_dip,
        t["y_q_r_r_xi"] + cos_dip * across - t["i5"] * sin_dip * sin_dip,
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
    cos_safe = _safe(~vertical, cos_dip)
    mu_ratio = 1.0 - 2.0 * poisson
    p = y * cos_dip + depth * sin_dip
    q = y * sin_dip - depth * cos_dip

    shape = jnp.broadcast_shapes(jnp.shape(x), jnp.shape(p), jnp.shape(length), jnp.shape(width))
    x, p, q = (jnp.broadcast_to(value, shape) for value in (x, p, q))
    length, width = jnp.broadcast_to(length, shape), jnp.broadcast_to(width, shape)
    xi = jnp.stack([x, x, x - length, x - length])
    eta = jnp.stack([p, p - width, p, p - width])
    corner_terms, weights = _corner(xi, eta, jnp.stack([q] * 4), sin_dip, cos_dip, cos_safe, vertical, mu_ratio)

    xi_lines = (x, x - length)
    eta_lines = (p, p - width)
    lines = dict.fromkeys(corner_terms, 0.0)
    lines["theta"] = _chinnery_lines(
        _atan_ratio, q, (xi_lines, weights["theta_xi"], 1), (eta_lines, weights["theta_eta"], 2)
    )
    i5_winding = functools.partial(_i5_winding, sin_dip=sin_dip, cos_dip=cos_safe)
    lines["i5"] = mu_ratio * 2.0 / cos_safe * _chinnery_lines(i5_winding, q, (xi_lines, weights["i5_xi"], 1))
    lines["i1"] = -sin_dip / cos_safe * lines["i5"]

    def behind(eta, q):
        square = eta * eta + q * q
        winding = jnp.where(square > 0, 2.0 * q / _safe(square > 0, square), 0.0)
        return (eta * cos_dip + q * sin_dip) * winding, (eta * sin_dip - q * cos_dip) * winding

    lines["y_q_r_r_xi"], lines["d_q_r_r_xi"] = _chinnery_lines(behind, q, (eta_lines, weights["behind_eta"], 2))

    def displacement(terms):
        strike, dip_part, tensile = _unit_displacements(terms, sin_dip, cos_dip)
        return [-strike_slip * a - dip_slip * b + opening * c for a, b, c in zip(strike, dip_part, tensile)]

    return tuple(
        (_chinnery(at_corners) + along_lines) / (2.0 * math.pi)
        for at_corners, along_lines in zip(displacement(corner_terms), displacement(lines))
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
