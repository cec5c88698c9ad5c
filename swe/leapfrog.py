"""One step of the long-wave equations on a staggered grid, leapfrog in time (TUNAMI-N2 family).

Unknowns: the elevation ``eta`` (m) at cell centres at whole steps; the depth-averaged velocities ``u, v``
(m/s) and the fluxes ``M, N`` (m²/s) at cell faces at half steps; ``D = h + eta`` is the total depth over
the still-water depth ``h``.

    deta/dt + dM/dx + dN/dy = 0
    du/dt + u du/dx + v du/dy + g deta/dx + g n² u |u| / D^(4/3) = 0   (and v likewise)

Continuity is in flux form with the face flux ``M = D_up u`` carried by the upwind total depth, and the
advection is the upwind form of Stelling & Duinmeijer (2003), momentum-conserving where the flow slows down
and energy-head where it speeds up: with it the scheme is mass-conservative, keeps depths non-negative,
stays stable in supercritical flow (dam breaks, run-down) and moves the wet/dry front without special cases. Manning friction is implicit in the new velocity with
``|u|`` lagged. Cells shallower than ``minimum_depth`` are dry; a face carries flow only when the water on
its upwind side stands above the higher of the two bottoms. The linear option drops advection and uses the
still-water depth at faces (deep water, no moving shoreline).
"""

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from swe.boundary import Boundaries, edge_velocity, has_sponge, sponge_factors
from swe.grid import Grid, config_from_mapping


@dataclasses.dataclass(frozen=True, kw_only=True)
class SWEConfig:
    """Static structure of a long-wave run (hashable; a jit static argument).

    Fields: ``grid``; ``time_step`` (s); ``nonlinear`` (False: linear long waves on the still depth, no
    advection, no moving shoreline); ``friction`` (Manning bottom friction); ``minimum_depth`` (m, cells
    shallower are dry); ``gravity`` (m/s²); ``boundaries``; ``courant_limit``: the largest allowed
    ``dt sqrt(g D_max) sqrt(1/dx² + 1/dy²)``.
    """

    grid: Grid
    time_step: float
    nonlinear: bool = True
    friction: bool = True
    minimum_depth: float = 1e-3
    gravity: float = 9.81
    boundaries: Boundaries = Boundaries()
    courant_limit: float = 1.0

    def __post_init__(self):
        if not isinstance(self.grid, Grid):
            raise ValueError(f"SWEConfig.grid must be a Grid, got {type(self.grid).__name__}")
        if not isinstance(self.boundaries, Boundaries):
            raise ValueError(f"SWEConfig.boundaries must be a Boundaries, got {type(self.boundaries).__name__}")
        for name, low in (("time_step", 0.0), ("minimum_depth", 0.0), ("gravity", 0.0), ("courant_limit", 0.0)):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= low:
                raise ValueError(f"SWEConfig.{name} must be a finite number > {low}, got {value!r}")
        if self.courant_limit > 1.0:
            raise ValueError(f"SWEConfig.courant_limit must be in (0, 1], got {self.courant_limit}")
        self.boundaries.check_fits(self.grid)

    @classmethod
    def from_dict(cls, mapping: Mapping[str, Any]) -> "SWEConfig":
        """The config described by a nested mapping (``grid`` and ``boundaries`` as mappings too).

        Raises:
            ValueError: naming any key the config (or its grid / boundaries) does not have.
        """
        mapping = dict(mapping)
        if isinstance(mapping.get("grid"), Mapping):
            mapping["grid"] = Grid.from_dict(mapping["grid"])
        if isinstance(mapping.get("boundaries"), Mapping):
            mapping["boundaries"] = Boundaries.from_dict(mapping["boundaries"])
        return config_from_mapping(cls, mapping)


class SWEParams(eqx.Module):
    """What a study varies: the still-water depth ``depth`` (m, positive below the datum, negative on land,
    shape ``(ny, nx)``) and Manning's roughness ``manning`` (s m^-1/3, a scalar or one per cell)."""

    depth: Float[Array, "ny nx"]
    manning: Float[Array, "*cells"]


class SWEState(eqx.Module):
    """The evolving fields: ``elevation`` (m) at step ``step`` and time ``time`` (s); at faces half a step
    earlier, the velocities ``velocity_x`` (m/s, x-faces, ``(ny, nx + 1)``), ``velocity_y`` (y-faces,
    ``(ny + 1, nx)``) and the fluxes ``flux_x``, ``flux_y`` (m²/s) that carried the last elevation update;
    ``maximum_elevation`` (m) over wet instants so far (dry cells keep their ground level)."""

    time: Float[Array, ""]
    step: Int[Array, ""]
    elevation: Float[Array, "ny nx"]
    velocity_x: Float[Array, "ny nx_faces"]
    velocity_y: Float[Array, "ny_faces nx"]
    flux_x: Float[Array, "ny nx_faces"]
    flux_y: Float[Array, "ny_faces nx"]
    maximum_elevation: Float[Array, "ny nx"]


def _is_concrete(tree) -> bool:
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(tree))


def stable_time_step(config: SWEConfig, params: SWEParams, state: SWEState | None = None) -> float:
    """The largest stable step (s): ``courant_limit / ((|u| + sqrt(g D_max)) sqrt(1/dx² + 1/dy²))``.

    ``D_max`` is the deepest still water plus the highest initial elevation; ``|u|`` the largest initial speed.
    """
    grid = config.grid
    depth = np.asarray(params.depth, dtype=np.float64)
    deepest = float(depth.max())
    speed = 0.0
    if state is not None:
        elevation = np.asarray(state.elevation, dtype=np.float64)
        total = depth + elevation
        deepest = float(total.max())
        speed = max(
            float(np.abs(np.asarray(state.velocity_x)).max()), float(np.abs(np.asarray(state.velocity_y)).max())
        )
    inverse_spacing = 1.0 / grid.dx if grid.is_transect else math.hypot(1.0 / grid.dx, 1.0 / grid.dy)
    celerity = math.sqrt(config.gravity * max(deepest, config.minimum_depth)) + speed
    return config.courant_limit / (celerity * inverse_spacing)


def check_inputs(config: SWEConfig, params: SWEParams, state: SWEState | None = None) -> None:
    """Refuse bad inputs before anything is compiled (ValueError naming the field and the allowed range).

    Checks: depth finite with the grid's shape, Manning n finite and >= 0, the state's shapes and finite
    values, and the time step within the CFL bound of :func:`stable_time_step`.
    """
    depth = np.asarray(params.depth)
    if depth.shape != config.grid.shape:
        raise ValueError(f"SWEParams.depth has shape {depth.shape}, expected the grid's {config.grid.shape}")
    bad = ~np.isfinite(depth)
    if bad.any():
        j, i = np.argwhere(bad)[0]
        raise ValueError(
            f"SWEParams.depth must be finite everywhere; {int(bad.sum())} cells are not "
            f"(first at row {j}, column {i}: {depth[j, i]})"
        )
    manning = np.asarray(params.manning)
    if not np.all(np.isfinite(manning)) or np.any(manning < 0):
        raise ValueError(f"SWEParams.manning must be finite and >= 0 s m^-1/3, got {manning.ravel()[:4].tolist()}")
    if state is not None:
        ny, nx = config.grid.shape
        expected = {"elevation": (ny, nx), "velocity_x": (ny, nx + 1), "velocity_y": (ny + 1, nx)}
        for name, shape in expected.items():
            value = np.asarray(getattr(state, name))
            if value.shape != shape:
                raise ValueError(f"SWEState.{name} has shape {value.shape}, expected {shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"SWEState.{name} must be finite")
    bound = stable_time_step(config, params, state)
    if config.time_step > bound:
        raise ValueError(
            f"SWEConfig.time_step = {config.time_step} s exceeds the CFL bound {bound:.6g} s "
            f"(courant_limit {config.courant_limit}); choose time_step <= {bound:.6g} s"
        )


def initial_state(
    config: SWEConfig,
    params: SWEParams,
    elevation: Float[Array, "ny nx"] | None = None,
    velocity_x: Float[Array, "ny nx_faces"] | None = None,
) -> SWEState:
    """The state at t = 0: still water (or ``elevation``, m) at rest (or moving with ``velocity_x``, m/s, on
    the x-faces half a step before t = 0), land left dry.

    Where the elevation lies below the ground (``h + eta < 0``) it is raised to the ground. Concrete inputs
    are checked with :func:`check_inputs`.
    """
    ny, nx = config.grid.shape
    depth = jnp.asarray(params.depth)
    eta = jnp.zeros_like(depth) if elevation is None else jnp.asarray(elevation, dtype=depth.dtype)
    if not config.nonlinear:
        eta = jnp.where(depth > config.minimum_depth, eta, 0.0)
    eta = jnp.maximum(eta, -depth)
    zeros_x, zeros_y = jnp.zeros((ny, nx + 1), depth.dtype), jnp.zeros((ny + 1, nx), depth.dtype)
    velocity_x = zeros_x if velocity_x is None else jnp.asarray(velocity_x, dtype=depth.dtype)
    state = SWEState(
        time=jnp.zeros((), depth.dtype),
        step=jnp.zeros((), jnp.int32),
        elevation=eta,
        velocity_x=velocity_x,
        velocity_y=zeros_y,
        flux_x=velocity_x * _face_depth(config, eta, depth, velocity_x, X_AXIS),
        flux_y=zeros_y,
        maximum_elevation=eta,
    )
    if _is_concrete((params, state)):
        check_inputs(config, params, state)
    return state


class _Axis:
    """Slices along one array axis: the faces or cells below, above and inside, and the two ends."""

    def __init__(self, axis: int):
        self.axis = axis

    def part(self, array, start, stop):
        stop = array.shape[self.axis] + stop if stop <= 0 else stop
        return jax.lax.slice_in_dim(array, start, stop, axis=self.axis)

    def low(self, array):
        return self.part(array, 0, -1)

    def high(self, array):
        return self.part(array, 1, 0)

    def inner(self, array):
        return self.part(array, 1, -1)

    def first(self, array):
        return self.part(array, 0, 1 - array.shape[self.axis])

    def last(self, array):
        return self.part(array, array.shape[self.axis] - 1, 0)

    def join(self, first, interior, last):
        return jnp.concatenate([first, interior, last], axis=self.axis)

    def inner_differences(self, array, inner: "_Axis"):
        """The differences to the next and from the previous slice along this axis, zero beyond the ends, on
        the inner slices along the other axis ``inner`` of a 2D ``array``."""
        if self.axis == array.ndim - 1:
            # Shifted slices of the flattened array: the neighbours along a row are one element away, every load
            # is a plain contiguous slice (XLA on CPU vectorizes these, not a padding along the contiguous axis),
            # and the two wrapped-around end columns are masked.
            rows, columns = array.shape
            flat = array.reshape(-1)
            low, high = columns, (rows - 1) * columns
            middle = flat[low:high].reshape(rows - 2, columns)
            following = flat[low + 1 : high + 1].reshape(rows - 2, columns)
            preceding = flat[low - 1 : high - 1].reshape(rows - 2, columns)
            column = jax.lax.broadcasted_iota(jnp.int32, middle.shape, 1)
            to_next = jnp.where(column == columns - 1, 0.0, following - middle)
            from_previous = jnp.where(column == 0, 0.0, middle - preceding)
            return to_next, from_previous
        step = inner.inner(self.high(array) - self.low(array))
        after, before = [(0, 0)] * array.ndim, [(0, 0)] * array.ndim
        after[self.axis], before[self.axis] = (0, 1), (1, 0)
        return jnp.pad(step, after), jnp.pad(step, before)


def _interior_face_depth(config, eta, depth, inner_velocity, along: _Axis):
    """Depth (m) carrying the flux through the interior faces along ``along``: the upwind water level over the
    higher bottom (nonlinear), or the mean still-water depth where both cells are wet (linear)."""
    low, high = along.low(depth), along.high(depth)
    if config.nonlinear:
        eta_low, eta_high = along.low(eta), along.high(eta)
        # The upwind level, the higher of the two at rest.
        level = jnp.maximum(
            jnp.where(inner_velocity < 0, -jnp.inf, eta_low), jnp.where(inner_velocity > 0, -jnp.inf, eta_high)
        )
        return jnp.maximum(level + jnp.minimum(low, high), 0.0)
    dmin = config.minimum_depth
    return jnp.where((low > dmin) & (high > dmin), 0.5 * (low + high), 0.0)


def _face_depth(config, eta, depth, velocity, along: _Axis):
    """:func:`_interior_face_depth` on every face along ``along``; the edge faces take the adjacent cell's depth."""
    total = jnp.maximum(depth + eta, 0.0) if config.nonlinear else jnp.where(depth > config.minimum_depth, depth, 0.0)
    interior = _interior_face_depth(config, eta, depth, along.inner(velocity), along)
    return along.join(along.first(total), interior, along.last(total))


def _advection(velocity, flux, across_flux, mean_depth, spacing, across_spacing, along: _Axis, across: _Axis | None):
    """Upwind advection ``u du/dx + v du/dy`` (m/s²) at the interior faces along ``along``, after Stelling &
    Duinmeijer (2003): where the flow slows down along itself the momentum-conserving form
    ``(d(q u*)/dx - u dq/dx) / D`` (cell-mean flux ``q``, upwind face velocity ``u*``), so bores move at the
    right speed; where it speeds up the energy-head form ``d(u²/2)/dx``, so a front running onto dry land
    is not held back. Across the flow (``across``, None for a transect) the momentum-conserving form is used.

    The momentum-conserving form is evaluated as ``min(q+, 0) (u+ - u) + max(q-, 0) (u - u-)``, with
    ``q-``, ``q+`` the fluxes behind and ahead of the face and ``u-``, ``u+`` the velocities there (the
    same upwind differences, without selecting products); beyond the outer rows the difference is zero.
    """
    inner = along.inner(velocity)
    behind, ahead = along.part(velocity, 0, -2), along.part(velocity, 2, 0)
    upstream = jnp.where(inner >= 0, behind, ahead)
    direction = jnp.where(inner >= 0, 1.0, -1.0)
    energy = direction * 0.5 * (inner * inner - upstream * upstream) / spacing
    discharge = 0.5 * (along.low(flux) + along.high(flux))
    change = (
        jnp.minimum(along.high(discharge), 0.0) * (ahead - inner)
        + jnp.maximum(along.low(discharge), 0.0) * (inner - behind)
    )
    result = jnp.where(inner * inner > upstream * upstream, energy, change / (spacing * mean_depth))
    if across is not None:
        across_discharge = 0.5 * (along.low(across_flux) + along.high(across_flux))
        to_next, from_previous = across.inner_differences(velocity, along)
        cross = (
            jnp.minimum(across.high(across_discharge), 0.0) * to_next
            + jnp.maximum(across.low(across_discharge), 0.0) * from_previous
        )
        result = result + cross / (across_spacing * mean_depth)
    return result


def _momentum(
    config, eta, depth, manning, velocity, flux, across_velocity, across_flux, spacing, across_spacing, along, across
):
    """New velocities (m/s) at the interior faces along ``along``; ``velocity``/``flux`` are the old values
    on these faces, ``across_*`` those on the faces of the other axis (``across`` None for a transect)."""
    g, dt, dmin = config.gravity, config.time_step, config.minimum_depth
    old = along.inner(velocity)
    carrying = _interior_face_depth(config, eta, depth, old, along)
    active = carrying > dmin
    if config.nonlinear:
        total = jnp.maximum(depth + eta, 0.0)
        mean_depth = jnp.maximum(0.5 * (along.low(total) + along.high(total)), dmin)
    else:
        mean_depth = carrying
    mean_depth = jnp.where(active, mean_depth, 1.0)
    tendency = g * (along.high(eta) - along.low(eta)) / spacing
    if config.nonlinear:
        tendency = tendency + _advection(
            velocity, flux, across_flux, mean_depth, spacing, across_spacing, along, across
        )
    new = old - dt * tendency
    if config.friction:
        speed_squared = old * old
        if across is not None:
            low, high = across.low(across_velocity), across.high(across_velocity)
            mean_across = 0.25 * (along.low(low) + along.high(low) + along.low(high) + along.high(high))
            speed_squared = speed_squared + mean_across * mean_across
        moving = speed_squared > 0
        speed = jnp.where(moving, jnp.sqrt(jnp.where(moving, speed_squared, 1.0)), 0.0)
        new = new / (1.0 + dt * g * manning * manning * speed * jnp.exp(-4.0 / 3.0 * jnp.log(mean_depth)))
    return jnp.where(active, new, 0.0)


def _with_edges(config, interior, eta, depth, low_kind, high_kind, along: _Axis):
    """Interior velocities with the two outer faces along ``along`` attached (walls, radiating edges)."""
    total = depth + eta if config.nonlinear else depth
    first_total, last_total = along.first(total), along.last(total)
    speeds = []
    for kind, sign, end_total, end_eta in (
        (low_kind, -1.0, first_total, along.first(eta)),
        (high_kind, 1.0, last_total, along.last(eta)),
    ):
        speeds.append(edge_velocity(kind, sign, end_eta, end_total, config.gravity, config.minimum_depth))
    return along.join(speeds[0], interior, speeds[1])


def _limit_outflow(config, total, flux_x, flux_y, two_dimensional):
    """Scale each cell's outgoing fluxes so that one step cannot drain more water than it holds."""
    dt, grid = config.time_step, config.grid
    outflow = dt * (jnp.maximum(flux_x[:, 1:], 0.0) - jnp.minimum(flux_x[:, :-1], 0.0)) / grid.dx
    if two_dimensional:
        outflow = outflow + dt * (jnp.maximum(flux_y[1:, :], 0.0) - jnp.minimum(flux_y[:-1, :], 0.0)) / grid.dy
    available = jnp.maximum(total, 0.0)
    excess = outflow > available
    # Where nothing drains too much the ratio is exactly 1 (or 0 in an empty cell that sends nothing), so the
    # factor is a function of the ratio alone and the flux updates read it alone; no denominator is zero.
    ratio = available / jnp.where(excess, outflow, jnp.where(available > 0, available, 1.0))
    factor = jnp.minimum(ratio, 1.0)

    def beside(width):
        return jnp.pad(factor, width, constant_values=1.0)

    # One padding per side, each with a single consumer, so that XLA fuses them into the flux update.
    flux_x = flux_x * jnp.where(flux_x >= 0, beside(((0, 0), (1, 0))), beside(((0, 0), (0, 1))))
    if two_dimensional:
        flux_y = flux_y * jnp.where(flux_y >= 0, beside(((1, 0), (0, 0))), beside(((0, 1), (0, 0))))
    return flux_x, flux_y


X_AXIS, Y_AXIS = _Axis(1), _Axis(0)


def loop_params(config: SWEConfig, params: SWEParams) -> SWEParams:
    """``params`` as a time loop over :func:`make_step` should carry them, with the same results: on a transect
    a scalar Manning n becomes one value per cell. Read as a scalar inside the loop, it keeps XLA on the CPU from
    vectorizing the transect's momentum update (3× slower at 1e6 cells); call this before the loop, in the same
    jitted function or outside it."""
    if config.grid.is_transect and jnp.ndim(params.manning) == 0:
        manning = jnp.broadcast_to(jnp.asarray(params.manning), jnp.shape(params.depth))
        return SWEParams(depth=params.depth, manning=manning)
    return params


def make_step(config: SWEConfig) -> Callable[[SWEState, SWEParams], SWEState]:
    """A pure function ``step(state, params) -> state`` advancing the fields by ``config.time_step``.

    Velocities and fluxes go from the half step before ``state.time`` to the one after, then the elevation from
    ``state.time`` to ``state.time + dt``. The grid's structure (transect or plane, linear or not, friction,
    sponges) is fixed here, so only what the scene needs is built. A time loop of one's own should step with
    :func:`loop_params` of the params, as :func:`swe.simulate` does.
    """
    grid, boundaries = config.grid, config.boundaries
    two_dimensional = not grid.is_transect
    dt, dmin = config.time_step, config.minimum_depth
    sponge = has_sponge(boundaries, grid)
    if sponge:
        cell_factor, x_face_factor, y_face_factor = sponge_factors(boundaries, grid, dt)

    def step(state: SWEState, params: SWEParams) -> SWEState:
        eta, depth = state.elevation, params.depth
        manning = params.manning
        manning_x = manning if jnp.ndim(manning) == 0 else 0.5 * (manning[:, :-1] + manning[:, 1:])
        interior_x = _momentum(
            config,
            eta,
            depth,
            manning_x,
            state.velocity_x,
            state.flux_x,
            state.velocity_y,
            state.flux_y,
            grid.dx,
            grid.dy,
            X_AXIS,
            Y_AXIS if two_dimensional else None,
        )
        velocity_x = _with_edges(config, interior_x, eta, depth, boundaries.west, boundaries.east, X_AXIS)
        if two_dimensional:
            manning_y = manning if jnp.ndim(manning) == 0 else 0.5 * (manning[:-1, :] + manning[1:, :])
            interior_y = _momentum(
                config,
                eta,
                depth,
                manning_y,
                state.velocity_y,
                state.flux_y,
                state.velocity_x,
                state.flux_x,
                grid.dy,
                grid.dx,
                Y_AXIS,
                X_AXIS,
            )
            velocity_y = _with_edges(config, interior_y, eta, depth, boundaries.south, boundaries.north, Y_AXIS)
        else:
            velocity_y = state.velocity_y
        if sponge:
            velocity_x = velocity_x * x_face_factor
            velocity_y = velocity_y * y_face_factor if two_dimensional else velocity_y
        flux_x = velocity_x * _face_depth(config, eta, depth, velocity_x, X_AXIS)
        flux_y = velocity_y * _face_depth(config, eta, depth, velocity_y, Y_AXIS) if two_dimensional else state.flux_y
        if config.nonlinear:
            flux_x, flux_y = _limit_outflow(config, depth + eta, flux_x, flux_y, two_dimensional)

        divergence = (flux_x[:, 1:] - flux_x[:, :-1]) / grid.dx
        if two_dimensional:
            divergence = divergence + (flux_y[1:, :] - flux_y[:-1, :]) / grid.dy
        new_eta = eta - dt * divergence
        wet = depth + new_eta > dmin
        if sponge:
            new_eta = jnp.where(wet, new_eta * cell_factor, new_eta)
        return SWEState(
            time=state.time + dt,
            step=state.step + 1,
            elevation=new_eta,
            velocity_x=velocity_x,
            velocity_y=velocity_y,
            flux_x=flux_x,
            flux_y=flux_y,
            maximum_elevation=jnp.where(wet, jnp.maximum(state.maximum_elevation, new_eta), state.maximum_elevation),
        )

    return step


def cell_velocity(config: SWEConfig, state: SWEState, params: SWEParams) -> tuple[Array, Array]:
    """Depth-averaged velocity (m/s) at cell centres, ``(u, v)``, each ``(ny, nx)``; zero in dry cells.

    The face fluxes are averaged to the centre and divided by the total depth.
    """
    total = params.depth + state.elevation
    wet = total > config.minimum_depth
    safe = jnp.where(wet, total, 1.0)
    u = jnp.where(wet, 0.5 * (state.flux_x[:, :-1] + state.flux_x[:, 1:]) / safe, 0.0)
    v = jnp.where(wet, 0.5 * (state.flux_y[:-1, :] + state.flux_y[1:, :]) / safe, 0.0)
    return u, v


def water_volume(config: SWEConfig, state: SWEState, params: SWEParams) -> Array:
    """Volume of water on the grid (m³; m² per metre of width for a transect of unit dy): sum of ``max(h + eta, 0)``."""
    total = jnp.maximum(params.depth + state.elevation, 0.0)
    return total.sum() * config.grid.dx * config.grid.dy
