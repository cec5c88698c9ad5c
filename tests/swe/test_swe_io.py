"""The host driver: chunked runs, gauge and interface records in HDF5, and numerical failures reported."""

import json
import math

import h5py
import jax.numpy as jnp
import numpy as np
import pytest

from swe import (
    Boundaries,
    GaugeFile,
    Gauges,
    Grid,
    SWEConfig,
    SWEParams,
    initial_state,
    interpolate,
    run,
    simulate,
)

GRAVITY = 9.81
DEPTH = 20.0
GRID = Grid(nx=60, ny=12, dx=100.0)
CONFIG = SWEConfig(grid=GRID, time_step=1.0, boundaries=Boundaries(east="open", west="open"))
GAUGES = Gauges(
    points=((1550.0, 600.0), (4050.0, 600.0)),
    line_start=(3000.0, 100.0),
    line_end=(3000.0, 1100.0),
    line_points=5,
    cadence=3,
)
STEPS = 90


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A plane wave moving east, run in chunks of 30 steps with gauges written to HDF5."""
    x, _ = GRID.mesh()
    faces = np.arange(GRID.nx + 1) * GRID.dx
    eta = 0.2 * np.exp(-(((x - 2000.0) / 300.0) ** 2))
    velocity = np.sqrt(GRAVITY / DEPTH) * 0.2 * np.exp(-(((faces - 2000.0) / 300.0) ** 2))
    params = SWEParams(depth=jnp.full(GRID.shape, DEPTH, jnp.float32), manning=jnp.asarray(0.02))
    state = initial_state(
        CONFIG, params, jnp.asarray(eta, jnp.float32), jnp.asarray(np.tile(velocity, (GRID.ny, 1)), jnp.float32)
    )
    path = tmp_path_factory.mktemp("swe") / "run.h5"
    with GaugeFile(path, CONFIG, GAUGES, params, extra={"scene": "plane wave"}) as output:
        result = run(CONFIG, params, state, steps=STEPS, gauges=GAUGES, chunk_steps=30, output=output, progress=False)
        output.finish(result.state, params)
    return path, result, params, state


def test_chunked_run_equals_single_rollout(recorded):
    """Three chunks of 30 steps give the same state and records as one 90-step rollout."""
    _, result, params, state = recorded
    final, records = simulate(CONFIG, params, state, STEPS, GAUGES)
    assert result.failure is None
    np.testing.assert_allclose(result.state.elevation, final.elevation, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(result.records.line_velocity_x, records.line_velocity_x, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(
        result.times, CONFIG.time_step * GAUGES.cadence * np.arange(1, STEPS // GAUGES.cadence + 1)
    )


def test_gauge_file_schema_and_physics(recorded):
    """The HDF5 file holds the documented datasets with units and the config as JSON; the interface records
    a long wave crossing the line with u = eta sqrt(g / h), and the point gauges see it pass in turn."""
    path, result, _, _ = recorded
    with h5py.File(path, "r") as handle:
        assert handle.attrs["schema"] == "swe-gauges/1"
        config = json.loads(handle.attrs["config"])
        assert config["grid"]["nx"] == GRID.nx and config["time_step"] == CONFIG.time_step
        assert handle.attrs["scene"] == "plane wave"
        time = handle["time"][...]
        interface = handle["interface"]
        assert interface["elevation"].shape == (STEPS // GAUGES.cadence, GAUGES.line_points)
        assert interface["velocity_x"].attrs["units"] == "m/s"
        np.testing.assert_allclose(interface["distance"][...], np.linspace(0.0, 1000.0, 5))
        np.testing.assert_allclose(interface["still_water_depth"][...], DEPTH)
        eta = interface["elevation"][:, 2]
        u = interface["velocity_x"][:, 2]
        points = handle["points/elevation"][...]
        assert handle["fields/maximum_elevation"].shape == GRID.shape
    np.testing.assert_allclose(time, result.times)
    peak = int(np.argmax(eta))
    assert eta[peak] > 0.1
    assert u[peak] == pytest.approx(eta[peak] * math.sqrt(GRAVITY / DEPTH), rel=0.05)
    first, second = np.argmax(points[:, 0]), np.argmax(points[:, 1])
    assert first < peak < second


def test_interpolate_is_bilinear():
    """Gauge interpolation reproduces a linear field exactly."""
    x, y = GRID.mesh()
    field = jnp.asarray(3.0 + 0.01 * x - 0.02 * y)
    positions = np.array([[123.0, 456.0], [2050.0, 1010.0], [5900.0, 300.0]])
    np.testing.assert_allclose(
        interpolate(GRID, field, positions), 3.0 + 0.01 * positions[:, 0] - 0.02 * positions[:, 1], rtol=1e-5
    )


def test_run_reports_overflow_with_step_and_cell_and_keeps_last_good_state():
    """Values that overflow float32 are caught: the run stops at the first non-finite step, names the field
    and cell, and returns the last finite state instead of raising."""
    grid = Grid(nx=50, dx=0.5)
    params = SWEParams(depth=jnp.ones(grid.shape), manning=jnp.asarray(0.0))
    config = SWEConfig(grid=grid, time_step=0.25 / math.sqrt(GRAVITY * 1e30))
    state = initial_state(config, params, jnp.zeros(grid.shape).at[0, 20].set(1e30))
    result = run(config, params, state, steps=40, chunk_steps=10, progress=False)
    assert result.failure is not None
    assert result.failure.step == 1
    assert result.failure.cell[1] in (19, 20, 21)
    assert int(result.state.step) == 0
    assert np.all(np.isfinite(np.asarray(result.state.elevation)))
    with pytest.raises(RuntimeError, match="non-finite .* at step 1"):
        result.raise_for_failure()
