"""Okada (1985) surface displacement: the paper's check list, symmetries, singular lines, batching, refusals."""

import csv
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swe import Fault, Grid, fault_displacement, initial_elevation, okada_local

TABLE = Path(__file__).resolve().parents[1] / "data" / "okada_1985_table2_case2.csv"
CASE2 = dict(depth=4.0, dip=70.0, length=3.0, width=2.0)
SLIP_KEYS = {"strike": "strike_slip", "dip": "dip_slip", "tensile": "opening"}


def _table_rows():
    with TABLE.open() as handle:
        return list(csv.DictReader(line for line in handle if not line.startswith("#")))


def _unit(kind):
    slips = dict(strike_slip=0.0, dip_slip=0.0, opening=0.0)
    slips[SLIP_KEYS[kind]] = 1.0
    return slips


@pytest.mark.parametrize("row", _table_rows(), ids=lambda row: row["slip"])
def test_okada_case2_matches_table(row, x64):
    """Case 2 of Okada's Table 2 (x=2, y=3): displacements and their horizontal derivatives (by autodiff)
    agree with the published values to 3 significant figures."""
    slips = _unit(row["slip"])

    def displacement(x, y):
        return jnp.stack(okada_local(x, y, **CASE2, **slips))

    values = jax.jit(displacement)(2.0, 3.0)
    d_dx, d_dy = jax.jit(jax.jacfwd(displacement, argnums=(0, 1)))(2.0, 3.0)
    computed = {
        "ux": values[0],
        "uy": values[1],
        "uz": values[2],
        "dux_dx": d_dx[0],
        "duy_dx": d_dx[1],
        "duz_dx": d_dx[2],
        "dux_dy": d_dy[0],
        "duy_dy": d_dy[1],
        "duz_dy": d_dy[2],
    }
    for name, value in computed.items():
        expected = float(row[name])
        assert float(value) == pytest.approx(expected, rel=1e-3), name


DERIVATIVE_FAULT = dict(length=20e3, width=10e3)
DIFFERENCE_STEP = 10.0


def _derivative_points(dip, top):
    """Depth of the deep edge and observation points for a fault whose top edge is at depth ``top`` (m): on the
    lines through the side edges (x = 0, x = L: xi = 0), and for a buried fault on the line where the fault's plane
    meets the surface (q = 0; y = 0 above a vertical fault) and the line eta = 0 of the top edge, or for a fault
    breaking the surface on its trace's extensions (eta = q = 0), besides generic points."""
    length, width = DERIVATIVE_FAULT["length"], DERIVATIVE_FAULT["width"]
    sin, cos = np.sin(np.deg2rad(dip)), np.cos(np.deg2rad(dip))
    depth = top + width * sin
    xs = [-7e3, 0.0, 5e3, length, 27e3]
    if top > 0:
        plane = 0.0 if dip == 90.0 else depth * cos / sin
        top_line = width * cos - top * sin / cos
        ys = [-12e3, -3e3, plane, plane + 4e3, 15e3, top_line if abs(top_line) < 30e3 else 6e3]
        points = [(x, y) for y in ys for x in xs]
    else:
        trace = width * cos
        points = [(x, y) for y in (-12e3, -3e3, 6e3, trace + 4e3, 15e3) for x in xs]
        points += [(x, trace) for x in (-20e3, -7e3, -1e3, length + 7e3, length + 15e3)]
    return depth, np.array(points)


@jax.jit
def _displacement_and_derivative(points, tangents, dip, depth, slips):
    """Displacement at ``points`` and its derivative along ``tangents`` by forward-mode autodiff (one jit)."""

    def displacement(point):
        return jnp.stack(okada_local(point[0], point[1], depth=depth, dip=dip, **DERIVATIVE_FAULT, **slips))

    return jax.vmap(lambda point, tangent: jax.jvp(displacement, (point,), (tangent,)))(points, tangents)


def _autodiff_and_differences(points, dip, depth, slips):
    """``d(ux, uy, uz) / d(x, y)`` at ``points``, shape (n, 3, 2), by autodiff and by central differences with steps
    ``h`` and ``h / 2`` combined by Richardson extrapolation."""
    n = len(points)
    steps = np.array([DIFFERENCE_STEP, 0.5 * DIFFERENCE_STEP])
    shifts = steps[:, None, None, None] * np.eye(2)[None, :, None, :] * np.array([1.0, -1.0])[None, None, :, None]
    shifted = (points[None, None, None] + shifts[..., None, :]).reshape(-1, 2)
    tangents = np.concatenate([np.repeat(np.eye(2), n, axis=0), np.zeros_like(shifted)])
    all_points = np.concatenate([points, points, shifted])
    values, derivatives = (np.asarray(a) for a in _displacement_and_derivative(all_points, tangents, dip, depth, slips))
    autodiff = np.stack([derivatives[:n], derivatives[n : 2 * n]], axis=-1)
    values = values[2 * n :].reshape(2, 2, 2, n, 3)
    central = (values[:, :, 0] - values[:, :, 1]) / (2.0 * steps[:, None, None, None])
    return autodiff, np.moveaxis((4.0 * central[1] - central[0]) / 3.0, 0, -1)


@pytest.mark.parametrize("kind", list(SLIP_KEYS))
@pytest.mark.parametrize("dip", [10.0, 30.0, 45.0, 60.0, 80.0, 89.9, 90.0])
def test_okada_autodiff_matches_central_differences(dip, kind, x64):
    """The horizontal derivatives by autodiff equal central differences of the displacement, also on the lines where
    Okada's terms are singular but the field is smooth (a buried fault's q = 0 line, the side edges' lines, the
    trace's extensions) and at their crossings."""
    slips = _unit(kind)
    for top in (2e3, 0.0):
        depth, points = _derivative_points(dip, top)
        autodiff, differences = _autodiff_and_differences(points, dip, depth, slips)
        scale = float(np.abs(differences).max())
        np.testing.assert_allclose(autodiff, differences, rtol=1e-5, atol=1e-6 * scale, err_msg=f"top at {top} m")


def _grid_points():
    x = jnp.linspace(-20e3, 20e3, 41)
    return jnp.meshgrid(x, x, indexing="xy")


def test_okada_along_strike_symmetry(x64):
    """About the fault's centre along strike, uplift is even for dip slip and odd for strike slip."""
    a = jnp.linspace(0.5e3, 30e3, 12)[None, :]
    y = jnp.linspace(-15e3, 15e3, 7)[:, None]
    base = dict(depth=12e3, dip=35.0, length=40e3, width=20e3, opening=0.0)
    centre = 20e3
    uplift = jax.jit(
        lambda x, strike_slip, dip_slip: okada_local(x, y, strike_slip=strike_slip, dip_slip=dip_slip, **base)[2]
    )
    dip_plus, dip_minus = uplift(centre + a, 0.0, 1.0), uplift(centre - a, 0.0, 1.0)
    strike_plus, strike_minus = uplift(centre + a, 1.0, 0.0), uplift(centre - a, 1.0, 0.0)
    np.testing.assert_allclose(dip_plus, dip_minus, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(strike_plus, -strike_minus, rtol=1e-9, atol=1e-14)
    assert float(jnp.abs(dip_plus).max()) > 1e-3


def test_okada_thrust_lifts_hanging_wall_and_rotates_with_strike(x64):
    """A thrust (rake 90) lifts the sea floor above the hanging wall more than it lowers the foot wall side, and
    turning strike by 90 degrees turns the uplift pattern with it."""
    x, y = _grid_points()
    north = Fault(x=0.0, y=0.0, depth=10e3, strike=0.0, dip=30.0, rake=90.0, slip=5.0, length=20e3, width=10e3)
    east = Fault(x=0.0, y=0.0, depth=10e3, strike=90.0, dip=30.0, rake=90.0, slip=5.0, length=20e3, width=10e3)
    uplift = jax.jit(lambda fault: fault_displacement(fault, x, y)[2])
    uz_north, uz_east = uplift(north), uplift(east)
    assert float(uz_north.max()) > 1.5 * float(-uz_north.min()) > 0
    # striking north, the fault dips east: its up-dip edge, and the uplift peak above it, lie west of the centroid
    peak_x = float(x.ravel()[jnp.argmax(uz_north)])
    assert peak_x < 0.0
    # rotating strike by 90 degrees clockwise maps (x, y) -> (y, -x)
    np.testing.assert_allclose(uz_east, jnp.rot90(uz_north, k=1), atol=1e-10)


def test_okada_gradients_finite_at_trace_and_vertical_dip(x64):
    """Values and gradients stay finite on the singular lines: points on the trace and at the corners of a
    fault that breaks the surface, and a vertical fault (dip = 90 degrees), which matches a nearly vertical one."""
    width, dip = 10e3, 60.0
    top_depth = 0.0
    fault = dict(length=20e3, width=width, dip=dip, strike_slip=1.0, dip_slip=2.0, opening=0.5)
    depth = top_depth + width * np.sin(np.deg2rad(dip))
    trace_y = width * np.cos(np.deg2rad(dip))
    xs = jnp.array([0.0, 5e3, 10e3, 20e3, 25e3])

    def uplift(x, y, depth, dip):
        return okada_local(x, y, depth=depth, **{**fault, "dip": dip})[2]

    grads = jax.jit(jax.vmap(jax.grad(uplift, argnums=(0, 1, 2, 3)), in_axes=(0, None, None, None)))(
        xs, trace_y, depth, dip
    )
    values = jax.jit(jax.vmap(uplift, in_axes=(0, None, None, None)))(xs, trace_y, depth, dip)
    assert np.all(np.isfinite(values))
    for grad in grads:
        assert np.all(np.isfinite(grad))

    vertical = dict(length=20e3, width=width, strike_slip=1.0, dip_slip=1.0, opening=0.0)
    y = jnp.linspace(-10e3, 10e3, 9)
    vertical_uplift = jax.jit(lambda y, dip: okada_local(7e3, y, depth=12e3, dip=dip, **vertical)[2])
    at_90 = vertical_uplift(y, 90.0)
    near_90 = vertical_uplift(y, 90.0 - 1e-5)
    gradient_dip = jax.jit(jax.vmap(jax.grad(vertical_uplift, argnums=(0, 1)), in_axes=(0, None)))(y, 90.0)
    np.testing.assert_allclose(at_90, near_90, atol=1e-5 * float(jnp.abs(at_90).max()))
    assert all(np.all(np.isfinite(g)) for g in gradient_dip)


def test_okada_batched_faults_equal_sum_of_single_faults(x64):
    """Many faults: ``initial_elevation`` of a batch (vmap) equals the sum over a Python loop of single faults."""
    grid = Grid(nx=30, ny=20, dx=2e3, x0=-30e3, y0=-20e3)
    parameters = dict(
        x=[-5e3, 4e3, 10e3],
        y=[0.0, 3e3, -6e3],
        depth=[8e3, 10e3, 12e3],
        strike=[10.0, 20.0, 200.0],
        dip=[15.0, 30.0, 90.0],
        rake=[90.0, 60.0, 0.0],
        slip=[3.0, 1.5, 2.0],
        length=[15e3, 12e3, 10e3],
        width=[8e3, 6e3, 9e3],
    )
    batch = Fault(**{k: jnp.asarray(v) for k, v in parameters.items()})
    summed = sum(initial_elevation(Fault(**{k: v[i] for k, v in parameters.items()}), grid) for i in range(3))
    np.testing.assert_allclose(initial_elevation(batch, grid), summed, rtol=1e-10, atol=1e-13)


def test_okada_horizontal_contribution_on_slope():
    """With ``horizontal=True`` the east displacement over a uniform eastward-deepening slope adds
    ``u_east * dh/dx`` to the uplift."""
    grid = Grid(nx=40, ny=30, dx=1e3, x0=-20e3, y0=-15e3)
    x, _ = grid.mesh()
    slope = 0.05
    depth = jnp.asarray(1000.0 + slope * x)
    fault = Fault(x=0.0, y=0.0, depth=8e3, strike=0.0, dip=20.0, rake=90.0, slip=4.0, length=20e3, width=10e3)
    vertical_only = initial_elevation(fault, grid)
    with_horizontal = initial_elevation(fault, grid, depth, horizontal=True)
    east = jax.jit(fault_displacement)(fault, jnp.asarray(x), jnp.asarray(grid.mesh()[1]))[0]
    np.testing.assert_allclose(with_horizontal - vertical_only, slope * east, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize(
    "change, field",
    [
        (dict(x=500e3), "Fault.x"),
        (dict(dip=0.0), "Fault.dip"),
        (dict(dip=95.0), "Fault.dip"),
        (dict(width=-1.0), "Fault.width"),
        (dict(depth=100.0), "Fault.depth"),
        (dict(slip=float("nan")), "Fault.slip"),
    ],
)
def test_okada_refuses_bad_faults(change, field):
    """Faults outside the grid, with dips outside (0, 90], negative sizes, a top edge above the surface or NaN
    slip are refused before anything is computed, naming the field."""
    grid = Grid(nx=20, ny=20, dx=1e3, x0=-10e3, y0=-10e3)
    fault = dict(x=0.0, y=0.0, depth=10e3, strike=0.0, dip=30.0, rake=90.0, slip=1.0, length=10e3, width=5e3)
    with pytest.raises(ValueError, match=field):
        initial_elevation(Fault(**{**fault, **change}), grid)
