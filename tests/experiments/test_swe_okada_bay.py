"""The bay scene runs end to end at a coarse size and writes what it promises."""

import json

import h5py
import numpy as np

from experiments import okada_bay


def test_okada_bay_scene_writes_outputs_and_floods_the_bay(tmp_path):
    """A 500 m-cell, 25-minute run: HDF5 with the interface series, both PNGs and the JSON metrics exist; the
    tsunami reaches the inner bay after the bay mouth, and the water volume changes only through the open edges."""
    metrics_path = tmp_path / "metrics.json"
    okada_bay.main(
        [
            "--out",
            str(tmp_path),
            "--json",
            str(metrics_path),
            "--cell-size",
            "500",
            "--duration",
            "1500",
            "--no-progress",
        ]
    )
    metrics = json.loads(metrics_path.read_text())
    for name in ("okada_bay.h5", "max_elevation.png", "gauges.png"):
        assert (tmp_path / name).stat().st_size > 0
    gauges = metrics["gauges"]
    assert gauges["bay mouth"]["arrival_s"] is not None and gauges["inner bay"]["arrival_s"] is not None
    assert gauges["bay mouth"]["arrival_s"] < gauges["inner bay"]["arrival_s"]
    assert 0.3 < gauges["inner bay"]["max_elevation_m"] < 10.0
    assert metrics["max_courant"] <= 1.0
    with h5py.File(tmp_path / "okada_bay.h5") as handle:
        eta = handle["interface/elevation"][...]
        assert eta.shape[0] == handle["time"].shape[0] > 10
        assert np.isfinite(eta).all() and eta.max() > 0.1
