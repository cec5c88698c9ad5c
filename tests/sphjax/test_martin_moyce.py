"""Tests of the Martin & Moyce loader and the surge-front metrics (sphjax/martin_moyce.py)."""

import numpy as np
import pytest

from sphjax import martin_moyce as mm


@pytest.fixture(scope="module")
def data():
    return mm.load_martin_moyce()


def dense_history(data, scale=1.0, t_advance=0.0, t_max=3.5, n=2001):
    """A smooth-enough simulated history built from the data: Zs(T) = scale * Ze(T + t_advance)."""
    T_e, Z_e = data
    # include the data's knots (advanced) so that interpolating back at T_exp is exact
    T = np.union1d(np.linspace(0.0, t_max, n), T_e[T_e - t_advance >= 0] - t_advance)
    T = T[(T >= 0.0) & (T <= t_max)]
    # extend the data linearly past its last point so that advanced histories stay defined
    slope = (Z_e[-1] - Z_e[-2]) / (T_e[-1] - T_e[-2])
    Tx = np.append(T_e, T_e[-1] + 2.0)
    Zx = np.append(Z_e, Z_e[-1] + 2.0 * slope)
    return T, scale * np.interp(T + t_advance, Tx, Zx)


# ---- loader ----------------------------------------------------------------------------------


def test_load_shapes_and_content(data):
    T, Z = data
    assert T.shape == Z.shape and T.size >= 10
    assert T.dtype == np.float64 and Z.dtype == np.float64
    assert np.all(np.diff(T) > 0)
    assert T[0] == 0.0 and Z[0] == 1.0  # the column's front at rest, Z = x/a = 1
    assert np.all(np.diff(Z) > 0)  # the surge only advances
    # points inside the comparison window exist on both sides of T = 1.5
    sel = (T >= 0.4) & (T <= 3.0)
    assert sel.sum() >= 10


def test_load_explicit_path_equals_default(data, tmp_path):
    p = tmp_path / "mm.csv"
    p.write_text("# comment\nT,Z\n1.0,2.0\n0.5,1.5\n")
    T, Z = mm.load_martin_moyce(p)
    np.testing.assert_array_equal(T, [0.5, 1.0])  # sorted by T
    np.testing.assert_array_equal(Z, [1.5, 2.0])
    T2, Z2 = mm.load_martin_moyce(mm.default_csv_path())
    np.testing.assert_array_equal(T2, data[0])
    np.testing.assert_array_equal(Z2, data[1])


def test_load_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="martin_moyce_1952_n2.csv"):
        mm.load_martin_moyce(tmp_path / "nope.csv")


def test_load_bad_header(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("t,z\n0,1\n1,2\n")
    with pytest.raises(ValueError, match="header"):
        mm.load_martin_moyce(p)


def test_dimensionless_time():
    assert mm.dimensionless_time(0.68) == pytest.approx(0.68 * np.sqrt(2 * 9.81), rel=1e-12)
    assert mm.dimensionless_time(1.0, a=2.0, g=1.0) == pytest.approx(1.0)


# ---- front_rms -------------------------------------------------------------------------------


def test_rms_zero_for_the_data_itself(data):
    T, Z = dense_history(data)
    assert mm.front_rms(T, Z) == pytest.approx(0.0, abs=1e-12)
    # the experimental points themselves, as a coarse history
    assert mm.front_rms(*data) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("scale", [1.1, 0.9, 1.12])
def test_rms_is_relative(data, scale):
    T, Z = dense_history(data, scale=scale)
    assert mm.front_rms(T, Z) == pytest.approx(abs(scale - 1.0), rel=1e-9)


def test_rms_absolute_offset_is_weighted_by_one_over_Z(data):
    T, Z = dense_history(data)
    T_e, Z_e = data
    sel = (T_e >= 0.4) & (T_e <= 3.0)
    expected = np.sqrt(np.mean((0.2 / Z_e[sel]) ** 2))
    assert mm.front_rms(T, Z + 0.2) == pytest.approx(expected, rel=1e-9)


def test_shift_moves_the_figure_the_right_way(data):
    # a simulation that runs 0.175 ahead in T: Zs(T) = Ze(T + 0.175)
    T, Z = dense_history(data, t_advance=mm.GATE_SHIFT)
    unshifted = mm.front_rms(T, Z)
    shifted = mm.front_rms(T, Z, shift=mm.GATE_SHIFT)
    assert unshifted > 0.05
    assert shifted < 0.01 * unshifted + 1e-12
    # shifting the wrong way makes it worse
    assert mm.front_rms(T, Z, shift=-mm.GATE_SHIFT) > unshifted
    pair = mm.front_rms_pair(T, Z)
    assert pair == pytest.approx((unshifted, shifted))


def test_shift_lowers_the_figure_of_a_front_running_ahead(data):
    T, Z = dense_history(data, scale=1.12)
    assert mm.front_rms(T, Z, shift=mm.GATE_SHIFT) < mm.front_rms(T, Z)


def test_only_points_in_the_window_count(data):
    T, Z = dense_history(data)
    Z_bad = Z.copy()
    Z_bad[T < 0.3] *= 5.0  # outside the window (0.4 <= T_exp <= 3): ignored
    assert mm.front_rms(T, Z_bad) == pytest.approx(0.0, abs=1e-12)
    Z_bad2 = Z.copy()
    Z_bad2[(T > 1.0) & (T < 1.5)] *= 1.5  # inside: seen
    assert mm.front_rms(T, Z_bad2) > 0.05
    # a wider window sees the early error too
    assert mm.front_rms(T, Z_bad, t_range=(0.0, 3.0)) > 0.5


def test_history_too_short_is_refused(data):
    T, Z = dense_history(data, t_max=2.5)
    with pytest.raises(ValueError, match="covers"):
        mm.front_rms(T, Z)
    # with the gate shift the needed interval ends at 2.96 - 0.175 < 2.9: accepted
    T3, Z3 = dense_history(data, t_max=2.9)
    mm.front_rms(T3, Z3, shift=mm.GATE_SHIFT)
    with pytest.raises(ValueError, match="covers"):
        mm.front_rms(T3, Z3)


def test_bad_history_inputs(data):
    with pytest.raises(ValueError, match="increasing"):
        mm.front_rms([0.0, 2.0, 1.0, 3.0], [1, 2, 3, 4])
    with pytest.raises(ValueError, match="equally long"):
        mm.front_rms([0.0, 3.0], [1.0])
    with pytest.raises(ValueError, match="finite"):
        mm.front_rms([0.0, 3.0], [1.0, np.nan])


# ---- surge_front -----------------------------------------------------------------------------


def lattice(nx, ny, dx, x0=0.0, y0=0.0):
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    return x0 + (i.ravel() + 0.5) * dx, y0 + (j.ravel() + 0.5) * dx


def test_surge_front_of_a_rest_column():
    dx, a, x_left = 0.025, 1.0, 0.075
    x, y = lattice(40, 80, dx, x0=x_left)
    Z = mm.surge_front(x, y, np.ones(x.size, bool), dx, x_left=x_left, a=a)
    # near-floor rows (y <= 2 dx): two rows of 40 columns; 99.5th percentile of the column
    # centres by order statistics, written out: index q = 0.995 (n - 1) between sorted values
    xs = np.sort(x[y <= 2 * dx])
    q = 0.995 * (xs.size - 1)
    lo = int(np.floor(q))
    p995 = xs[lo] + (q - lo) * (xs[lo + 1] - xs[lo])
    assert Z == pytest.approx((p995 + dx / 2 - x_left) / a, rel=1e-12)
    # and that is within a particle spacing of the column's true right edge, Z = 1
    assert abs(Z - 1.0) < dx / a


def test_surge_front_ignores_walls_high_fluid_and_rare_spray():
    dx = 0.01
    xf, yf = lattice(300, 10, dx)  # fluid layer 3 a long (a = 1), 10 rows
    xw, yw = lattice(330, 3, dx, x0=-0.03, y0=-0.03)  # floor wall particles, below y = 0
    x_r = np.concatenate([xf, xw, [5.0, 5.0]])
    y_r = np.concatenate([yf, yw, [0.005, 0.5]])
    fluid = np.concatenate([np.ones(xf.size, bool), np.zeros(xw.size, bool), [True, True]])
    Z_clean = mm.surge_front(xf, yf, np.ones(xf.size, bool), dx)
    Z = mm.surge_front(x_r, y_r, fluid, dx)
    # walls (not fluid), the particle at y = 0.5 (above 2 dx) and one droplet out of 601 near
    # the floor (under 0.5 %) barely move the front
    assert Z == pytest.approx(Z_clean, abs=0.02)
    assert Z_clean == pytest.approx(3.0, abs=2 * dx)
    # ... but if all wall particles counted as fluid, walls reaching x = 3.27 would move it
    Z_walls = mm.surge_front(x_r, y_r, np.ones(x_r.size, bool), dx)
    assert Z_walls > Z_clean + 0.1


def test_surge_front_scales_with_a_and_x_left():
    dx = 0.02
    x, y = lattice(100, 5, dx)
    f = np.ones(x.size, bool)
    Z1 = mm.surge_front(x, y, f, dx)
    assert mm.surge_front(x + 0.7, y, f, dx, x_left=0.7) == pytest.approx(Z1, rel=1e-12)
    assert mm.surge_front(x, y, f, dx, a=2.0) == pytest.approx(Z1 / 2.0, rel=1e-12)


def test_surge_front_errors():
    with pytest.raises(ValueError, match="floor"):
        mm.surge_front([0.5], [0.5], [True], 0.01)
    with pytest.raises(ValueError, match="dx"):
        mm.surge_front([0.5], [0.0], [True], 0.0)
    with pytest.raises(ValueError, match="length"):
        mm.surge_front([0.5, 0.6], [0.0], [True], 0.01)


def test_definition_reads_the_peer_table_figures(data):
    # peer_dambreak.md: codes running ~12 % ahead score 0.118 unshifted and 0.035-0.038 with
    # T + 0.175. A history 12 % ahead of the data, stopped by the far wall (Z <= 4), must land
    # near both under the documented definition (relative RMS, Zs(T_exp - shift)).
    T, Z = dense_history(data, scale=1.12)
    Z = np.minimum(Z, 4.0)
    unshifted, shifted = mm.front_rms_pair(T, Z)
    assert unshifted == pytest.approx(0.118, abs=0.01)
    assert shifted == pytest.approx(0.037, abs=0.01)
