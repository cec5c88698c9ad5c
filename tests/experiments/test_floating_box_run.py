"""experiments.floating_box writes its files and metrics (a wiring check of the experiment's outputs).

The draft itself is validated in `test_rigid_fluid_float.py` (2 s at H/4 and H/8 against ρ_b H / ρ_w). Here the
run is 0.2 s, under half the heave period 2π √(ρ_b H / (ρ_w g)) = 0.45 s of a body released at its analytic draft,
so its draft error is a transient, not an accuracy: the test checks that the metric is what the written series
gives, and holds the transient to its measured size (below) so that a body that sinks or jumps at the start fails.
"""

import json

import h5py
import numpy as np
import pytest

from experiments import floating_box

EQUILIBRIUM = 0.05  # m: ρ_b H / ρ_w for the default 500 kg/m³ and H = 0.1 m


def test_floating_box_run_writes_outputs(tmp_path):
    metrics_path = tmp_path / "metrics.json"
    floating_box.main(["--time", "0.2", "--out", str(tmp_path), "--json", str(metrics_path)])
    metrics = json.loads(metrics_path.read_text())
    assert metrics["failure"] is None
    assert metrics["equilibrium_draft_m"] == pytest.approx(EQUILIBRIUM, rel=1e-12)
    with h5py.File(tmp_path / "floating_box.h5") as f:
        assert f["body/position"].shape == (len(f["body/time"]), 2)
        assert f["body/draft"].attrs["units"] == "m"
        time, draft = f["body/time"][:], f["body/draft"][:]
    late = time > time[-1] / 2
    assert metrics["mean_draft_m"] == pytest.approx(np.mean(draft[late]), rel=1e-6)
    assert metrics["draft_error"] == pytest.approx(np.mean(draft[late]) / EQUILIBRIUM - 1.0, abs=1e-6)
    # the transient after 0.2 s at H/4: measured −3.0 %; bound 5 % (margin 2 points). A buoyancy 10 % off would
    # swing the body about 5 mm further from its start by then, −10 % or more on this mean
    assert abs(metrics["draft_error"]) < 0.05
    assert (tmp_path / "floating_box.png").stat().st_size > 0
    assert (tmp_path / "snapshot.png").stat().st_size > 0
