"""experiments.floating_box writes its files and metrics."""

import json

import h5py

from experiments import floating_box


def test_floating_box_run_writes_outputs(tmp_path):
    metrics_path = tmp_path / "metrics.json"
    floating_box.main(["--time", "0.2", "--out", str(tmp_path), "--json", str(metrics_path)])
    metrics = json.loads(metrics_path.read_text())
    assert metrics["failure"] is None
    assert abs(metrics["draft_error"]) < 0.5
    with h5py.File(tmp_path / "floating_box.h5") as f:
        assert f["body/position"].shape == (len(f["body/time"]), 2)
        assert f["body/draft"].attrs["units"] == "m"
    assert (tmp_path / "floating_box.png").stat().st_size > 0
    assert (tmp_path / "snapshot.png").stat().st_size > 0
